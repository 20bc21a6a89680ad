# CI: both trajectories, the two feedforward controllers, one trial each; models identified from
# the bundled virtual-rig characterisation (not taken from notebook 02), so that the checked
# numbers do not depend on other notebooks having run
port: "sim://"
model_source: "bundled"
mpi_model_file: ""
poly_model_file: ""
bundled_run: ""
characterisation_seed: 100
trajectories: ["full", "half"]
controllers: ["poly", "mpi"]
inverses: ["bisection", "exact"]
published_model: true
trials: 1
seed: 0
dwell_s: 5.0
settle_s: 2.5
eps_mm: 0.05
pid_gains: [0.001, 0.0005, 0.0]
progress: false
interactive: false      # batch: the explorer cells draw their default view, no widgets
