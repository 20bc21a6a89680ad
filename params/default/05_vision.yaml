seed: 0
n_views: 15
h_step_mm: 0.1
noise_sigma: 3.0
overlay_heights: [0.0, 6.0, 14.0, 22.0]
looks_step_mm: 0.25
looks_show_mm: 12.0
