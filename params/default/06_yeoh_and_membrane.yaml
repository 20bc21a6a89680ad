terms: 3
weighting: relative
radius_mm: 10.0
thickness_mm: 0.5
apex_stretch_max: 4.0
n_curve: 50
plateau_bar: 0.08
plateau_mm: [8.5, 14.0]
peak_mm: 25.7
peak_bar: 0.19
calibration_model: exact
calibration_points: 40
calibration_steps: 800
