"""Command-line entries ``softact calibrate`` and ``softact track``.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(prog="softact track")
>>> cli_track(p)
>>> args = p.parse_args(["frames/", "--camera", "camera.json", "--roi", "172,96,297,256",
...                      "--out", "position.csv"])
>>> args.roi, args.fps
(Roi(x=172, y=96, w=297, h=256), 30.0)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from softact.errors import MissingFileError
from softact.files import check_output_file
from softact.vision.apex import Baseline, Roi
from softact.vision.calibrate import (PlaneScale, calibrate_camera, load_camera, parse_pattern,
                                      plane_from_checkerboard, save_camera)
from softact.vision.track import FrameSource, TrackConfig, track_frames

__all__ = ["cli_calibrate", "cli_track"]


def _roi(text: str) -> Roi:
    try:
        return Roi.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _pattern(text: str) -> tuple[int, int]:
    try:
        return parse_pattern(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cli_calibrate(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact calibrate``."""
    parser.add_argument("images", nargs="+", help="checkerboard images")
    parser.add_argument("--pattern", type=_pattern, default=(9, 6),
                        help="inner corners COLUMNSxROWS (default 9x6)")
    parser.add_argument("--square-mm", type=float, required=True, help="square side, mm")
    parser.add_argument("--out", required=True, help="camera JSON to write")
    parser.add_argument("--plane-image", help="image of the same board held in the membrane "
                                              "plane: stores the plane's pose (pixel-to-mm scale)")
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
    print(f"wrote {args.out}")
    return 0


def cli_track(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact track``."""
    parser.add_argument("source", help="video file or folder of frames")
    parser.add_argument("--camera", required=True, help="camera JSON from softact calibrate")
    parser.add_argument("--roi", type=_roi, required=True, help="membrane region x,y,w,h (pixels)")
    parser.add_argument("--led-roi", type=_roi, help="LED region x,y,w,h (pixels)")
    parser.add_argument("--out", required=True, help="position CSV to write")
    parser.add_argument("--fps", type=float, default=30.0,
                        help="frame rate for folders without timestamps.csv (default 30)")
    parser.add_argument("--timestamps", help="CSV of per-frame times: frame,t_s (video) or "
                                             "file,t_s (folder)")
    parser.add_argument("--colour", default="red", help="membrane colour (red, green, blue, dark, "
                                                        "bright)")
    parser.add_argument("--baseline-frames", type=int, default=15,
                        help="undeformed frames at the start used for the baseline (default 15)")
    parser.add_argument("--baseline-px", help="known baseline apex X,Y in pixels instead")
    parser.add_argument("--px-per-mm", type=float,
                        help="scale in the membrane plane, if the camera file has no plane")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run_track)


def _run_track(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    check_output_file(Path(args.out).with_suffix(".json"), option="--out (its .json sidecar)")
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
        try:
            x, y = (float(v) for v in args.baseline_px.split(","))
        except ValueError:
            raise ValueError(f"--baseline-px {args.baseline_px!r}: expected X,Y") from None
        baseline = Baseline(x_px=x, y_px=y, y_whole_px=float(round(y)), n=0, spread_px=0.0)
    source = FrameSource(args.source, fps=args.fps, timestamps=args.timestamps)
    config = TrackConfig(roi=args.roi, intrinsics=intr, plane=plane, led_roi=args.led_roi,
                         baseline=baseline, baseline_frames=args.baseline_frames,
                         colour=args.colour)
    res = track_frames(source, config, out=args.out, progress=not args.no_progress,
                       source=str(args.source))
    counts = ", ".join(f"{q} {n}" for q, n in sorted(res.counts.items()))
    print(f"{len(res.table)} frames: {counts}")
    print(f"wrote {args.out} and {Path(args.out).with_suffix('.json')}")
    if res.baseline is None:
        print("no baseline: no frame gave a usable apex; check --roi and --colour")
        return 1
    return 0
