# CI: record a short two-loop characterisation live on the virtual rig (about 80 s of rig time,
# a second of wall time), so the whole path (client, recorder, sync, merge) runs
port: "sim://"
record: true
run_name: "virtual_characterisation_seed7"
loops: [0.12, 0.06]
step: 0.01
dwell_s: 2.0
seed: 3
progress: false
