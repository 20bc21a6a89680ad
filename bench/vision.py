"""Vision benchmarks: calibration, apex accuracy over 0..22 mm, every membrane look with the
automatic baseline, live tracking headroom and replay gaps, tracking and rendering speed.

Run: ``.venv/bin/python bench/vision.py`` (``--quick`` skips the full 48,000-frame run and uses a
coarser height step for the looks). Every figure is measured here on rendered frames with ground
truth (640 x 480, 8.2 px/mm unless stated, default noise: Gaussian sigma 3 grey levels, blur
0.8 px, lighting gradient and vignetting), printed with its target and the ratio to a baseline
measured in the same run (the whole-pixel topmost point of the same segmentation; for live
tracking, the 30 fps frame interval). Speeds are for one core (OpenCV limited to one thread) and
medians of repeated runs.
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
from softact.vision import live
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


def looks_section(step_mm: float) -> None:
    """Every look, both baseline paths, default options: median / max error against targets."""
    hs = np.round(np.arange(0.0, 22.0 + 1e-9, step_mm), 4)
    heights = np.concatenate([np.zeros(15), hs])
    print(f"membrane looks, default options (automatic segmentation and baseline), heights 0..22 mm "
          f"step {step_mm} mm after 15 frames at 0; targets: median <= 0.03 mm, max <= 0.1 mm")
    print(f"  {'look':28s} {'px/mm':>5s} {'undeformed':10s} {'baseline':8s} {'segment':10s} "
          f"{'median':>7s} {'max':>7s} {'whole-px median':>15s} {'flat':>4s}")
    worst = (0.0, 0.0)
    for name in render.LOOKS:
        for offset, ppm, label in ((1.0, 8.2, "above"), (0.0, 8.8, "flush")):
            scene, cam = render.look(name, membrane_offset_mm=offset), render.CameraModel(px_per_mm=ppm)
            rng = np.random.default_rng(11)
            frames = [tr.Frame(i, i / 30, render.render_frame(h, False, scene, cam, rng), "")
                      for i, h in enumerate(heights)]
            cfg = tr.TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale())
            res = tr.track_frames(frames, cfg)
            t = res.table
            measured = t["quality"].isin(ap.MEASURED).to_numpy()
            err = np.abs(t["h_mm"].to_numpy() - heights)[measured]
            # the same segmentation's whole-pixel topmost row, same baseline
            seg, floor = res.setup.segmentation, res.setup.floor_px
            whole = []
            base = res.setup.baseline
            for f, h in zip(frames[15:], hs):
                a = ap.find_apex(f.image, cfg.roi, segmentation=seg, floor_px=floor)
                if a.ok:
                    whole.append(abs(ap.height_mm([[a.x_px, a.y_whole_px]], (base.x_px, base.y_px),
                                                  cam.intrinsics, cam.plane_scale())[0] - h))
            flat = int((t["quality"] == "flat").sum())
            worst = (max(worst[0], float(np.median(err))), max(worst[1], float(err.max())))
            print(f"  {name:28s} {ppm:5.1f} {label:10s} {base.source:8s} {seg.method:10s} "
                  f"{np.median(err):7.4f} {err.max():7.4f} {np.median(whole):15.4f} {flat:4d}"
                  f"{'' if measured.all() else f'  ({(~measured).sum()} frames not measured)'}")
    print(f"  worst look: median {worst[0]:.4f} mm, max {worst[1]:.4f} mm (targets 0.03 / 0.1: "
          f"{0.03 / worst[0]:.1f}x / {0.1 / worst[1]:.1f}x inside)")


def live_section(frames_n: int) -> None:
    """Live path: tracking time per frame against the 30 fps interval; a video replayed at 30
    fps through LiveCamera: frames recorded, gaps between their host-clock stamps."""
    scene, cam = render.Scene(), render.CameraModel()
    rng = np.random.default_rng(12)
    n = frames_n
    hs = np.concatenate([np.zeros(15), 9.0 - 9.0 * np.cos(np.linspace(0, 6 * np.pi, n - 15))])
    on = (np.arange(n) // 45) % 3 == 1
    frames = [render.render_frame(h, o, scene, cam, rng) for h, o in zip(hs, on)]
    cfg = tr.TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale(),
                         led_roi=render.led_roi(scene, cam))
    with tempfile.TemporaryDirectory() as d:
        video = Path(d) / "replay.avi"
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
        for f in frames:
            writer.write(f)
        writer.release()

        def per_frame_csv():   # what the live tracking thread does per frame: track, write, flush
            tracker = tr.Tracker(cfg)
            with open(Path(d) / "t.csv", "w") as fh:
                for i, f in enumerate(frames):
                    for row in tracker.push(tr.Frame(i, i / 30, f, "")):
                        fh.write(tr.format_row(row) + "\n")
                        fh.flush()
            return tracker

        per_frame_csv()
        tracker = tr.Tracker(cfg)
        for i, f in enumerate(frames[:15]):
            tracker.push(tr.Frame(i, i / 30, f, ""))
        times = []
        with open(Path(d) / "t.csv", "w") as fh:
            for i, f in enumerate(frames[15:], start=15):
                t0 = time.perf_counter()
                for row in tracker.push(tr.Frame(i, i / 30, f, "")):
                    fh.write(tr.format_row(row) + "\n")
                    fh.flush()
                times.append(time.perf_counter() - t0)
        t_frame = float(np.median(times))
        print("live tracking, one core:")
        print(f"  per frame (apex + LED + CSV row written and flushed): median {1e3 * t_frame:.2f} ms, "
              f"99th percentile {1e3 * np.percentile(times, 99):.2f} ms -> {1 / t_frame:.0f} frames/s, "
              f"{(1 / 30) / t_frame:.1f}x the 30 fps frame interval (target >= 5x)")
        camera = live.LiveCamera(live.ReplayCapture(video), cfg)
        t0 = time.monotonic()
        camera.start(Path(d) / "live.csv")
        while not camera.wait(0.13):
            camera.poll()
        camera.close()
        wall = time.monotonic() - t0
        table = tr.read_track(Path(d) / "live.csv")
        gaps = np.diff(table["t_s"].to_numpy())
        st = camera.stats()
        print(f"  {n} frames replayed at 30 fps through LiveCamera ({wall:.1f} s): {len(table)} rows "
              f"written, {st['dropped'] + st['dropped_by_capture']} dropped; gaps between host-clock "
              f"stamps: median "
              f"{1e3 * np.median(gaps):.2f} ms, largest {1e3 * gaps.max():.2f} ms (target <= one frame "
              f"interval, 33.33 ms); stamps from the {st['stamps']} (its capture times), frames read "
              f"at most {1e3 * st['max_read_delay_s']:.1f} ms after capture; tracking "
              f"{st['process_ms_median']:.2f} ms per frame (median), setup {st['process_ms_max']:.0f} "
              f"ms once")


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
    looks_section(0.25 if args.quick else 0.05)
    live_section(150 if args.quick else 300)
    speed_section(full=not args.quick)
    render_section()


if __name__ == "__main__":
    main()
