"""Vision: camera calibration, membrane apex, LED events, tracking, and a ground-truth renderer.

Modules
-------
calibrate   checkerboard calibration, undistortion, the membrane plane's scale, camera JSON
apex        segmentation and sub-pixel apex of the membrane; heights above the baseline
led         LED level in a region and its rising-edge times (for clock synchronisation)
track       a video or a folder of frames -> ``t_s, h_mm, quality, led_level`` CSV
render      synthetic side-view frames and checkerboard views with ground truth
"""

from softact.vision import apex, calibrate, led, render, track

__all__ = ["apex", "calibrate", "led", "render", "track"]
