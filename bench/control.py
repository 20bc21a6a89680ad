"""Control benchmarks: MPI feedforward commands per second in Python, and the instructions per
inverse command of the exported C code (valgrind's callgrind counts instructions, so the figure is
repeatable on a loaded machine).

Run: ``.venv/bin/python bench/control.py``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from softact import embedded, paper
from softact.control.feedforward import MPIFeedforward

HERE = Path(__file__).resolve().parent


def python_feedforward(model, targets) -> tuple[float, float]:
    """Commands/s issuing one command per call (as a control loop does) and in one batch."""
    state = model.initial_state()
    model.invert(targets[:10])  # compile
    t0 = time.perf_counter()
    for t in targets:
        state = model.invert([t], state).state
    per_call = targets.size / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    model.invert(targets)
    batch = targets.size / (time.perf_counter() - t0)
    return per_call, batch


def controller_commands(model, targets) -> float:
    """Commands/s through ``MPIFeedforward.command`` (clamp, inverse, state and iteration log)."""
    ff = MPIFeedforward(model, allow_non_invertible=True)
    ff.command(float(targets[0]))
    ff.reset()
    t0 = time.perf_counter()
    for t in targets:
        ff.command(float(t))
    return targets.size / (time.perf_counter() - t0)


def callgrind_instructions(exe: Path, *args: str) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe),
                        *args], check=True, capture_output=True, text=True)
        text = out.read_text()
    match = re.search(r"^(?:summary|totals):\s+(\d+)", text, re.M)
    return int(match.group(1))


def c_instructions_per_command(model) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp)
        embedded.export_c(model, src)
        exe = src / "driver"
        subprocess.run(["gcc", "-std=c99", "-O2", "-I", str(src), str(src / "softact_mpi.c"),
                        str(HERE / "c_inverse_driver.c"), "-o", str(exe)], check=True)
        per = {}
        for mode in ("bisect", "scan"):
            lo = callgrind_instructions(exe, "1000", mode)
            hi = callgrind_instructions(exe, "3000", mode)
            per[mode] = (hi - lo) / 2000
        return per["bisect"], per["scan"]


def main() -> None:
    model = paper.hbma_mpi()
    rng = np.random.default_rng(0)
    targets = rng.uniform(5.0, 24.0, 20_000)
    runs = [python_feedforward(model, targets) for _ in range(5)]
    per_call = float(np.median([r[0] for r in runs]))
    batch = float(np.median([r[1] for r in runs]))
    print(f"Python MPI feedforward (published model, 28 play + 30 dead-zone): {per_call:,.0f} "
          f"commands/s one call per command; {batch:,.0f} commands/s batched "
          f"(batch is {batch / per_call:.0f}x the per-call rate)")
    ctrl = float(np.median([controller_commands(model, targets[:5000]) for _ in range(5)]))
    print(f"Python MPIFeedforward.command: {ctrl:,.0f} commands/s ({ctrl / per_call:.2f}x the "
          f"bare per-call inverse; the rig's 7.5 Hz loop needs 7.5/s, a 1 kHz loop 1,000/s)")
    if shutil.which("valgrind") is None or shutil.which("gcc") is None:
        print("C inverse: valgrind or gcc not on this machine, skipped")
        return
    bisect, scan = c_instructions_per_command(model)
    print(f"C inverse (double, gcc -O2, x86-64): {bisect:,.0f} instructions per command "
          f"(target <= 20,000); baseline grid scan at 1/1024: {scan:,.0f} "
          f"({scan / bisect:.1f}x more); at 480 MHz and 1 instruction/cycle a command takes "
          f"{bisect / 480e6 * 1e6:.1f} us")


if __name__ == "__main__":
    main()
