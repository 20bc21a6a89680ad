# CI: a 4 x 4 corner of the grid that still contains seed 000's (28, 30), in one process
data_source: auto
run_name: ""
noise_p_bar: 0.0005
noise_h_mm: 0.1
noise_seed: 0
settle_s: 2.0
smooth_window: 5
poly_degree: 6
np_range: "4:28:8"
nd_range: "0:30:10"
r_schemes: ["power:1.4"]
d_schemes: ["power:1.25"]
lam_play: [0.0001]
lam_dz: [0.0001]
starts: 2
seed: 0
jobs: 1
