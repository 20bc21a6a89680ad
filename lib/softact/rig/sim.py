"""The virtual rig: a firmware simulator speaking the rig protocol over a simulated link.

Three layers:

* :class:`Firmware` is the Python twin of ``firmware/hbma_rig/hbma_device.h``: for the same
  input bytes, times and sensor readings it produces the same output bytes (tested on shared
  transcripts).
* :class:`VirtualRig` joins the firmware to the actuator twin (:mod:`softact.plants.hbma`) and the
  virtual camera on one virtual clock in microseconds, and injects the faults of
  :class:`Faults`.
* Two transports: the pyserial URL handler ``sim://`` (in-process, virtual time, far faster
  than real time) and :class:`PtyServer` (a pseudo-terminal at real time, so the real serial
  path is exercised end to end; ``softact rig-sim --pty``).

``sim://`` URLs take the seed and faults as query parameters, e.g.
``sim://?seed=3&drop=0.01&garbage=0.01&badsum=0.01&flip=0.01&junk=0.01&split=1&stall=60:3&disconnect=90:2&txdrop=0.05``
(probabilities per line; ``stall=AT:SECONDS``, ``disconnect=AT:UNPLUG_SECONDS``, ``cut=AT`` and
``hold=AT`` in rig time; see :class:`Faults`).
``sim://NAME?...`` opens a rig registered with :func:`register_rig` (another twin, or a camera
that renders frames and tracks them). pyserial finds :class:`SimSerial` through
:mod:`softact.rig.protocol_sim`.

Virtual time advances only when the host waits: the host client grants an advance up to a
deadline with :meth:`SimSerial.pace` and the simulator stops at the first output or at the
deadline, so a run is deterministic for a given seed whatever the thread timing. A plain
pyserial user who never calls ``pace`` gets an implicit grant of ``timeout`` virtual seconds
per ``read``.

Examples
--------
>>> import serial
>>> port = serial.serial_for_url("sim://?seed=1", timeout=0.5)
>>> port.read(200).startswith(b"$HELLO,1,hbma_rig,1.0.0,")
True
>>> _ = port.write(b"$PING,1*0D\\n")
>>> port.read(200)
b'$OK,1,PING,0*39\\n'
>>> port.close()
"""

from __future__ import annotations

import math
import os
import re
import select
import sys
import threading
import time
import tty
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pandas as pd
import serial

from softact.rig import protocol as P
from softact.identify.excitation import Waveform
from softact.plants.hbma import CameraSensor, CameraStream, Twin, TwinParams

__all__ = ["Firmware", "Faults", "VirtualRig", "VirtualCamera", "SimSerial", "PtyServer",
           "parse_sim_url", "register_rig", "twin_log", "HOLD_NOTICE"]

_UINT32 = 0xFFFFFFFF
_ARG_UINT5 = re.compile(r"^[0-9]{1,5}$")
_DISCONNECT_MESSAGE = ("device reports readiness to read but returned no data "
                       "(device disconnected or multiple access on port?)")


# ----------------------------------------------------------------------------- firmware
class Firmware:
    """The rig firmware's logic (``hbma_device.h``) in Python, byte for byte.

    Parameters
    ----------
    boot_id : int
        32-bit boot identifier announced in ``HELLO``.
    read_adc : callable
        ``read_adc() -> int`` raw sensor counts (0..65535) at the current time.
    set_output, set_led : callable, optional
        ``set_output(p_e4)``: regulator set point in 0.1 mbar; ``set_led(on)``.
    now_us : int
        Boot time.

    Attributes
    ----------
    out : bytearray
        Bytes written to the serial port and not yet taken.

    Examples
    --------
    >>> fw = Firmware(0xBEEF, read_adc=lambda: 6129)
    >>> bytes(fw.out)
    b'$HELLO,1,hbma_rig,1.0.0,0000BEEF,0.3000,1000*7F\\n'
    >>> fw.out.clear(); fw.receive(b"$SET,1,0.05*68\\n", 1000); bytes(fw.out)
    b'$OK,1,SET,0.0500*40\\n'
    """

    NAME = "hbma_rig"
    VERSION = "1.0.0"
    P_MAX_E4 = 3000
    WDT_MS = 1000
    ADC_NUM = 10000
    ADC_DEN = 61290
    RATE_MHZ = (100, 50000)
    BLINK_MS = (10, 10000)
    BLINK_MAX_COUNT = 20

    def __init__(self, boot_id: int, *, read_adc: Callable[[], int],
                 set_output: Callable[[int], None] | None = None,
                 set_led: Callable[[int], None] | None = None, now_us: int = 0):
        self.read_adc = read_adc
        self.set_output = set_output or (lambda p_e4: None)
        self.set_led = set_led or (lambda on: None)
        self.out = bytearray()
        self.boot_id = int(boot_id) & _UINT32
        self.now_us = int(now_us)
        self._buf = bytearray()
        self._skipping = False
        self.rx_lines = self.rx_bad = self.tx_samples = self.wdt_trips = self.seq = 0
        self.setpoint_e4 = 0
        self.state = "I"
        self.led = 0
        self.streaming = False
        self.rate_mhz = 0
        self.period_us = 0
        self.next_sample_us = 0
        self.wdt_armed = False
        self.last_rx_us = 0
        self.blink_edges_left = 0
        self.blink_on_ms = self.blink_off_ms = 0
        self.next_edge_us = 0
        self.set_output(0)
        self.set_led(0)
        self._emit("HELLO," + ",".join(self.hello().fields()))

    # -- helpers
    def hello(self) -> P.Hello:
        return P.Hello(P.PROTOCOL_VERSION, self.NAME, self.VERSION, f"{self.boot_id:08X}",
                       self.P_MAX_E4, self.WDT_MS)

    @property
    def t_ms(self) -> int:
        return (self.now_us // 1000) & _UINT32

    def _emit(self, body: str) -> None:
        raw = body.encode("ascii")
        self.out += b"$%s*%02X\n" % (raw, P.checksum(raw))

    def _led(self, on: int) -> None:
        if self.led == on:
            return
        self.led = on
        self.set_led(on)
        self._emit(f"EV,{self.t_ms},LED,{on}")

    def _set_point(self, p_e4: int, state: str) -> None:
        self.setpoint_e4 = p_e4
        self.state = state
        self.set_output(p_e4)

    # -- input
    def receive(self, data: bytes, now_us: int) -> None:
        """Bytes from the host arriving at ``now_us`` (then call :meth:`poll`)."""
        self.now_us = int(now_us)
        for b in data:
            if b == 0x0A:
                if self._skipping:
                    self._skipping = False
                elif len(self._buf) + 1 > P.MAX_LINE:
                    self.rx_bad += 1
                    self._buf.clear()
                else:
                    line = bytes(self._buf)
                    self._buf.clear()
                    self._line(line)
            elif self._skipping:
                continue
            elif len(self._buf) >= P.MAX_LINE:
                self.rx_bad += 1
                self._buf.clear()
                self._skipping = True
            else:
                self._buf.append(b)

    def _line(self, line: bytes) -> None:
        try:
            cmd = P.parse_command(line)
        except P.ProtocolError:
            self.rx_bad += 1
            return
        self.rx_lines += 1
        self.last_rx_us = self.now_us
        self.wdt_armed = True
        self._command(cmd)

    def _err(self, cmd: P.Command, code: str) -> None:
        self._emit(f"ERR,{cmd.id},{cmd.verb},{code}")

    def _ok(self, cmd: P.Command, *values: str) -> None:
        self._emit(",".join(("OK", str(cmd.id), cmd.verb) + values))

    def _command(self, cmd: P.Command) -> None:
        verb, args = cmd.verb, cmd.args
        if verb in ("HELLO", "PING", "VENT", "STAT"):
            if args:
                return self._err(cmd, "ARGS")
            if verb == "VENT":
                self._set_point(0, "V")
                return self._ok(cmd)
            if verb == "HELLO":
                return self._ok(cmd, *self.hello().fields())
            if verb == "PING":
                return self._ok(cmd, str(self.t_ms))
            return self._ok(cmd, str(self.rx_lines), str(self.rx_bad), str(self.tx_samples),
                            str(self.wdt_trips))
        if verb == "SET":
            try:
                (text,) = args
                p = P.parse_e4(text, strict=False)
            except (ValueError, P.ProtocolError):
                return self._err(cmd, "ARGS")
            if p > self.P_MAX_E4:
                return self._err(cmd, "RANGE")
            self._set_point(p, "A")
            return self._ok(cmd, P.format_e4(p))
        if verb == "STREAM":
            try:
                on_text, rate_text = args
                if on_text not in ("0", "1"):
                    raise ValueError(on_text)
                mhz = P._parse_mhz(rate_text)
            except (ValueError, P.ProtocolError):
                return self._err(cmd, "ARGS")
            if not self.RATE_MHZ[0] <= mhz <= self.RATE_MHZ[1]:
                return self._err(cmd, "RANGE")
            on = on_text == "1"
            if on and (not self.streaming or self.rate_mhz != mhz):
                self.rate_mhz = mhz
                self.period_us = 10**9 // mhz
                self.next_sample_us = self.now_us
            self.streaming = on
            return self._ok(cmd, on_text, P.format_mhz(mhz))
        if verb == "LED":
            if len(args) != 1 or args[0] not in ("0", "1"):
                return self._err(cmd, "ARGS")
            if self.blink_edges_left > 0:
                return self._err(cmd, "BUSY")
            self._ok(cmd, args[0])
            return self._led(int(args[0]))
        if verb == "BLINK":
            if len(args) != 3 or not all(_ARG_UINT5.match(a) for a in args):
                return self._err(cmd, "ARGS")
            on_ms, off_ms, count = (int(a) for a in args)
            lo, hi = self.BLINK_MS
            if not (lo <= on_ms <= hi and lo <= off_ms <= hi and 1 <= count <= self.BLINK_MAX_COUNT):
                return self._err(cmd, "RANGE")
            if self.blink_edges_left > 0 or self.led:
                return self._err(cmd, "BUSY")
            self._ok(cmd, str(count))
            self.blink_on_ms, self.blink_off_ms = on_ms, off_ms
            self.blink_edges_left = 2 * count - 1
            self.next_edge_us = self.now_us + 1000 * on_ms
            return self._led(1)
        return self._err(cmd, "VERB")

    # -- timers
    def poll(self, now_us: int) -> None:
        """Run the timers due at ``now_us``: watchdog, LED blink, sampling (in that order)."""
        self.now_us = now = int(now_us)
        if self.wdt_armed and now - self.last_rx_us >= 1000 * self.WDT_MS:
            self.wdt_armed = False
            self.wdt_trips += 1
            self._set_point(0, "W")
            self._emit(f"EV,{self.t_ms},WDT")
        if self.blink_edges_left > 0 and now >= self.next_edge_us:
            on = 1 - self.led
            self.blink_edges_left -= 1
            self.next_edge_us = now + 1000 * (self.blink_on_ms if on else self.blink_off_ms)
            self._led(on)
        if self.streaming and now >= self.next_sample_us:
            adc = int(self.read_adc())
            p_meas = (adc * self.ADC_NUM + self.ADC_DEN // 2) // self.ADC_DEN
            self._emit(f"S,{self.seq},{self.t_ms},{P.format_e4(self.setpoint_e4)},"
                       f"{P.format_e4(p_meas)},{adc},{self.led},{self.state}")
            self.seq = (self.seq + 1) & _UINT32
            self.tx_samples += 1
            self.next_sample_us += self.period_us
            if self.next_sample_us <= now:
                self.next_sample_us = now + self.period_us

    def next_deadline_us(self) -> int | None:
        """Earliest time :meth:`poll` has work, or ``None``."""
        times = []
        if self.wdt_armed:
            times.append(self.last_rx_us + 1000 * self.WDT_MS)
        if self.blink_edges_left > 0:
            times.append(self.next_edge_us)
        if self.streaming:
            times.append(self.next_sample_us)
        return min(times) if times else None


# ----------------------------------------------------------------------------- faults
@dataclass(frozen=True)
class Faults:
    """Faults the virtual rig injects (all off by default).

    Attributes
    ----------
    drop : float
        Probability that a device line is lost on the link.
    badsum : float
        Probability that a device line arrives with a wrong checksum.
    garbage : float
        Probability of a burst of 1-8 random bytes inserted into or before a device line.
    flip : float
        Probability that one bit of a device line is flipped (never into a newline): the
        checksum catches every single-bit error, so each flip is exactly one corrupt line.
    junk : float
        Probability of a burst of 1-8 random bytes (never ``$`` or a newline) before a device
        line: line noise between frames, which the host skips and counts as garbage bytes.
    split : bool
        Deliver received bytes in random small chunks (lines split at random boundaries).
    txdrop : float
        Probability that a host line is lost on its way to the device.
    stall_at_s, stall_s : float or None, float
        The firmware freezes for ``stall_s`` seconds at rig time ``stall_at_s``.
    disconnect_at_s, unplug_s : float or None, float
        The USB link drops at ``disconnect_at_s``; the device stays away ``unplug_s`` seconds
        of rig time before it can be reopened (the firmware keeps running meanwhile).
    cut_at_s : float or None
        From rig time ``cut_at_s`` on no byte passes either way, for good (a cut cable); the
        firmware runs on and its watchdog vents the rig.
    hold_at_s : float or None
        ``sim://`` only: at rig time ``hold_at_s`` the virtual clock stops, so the host blocks
        in its next read (as a host frozen at that moment would) until a signal interrupts it
        (Ctrl-C, a kill); after that the clock runs on. The simulator first writes
        :data:`HOLD_NOTICE` to stderr, so a test interrupts or kills a run at a known point
        of it, whatever the machine's speed.
    """

    drop: float = 0.0
    badsum: float = 0.0
    garbage: float = 0.0
    split: bool = False
    txdrop: float = 0.0
    stall_at_s: float | None = None
    stall_s: float = 0.0
    disconnect_at_s: float | None = None
    unplug_s: float = 2.0
    flip: float = 0.0
    junk: float = 0.0
    cut_at_s: float | None = None
    hold_at_s: float | None = None

    #: Names accepted by :meth:`from_query` (``sim://`` parameters, ``rig-sim --faults``).
    QUERY_NAMES = ("drop", "badsum", "garbage", "flip", "junk", "split", "txdrop", "stall",
                   "disconnect", "cut", "hold")

    def __post_init__(self) -> None:
        for name in ("drop", "badsum", "garbage", "txdrop", "flip", "junk"):
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise ValueError(f"Faults.{name}: expected a probability in [0, 1], got {value}")
        for name in ("stall_s", "unplug_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"Faults.{name}: expected >= 0, got {getattr(self, name)}")

    @classmethod
    def from_query(cls, query: dict[str, str]) -> "Faults":
        """From URL query values, e.g. ``{"drop": "0.01", "stall": "60:3", "cut": "90"}``.

        Unknown names are refused (a misspelt fault must not be silently ignored).
        """
        unknown = sorted(set(query) - set(cls.QUERY_NAMES) - {"seed"})
        if unknown:
            raise ValueError(f"unknown fault(s) {unknown}; known: {list(cls.QUERY_NAMES)}")
        kw: dict = {}
        for name in ("drop", "badsum", "garbage", "txdrop", "flip", "junk"):
            if name in query:
                kw[name] = float(query[name])
        for name in ("cut", "hold"):
            if name in query:
                kw[f"{name}_at_s"] = float(query[name])
        if "split" in query:
            kw["split"] = query["split"] not in ("0", "", "false", "no")
        for name, (at, dur) in (("stall", ("stall_at_s", "stall_s")),
                                ("disconnect", ("disconnect_at_s", "unplug_s"))):
            if name in query:
                first, _, second = query[name].partition(":")
                kw[at] = float(first)
                if second:
                    kw[dur] = float(second)
        return cls(**kw)


#: Faults added after run.json first described them: listed only when used, so the record of a
#: fault-free run keeps its bytes.
_LATER_FAULTS = ("flip", "junk", "cut_at_s", "hold_at_s")
#: What a ``sim://`` rig held by ``hold=AT`` writes to stderr (formatted with the rig time, s).
HOLD_NOTICE = "sim://: held at rig time {:.3f} s until a signal\n"
_FAULT_DEFAULTS = asdict(Faults())


class _LinkFaults:
    """Applies :class:`Faults` to the byte stream of one link, and records what it did.

    ``log`` lists every fault applied as ``(kind, line, detail)``: the device line as the
    firmware wrote it (or the host line), and for ``junk`` the number of bytes inserted.
    ``counts`` totals them by kind; ``cut_bytes`` counts the bytes a cut swallowed.
    """

    def __init__(self, faults: Faults, rng: np.random.Generator):
        self.faults = faults
        # separate streams, so that how the host happens to chunk its reads cannot change
        # which lines are corrupted
        seq = rng.bit_generator.seed_seq
        self.rng, self._rng_split, self._rng_tx = (np.random.default_rng(s) for s in seq.spawn(3))
        self._rng_flip = self._rng_junk = None
        if faults.flip or faults.junk:
            self._rng_flip, self._rng_junk = (np.random.default_rng(s) for s in seq.spawn(2))
        self.log: list[tuple[str, bytes, int]] = []
        self.counts: dict[str, int] = {}
        self.cut_bytes = 0

    def _note(self, kind: str, line: bytes, detail: int = 0) -> None:
        self.log.append((kind, bytes(line), detail))
        self.counts[kind] = self.counts.get(kind, 0) + 1

    def is_cut(self, now_us: int | None) -> bool:
        """Whether the cable is cut at ``now_us``."""
        at = self.faults.cut_at_s
        return at is not None and now_us is not None and now_us >= round(at * 1e6)

    def device_to_host(self, data: bytes, now_us: int | None = None) -> bytes:
        f = self.faults
        if self.is_cut(now_us):
            self.cut_bytes += len(data)
            return b""
        if not (f.drop or f.badsum or f.garbage or f.flip or f.junk) or not data:
            return data
        out = bytearray()
        for line in data.splitlines(keepends=True):
            original = line
            if f.drop and self.rng.random() < f.drop:
                self._note("drop", original)
                continue
            if f.badsum and self.rng.random() < f.badsum and len(line) > 4:
                good = line[-3:-1]
                bad = good
                while bad == good:
                    bad = b"%02X" % int(self.rng.integers(0, 256))
                line = line[:-3] + bad + b"\n"
                self._note("badsum", original)
            if f.flip and self._rng_flip.random() < f.flip and len(line) > 1:
                rng = self._rng_flip
                while True:  # one bit of one byte before the newline, never into a newline
                    at, bit = int(rng.integers(0, len(line) - 1)), int(rng.integers(0, 7))
                    if line[at] ^ (1 << bit) != 0x0A:
                        break
                line = line[:at] + bytes([line[at] ^ (1 << bit)]) + line[at + 1:]
                self._note("flip", original)
            if f.garbage and self.rng.random() < f.garbage:
                junk = self.rng.integers(0, 256, int(self.rng.integers(1, 9))).astype(np.uint8)
                at = int(self.rng.integers(0, len(line)))
                line = line[:at] + junk.tobytes() + line[at:]
                self._note("garbage", original)
            if f.junk and self._rng_junk.random() < f.junk:
                n = int(self._rng_junk.integers(1, 9))
                draw = self._rng_junk.integers(0, 256, 3 * n).astype(np.uint8).tobytes()
                junk = bytes(b for b in draw if b not in (0x24, 0x0A))[:n]  # no '$', no newline
                line = junk + line
                self._note("junk", original, len(junk))
            out += line
        return bytes(out)

    def chunk(self, available: int, size: int) -> int:
        n = min(size, available)
        if self.faults.split and n > 1:
            return int(self._rng_split.integers(1, n + 1))
        return n

    def host_to_device(self, data: bytes, now_us: int | None = None) -> bytes:
        if self.is_cut(now_us):
            self.cut_bytes += len(data)
            return b""
        if self.faults.txdrop and self._rng_tx.random() < self.faults.txdrop:
            self._note("txdrop", data)
            return b""
        return data


# ----------------------------------------------------------------------------- the rig
class VirtualRig:
    """Firmware + actuator twin + camera on one virtual clock (integer microseconds).

    Parameters
    ----------
    params : TwinParams, optional
        The twin's parameters.
    seed : int
        Seeds every random stream (sensor noise, camera, faults, boot id).
    faults : Faults, optional
    camera : bool or CameraSensor
        ``True``: :class:`~softact.plants.hbma.PositionCamera`; ``False``: no camera frames;
        or a camera model such as :class:`~softact.plants.hbma.FrameCamera`.

    Attributes
    ----------
    truth : list of bytes
        Every line the firmware emitted, before link faults (ground truth for tests).
    effects : list of (t_us, kind, value)
        Regulator set points (``"OUT"``, 0.1 mbar) and LED changes (``"LED"``).

    Examples
    --------
    >>> rig = VirtualRig(seed=0)
    >>> rig.take_output()[:7]
    b'$HELLO,'
    >>> rig.receive(P.format_command("STREAM", 1, 1, 7.5)); rig.take_output()[:20]
    b'$OK,1,STREAM,1,7.500'
    >>> rig.run_until(1_000_000); rig.take_output()[:4]
    True
    b'$S,1'
    """

    def __init__(self, params: TwinParams | None = None, *, seed: int = 0,
                 faults: Faults | None = None, camera: bool | CameraSensor = True):
        self.params = params if params is not None else TwinParams()
        self.seed = int(seed)
        self.faults = faults if faults is not None else Faults()
        streams = np.random.SeedSequence(self.seed).spawn(4)
        rng_twin, rng_cam, rng_faults, rng_boot = (np.random.default_rng(s) for s in streams)
        self.fault_rng = rng_faults
        self.twin = Twin(self.params, rng=rng_twin)
        model = None if camera is True else camera
        self.camera = (CameraStream(self.params, model=model, rng=rng_cam)
                       if camera is not False else None)
        self.now_us = 0
        self.led = 0
        self.stalled = False
        self.unplugged = False
        self._stall_done = self._disconnect_done = False
        self._rx_held = bytearray()
        self._camera_rows: list[np.ndarray] = []
        self.truth: list[bytes] = []
        self.effects: list[tuple[int, str, int]] = []
        self.firmware = Firmware(int(rng_boot.integers(0, 2**32)), read_adc=self._read_adc,
                                 set_output=self._on_output, set_led=self._on_led, now_us=0)

    @property
    def now_s(self) -> float:
        return self.now_us / 1e6

    def _read_adc(self) -> int:
        return self.twin.adc(self.now_s)

    def _on_output(self, p_e4: int) -> None:
        self.flush()
        self.twin.command(p_e4 / 10000.0)
        self.effects.append((self.now_us, "OUT", p_e4))

    def _on_led(self, on: int) -> None:
        self.flush()
        self.led = on
        self.effects.append((self.now_us, "LED", on))

    def flush(self) -> None:
        """Bring the membrane and the camera up to the current time.

        Physics is evaluated lazily: the pressure is known in closed form between set-point
        changes (and monotone there), so the rate-independent membrane only needs evaluating
        at camera exposures, set-point changes and LED changes; this is exact.
        """
        t_s = self.now_s
        if t_s <= self.twin.t_s:
            return
        if self.camera is None:
            self.twin.advance([t_s])
            return
        exposures = np.clip(self.camera.exposures_until(t_s), self.twin.t_s, t_s)
        h = self.twin.advance(np.append(exposures, t_s))
        if exposures.size:
            rows = self.camera.record(exposures, h[:-1], np.full(exposures.size, self.led))
            if rows.size:
                self._camera_rows.append(rows)

    def _fault_times(self) -> list[int]:
        f, times = self.faults, []
        if f.stall_at_s is not None and not self._stall_done:
            times.append(round((f.stall_at_s + (f.stall_s if self.stalled else 0.0)) * 1e6))
        if f.disconnect_at_s is not None and not self._disconnect_done:
            times.append(round(f.disconnect_at_s * 1e6))
        return times

    def next_event_us(self) -> int | None:
        """Next time something happens on the rig (firmware timer or fault), or ``None``."""
        times = self._fault_times()
        if not self.stalled:
            fw = self.firmware.next_deadline_us()
            if fw is not None:
                times.append(fw)
        return max(min(times), self.now_us) if times else None

    def _faults_at(self, t_us: int) -> None:
        f = self.faults
        if f.stall_at_s is not None and not self._stall_done:
            if not self.stalled and t_us >= round(f.stall_at_s * 1e6):
                self.stalled = True
            if self.stalled and t_us >= round((f.stall_at_s + f.stall_s) * 1e6):
                self.stalled = False
                self._stall_done = True
                held, self._rx_held = bytes(self._rx_held), bytearray()
                self.firmware.receive(held, t_us)
        if (f.disconnect_at_s is not None and not self._disconnect_done
                and t_us >= round(f.disconnect_at_s * 1e6)):
            self._disconnect_done = True
            self.unplugged = True

    def run_until(self, deadline_us: int, *, stop_on_output: bool = True) -> bool:
        """Advance the clock to ``deadline_us``, or only to the first output if ``stop_on_output``.

        Returns whether output is waiting in the firmware's buffer. Stops early when the link
        is unplugged (see :attr:`unplugged`).
        """
        deadline_us = int(deadline_us)
        while True:
            nxt = self.next_event_us()
            t = deadline_us if nxt is None else min(nxt, deadline_us)
            t = max(t, self.now_us)
            self.now_us = t
            self._faults_at(t)
            if not self.stalled:
                self.firmware.poll(t)
            if self.unplugged:
                return bool(self.firmware.out)
            if (stop_on_output and self.firmware.out) or t >= deadline_us:
                return bool(self.firmware.out)

    def receive(self, data: bytes) -> None:
        """Host bytes arriving now."""
        if self.stalled:
            self._rx_held += data
            return
        self.firmware.receive(data, self.now_us)
        self.firmware.poll(self.now_us)

    def take_output(self) -> bytes:
        """The bytes the firmware wrote since the last call (before link faults)."""
        out = bytes(self.firmware.out)
        self.firmware.out.clear()
        if out:
            self.truth.extend(out.splitlines(keepends=True))
        return out

    def poll_camera(self) -> np.ndarray:
        """Camera rows ``(t_cam_s, h_mm, led)`` recorded since the last call, shape (n, 3)."""
        self.flush()
        if not self._camera_rows:
            return np.zeros((0, 3))
        rows = np.concatenate(self._camera_rows)
        self._camera_rows.clear()
        return rows

    def replug(self) -> "VirtualRig":
        """Come back after an unplug: the device ran on alone for ``faults.unplug_s``."""
        self.unplugged = False
        self.run_until(self.now_us + round(self.faults.unplug_s * 1e6), stop_on_output=False)
        self.take_output()  # written while nobody listened: lost
        return self

    def describe(self) -> dict:
        """JSON-ready description for ``run.json``."""
        return {"seed": self.seed, "twin": self.params.to_dict(),
                "faults": {k: v for k, v in asdict(self.faults).items()
                           if k not in _LATER_FAULTS or v != _FAULT_DEFAULTS[k]},
                "camera": None if self.camera is None else type(self.camera.model).__name__}


class VirtualCamera:
    """The virtual rig's camera as a camera source for the recorder.

    :meth:`poll` hands over new frames at most every ``batch_s`` of rig time (like a camera
    pipeline's latency; batching keeps the simulation fast); :meth:`close` the rest, so a run
    need not wait for it to catch up (``lags = False``).
    """

    lags = False

    def __init__(self, rig: VirtualRig, batch_s: float = 0.5):
        if rig.camera is None:
            raise ValueError("this virtual rig has no camera (camera=False)")
        self.rig = rig
        self.batch_s = float(batch_s)
        self._last = -math.inf

    def poll(self) -> np.ndarray:
        if self.rig.now_s - self._last < self.batch_s:
            return np.zeros((0, 3))
        self._last = self.rig.now_s
        return self.rig.poll_camera()

    def close(self) -> np.ndarray:
        return self.rig.poll_camera()

    def describe(self) -> dict:
        return {"kind": "virtual", "model": type(self.rig.camera.model).__name__,
                "rate_hz": self.rig.params.camera_rate_hz}


# ----------------------------------------------------------------------------- logs without the link
def twin_log(wave: Waveform, *, rate_hz: float = 50.0, seed: int = 0,
             params=None) -> pd.DataFrame:
    """A log of the virtual rig's actuator twin driven by ``wave``, sampled at ``rate_hz``.

    The twin (:class:`softact.plants.hbma.Twin`: regulator lag, deadband, creep, the published
    membrane) is driven directly, without the serial link, so the rate is not limited to the
    firmware's 50 Hz: the pressure as the firmware reports it (sensor noise, 16-bit counts,
    0.1 mbar steps) and the position with the camera's noise, both at every sample.
    ``softact characterise`` on ``sim://`` records the same twin through the whole rig.

    Returns
    -------
    pandas.DataFrame
        ``t_s, p_cmd_bar, p_meas_bar, h_mm, cycle``.

    Examples
    --------
    >>> from softact.identify import excitation
    >>> frame = twin_log(excitation.sine(freq_hz=0.5, cycles=2), rate_hz=20.0, seed=1)
    >>> len(frame), round(float(frame.p_meas_bar.max()), 2)
    (80, 0.2)
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: expected > 0, got {rate_hz!r}")
    prm = params if params is not None else TwinParams()
    rng = np.random.default_rng(seed)
    twin = Twin(prm, rng=rng)
    t, p_cmd, cycle = wave.sample(rate_hz)
    h = np.empty(t.size)
    counts = np.empty(t.size, dtype=np.int64)
    changes = np.flatnonzero(np.concatenate([[True], p_cmd[1:] != p_cmd[:-1]]))
    bounds = np.concatenate([changes, [t.size]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        twin.command(float(p_cmd[a]))
        for k in range(a, b):  # the sensor is read at each sample's time
            h[k] = twin.advance([t[k]])[0]
            counts[k] = twin.adc()
    p_meas = ((counts * Firmware.ADC_NUM + Firmware.ADC_DEN // 2) // Firmware.ADC_DEN) / 1e4
    h_meas = h + rng.normal(0.0, prm.camera_noise_mm, t.size)
    return pd.DataFrame({"t_s": np.round(t, 6), "p_cmd_bar": p_cmd, "p_meas_bar": p_meas,
                         "h_mm": h_meas, "cycle": cycle})


# ----------------------------------------------------------------------------- sim:// handler
def parse_sim_url(url: str) -> tuple[int, Faults]:
    """Seed and faults of a ``sim://`` URL.

    Examples
    --------
    >>> seed, faults = parse_sim_url("sim://?seed=4&drop=0.1&stall=5:2")
    >>> seed, faults.drop, faults.stall_at_s, faults.stall_s
    (4, 0.1, 5.0, 2.0)
    """
    parts = urlsplit(url)
    if parts.scheme.lower() != "sim":
        raise ValueError(f"{url!r}: not a sim:// URL")
    query = {k: v[-1] for k, v in parse_qs(parts.query, keep_blank_values=True).items()}
    known = {"seed", *Faults.QUERY_NAMES}
    unknown = sorted(set(query) - known)
    if unknown:
        raise ValueError(f"{url!r}: unknown parameter(s) {unknown}; known: {sorted(known)}")
    try:
        return int(query.get("seed", "0")), Faults.from_query(query)
    except ValueError as exc:
        raise ValueError(f"{url!r}: {exc}") from None


#: Unplugged virtual rigs waiting to be reopened, by URL.
_UNPLUGGED: dict[str, VirtualRig] = {}
#: Named virtual rigs: ``sim://NAME?...`` builds its rig with ``factory(seed, faults)``.
_FACTORIES: dict[str, Callable[[int, Faults], VirtualRig]] = {}


def register_rig(name: str, factory: Callable[[int, Faults], VirtualRig]) -> None:
    """Make ``sim://NAME?seed=...`` open ``factory(seed, faults)``: a custom twin or camera.

    ``sim://`` without a name is the default rig, ``VirtualRig(seed=seed, faults=faults)``.

    Examples
    --------
    >>> from softact.plants.hbma import TwinParams
    >>> register_rig("stiff", lambda seed, faults: VirtualRig(TwinParams(creep_fraction=0.0),
    ...                                                        seed=seed, faults=faults))
    >>> port = serial.serial_for_url("sim://stiff?seed=2")
    >>> port.rig.params.creep_fraction, port.rig.seed
    (0.0, 2)
    >>> port.close()
    """
    if not re.match(r"^[a-z0-9_-]{1,32}$", name):
        raise ValueError(f"virtual rig name {name!r}: use 1-32 of a-z, 0-9, '_' and '-'")
    _FACTORIES[name] = factory


class SimSerial(serial.SerialBase):
    """pyserial port for ``sim://`` URLs: a :class:`VirtualRig` on a virtual clock."""

    rig: VirtualRig

    def open(self) -> None:
        if self._port is None:
            raise serial.SerialException("port must be configured before it can be used")
        if self.is_open:
            raise serial.SerialException("port already open")
        url = str(self._port)
        seed, faults = parse_sim_url(url)
        name = urlsplit(url).netloc.lower()
        if url in _UNPLUGGED:
            self.rig = _UNPLUGGED.pop(url).replug()
        elif name:
            if name not in _FACTORIES:
                raise serial.SerialException(f"{url}: no virtual rig registered as {name!r} "
                                             f"(known: {sorted(_FACTORIES)}); see register_rig")
            self.rig = _FACTORIES[name](seed, faults)
        else:
            self.rig = VirtualRig(seed=seed, faults=faults)
        self._url = url
        self._cond = threading.Condition()
        self._rx = bytearray()
        self._grant: tuple[int, int] | None = None
        self._explicit = False
        self.bytes_read = 0
        self._dead = False
        hold = self.rig.faults.hold_at_s
        self._hold_us = None if hold is None else round(hold * 1e6)
        self._link = _LinkFaults(self.rig.faults, self.rig.fault_rng)
        self._deliver(self.rig.take_output())
        self.is_open = True

    def close(self) -> None:
        if self.is_open:
            self.is_open = False
            with self._cond:
                self._cond.notify_all()

    def _reconfigure_port(self, *args, **kwargs) -> None:
        """Nothing to configure on a virtual link."""

    def _update_rts_state(self) -> None:
        """No modem lines."""

    def _update_dtr_state(self) -> None:
        """No modem lines."""

    def _update_break_state(self) -> None:
        """No modem lines."""

    @property
    def in_waiting(self) -> int:
        return len(self._rx) if self.is_open else 0

    def reset_input_buffer(self) -> None:
        with self._cond:
            self._rx.clear()

    def reset_output_buffer(self) -> None:
        """Writes are delivered at once: nothing buffered."""

    def _deliver(self, data: bytes) -> None:
        if data:
            self._rx += self._link.device_to_host(data, self.rig.now_us)

    def _check_link(self) -> None:
        if not self.is_open:
            raise serial.PortNotOpenError()
        if self._dead or self.rig.unplugged:
            if not self._dead:
                self._dead = True
                self._rx.clear()
                _UNPLUGGED[self._url] = self.rig
            raise serial.SerialException(_DISCONNECT_MESSAGE)

    def clock(self) -> float:
        """The rig's virtual time (s)."""
        return self.rig.now_us / 1e6

    def hold(self) -> None:
        """Stop implicit advancing: from now on virtual time moves only through :meth:`pace`."""
        with self._cond:
            self._explicit = True
            self._grant = None

    def pace(self, deadline_s: float, seen: int) -> None:
        """Allow the simulation to advance up to ``deadline_s``, stopping at the first output.

        ``seen`` is how many bytes the host has read and processed. The grant holds only while
        that equals :attr:`bytes_read` and nothing is waiting: a host that has not yet looked
        at everything it was given must look before time moves on. This keeps runs
        deterministic whatever the thread timing.
        """
        with self._cond:
            self._explicit = True
            self._grant = (int(math.ceil(deadline_s * 1e6)), int(seen))
            self._cond.notify_all()

    def read(self, size: int = 1) -> bytes:
        wall_end = None if self._timeout is None else time.monotonic() + self._timeout
        with self._cond:
            while True:
                self._check_link()
                if self._rx:
                    n = self._link.chunk(len(self._rx), size)
                    data = bytes(self._rx[:n])
                    del self._rx[:n]
                    self.bytes_read += n
                    return data
                if self._explicit:
                    grant = None
                    if self._grant is not None:
                        (grant, seen), self._grant = self._grant, None
                        if seen != self.bytes_read:
                            return b""  # stale: the host has more to look at first
                else:
                    span = 3600.0 if self._timeout is None else self._timeout
                    grant = self.rig.now_us + int(span * 1e6)
                if grant is not None:
                    if self._hold_us is not None:
                        grant = min(grant, self._hold_us)
                    self.rig.run_until(grant)
                    self._deliver(self.rig.take_output())
                    self._check_link()
                    if self._rx:
                        continue
                    if self._hold_us is not None and self.rig.now_us >= self._hold_us:
                        self._hold()
                    return b""
                remaining = None if wall_end is None else wall_end - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return b""
                self._cond.wait(remaining)

    def _hold(self) -> None:
        """``hold=AT`` reached: say so on stderr, then wait for a signal (once per port)."""
        self._hold_us = None
        sys.stderr.write(HOLD_NOTICE.format(self.rig.now_s))
        sys.stderr.flush()
        while self.is_open:
            self._cond.wait()

    def write(self, data: bytes) -> int:
        with self._cond:
            self._check_link()
            data = bytes(data)
            self.rig.receive(self._link.host_to_device(data, self.rig.now_us))
            self._deliver(self.rig.take_output())
            self._cond.notify_all()
        return len(data)

    def flush(self) -> None:
        """Writes are delivered at once."""

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True




# ----------------------------------------------------------------------------- pty transport
class PtyServer:
    """Serve a :class:`VirtualRig` on a pseudo-terminal at real time.

    Hosts open :attr:`path` like any serial port. Camera frames go to ``camera_csv`` (header
    ``t_cam_s,h_mm,led``), flushed as they are produced, like a separate camera program's log.
    Every fault of :class:`Faults` applies except ``disconnect`` (a pseudo-terminal cannot be
    unplugged; ``cut`` silences it for good instead): device-to-host faults from the moment a
    host first writes (what was sent before nobody could have read), host-to-device faults
    (``txdrop``) per host line, ``split`` as separate writes a fraction of a millisecond
    apart. :attr:`faults_applied` totals what was injected, :attr:`fault_log` lists it.
    ``flush_s`` keeps the twin's state at most that old (rig time) for readers in other threads,
    e.g. a frame server rendering the membrane (``--frames-port``). Another thread waits for a
    state of the rig with :meth:`wait_for` (each step of :meth:`serve` is taken under a lock
    and announced), e.g. for the boot ``HELLO`` to be out or the watchdog to have vented.
    """

    #: Pause between the pieces of a split device line (s).
    SPLIT_PAUSE_S = 0.0005

    def __init__(self, rig: VirtualRig, *, camera_csv: str | Path | None = None,
                 flush_s: float | None = None):
        if rig.faults.disconnect_at_s is not None:
            raise ValueError("PtyServer: a pseudo-terminal cannot be unplugged; use the sim:// "
                             "URL for disconnect faults, or cut=AT to silence the link")
        if rig.faults.hold_at_s is not None:
            raise ValueError("PtyServer: a pseudo-terminal runs at real time and cannot hold "
                             "its host; use the sim:// URL for hold=AT")
        self.rig = rig
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self._link = _LinkFaults(rig.faults, rig.fault_rng)
        self._host_seen = False
        self._host_buf = b""
        self._camera = None
        if camera_csv is not None:
            self._camera = open(camera_csv, "w", encoding="ascii", newline="")
            self._camera.write("t_cam_s,h_mm,led\n")
            self._camera.flush()
        self.bytes_dropped = 0
        self.flush_s = flush_s
        self._polled_s = 0.0
        self._stepped = threading.Condition()
        self.booted = False  # the boot HELLO is written: a host opening now reads whole lines

    @property
    def faults_applied(self) -> dict[str, int]:
        """Faults injected so far by kind (``drop``, ``flip``, ``junk``, ``txdrop``, ...)."""
        return dict(self._link.counts)

    @property
    def fault_log(self) -> list[tuple[str, bytes, int]]:
        """Every fault injected: ``(kind, line as sent, detail)`` (detail: junk bytes)."""
        return list(self._link.log)

    def _write(self, data: bytes) -> None:
        pieces = [data]
        if self.rig.faults.split and len(data) > 1:
            pieces = []
            while data:
                n = self._link.chunk(len(data), len(data))
                pieces.append(data[:n])
                data = data[n:]
        for i, piece in enumerate(pieces):
            if i:
                time.sleep(self.SPLIT_PAUSE_S)
            try:
                os.write(self._master, piece)
            except BlockingIOError:  # nobody reads: the device's output is lost, as over USB
                self.bytes_dropped += len(piece)

    def _from_host(self, data: bytes) -> None:
        """Host bytes: whole lines pass the host-to-device faults one by one."""
        self._host_seen = True
        *lines, rest = (self._host_buf + data).split(b"\n")
        lines = [line + b"\n" for line in lines]
        if len(rest) > P.MAX_LINE:  # no newline in sight: let the firmware see the overflow
            lines.append(rest)
            rest = b""
        self._host_buf = rest
        for line in lines:
            passed = self._link.host_to_device(line, self.rig.now_us)
            if passed:
                self.rig.receive(passed)

    def _to_host(self, out: bytes) -> None:
        if out and (self._host_seen or self._link.is_cut(self.rig.now_us)):
            out = self._link.device_to_host(out, self.rig.now_us)
        if out:
            self._write(out)

    def wait_for(self, predicate: Callable[["PtyServer"], bool], timeout_s: float = 60.0) -> bool:
        """Block until ``predicate(self)`` holds between two steps of :meth:`serve` (it is
        evaluated under the serving lock, so it sees the rig in one consistent state); whether
        it did within ``timeout_s`` seconds (a bound for a broken program, not a wait)."""
        with self._stepped:
            return self._stepped.wait_for(lambda: predicate(self), timeout_s)

    def serve(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Run until ``stop`` is set (or ``duration_s`` of real time, which is rig time, has
        passed)."""
        t0 = time.monotonic()
        with self._stepped:
            self._to_host(self.rig.take_output())
            self.booted = True
            self._stepped.notify_all()
        while not stop.is_set():
            elapsed = time.monotonic() - t0
            if duration_s is not None and elapsed >= duration_s:
                break
            with self._stepped:
                self._step(elapsed)
                self._stepped.notify_all()
            nxt = self.rig.next_event_us()
            wait = 0.02 if nxt is None else min(max(nxt / 1e6 - (time.monotonic() - t0), 0.0), 0.02)
            select.select([self._master], [], [], wait)

    def _step(self, elapsed: float) -> None:
        """One step of :meth:`serve`: the rig to ``elapsed`` seconds, bytes both ways, the
        camera log."""
        self.rig.run_until(int(elapsed * 1e6), stop_on_output=False)
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, OSError):
            data = b""
        if data:
            self._from_host(data)
        self._to_host(self.rig.take_output())
        if self._camera is not None and self.rig.now_s - self._polled_s >= 0.1:
            self._polled_s = self.rig.now_s
            rows = self.rig.poll_camera()
            if rows.size:
                self._camera.write("".join(f"{t:.4f},{h:.3f},{int(led)}\n" for t, h, led in rows))
                self._camera.flush()
        if self.flush_s is not None and self.rig.now_s - self.rig.twin.t_s >= self.flush_s:
            self.rig.flush()

    def close(self) -> None:
        """Close the tty (it vanishes, as an unplugged device does) and the camera log; a
        second call does nothing."""
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1
        if self._camera is not None:
            self._camera.close()
