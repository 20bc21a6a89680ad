"""``softact characterise`` (record a characterisation) and ``softact rig-sim`` (the virtual rig
on a pseudo-terminal)."""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

from softact.errors import UsageError, show
from softact.files import check_output_dir
from softact.identify.excitation import WAVEFORMS
from softact.protocols.seed000 import SETUP
from softact.rig.characterise import characterise
from softact.rig.record import FileCamera
from softact.rig.run_folder import RUN_FILES
from softact.rig.faults import Faults
from softact.rig.transport import PtyServer
from softact.rig.virtual_rig import VirtualRig
from softact.vision.live import run_camera, serve_rig_frames

__all__ = ["cli_characterise", "cli_rig_sim", "parse_faults", "add_camera_options"]

#: The continuous waveforms' options: waveform parameter -> (flag, type, help).
_WAVE_OPTIONS = {
    "low": ("--low", float, "lowest set point, bar (sine 0, am-sine and random 0.01)"),
    "high": ("--high", float, "highest set point, bar (0.2)"),
    "freq_hz": ("--freq", float, "sine frequency, Hz (sine 0.1, am-sine 1)"),
    "cycles": ("--cycles", float, "sine cycles (sine 3, am-sine 40)"),
    "depth": ("--depth", float, "am-sine: share of the swing the amplitude loses (0.8)"),
    "envelopes": ("--envelopes", float, "am-sine: shrink-and-grow cycles of the amplitude (2)"),
    "duration_s": ("--duration", float, "random: duration, s (120)"),
    "step_bar": ("--step-std", float, "random: standard deviation of a step, bar (0.005)"),
    "update_hz": ("--update-hz", float, "set-point updates per second (20)"),
    "seed": ("--wave-seed", int, "random: seed of the walk (0)"),
}
_WAVE_TAKES = {"sine": ("low", "high", "freq_hz", "cycles", "update_hz"),
               "am-sine": ("low", "high", "freq_hz", "cycles", "depth", "envelopes", "update_hz"),
               "random": ("low", "high", "duration_s", "step_bar", "update_hz", "seed")}


def add_camera_options(parser, during: str) -> None:
    """The camera options of a command that records on the rig; ``during`` names what."""
    parser.add_argument("--camera", default=None, help="camera CSV (t_cam_s,h_mm,led) written by "
                        f"a camera program during {during}, e.g. rig-sim --pty --camera-csv FILE "
                        "(default: the virtual camera on sim://, none on a serial port)")
    parser.add_argument("--camera-device", default=None,
                        help=f"live camera tracked during {during} (the position feedback of "
                        "mpi+pid): index, /dev/videoN, URL or realsense[:SERIAL] (with "
                        "--camera-settings)")
    parser.add_argument("--camera-settings", default=None, help="tracking settings for "
                        "--camera-device (softact track --save-settings, or a tracked CSV's .json)")


def _characterise_cmd(args) -> int:
    out = check_output_dir(args.out, option="--out")
    held = [name for name in RUN_FILES if (out / name).exists()]
    if held and not args.overwrite:
        raise UsageError(f"--out {out}: already holds a run ({', '.join(held)}); use --overwrite "
                         f"to replace it")
    params = {}
    if args.waveform != "staircase":
        takes = _WAVE_TAKES[args.waveform]
        for name, (flag, _, _) in _WAVE_OPTIONS.items():
            value = getattr(args, flag[2:].replace("-", "_"))
            if value is None:
                continue
            if name not in takes:
                raise UsageError(f"{flag} does not apply to --waveform {args.waveform} (it takes "
                                 + ", ".join(_WAVE_OPTIONS[n][0] for n in takes) + ")")
            params[name] = value
    try:
        loops = [float(x) for x in args.loops.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--loops {args.loops!r}: expected comma-separated peak pressures in "
                         f"bar, e.g. 0.2,0.15") from None
    camera = run_camera(args.camera, args.camera_device, args.camera_settings)
    if args.camera:
        if not Path(args.camera).is_file():
            print(f"waiting for the camera file {args.camera} (not there yet)", file=sys.stderr)
        camera = FileCamera(args.camera)
    res = characterise(args.port, loops=loops, step=args.step, dwell_s=args.dwell,
                       peak_dwell_s=args.peak_dwell, out_dir=out, seed=args.seed,
                       camera=camera, progress=not args.no_progress, p_max_bar=args.p_max,
                       wave=args.waveform, wave_params=params, rate_hz=args.rate_hz)
    c = res.meta["counts"]
    fw_max = (res.meta.get("firmware") or {}).get("p_max_bar")
    limit = args.p_max if fw_max is None else min(args.p_max, fw_max)
    print(f"{res.status}: {out} - {args.waveform}, {c['samples_recorded']} samples at "
          f"{args.rate_hz:g} Hz, {c['camera_frames']} camera frames, {c['lost_samples']} lost, "
          f"{c['lines_corrupt']} corrupt lines; pressure limit {limit:g} bar (--p-max "
          f"{args.p_max:g}, firmware p_max {show(fw_max)})"
          + (f"; {res.meta['message']}" if res.meta["message"] else ""))
    if "error" in res.meta.get("sync", {}):
        print(f"sync: {res.meta['sync']['error']}")
    if not c["camera_frames"]:
        print(f"no camera frames: {args.camera} received none (is the camera program writing "
              f"it, header {FileCamera.header})" if args.camera else
              "no camera frames: only sim:// has a built-in camera. On a serial port pass "
              f"--camera FILE, the CSV ({FileCamera.header}) your camera program writes during "
              "the run; for `softact rig-sim --pty`, start it with --camera-csv FILE and pass "
              "the same FILE")
    for warning in res.meta.get("warnings", []):
        print(f"softact characterise: warning: {warning}", file=sys.stderr)
    missing_table = bool(args.camera) and res.meta.get("table") is None
    return 0 if res.status == "complete" and not missing_table else 1


def cli_characterise(parser) -> None:
    """``softact characterise``: record a characterisation (staircase or continuous)."""
    parser.add_argument("--port", default="sim://", help="serial URL: sim:// (default), a pty "
                        "path or /dev/ttyACM0")
    parser.add_argument("--waveform", choices=WAVEFORMS, default="staircase",
                        help="staircase (seed 000's protocol, default), sine, am-sine "
                             "(amplitude-modulated sine with nested minor loops) or random "
                             "(random walk)")
    parser.add_argument("--rate-hz", type=float, default=SETUP.rate_hz,
                        help="sample rate asked of the firmware, Hz (default 7.5, at most 50)")
    parser.add_argument("--p-max", type=float, default=SETUP.p_range_bar[1],
                        help="host pressure limit, bar; every set point must lie within it")
    s = parser.add_argument_group("staircase")
    s.add_argument("--loops", default=",".join(f"{x:g}" for x in SETUP.loops_bar),
                   help="peak pressures of the loops, bar (comma-separated)")
    s.add_argument("--step", type=float, default=SETUP.step_bar, help="pressure step, bar")
    s.add_argument("--dwell", type=float, default=SETUP.dwell_s, help="hold per step, s")
    s.add_argument("--peak-dwell", type=float, default=None, help="extra hold at the peak, "
                   "s (default: --dwell)")
    c = parser.add_argument_group("continuous waveforms (defaults: softact.identify.excitation)")
    for flag, kind, text in _WAVE_OPTIONS.values():
        c.add_argument(flag, type=kind, default=None, help=text)
    parser.add_argument("--seed", type=int, default=None, help="seed for a sim:// port")
    add_camera_options(parser, "the run")
    parser.add_argument("--out", required=True, help="run folder to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_characterise_cmd)


def parse_faults(text: str) -> Faults:
    """``rig-sim --faults`` text: ``NAME=VALUE`` pairs separated by commas.

    Examples
    --------
    >>> parse_faults("txdrop=1.0,stall=5:2").txdrop
    1.0
    """
    pairs = [kv for kv in text.split(",") if kv.strip()]
    if any("=" not in kv for kv in pairs):
        raise UsageError(f"--faults {text!r}: expected NAME=VALUE pairs separated by commas, "
                         f"e.g. drop=0.01,stall=5:2; names: {list(Faults.QUERY_NAMES)}")
    try:
        return Faults.from_query(dict(kv.strip().split("=", 1) for kv in pairs))
    except ValueError as exc:
        raise UsageError(f"--faults {text!r}: {exc}") from None


def _rig_sim(args) -> int:
    if not args.pty:
        raise UsageError("use --pty (in-process, open the sim:// URL instead)")
    faults = parse_faults(args.faults)
    rig = VirtualRig(seed=args.seed, faults=faults)
    frames = None
    server = PtyServer(rig, camera_csv=args.camera_csv,
                       flush_s=None if args.frames_port is None else 0.01)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(server.path, flush=True)
    if args.frames_port is not None:
        frames = serve_rig_frames(rig, port=args.frames_port, settings=args.frames_settings,
                                  seed=args.seed)
        print(frames.url, flush=True)
    print(f"rig-sim: virtual HBMA rig (seed {args.seed}) on {server.path}; Ctrl-C to stop",
          file=sys.stderr, flush=True)
    print(f"rig-sim: camera log {args.camera_csv} (pass it to the host: --camera "
          f"{args.camera_csv})" if args.camera_csv else "rig-sim: no camera log: hosts on this "
          "port record no camera frames (use --camera-csv FILE, then the host's --camera FILE)",
          file=sys.stderr, flush=True)
    try:
        server.serve(stop, args.duration)
    finally:
        server.close()
        if frames is not None:
            frames.close()
    if server.bytes_dropped:
        print(f"rig-sim: {server.bytes_dropped} bytes written while no host read them were lost",
              file=sys.stderr)
    if server.faults_applied:
        print("rig-sim: faults injected: " + ", ".join(
            f"{k} {n}" for k, n in sorted(server.faults_applied.items())), file=sys.stderr)
    return 0


def cli_rig_sim(parser) -> None:
    """``softact rig-sim --pty``: the virtual rig on a pseudo-terminal at real time."""
    parser.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal "
                        "and print its path (required)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--camera-csv", default=None, help="write the camera log here")
    parser.add_argument("--faults", default="", help="link faults, e.g. drop=0.01,flip=0.01,"
                        "junk=0.01,split=1,txdrop=0.05,stall=5:2,cut=60 "
                        "(see softact.rig.faults.Faults)")
    parser.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    parser.add_argument("--frames-port", type=int, default=None, help="also serve camera frames "
                        "rendered from the twin as MJPEG on http://127.0.0.1:PORT/frames.mjpg "
                        "(0: any free port; the URL is printed after the tty path)")
    parser.add_argument("--frames-settings", default=None, help="write the tracking settings of "
                        "those frames here (for --camera-settings)")
    parser.set_defaults(func=_rig_sim)
