# CI: the full protocol is cheap for the rate-independent model
loops: [0.20, 0.15, 0.13, 0.12, 0.11, 0.08]
step: 0.005
dwell_s: 5.0
eps_mm: 0.05
max_iter: 64
sweep_step_mm: 0.01
interactive: false      # batch: the explorer cells draw their default view, no widgets
