"""Rig I/O benchmark: the virtual rig's speed on ``sim://`` and the sample rate over a pty.

1. ``sim://``: the full six-loop characterisation of seed 000 (about 1,650 s of rig time)
   through the client, the recorder and the sync, in simulated seconds per wall second.
   Baseline in the same run: the virtual rig alone (firmware + twin + camera stepped directly,
   no link, client or files). Target: at least 200x real time (the protocol in under 10 s).
2. pty: ``softact rig-sim --pty`` in its own process at real time, the client on the tty;
   the sample rate measured from the host's arrival times. Target: 7.5 Hz within 1 %.

Run: ``.venv/bin/python bench/rig.py [--repeats 3] [--pty-seconds 24]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from softact import paths
from softact.rig import protocol as P
from softact.rig.client import RigClient
from softact.rig.characterise import characterise
from softact.protocols.seed000 import SETUP
from softact.rig.virtual_rig import VirtualRig


def sim_full(repeats: int) -> tuple[list[float], float]:
    walls, sim_s = [], 0.0
    for k in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = characterise("sim://", seed=7, loops=SETUP.loops_bar, step=SETUP.step_bar,
                               dwell_s=SETUP.dwell_s, out_dir=Path(tmp) / "run", progress=False)
            walls.append(time.perf_counter() - t0)
            assert res.status == "complete", res.meta["message"]
            sim_s = float(res.pressure["t_s"].iloc[-1])
    return walls, sim_s


def sim_rig_alone(repeats: int) -> tuple[list[float], float]:
    st = SETUP.staircase()
    walls = []
    for _ in range(repeats):
        rig = VirtualRig(seed=7)
        t0 = time.perf_counter()
        cid = 0

        def send(verb, *args):
            nonlocal cid
            cid = cid % 65535 + 1
            rig.receive(P.format_command(verb, cid, *args))

        send("STREAM", 1, 7.5)
        ends = np.append(st.t_s[1:], st.duration_s)
        for t_start, t_end, p in zip(st.t_s, ends, st.p_bar):
            rig.run_until(int(t_start * 1e6), stop_on_output=False)
            send("SET", float(p))
            for t in np.arange(t_start + 0.3, t_end, 0.3):  # heartbeat and camera hand-over
                rig.run_until(int(t * 1e6), stop_on_output=False)
                send("PING")
                rig.poll_camera()
            rig.take_output()
        walls.append(time.perf_counter() - t0)
    return walls, st.duration_s


def pty_rate(seconds: float) -> list[tuple[float, float]]:
    proc = subprocess.Popen([sys.executable, "-m", "softact", "rig-sim", "--pty", "--seed", "7"],
                            cwd=paths.project_root(), stdout=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        arrivals, device = [], []

        def listener(rx):
            if isinstance(rx.msg, P.Sample):
                arrivals.append(rx.t_host_s)
                device.append(rx.t_dev_s)

        with RigClient(path) as rig:
            rig.add_listener(listener)
            rig.stream(True, 7.5)
            rig.sleep(seconds)
            lost = rig.stats.lost_samples
        assert lost == 0, f"{lost} samples lost on the pty"
    finally:
        proc.terminate()
        proc.wait(10)
    windows = []
    a, d = np.array(arrivals), np.array(device)
    for chunk_a, chunk_d in zip(np.array_split(a, 3), np.array_split(d, 3)):
        windows.append(((chunk_a.size - 1) / (chunk_a[-1] - chunk_a[0]),
                        (chunk_d.size - 1) / (chunk_d[-1] - chunk_d[0])))
    return windows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pty-seconds", type=float, default=24.0)
    args = ap.parse_args()

    walls, sim_s = sim_full(args.repeats)
    base_walls, base_sim = sim_rig_alone(args.repeats)
    wall, base = statistics.median(walls), statistics.median(base_walls)
    speed, base_speed = sim_s / wall, base_sim / base
    print(f"sim:// full characterisation ({sim_s:.0f} s of rig time, {args.repeats} runs): "
          f"median {wall:.2f} s wall -> {speed:.0f}x real time "
          f"(runs: {', '.join(f'{w:.2f}' for w in walls)} s)")
    print(f"  baseline, virtual rig alone: median {base:.2f} s -> {base_speed:.0f}x; "
          f"full path / baseline = {speed / base_speed:.2f}")
    print(f"  target: >= 200x and < 10 s for the protocol -> "
          f"{'met' if speed >= 200 and wall < 10 else 'NOT met'}")

    windows = pty_rate(args.pty_seconds)
    host = [w[0] for w in windows]
    rate = statistics.median(host)
    print(f"pty: {args.pty_seconds:.0f} s at a nominal 7.5 Hz, 3 windows: host-measured "
          f"{', '.join(f'{r:.4f}' for r in host)} Hz (median {rate:.4f} Hz, "
          f"{100 * (rate / 7.5 - 1):+.3f} % vs nominal); device clock "
          f"{statistics.median(w[1] for w in windows):.4f} Hz")
    print(f"  target: 7.5 Hz within 1 % -> {'met' if abs(rate / 7.5 - 1) <= 0.01 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
