"""Firmware: the C header (compiled with gcc) and the Python simulator against shared transcripts.

Each transcript in firmware/test/transcripts/ is a script of host bytes, times and sensor
readings with the exact device output (``expect``) and hardware effects (``effect``). The C
harness and :class:`softact.rig.firmware_sim.Firmware` both run it; both must give exactly the
expected bytes.
"""

import shutil
import subprocess

import pytest

from softact import paths
from softact.rig import protocol as P
from softact.rig.firmware_sim import Firmware

FIRMWARE = paths.project_root() / "firmware"
TRANSCRIPTS = sorted((FIRMWARE / "test" / "transcripts").glob("*.txt"))
GCC = shutil.which("gcc")
GXX = shutil.which("g++")


def unescape(text: str) -> bytes:
    out, i = bytearray(), 0
    while i < len(text):
        if text[i] == "\\" and i + 1 < len(text):
            c = text[i + 1]
            if c == "x":
                out.append(int(text[i + 2:i + 4], 16))
                i += 4
                continue
            out += {"n": b"\n", "r": b"\r", "\\": b"\\"}.get(c, c.encode())
            i += 2
        else:
            out += text[i].encode()
            i += 1
    return bytes(out)


def expected(path):
    lines = path.read_text().splitlines()
    out = b"".join(unescape(ln[7:]) + b"\n" for ln in lines if ln.startswith("expect "))
    effects = [ln[7:] for ln in lines if ln.startswith("effect ")]
    return out, effects


def run_python(path):
    """Replay a transcript script through the Python firmware (harness.c semantics)."""
    out, effects, adc, fw, now = bytearray(), [], [0], None, 0
    for ln in path.read_text().splitlines():
        if not ln or ln.startswith(("#", "expect ", "effect ")):
            continue
        cmd, _, arg = ln.partition(" ")
        if cmd == "boot":
            boot, t = arg.split()
            now = int(t)
            fw = Firmware(int(boot, 16), read_adc=lambda: adc[0],
                          set_output=lambda p: effects.append(f"OUT {p}"),
                          set_led=lambda on: effects.append(f"LED {on}"), now_us=now)
        elif cmd == "adc":
            adc[0] = int(arg)
        elif cmd == "at":
            now = int(arg)
            while (due := fw.next_deadline_us()) is not None and due <= now:
                fw.poll(due)
            fw.poll(now)
        elif cmd == "send":
            fw.receive(unescape(arg), now)
            fw.poll(now)
        else:
            raise AssertionError(f"{path}: bad script line {ln!r}")
        out += fw.out
        fw.out.clear()
    return bytes(out), effects


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    if GCC is None:
        pytest.skip("gcc not installed")
    exe = tmp_path_factory.mktemp("fw") / "harness"
    cmd = [GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1",
           f"-I{FIRMWARE / 'hbma_rig'}", str(FIRMWARE / "test" / "harness.c"), "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


def test_transcripts_exist():
    assert {p.stem for p in TRANSCRIPTS} >= {"handshake", "stream", "errors", "blink"}


def test_c_selftest(harness):
    res = subprocess.run([harness, "selftest"], capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    assert "checks passed" in res.stdout


@pytest.mark.parametrize("path", TRANSCRIPTS, ids=lambda p: p.stem)
def test_c_firmware_transcript(harness, path):
    res = subprocess.run([harness, "run", str(path)], capture_output=True, timeout=30)
    assert res.returncode == 0, res.stderr.decode()
    out, effects = expected(path)
    assert res.stdout == out
    assert res.stderr.decode().splitlines() == effects


@pytest.mark.parametrize("path", TRANSCRIPTS, ids=lambda p: p.stem)
def test_python_firmware_transcript(path):
    out, effects = expected(path)
    got, got_effects = run_python(path)
    assert got == out
    assert got_effects == effects


@pytest.mark.parametrize("path", TRANSCRIPTS, ids=lambda p: p.stem)
def test_host_parser_accepts_every_device_line(path):
    out, _ = expected(path)
    for raw in P.LineSplitter().feed(out):
        P.parse_device_line(raw)


def test_headers_compile_as_cpp_for_the_sketch(tmp_path):
    if GXX is None:
        pytest.skip("g++ not installed")
    src = tmp_path / "sketch.cpp"
    src.write_text('#include "hbma_device.h"\nint main() { return hb_adc_to_e4(61290) == 10000 ? 0 : 1; }\n')
    subprocess.run([GXX, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    f"-I{FIRMWARE / 'hbma_rig'}", str(src), "-o", str(tmp_path / "sketch")],
                   check=True, capture_output=True, text=True)
    assert subprocess.run([tmp_path / "sketch"]).returncode == 0


def test_sketch_uses_the_shared_headers():
    ino = (FIRMWARE / "hbma_rig" / "hbma_rig.ino").read_text()
    assert '#include "hbma_device.h"' in ino
    for call in ("hb_init(", "hb_rx(", "hb_poll("):
        assert call in ino
