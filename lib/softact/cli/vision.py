"""``softact calibrate`` and ``softact track`` (recordings and live cameras)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

from softact.cli import argument_type
from softact.errors import MissingFileError
from softact.files import check_output_file
from softact.vision.apex import Baseline, Roi
from softact.vision.calibrate import (PlaneScale, calibrate_camera, load_camera, parse_pattern,
                                      plane_from_checkerboard, save_camera)
from softact.vision.segment import COLOUR_NAMES, METHODS
from softact.vision.track import (FrameSource, TrackConfig, load_settings, save_settings,
                                  track_frames)

__all__ = ["cli_calibrate", "cli_track"]


_roi = argument_type(Roi.parse)
_pattern = argument_type(parse_pattern)


def cli_calibrate(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact calibrate``."""
    parser.add_argument("images", nargs="+", help="checkerboard images")
    parser.add_argument("--pattern", type=_pattern, default=(9, 6),
                        help="inner corners COLUMNSxROWS (default 9x6)")
    parser.add_argument("--square-mm", type=float, required=True, help="square side, mm")
    parser.add_argument("--out", required=True, help="camera JSON to write")
    parser.add_argument("--plane-image", help="image of the same board held in the membrane "
                                              "plane: stores the plane's pose (pixel-to-mm scale)")
    parser.add_argument("--plane-baseline-mm", help="where the undeformed membrane's apex lies on "
                        "that board, X,Y mm in board coordinates (columns, rows from the first "
                        "inner corner): stored, so track projects it as the baseline")
    parser.add_argument("--plane-baseline-tol-mm", type=float, default=0.1,
                        help="how well that point is known, mm (default 0.1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run_calibrate)


def _run_calibrate(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    if args.plane_image and not Path(args.plane_image).is_file():
        raise MissingFileError(f"--plane-image {args.plane_image}: no such file")
    cal = calibrate_camera(args.images, args.pattern, args.square_mm, progress=not args.no_progress)
    plane = None
    if args.plane_image:
        import cv2

        image = cv2.imread(args.plane_image, cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError(f"{args.plane_image}: unreadable image")
        plane = plane_from_checkerboard(image, cal.intrinsics, args.pattern, args.square_mm,
                                        source=Path(args.plane_image).name)
        if args.plane_baseline_mm:
            if not (math.isfinite(args.plane_baseline_tol_mm) and args.plane_baseline_tol_mm >= 0):
                raise ValueError(f"--plane-baseline-tol-mm must be >= 0, "
                                 f"got {args.plane_baseline_tol_mm}")
            plane = dataclasses.replace(plane, baseline_mm=_pair(args.plane_baseline_mm,
                                                                 "--plane-baseline-mm"),
                                        baseline_tol_mm=args.plane_baseline_tol_mm)
    elif args.plane_baseline_mm:
        raise ValueError("--plane-baseline-mm needs --plane-image (the board in the plane)")
    save_camera(args.out, cal.intrinsics, cal, plane)
    k = cal.intrinsics
    print(f"used {len(cal.per_image_rms_px)} images, skipped {len(cal.skipped)}")
    for name, why in cal.skipped:
        print(f"  skipped {name}: {why}")
    for name, rms in cal.per_image_rms_px:
        print(f"  {name}: {rms:.3f} px")
    print(f"reprojection RMS {cal.rms_px:.3f} px")
    print(f"fx {k.fx:.2f} fy {k.fy:.2f} cx {k.cx:.2f} cy {k.cy:.2f} px; "
          f"dist {', '.join(f'{d:.4g}' for d in k.dist)}")
    if plane is not None:
        print(f"plane: {plane.px_per_mm(k):.4f} px/mm (+-{100 * plane.rel_uncertainty:.3f} %)")
        if plane.baseline_mm is not None:
            px = plane.baseline_px(k)
            print(f"plane baseline {list(plane.baseline_mm)} mm on the board -> "
                  f"({px[0]:.2f}, {px[1]:.2f}) px in the image")
    print(f"wrote {args.out}")
    return 0


def _pair(text: str, option: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{option} {text!r}: expected X,Y") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{option} {text!r}: not finite")
    return x, y


def cli_track(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact track``."""
    parser.add_argument("source", nargs="?", help="video file or folder of frames (or --device)")
    parser.add_argument("--device", help="live camera instead: index (0), /dev/videoN, rtsp:// "
                                         "or http(s):// URL, or realsense[:SERIAL]")
    parser.add_argument("--camera", help="camera JSON from softact calibrate")
    parser.add_argument("--roi", type=_roi, help="membrane region x,y,w,h (pixels)")
    parser.add_argument("--led-roi", type=_roi, help="LED region x,y,w,h (pixels)")
    parser.add_argument("--settings", help="take camera, ROIs, segmentation and baseline options "
                                           "from a settings file (--save-settings, or a tracked "
                                           "CSV's .json) instead")
    parser.add_argument("--out", required=True, help="position CSV to write")
    parser.add_argument("--save-settings", help="write the settings used here, for --settings and "
                                                "--camera-settings of characterise/run-controller")
    parser.add_argument("--fps", type=float, default=30.0,
                        help="frame rate for folders without timestamps.csv (default 30)")
    parser.add_argument("--timestamps", help="CSV of per-frame times: frame,t_s (video) or "
                                             "file,t_s (folder)")
    parser.add_argument("--segment", default=None, choices=METHODS,
                        help="segmentation: auto (default: learned from the frames, says which), "
                             "colour, brightness, difference")
    parser.add_argument("--colour", help="membrane colour: a name (" + ", ".join(COLOUR_NAMES) +
                                         ") or HSV ranges H0-H1,S0-S1,V0-V1 (OpenCV: H 0-179)")
    parser.add_argument("--reference", help="image of the undeformed membrane (difference "
                                            "segmentation)")
    parser.add_argument("--baseline-frames", type=int, default=None,
                        help="first frames looked at for the baseline and the look (default 15)")
    parser.add_argument("--baseline-px", help="known baseline apex X,Y in pixels")
    parser.add_argument("--clamp-offset-mm", type=float, help="undeformed membrane's top above "
                        "the rigid cover/base edge in the ROI, mm (default 0, checked)")
    parser.add_argument("--baseline-spread-px", type=float, default=None,
                        help="largest spread of the first frames' apex rows for a first-frames "
                             "baseline (default 0.5)")
    parser.add_argument("--px-per-mm", type=float,
                        help="scale in the membrane plane, if the camera file has no plane")
    parser.add_argument("--duration", type=float, help="live: stop after this many seconds "
                                                       "(default: Ctrl-C or end of stream)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run_track)


_SETTINGS_CONFLICTS = ("camera", "roi", "led_roi", "segment", "colour", "reference",
                       "baseline_frames", "baseline_px", "clamp_offset_mm", "baseline_spread_px",
                       "px_per_mm")


def _config(args: argparse.Namespace) -> TrackConfig:
    """The tracking configuration from the command line (or ``--settings``)."""
    if args.settings:
        given = [f"--{n.replace('_', '-')}" for n in _SETTINGS_CONFLICTS
                 if getattr(args, n) is not None]
        if given:
            raise ValueError(f"--settings gives the tracking options; drop {', '.join(given)}")
        return load_settings(args.settings)
    if not args.camera or args.roi is None:
        raise ValueError("give --camera and --roi (or --settings FILE)")
    cam = load_camera(args.camera)
    intr = cam.intrinsics
    if args.px_per_mm is not None:
        if not (math.isfinite(args.px_per_mm) and args.px_per_mm > 0):
            raise ValueError(f"--px-per-mm must be > 0, got {args.px_per_mm}")
        plane = PlaneScale(rvec=(math.pi, 0.0, 0.0), tvec=(0.0, 0.0, intr.fx / args.px_per_mm),
                           method="reference", rel_uncertainty=0.0, source="--px-per-mm")
    elif cam.plane is not None:
        plane = cam.plane
    else:
        raise ValueError(f"{args.camera}: no plane scale; run softact calibrate with --plane-image "
                         f"or pass --px-per-mm")
    baseline = None
    if args.baseline_px:
        x, y = _pair(args.baseline_px, "--baseline-px")
        baseline = Baseline(x_px=x, y_px=y, y_whole_px=float(round(y)), n=0, spread_px=0.0,
                            source="given")
    reference = None
    if args.reference:
        import cv2

        reference = cv2.imread(args.reference, cv2.IMREAD_COLOR)
        if reference is None:
            raise ValueError(f"--reference {args.reference}: unreadable image")
    return TrackConfig(roi=args.roi, intrinsics=intr, plane=plane, led_roi=args.led_roi,
                       baseline=baseline, baseline_frames=args.baseline_frames or 15,
                       colour=args.colour, segment=args.segment or "auto", reference=reference,
                       clamp_offset_mm=args.clamp_offset_mm,
                       baseline_spread_px=args.baseline_spread_px or 0.5)


def _report(counts: dict[str, int], setup, out: str) -> None:
    text = ", ".join(f"{q} {n}" for q, n in sorted(counts.items()))
    print(f"{sum(counts.values())} frames: {text}")
    if setup is not None:
        b = setup.baseline
        print(f"segmentation: {setup.segmentation.source}")
        unc = "" if b.uncertainty_px != b.uncertainty_px else f" +- {b.uncertainty_px:.2f} px"
        print(f"baseline ({b.source}): ({b.x_px:.2f}, {b.y_px:.2f}) px{unc}; {b.detail}")
        for note in setup.notes:
            print(f"note: {note}")
    print(f"wrote {out} and {Path(out).with_suffix('.json')}")


def _run_track(args: argparse.Namespace) -> int:
    if (args.source is None) == (args.device is None):
        raise ValueError("give a video or folder, or --device for a live camera (not both)")
    if args.duration is not None and not (args.device and args.duration > 0):
        raise ValueError("--duration applies to --device, and must be > 0")
    check_output_file(args.out, option="--out")
    check_output_file(Path(args.out).with_suffix(".json"), option="--out (its .json sidecar)")
    config = _config(args)
    if args.save_settings:
        save_settings(args.save_settings, config, args.reference)
    if args.device is not None:
        return _run_live(args, config)
    source = FrameSource(args.source, fps=args.fps, timestamps=args.timestamps)
    res = track_frames(source, config, out=args.out, progress=not args.no_progress,
                       source=str(args.source))
    _report(res.counts, res.setup, args.out)
    return 0


def _run_live(args: argparse.Namespace, config: TrackConfig) -> int:
    import signal
    import threading

    from softact.vision.live import LiveCamera, open_capture

    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    live = LiveCamera(open_capture(args.device), config)
    try:
        live.start(args.out)
        print(f"tracking {args.device} into {args.out}; Ctrl-C to stop", flush=True)
        t_end = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set() and not live.wait(0.2):
            live.poll()
            if t_end is not None and time.monotonic() >= t_end:
                break
    finally:
        live.close()
        signal.signal(signal.SIGINT, previous)
    s = live.stats()
    fps = "" if s["fps_measured"] is None else f" at {s['fps_measured']:.1f} fps"
    print(f"live: {s['frames']} frames{fps}, largest gap {1e3 * s['max_gap_s']:.1f} ms, tracking "
          f"{s['process_ms_median'] or 0:.2f} ms per frame (median)")
    _report(live.counts, live.tracker.setup if live.tracker else None, args.out)
    if live.error:
        raise ValueError(live.error)
    return 0
