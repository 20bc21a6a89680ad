"""The two ways a host reaches the virtual rig, both with the link's faults: :class:`SimSerial`,
the in-process ``sim://`` pyserial port on the virtual clock, and :class:`PtyServer`, a
pseudo-terminal at real time (``softact rig-sim --pty``).

``sim://?seed=3&drop=0.01&stall=60:3`` takes the seed and :class:`~softact.rig.faults.Faults`;
``sim://NAME?...`` opens a rig registered with :func:`register_rig`. Virtual time advances only
up to the deadline the client grants (:meth:`SimSerial.pace`), stopping at the first output, so a
run is deterministic for a seed whatever the thread timing; a plain pyserial ``read`` grants
``timeout`` virtual seconds.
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
from pathlib import Path
from typing import Callable
from urllib.parse import parse_qs, urlsplit

import serial

from softact.rig import protocol as P
from softact.rig.faults import HOLD_NOTICE, Faults, LinkFaults
from softact.rig.virtual_rig import VirtualRig

__all__ = ["SimSerial", "PtyServer", "parse_sim_url", "register_rig"]

_DISCONNECT_MESSAGE = ("device reports readiness to read but returned no data "
                       "(device disconnected or multiple access on port?)")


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
    """Make ``sim://NAME?seed=...`` open ``factory(seed, faults)`` (a custom twin or camera).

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
        self._link = LinkFaults(self.rig.faults, self.rig.fault_rng)
        self._deliver(self.rig.take_output())
        self.is_open = True

    def close(self) -> None:
        if self.is_open:
            self.is_open = False
            with self._cond:
                self._cond.notify_all()

    def _reconfigure_port(self, *args, **kwargs) -> None:
        """Nothing to configure on a virtual link."""

    _update_rts_state = _update_dtr_state = _update_break_state = _reconfigure_port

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
        return self.rig.now_s

    def hold(self) -> None:
        """Stop implicit advancing: from now on virtual time moves only through :meth:`pace`."""
        with self._cond:
            self._explicit = True
            self._grant = None

    def pace(self, deadline_s: float, seen: int) -> None:
        """Allow the simulation up to ``deadline_s`` (to the first output) while ``seen`` equals
        :attr:`bytes_read`: the host must look at all it was given before time moves on."""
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


class PtyServer:
    """Serve a :class:`VirtualRig` on a pseudo-terminal at real time; hosts open :attr:`path`.

    Camera frames go to ``camera_csv`` as a camera program's log would. Every fault applies
    except ``disconnect`` and ``hold``; device-to-host faults from the first host write on.
    ``flush_s`` keeps the twin's state at most that old for readers in other threads (a frame
    server).
    """

    SPLIT_PAUSE_S = 0.0005
    #: The most rig time one step of :meth:`serve` advances (s): if the thread was not run for
    #: longer, the rig's clock pauses rather than jump past the watchdog of a host that sent.
    MAX_STEP_S = 0.25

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
        self._link = LinkFaults(rig.faults, rig.fault_rng)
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
        self.paused_s = 0.0  # real time the rig's clock stood still (see MAX_STEP_S)
        self._stepped = threading.Condition()
        self.booted = False  # the boot HELLO is written: a host opening now reads whole lines

    @property
    def faults_applied(self) -> dict[str, int]:
        """Faults injected so far by kind."""
        return dict(self._link.counts)

    @property
    def fault_log(self) -> list[tuple[str, bytes, int]]:
        """Every fault injected: ``(kind, line as sent, junk bytes)``."""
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
        """Block until ``predicate(self)`` holds between two steps of :meth:`serve`; whether it
        did within ``timeout_s``."""
        with self._stepped:
            return self._stepped.wait_for(lambda: predicate(self), timeout_s)

    def serve(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Run until ``stop`` is set or ``duration_s`` of rig time passed."""
        t0 = time.monotonic()
        with self._stepped:
            self._to_host(self.rig.take_output())
            self.booted = True
            self._stepped.notify_all()
        while not stop.is_set():
            elapsed = time.monotonic() - t0
            if duration_s is not None and elapsed - self.paused_s >= duration_s:
                break
            with self._stepped:
                self._step(elapsed)
                self._stepped.notify_all()
            nxt = self.rig.next_event_us()
            now_s = time.monotonic() - t0 - self.paused_s
            wait = 0.02 if nxt is None else min(max(nxt / 1e6 - now_s, 0.0), 0.02)
            select.select([self._master], [], [], wait)

    def _step(self, elapsed: float) -> None:
        """One step: the host's bytes (at the previous step's rig time: they came in the gap),
        the rig to ``elapsed`` less the pauses, the device's bytes, the camera log."""
        self.paused_s = max(self.paused_s, elapsed - self.rig.now_s - self.MAX_STEP_S)
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, OSError):
            data = b""
        if data:
            self._from_host(data)
        self.rig.run_until(int((elapsed - self.paused_s) * 1e6), stop_on_output=False)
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
        """Close the tty (it vanishes, as an unplugged device does) and the camera log."""
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1
        if self._camera is not None:
            self._camera.close()
