# Seed 001 SBPSA on the twin: the full protocol (Eq. 17 sweep of 1257 s, three Eq. 12 periods),
# four controllers point-to-point and on all six tracking cases, a 16-point fixed-PID grid.
seed: 1
sweep: {a_bar: 0.15, a0_bar: 0.19, T0_s: 628.3185307179587}
sweep_skip_s: 20.0
excitation_b_bar: [0.30, 0.18, 0.24]
excitation_T_s: [8.0, 6.0, 10.0]
excitation_periods: 3
degree: 5
n_samples: 1001
n_play: 6
n_poly: 2
r_max: 0.3
controllers: [proposed, open-loop, smc, pid]
settings: {}
p2p_duration_s: 8.0
cases: [sine 1, sine 2, sine 3, triangle 1, triangle 2, triangle 3]
track_controllers: [proposed, open-loop, smc, pid]
track_duration_s: 20.0
pid_grid_kp: [0.2, 0.3, 0.4, 0.5]
pid_grid_ki: [3.0, 4.0, 5.0, 6.0]
pid_grid_duration_s: 4.0
