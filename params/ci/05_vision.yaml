seed: 0
n_views: 8
h_step_mm: 1.0
noise_sigma: 3.0
overlay_heights: [0.0, 22.0]
looks_step_mm: 1.0
looks_show_mm: 12.0
