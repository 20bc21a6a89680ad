# seed 000's experiments on the virtual rig: both trajectories, three controllers, five trials each
port: "sim://"
model_source: "auto"
mpi_model_file: ""
poly_model_file: ""
bundled_run: ""
characterisation_seed: 100
trajectories: ["full", "half"]
controllers: ["poly", "mpi", "mpi+pid"]
inverses: ["bisection", "exact"]
published_model: true
trials: 5
seed: 0
dwell_s: 5.0
settle_s: 2.5
eps_mm: 0.05
pid_gains: [0.001, 0.0005, 0.0]
progress: false
interactive: false      # batch: the explorer cells draw their default view, no widgets
