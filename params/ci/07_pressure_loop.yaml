# CI: coarse tuning grids, shorter square wave
dt_s: 0.001
accumulator_ml: 300.0
small_accumulator_ml: 10.0
pid_kp: [8.0, 32.0, 128.0]
pid_ki: [10.0, 40.0, 160.0]
pid_kd: [0.0]
fuzzy_e_scale: [5.0, 20.0]
fuzzy_de_scale: [10.0, 50.0]
alpha: [0.12, 0.08, 0.15]
fuzzy_update: recursive
k_bounds: [0.2, 5.0]
pre_s: 3.0
window_s: 10.0
staircase_s: 45.0
square_s: 40.0
