# make ui-check: notebook 03 cut short (one trajectory, seed 000's two controllers, two trials each),
# enough to replay and quick on a fresh machine
model_source: "bundled"
trajectories: ["half"]
controllers: ["poly", "mpi"]
inverses: ["bisection"]
published_model: false
trials: 2
interactive: true
