"""``make firmware-check``: the firmware's C on its target processor, the Portenta's Cortex-M7.

Cross-compiles with Debian's ``arm-none-eabi-gcc`` (``-mcpu=cortex-m7 -mfpu=fpv5-d16
-mfloat-abi=hard``, newlib with semihosting: ``--specs=rdimon.specs``, the startup code and linker
script in this folder) and runs under ``qemu-system-arm -M mps2-an500 -cpu cortex-m7
-semihosting``:

1. the firmware's host harness (``firmware/test/harness.c`` over ``firmware/hbma_rig/*.h``): its
   self-test, and every transcript in ``firmware/test/transcripts/``, whose device bytes and
   hardware effects must equal the transcript's ``expect`` and ``effect`` lines (the check
   ``tests/test_rig_firmware.py`` makes on the host);
2. seed 000's published model exported by ``softact export-c`` with the test driver
   ``tests/c/mpi_driver.c``: the exact inverse and the bisection on 10,000 targets with reversals
   give the same commands and outputs as Python to 1e-9 (normalised) in double, with the same
   piece / iteration counts and flags;
3. the code size (text + data bytes, ``-Os``) of the protocol and of the inverse.

Run from the project root: ``.venv/bin/python firmware/target/check.py``; exit status 0 when every
check passes.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from softact import export_c, paper

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from test_rig_firmware import expected  # noqa: E402  (a transcript's device bytes and effects)

HERE = ROOT / "firmware" / "target"
BUILD = ROOT / "build" / "firmware-check"
CPU = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
LINK = ["-T", str(HERE / "gcc.ld"), "--specs=rdimon.specs"]
QEMU = ["qemu-system-arm", "-M", "mps2-an500", "-cpu", "cortex-m7", "-nographic", "-monitor",
        "none", "-serial", "none"]
TOL = 1e-9


def startup() -> Path:
    """The vendor startup code (built as shipped, without the project's warning flags): 64 KiB
    stack, 1 MiB heap for the C library."""
    obj = BUILD / "startup_ARMCM7.o"
    subprocess.run(["arm-none-eabi-gcc", *CPU, "-D__STACK_SIZE=0x10000", "-D__HEAP_SIZE=0x100000",
                    "-c", str(HERE / "startup_ARMCM7.S"), "-o", str(obj)], check=True)
    return obj


def build(name: str, sources: list, includes: list) -> Path:
    """Cross-compile and link one program for the Cortex-M7."""
    elf = BUILD / f"{name}.elf"
    cmd = ["arm-none-eabi-gcc", *CPU, *WARN, "-O2", *(f"-I{i}" for i in includes),
           *map(str, sources), str(HERE / "system.c"), str(startup()), *LINK, "-o", str(elf)]
    subprocess.run(cmd, check=True)
    return elf


def qemu(elf: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``elf`` with ``args`` as its command line (semihosting); stdout and stderr kept apart."""
    if any("," in a for a in (elf.name, *args)):
        raise ValueError(f"semihosting arguments cannot contain commas: {args}")
    config = ",".join(["enable=on", "target=native", f"arg={elf.name}", *(f"arg={a}" for a in args)])
    return subprocess.run([*QEMU, "-semihosting-config", config, "-kernel", str(elf)],
                          capture_output=True, timeout=timeout)


def check_harness() -> list[str]:
    """The harness self-test and every transcript on the target; returns the failures."""
    elf = build("harness", [ROOT / "firmware" / "test" / "harness.c"],
                [ROOT / "firmware" / "hbma_rig"])
    failures = []
    res = qemu(elf, "selftest")
    out = res.stdout.decode(errors="replace").strip()
    print(f"  harness selftest: {out} (exit {res.returncode})")
    if res.returncode != 0 or "checks passed" not in out:
        failures.append(f"selftest: {res.stderr.decode(errors='replace')}")
    for path in sorted((ROOT / "firmware" / "test" / "transcripts").glob("*.txt")):
        expect, effects = expected(path)
        res = qemu(elf, "run", str(path))
        ok = (res.returncode == 0 and res.stdout == expect
              and res.stderr.decode().splitlines() == effects)
        print(f"  transcript {path.stem}: {len(expect.splitlines())} device lines, "
              f"{len(effects)} effects: {'same as expected' if ok else 'DIFFERENT'}")
        if not ok:
            failures.append(f"transcript {path.stem}: exit {res.returncode}, "
                            f"{res.stderr.decode(errors='replace')[:300]}")
    return failures


def targets_with_reversals(n: int = 10_000, seed: int = 0) -> np.ndarray:
    """Seed 000's staircase (its last target is out of reach), random jumps, noisy slow sweeps."""
    rng = np.random.default_rng(seed)
    steps = np.concatenate([np.arange(3.5, 21, 1.0), np.arange(19.5, 3, -1.0)])
    m = (n - 3 * steps.size) // 2
    sweeps = (14 + 9 * np.sin(np.linspace(0, 40 * np.pi, n - 3 * steps.size - m))
              + rng.normal(0, 0.3, n - 3 * steps.size - m))
    return np.concatenate([steps, rng.uniform(3.0, 26.0, m), steps, sweeps, steps])


def check_inverse() -> list[str]:
    """Both inverses of the published model on the target against Python; returns failures."""
    model = paper.hbma_mpi()
    src = BUILD / "published_model"
    export_c.export_c(model, src)
    elf = build("mpi_driver", [src / "softact_mpi.c", ROOT / "tests" / "c" / "mpi_driver.c"],
                [src])
    targets = targets_with_reversals()
    path = BUILD / "targets.txt"
    path.write_text("".join(f"{t:.17g}\n" for t in targets))
    sc, failures = model.scaling, []
    for method, args in (("exact", ["exact", str(path)]),
                         ("bisection", ["bisect", "0.05", "64", str(path)])):
        res = qemu(elf, *args)
        if res.returncode != 0:
            failures.append(f"{method}: exit {res.returncode}: {res.stderr.decode()[:300]}")
            continue
        rows = np.array([ln.split() for ln in res.stdout.decode().splitlines()], dtype=float)
        ref = model.invert(targets, eps=0.05, max_iter=64, method=method)
        if rows.shape != (targets.size, 4):
            failures.append(f"{method}: {rows.shape[0]} result lines for {targets.size} targets")
            continue
        dx = float(np.abs(sc.x_to_n(rows[:, 0]) - sc.x_to_n(ref.x)).max())
        dy = float(np.abs(sc.y_to_n(rows[:, 1]) - sc.y_to_n(ref.y)).max())
        same_it = bool(np.array_equal(rows[:, 2].astype(int), ref.iterations))
        same_ok = bool(np.array_equal(rows[:, 3].astype(bool), ref.converged))
        met = float(np.abs(sc.y_to_n(rows[:, 1]) - sc.y_to_n(targets))[rows[:, 3] == 1].max())
        print(f"  {method:9s}: {targets.size} targets, {int((rows[:, 3] == 0).sum())} not met "
              f"(clamped); Cortex-M7 against Python: max |dx| {dx:.2g}, max |dy| {dy:.2g} "
              f"(normalised), same counts {same_it}, same flags {same_ok}; met targets within "
              f"{met:.2g} normalised")
        if not (dx <= TOL and dy <= TOL and same_it and same_ok):
            failures.append(f"{method}: the Cortex-M7 differs from Python (dx {dx:.3g}, "
                            f"dy {dy:.3g}, counts {same_it}, flags {same_ok})")
    return failures


def size(obj: Path) -> tuple[int, int]:
    out = subprocess.run(["arm-none-eabi-size", str(obj)], check=True, capture_output=True,
                         text=True).stdout.splitlines()[1].split()
    return int(out[0]), int(out[1])


def report_sizes() -> None:
    """Text + data of the protocol unit and of the exported inverse, compiled with -Os."""
    src = BUILD / "published_model"
    parts = {"protocol (hb_init, hb_rx, hb_poll)": (HERE / "protocol_unit.c",
                                                     ROOT / "firmware" / "hbma_rig"),
             "MPI model + inverses (softact_mpi.c, published model)": (src / "softact_mpi.c", src)}
    total = 0
    for what, (c_file, inc) in parts.items():
        obj = BUILD / (c_file.stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", *CPU, *WARN, "-Os", "-ffunction-sections",
                        "-fdata-sections", f"-I{inc}", "-c", str(c_file), "-o", str(obj)],
                       check=True)
        text, data = size(obj)
        total += text + data
        print(f"  {what}: text {text} + data {data} = {text + data} bytes")
    print(f"  protocol + inverse: {total} bytes (-Os, Cortex-M7 Thumb-2, double FPU)")


def main() -> int:
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm"):
        if shutil.which(tool) is None:
            print(f"firmware-check: {tool} not found (make firmware-check installs it on Debian)")
            return 1
    BUILD.mkdir(parents=True, exist_ok=True)
    print("firmware C on the Cortex-M7 (qemu-system-arm -M mps2-an500 -cpu cortex-m7, semihosting)")
    failures = check_harness() + check_inverse()
    report_sizes()
    for f in failures:
        print(f"FAILED: {f}")
    print("firmware-check: " + ("passed" if not failures else f"{len(failures)} failure(s)"))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
