# The full seed 000 grid: n_p 1..31 x n_d 0..30, two starts each (1,922 fits)
data_source: auto
run_name: ""
noise_p_bar: 0.0005
noise_h_mm: 0.1
noise_seed: 0
settle_s: 2.0
smooth_window: 5
poly_degree: 6
np_range: "1:31"
nd_range: "0:30"
r_schemes: ["power:1.4"]
d_schemes: ["power:1.25"]
lam_play: [0.0001]
lam_dz: [0.0001]
starts: 2
seed: 0
jobs: 2
val_noise_mm: 0.5
val_cycles: 8
val_fraction: 0.4
val_np_range: "2,4,8,16,31"
val_nd_range: "0,5,10,30"
interactive: false      # batch: the explorer cell draws its default view, no widgets
