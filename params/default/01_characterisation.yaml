# Default: load the bundled virtual-rig characterisation (data/runs/virtual_characterisation_seed7)
port: "sim://"
record: false
run_name: "virtual_characterisation_seed7"
loops: [0.20, 0.15, 0.13, 0.12, 0.11, 0.08]
step: 0.005
dwell_s: 5.0
seed: 7
progress: false
