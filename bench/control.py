"""Control benchmarks: MPI inverse commands per second in Python, exact inverse beside seed 000's
bisection (batched, and one call per command as a control loop issues them), and the instructions
per command of the exported C code under valgrind's callgrind (which counts instructions, so the
figure is repeatable on a loaded machine).

Targets: C exact inverse <= 1,500 instructions per command on the published model; Python batched
exact >= 2x the bisection's rate, both measured in this run.

Run: ``.venv/bin/python bench/control.py``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from _timing import median_time
from softact import export_c, paper
from softact.control.feedforward import MPIFeedforward

HERE = Path(__file__).resolve().parent
METHODS = ("exact", "bisection")


def per_call_rate(model, targets, method: str) -> float:
    """Commands/s issuing one ``MPIModel.invert`` call per command, the state carried over."""
    def loop():
        state = model.initial_state()
        for t in targets:
            state = model.invert([t], state, eps=0.05, max_iter=64, method=method).state
    return targets.size / median_time(loop, repeats=3)


def batch_rate(model, targets, method: str) -> float:
    """Commands/s inverting the whole target sequence in one call."""
    return targets.size / median_time(lambda: model.invert(targets, eps=0.05, max_iter=64,
                                                           method=method), repeats=7)


def controller_rate(model, targets, inverse: str) -> float:
    """Commands/s through ``MPIFeedforward.command`` (clamp, inverse, state, counts, log)."""
    ff = MPIFeedforward(model, inverse=inverse, eps=0.05, max_iter=64)

    def loop():
        ff.reset()
        for t in targets:
            ff.command(float(t))
    return targets.size / median_time(loop, repeats=3)


def callgrind_instructions(exe: Path, *args: str) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe),
                        *args], check=True, capture_output=True, text=True)
        text = out.read_text()
    match = re.search(r"^(?:summary|totals):\s+(\d+)", text, re.M)
    return int(match.group(1))


def c_instructions_per_command(model) -> dict[str, float]:
    """Instructions per command (difference of 3,000 and 1,000 commands: start-up cancels)."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp)
        export_c.export_c(model, src)
        exe = src / "driver"
        subprocess.run(["gcc", "-std=c99", "-O2", "-I", str(src), str(src / "softact_mpi.c"),
                        str(HERE / "c_inverse_driver.c"), "-o", str(exe)], check=True)
        return {mode: (callgrind_instructions(exe, "3000", mode)
                       - callgrind_instructions(exe, "1000", mode)) / 2000
                for mode in ("exact", "bisect", "scan")}


def main() -> None:
    model = paper.hbma_mpi()
    rng = np.random.default_rng(0)
    targets = rng.uniform(5.0, 24.0, 20_000)
    for method in METHODS:
        model.invert(targets[:10], eps=0.05, max_iter=64, method=method)          # compile
    batch = {m: batch_rate(model, targets, m) for m in METHODS}
    call = {m: per_call_rate(model, targets[:5000], m) for m in METHODS}
    ctrl = {m: controller_rate(model, targets[:2000], m) for m in METHODS}
    print("Python MPI inverse, published model (28 play + 30 dead-zone), random targets 5-24 mm, "
          "medians:")
    for m in METHODS:
        print(f"  {m:9s}: {batch[m]:>12,.0f} commands/s batched, {call[m]:>9,.0f} one call per "
              f"command, {ctrl[m]:>9,.0f} through MPIFeedforward.command")
    ratio = batch["exact"] / batch["bisection"]
    print(f"  exact / bisection, batched: {ratio:.2f}x (target >= 2x: "
          f"{'met' if ratio >= 2 else 'NOT met'}); one call per command: "
          f"{call['exact'] / call['bisection']:.2f}x (the rig's 7.5 Hz loop needs 7.5/s, a 1 kHz "
          "loop 1,000/s)")
    if shutil.which("valgrind") is None or shutil.which("gcc") is None:
        print("C inverse: valgrind or gcc not on this machine, skipped")
        return
    per = c_instructions_per_command(model)
    print(f"C inverse (double, gcc -O2, x86-64, callgrind): exact {per['exact']:,.0f} instructions "
          f"per command (target <= 1,500: {'met' if per['exact'] <= 1500 else 'NOT met'}); "
          f"bisection {per['bisect']:,.0f} ({per['bisect'] / per['exact']:.1f}x the exact); "
          f"baseline grid scan at 1/1024: {per['scan']:,.0f}; at 480 MHz and 1 instruction/cycle "
          f"an exact command takes {per['exact'] / 480e6 * 1e6:.1f} us")


if __name__ == "__main__":
    main()
