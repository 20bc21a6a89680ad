"""Vision: camera calibration, membrane segmentation and apex, baseline, LED events, tracking of
recordings and live cameras, and a ground-truth renderer.

Modules
-------
calibrate   checkerboard calibration, the membrane plane's scale (and baseline), camera JSON
segment     segmentation of any membrane look: colour, brightness, difference from a reference
apex        sub-pixel apex of the segmented membrane; heights above the baseline
baseline    the baseline measured (given, calibrated plane, clamp edge, flat first frames) or refused
led         LED level in a region and its switch and blink times (for clock synchronisation)
track       a video or a folder of frames -> ``t_s, h_mm, quality, led_level`` CSV
live        live cameras tracked in real time; an MJPEG frame server
render      synthetic side-view frames and checkerboard views with ground truth

OpenCV's SIMD code paths differ by CPU at about 1e-7 relative; ``SOFTACT_CPU_BASELINE=1`` (set by
``make run`` and the notebook checks) switches them off, so every x86-64 machine computes the same
numbers (tracking is then slower).
"""

import os

import cv2

if os.environ.get("SOFTACT_CPU_BASELINE") == "1":
    cv2.setUseOptimized(False)

from softact.vision import apex, baseline, calibrate, led, live, render, segment, track

__all__ = ["apex", "baseline", "calibrate", "led", "live", "render", "segment", "track"]
