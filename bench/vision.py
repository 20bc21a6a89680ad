"""Vision benchmarks: calibration accuracy, apex accuracy over 0..22 mm, tracking and rendering speed.

Run: ``.venv/bin/python bench/vision.py`` (``--quick`` skips the full 48,000-frame run). Every
figure is measured here on rendered frames with ground truth (640 x 480, 8.2 px/mm, default
noise: Gaussian sigma 3 grey levels, blur 0.8 px, lighting gradient and vignetting), printed with
the target of the vision issue and the ratio to a baseline measured in the same run (the
whole-pixel topmost point of the same segmentation). Speeds are for one core (OpenCV limited to
one thread) and medians of repeated runs.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from softact.vision import apex as ap
from softact.vision import calibrate as cal
from softact.vision import led as ld
from softact.vision import render
from softact.vision import track as tr
from _timing import median_time


def whole_pixel_apex(frame: np.ndarray, roi: ap.Roi) -> tuple[float, float]:
    """Baseline: the same segmentation, whole-pixel topmost point (median x of the tied points)."""
    score = ap.colour_score(roi.crop(frame), "red")
    _, mask = cv2.threshold(score, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = max(contours, key=cv2.contourArea).reshape(-1, 2)
    top = pts[:, 1].min()
    return float(np.median(pts[pts[:, 1] == top, 0]) + roi.x), float(top + roi.y)


def calibration_section(runs: int, views: int) -> cal.Intrinsics:
    true = cal.Intrinsics()
    scene, cam = render.Scene(), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    roi_box = (roi.x, roi.y, roi.x + roi.w - 1, roi.y + roi.h - 1)
    errs, box_d, roi_d, full_d, full_k3, rms = [], [], [], [], [], []
    first = None
    for seed in range(runs):
        rng = np.random.default_rng(100 + seed)
        imgs = [render.render_checkerboard(true, p, rng) for p in render.checkerboard_views(true, views, rng)]
        c = cal.calibrate_camera(imgs, (9, 6), 5.0)
        c3 = cal.calibrate_camera(imgs, (9, 6), 5.0, k3=True)
        k = c.intrinsics
        first = first or k
        errs.append(max(abs(getattr(k, n) / getattr(true, n) - 1) for n in ("fx", "fy", "cx", "cy")))
        box_d.append(cal.distortion_difference_px(true, k, region=c.corner_box_px))
        roi_d.append(cal.distortion_difference_px(true, k, region=roi_box))
        full_d.append(cal.distortion_difference_px(true, k))
        full_k3.append(cal.distortion_difference_px(true, c3.intrinsics))
        rms.append(c.rms_px)
    print(f"calibration, {runs} runs x {views} rendered 9x6 boards (k1 k2 p1 p2):")
    print(f"  focal lengths and principal point: worst error {100 * max(errs):.3f} % "
          f"(median {100 * np.median(errs):.3f} %; target <= 0.5 %)")
    print(f"  distortion mapping: worst {max(box_d):.3f} px where the boards were seen, "
          f"{max(roi_d):.3f} px over the membrane ROI (stated tolerances 0.25 px and 0.1 px); "
          f"{max(full_d):.2f} px over the whole image (its corners are extrapolated); "
          f"with k3 free {max(full_k3):.2f} px")
    print(f"  reprojection RMS median {np.median(rms):.3f} px")
    return first


def heights_of(points, base, intr, plane) -> np.ndarray:
    return ap.height_mm(points, base, intr, plane)


def apex_section(calibrated: cal.Intrinsics) -> float:
    scene, cam = render.Scene(), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    rng = np.random.default_rng(7)
    hs = np.round(np.arange(0.0, 22.0 + 1e-9, 0.05), 4)
    base_frames = [render.render_frame(0.0, False, scene, cam, rng) for _ in range(15)]
    frames = [render.render_frame(h, False, scene, cam, rng) for h in hs]
    base = ap.find_baseline(base_frames, roi)
    base_whole = np.median([whole_pixel_apex(f, roi) for f in base_frames], axis=0)
    apices = [ap.find_apex(f, roi) for f in frames]
    assert all(a.ok for a in apices)
    sub = np.array([[a.x_px, a.y_px] for a in apices])
    whole = np.array([whole_pixel_apex(f, roi) for f in frames])

    planes = {"true camera and plane": (cam.intrinsics, cam.plane_scale())}
    plane_img = render.render_plane_board(cam, np.random.default_rng(8))
    planes["calibrated camera, board in the plane"] = (
        calibrated, cal.plane_from_checkerboard(plane_img, calibrated, (9, 6), 5.0))
    v = int(round(cam.project([[0.0, -scene.membrane_offset_mm - 8.0]])[0, 1]))
    left, right = cal.reference_edges(base_frames[0], (v - 4, v + 5), (40, 600))
    planes["calibrated camera, 58 mm cover as reference"] = (
        calibrated, cal.plane_from_reference(calibrated, left, right, 58.0, length_tol_mm=0.05))
    print(f"apex over 0..22 mm ({len(hs)} frames, {cam.px_per_mm} px/mm, noise sigma "
          f"{scene.noise_sigma}, blur {scene.blur_sigma_px} px; baseline from 15 undeformed frames):")
    sigma = float("nan")
    for name, (intr, plane) in planes.items():
        e_sub = np.abs(heights_of(sub, (base.x_px, base.y_px), intr, plane) - hs)
        e_whole = np.abs(heights_of(whole, base_whole, intr, plane) - hs)
        if sigma != sigma:
            sigma = float(np.std(heights_of(sub, (base.x_px, base.y_px), intr, plane) - hs))
        print(f"  {name} (scale +-{100 * plane.rel_uncertainty:.3f} %): median {np.median(e_sub):.4f} mm, "
              f"max {e_sub.max():.4f} mm (targets <= 0.05 / 0.2); whole-pixel baseline median "
              f"{np.median(e_whole):.4f}, max {e_whole.max():.4f} mm; ratio "
              f"{np.median(e_whole) / np.median(e_sub):.1f}x median, {e_whole.max() / e_sub.max():.1f}x max")
    print(f"  error standard deviation (true camera): {sigma:.4f} mm "
          f"(render.position_only's default noise_mm is 0.005)")
    return sigma


def speed_section(full: bool) -> None:
    scene, cam = render.Scene(), render.CameraModel()
    roi, led_roi = render.membrane_roi(scene, cam), render.led_roi(scene, cam)
    rng = np.random.default_rng(9)
    n = 480
    hs = np.concatenate([np.zeros(15), np.linspace(0, 22, n - 15)])
    on = (np.arange(n) // 20) % 2 == 1
    frames = [render.render_frame(h, o, scene, cam, rng) for h, o in zip(hs, on)]

    def per_frame():
        for f in frames:
            ap.find_apex(f, roi)
            ld.led_level(f, led_roi)

    def baseline():
        for f in frames:
            whole_pixel_apex(f, roi)
            ld.led_level(f, led_roi)

    t = median_time(per_frame, 5) / n
    tb = median_time(baseline, 5) / n
    print("tracking speed, one core, 640 x 480:")
    print(f"  apex + LED: {1 / t:.0f} frames/s ({1e3 * t:.2f} ms; target >= 300 frames/s); "
          f"whole-pixel baseline {1 / tb:.0f} frames/s (sub-pixel costs {t / tb:.2f}x)")
    cfg = tr.TrackConfig(roi, cam.intrinsics, cam.plane_scale(), led_roi=led_roi)
    with tempfile.TemporaryDirectory() as d:
        count = 48_000 if full else 4_800

        def cycled():
            for i in range(count):
                yield tr.Frame(i, i / 30.0, frames[i % n], "")

        t0 = time.perf_counter()
        res = tr.track_frames(cycled(), cfg, out=Path(d) / "p.csv", total=count)
        dt = time.perf_counter() - t0
        assert res.counts.get("ok") == count
        label = "full characterisation" if full else "a tenth of a characterisation"
        print(f"  track_frames over {count:,} in-memory frames ({label}, CSV written): {dt:.1f} s, "
              f"{count / dt:.0f} frames/s -> 48,000 frames in {48_000 / (count / dt):.0f} s "
              f"(target < 180 s)")
        video = Path(d) / "run.avi"
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
        for f in frames:
            writer.write(f)
        writer.release()

        def decode_only():
            cap = cv2.VideoCapture(str(video))
            while cap.read()[0]:
                pass
            cap.release()

        td = median_time(decode_only, 3) / n
        tv = median_time(lambda: tr.track_frames(tr.FrameSource(video), cfg, out=Path(d) / "v.csv"),
                         3) / n
        print(f"  from an MJPG video, decoding included: {1 / tv:.0f} frames/s "
              f"(decoding alone {1 / td:.0f} frames/s; lossless FFV1 decodes far slower)")


def render_section() -> None:
    scene, cam = render.Scene(), render.CameraModel()
    rng = np.random.default_rng(10)
    hs = np.linspace(0, 22, 50)

    def frames():
        for h in hs:
            render.render_frame(h, True, scene, cam, rng)

    quiet = render.Scene(noise_sigma=0.0)

    def quiet_frames():
        for h in hs:
            render.render_frame(h, True, quiet, cam, None)

    t = median_time(frames, 5) / hs.size
    tq = median_time(quiet_frames, 5) / hs.size
    tp = median_time(lambda: render.position_only(np.full(48_000, 5.0), np.zeros(48_000), scene, cam,
                                                  rng), 5)
    print(f"rendering, one core: {1e3 * t:.1f} ms per 640 x 480 frame ({1 / t:.0f} frames/s); "
          f"without noise {1e3 * tq:.1f} ms (the Gaussian noise is the rest); "
          f"position_only fast mode: 48,000 samples in {1e3 * tp:.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4,800 instead of 48,000 tracked frames")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    print(f"cores available {len(os.sched_getaffinity(0))}; OpenCV threads {cv2.getNumThreads()}")
    calibrated = calibration_section(runs=5, views=15)
    apex_section(calibrated)
    speed_section(full=not args.quick)
    render_section()


if __name__ == "__main__":
    main()
