"""Host client for the rig (:class:`RigClient`) on any pyserial URL: a real port, a
pseudo-terminal from ``softact rig-sim --pty`` or the in-process virtual rig ``sim://``.

Safety: set points outside ``p_range_bar`` are refused before anything is sent, as is 1200 baud
(it resets an Arduino into its bootloader); ports are opened exclusively; a heartbeat ``PING``
goes out while the client waits, and the firmware vents after 1 s without a command, so a host
that hangs or loses the cable leaves a vented rig. On ``sim://`` the clock is the rig's virtual
clock, which advances only while the client waits: scripts run fast and are reproducible.

Examples
--------
>>> with RigClient("sim://?seed=2") as rig:
...     rate = rig.stream(True, 7.5)
...     applied = rig.set_pressure(0.05)
...     s = rig.wait_sample(1.0)
...     rig.sleep(2.0)
...     rig.hello.fw_name, rate, applied, s.msg.seq, round(rig.clock(), 3)
('hbma_rig', 7.5, 0.05, 0, 2.0)
"""

from __future__ import annotations

import collections
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import serial
import serial.tools.list_ports

from softact.errors import DeviceError, UsageError, show
from softact.rig import protocol as P

__all__ = ["RigClient", "RigError", "RigTimeout", "RigDisconnected", "RigPortError",
           "RigReconnectFailed", "Received", "Gap", "LinkStats"]


class RigError(DeviceError):
    """The rig refused a command or cannot be used."""


class RigTimeout(RigError):
    """No reply within the timeout (after the allowed retries)."""


class RigDisconnected(RigError):
    """The serial link is gone (USB unplugged, port closed, device vanished)."""


class RigPortError(RigError):
    """The serial port cannot be opened: missing, in use by another program, no permission."""


class RigReconnectFailed(RigDisconnected):
    """:meth:`RigClient.reconnect` gave up at its deadline."""


@dataclass(frozen=True)
class Received:
    """A sample, event or ``HELLO`` with its device time (unwrapped, s) and the client's clock."""

    msg: P.Sample | P.Event | P.Hello
    t_dev_s: float | None
    t_host_s: float


@dataclass(frozen=True)
class Gap:
    """A break in the sample stream (device times, s): ``"lost"`` (``missing`` samples), a
    ``"stall"`` (the device time jumped) or a ``"reset"`` (a reboot)."""

    kind: str
    after_seq: int
    missing: int
    t_from_s: float
    t_to_s: float


@dataclass
class LinkStats:
    """What the reader saw on the link."""

    lines_ok: int = 0
    lines_corrupt: int = 0
    garbage_bytes: int = 0
    overflows: int = 0
    samples: int = 0
    lost_samples: int = 0
    timeouts: int = 0
    retries: int = 0
    late_replies: int = 0
    refused: int = 0
    reconnects: int = 0
    unsolicited_hello: int = 0
    corrupt_reasons: dict = field(default_factory=dict)
    gaps: list = field(default_factory=list)


class RigClient:
    """Talk to the rig firmware over a serial URL: replies go to the waiting command, samples to
    a queue, every sample and event to the listeners; corrupt lines are counted.

    Parameters
    ----------
    timeout_s : float
        Reply timeout per attempt (client clock: virtual seconds on ``sim://``).
    retries : int
        Extra attempts for idempotent commands (``protocol.IDEMPOTENT``); others never retry.
    p_range_bar : (float, float)
        Set points the host accepts, the upper end capped at the firmware's ``p_max``.
    reader_thread : bool or None
        Read in a background thread. Default: yes for real ports; on ``sim://`` the client
        reads inline while it waits (byte-identical records, no thread hand-offs).
    """

    def __init__(self, url: str, *, baudrate: int = 115200, timeout_s: float = 0.5,
                 retries: int = 2, p_range_bar: tuple[float, float] = (0.0, 0.25),
                 heartbeat_s: float = 0.3, reconnect_timeout_s: float = 10.0,
                 reader_thread: bool | None = None):
        if int(baudrate) == 1200:
            raise ValueError("baudrate 1200 is refused: opening an Arduino at 1200 baud resets "
                             "it into the bootloader")
        lo, hi = (float(v) for v in p_range_bar)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise ValueError(f"p_range_bar: expected 0 <= low < high, got {p_range_bar}")
        if not (timeout_s > 0 and heartbeat_s > 0 and retries >= 0):
            raise ValueError("timeout_s and heartbeat_s must be > 0 and retries >= 0")
        self.url = url
        self.baudrate = int(baudrate)
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.p_range_requested = (lo, hi)
        self.heartbeat_s = float(heartbeat_s)
        self.reconnect_timeout_s = float(reconnect_timeout_s)
        self.reader_thread = reader_thread
        self.stats = LinkStats()
        self.hello: P.Hello | None = None
        self._ser = None
        self._virtual = False
        self._usb_id: tuple | None = None
        self._cond = threading.Condition()
        self._wlock = threading.Lock()
        self._gen = 0
        self._queue: collections.deque = collections.deque()
        self._pending: dict[int, P.Reply | None] = {}
        self._fire_and_forget: set[int] = set()
        self._listeners: list[Callable[[Received], None]] = []
        self._link_error: BaseException | None = None
        self._listener_error: BaseException | None = None
        self._reader: threading.Thread | None = None
        self._stop: threading.Event | None = None
        self._splitter = P.LineSplitter()
        self._processed = 0
        self._next_cid = 0
        self._heartbeat = False
        self._last_tx = -math.inf
        self._stream_rate_hz: float | None = None
        self._period_s: float | None = None
        self._last_sample: tuple[int, float] | None = None
        self._t_wrap = 0
        self._last_t_ms: int | None = None

    def __enter__(self) -> "RigClient":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def is_virtual(self) -> bool:
        return self._virtual

    @property
    def virtual_rig(self):
        """The :class:`~softact.rig.virtual_rig.VirtualRig` behind a ``sim://`` port, or None."""
        return getattr(self._ser, "rig", None) if self._virtual else None

    @property
    def p_range_bar(self) -> tuple[float, float]:
        lo, hi = self.p_range_requested
        if self.hello is not None:
            hi = min(hi, self.hello.p_max_bar)
        return lo, hi

    @property
    def limit_note(self) -> str:
        """Why the limit is lower than requested (the firmware's ``p_max``), or ``""``."""
        hi = self.p_range_requested[1]
        if self.hello is None or hi <= self.hello.p_max_bar:
            return ""
        return (f"the requested limit {hi:g} bar is above the firmware's p_max "
                f"{self.hello.p_max_bar:g} bar; set points are limited to "
                f"{self.hello.p_max_bar:g} bar")

    @property
    def connected(self) -> bool:
        return self._ser is not None and self._link_error is None

    def clock(self) -> float:
        """The client's clock (s): virtual rig time on ``sim://``, else ``time.monotonic``."""
        if self._virtual:
            return self._ser.clock()
        return time.monotonic()

    def reached(self, t_s: float) -> bool:
        """Whether the clock has reached ``t_s`` to within 0.1 us (the virtual clock's tick)."""
        return self.clock() >= t_s - 1e-7

    def open(self) -> P.Hello:
        """Open the port, start the reader and shake hands (``HELLO``)."""
        if self._ser is not None:
            raise RigError(f"{self.url}: already open")
        self._open_port(self.url)
        try:
            self.hello = self._handshake()
        except BaseException:
            self._shutdown_port()
            raise
        self._heartbeat = True
        return self.hello

    def close(self, vent: bool = True) -> None:
        """Vent (by default) and stop streaming, then close the port. Safe to call twice."""
        if self._ser is None:
            return
        if self.connected:
            try:
                if vent:
                    self.vent()
                if self._stream_rate_hz is not None:
                    self.command("STREAM", 0, self._stream_rate_hz)
            except RigError:
                pass
        self._heartbeat = False
        self._shutdown_port()

    def _open_port(self, url: str) -> None:
        try:
            ser = serial.serial_for_url(url, baudrate=self.baudrate, timeout=0.05,
                                        write_timeout=2.0, exclusive=True)
        except (serial.SerialException, OSError) as exc:
            raise RigPortError(_open_failure(url, exc)) from exc
        if ser.baudrate == 1200:  # never, whatever a handler did
            ser.close()
            raise RigError("port came up at 1200 baud; refusing")
        self._ser = ser
        self._virtual = callable(getattr(ser, "pace", None))
        ser.reset_input_buffer()  # a boot HELLO from before we opened is not news
        if self._virtual:
            ser.hold()  # from now on virtual time moves only while the client waits
        elif self._usb_id is None:
            self._usb_id = _usb_id(url)
        self._splitter = P.LineSplitter()
        self._processed = 0
        self._link_error = None
        self._stop = threading.Event()
        if self._virtual and self.reader_thread is not True:
            return  # reads happen inline while the client waits (see _wait)
        self._reader = threading.Thread(target=self._read_loop, args=(ser, self._stop),
                                        name="rig-reader", daemon=True)
        self._reader.start()

    def _shutdown_port(self) -> None:
        if self._stop is not None:
            self._stop.set()
        if self._virtual and self._ser is not None:
            with self._ser._cond:
                self._ser._cond.notify_all()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=2.0)
        if self._ser is not None:
            try:
                self._ser.close()
            except (serial.SerialException, OSError):
                pass
        self._ser = None
        self._reader = None

    def _handshake(self, budget_s: float | None = None) -> P.Hello:
        """``HELLO`` with retries; within ``budget_s`` (wall or virtual seconds) when given."""
        timeout, attempts = max(self.timeout_s, 0.5), 1 + max(self.retries, 4)
        if budget_s is not None:
            attempts = max(1, min(attempts, int(budget_s // timeout)))
            timeout = min(timeout, max(budget_s, 0.05))
        reply = self.command("HELLO", timeout_s=timeout, retries=attempts - 1)
        return P.Hello.from_fields(reply.values)

    def reconnect(self, timeout_s: float | None = None) -> P.Hello:
        """Reopen the link after an unplug (a USB device by its USB id, whatever its new name),
        redo the handshake and restart streaming; :class:`RigReconnectFailed` after ``timeout_s``
        of wall time."""
        timeout = self.reconnect_timeout_s if timeout_s is None else float(timeout_s)
        old = self.hello
        self._shutdown_port()
        start = time.monotonic()
        end = start + timeout
        attempts, last = 0, None
        while True:
            left = end - time.monotonic()
            if left <= 0:
                raise RigReconnectFailed(
                    f"{self.url}: could not reconnect within {timeout:g} s ({attempts} "
                    f"attempt(s) in {time.monotonic() - start:.1f} s; last: {last})")
            attempts += 1
            try:
                self._open_port(self._locate_port())
                hello = self._handshake(budget_s=left)
                break
            except (serial.SerialException, OSError, RigError, ValueError) as exc:
                self._shutdown_port()
                last = " ".join(str(exc).split())
                time.sleep(min(0.2, max(end - time.monotonic(), 0.0)))
        self.hello = hello
        self.stats.reconnects += 1
        if old is not None and hello.boot_id != old.boot_id:
            self._rebooted()
        self._heartbeat = True
        if self._stream_rate_hz is not None:
            self.stream(True, self._stream_rate_hz)
        return hello

    def _locate_port(self) -> str:
        if self._usb_id is None:
            return self.url
        for port in serial.tools.list_ports.comports():
            if (port.vid, port.pid, port.serial_number) == self._usb_id:
                return port.device
        raise serial.SerialException(f"no port with USB id {self._usb_id} present")

    def _read_once(self, ser) -> None:
        waiting = ser.in_waiting
        data = ser.read(waiting if waiting else 1)
        if data and ser.in_waiting:
            data += ser.read(ser.in_waiting)
        if data:
            for line in self._splitter.feed(data):
                self._line(line)
            self.stats.overflows = self._splitter.overflows
        if data or self._virtual:
            with self._cond:
                self._processed += len(data)
                self._gen += 1
                self._cond.notify_all()

    def _read_loop(self, ser, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                self._read_once(ser)
            except Exception as exc:  # noqa: BLE001 - any failure of the port ends the link
                if not stop.is_set():
                    with self._cond:
                        self._link_error = exc
                        self._gen += 1
                        self._cond.notify_all()
                return

    def _device_time(self, t_ms: int) -> float:
        if self._last_t_ms is not None and t_ms < self._last_t_ms - 2**31:
            self._t_wrap += 2**32
        self._last_t_ms = t_ms
        return (t_ms + self._t_wrap) / 1000.0

    def _rebooted(self) -> None:
        """The device restarted: record a reset gap; device times continue after the last one."""
        if self._last_sample is None:
            return
        seq, t = self._last_sample
        self.stats.gaps.append(Gap("reset", seq, 0, t, t))
        self._last_sample = None
        self._last_t_ms = None
        self._t_wrap = int(round(t * 1000)) + 1

    def _line(self, line: bytes) -> None:
        try:
            msg = P.parse_device_line(line)
        except P.ProtocolError as exc:
            with self._cond:
                self.stats.lines_corrupt += 1
                self.stats.corrupt_reasons[exc.reason] = self.stats.corrupt_reasons.get(exc.reason, 0) + 1
            return
        self.stats.lines_ok += 1
        self.stats.garbage_bytes += line.rfind(b"$")
        if isinstance(msg, P.Reply):
            with self._cond:
                if msg.id in self._pending:
                    self._pending[msg.id] = msg
                elif msg.id in self._fire_and_forget:
                    self._fire_and_forget.discard(msg.id)
                else:
                    self.stats.late_replies += 1
                self._gen += 1
                self._cond.notify_all()
            return
        t_host = self.clock()
        if isinstance(msg, P.Hello):
            self.stats.unsolicited_hello += 1
            self._rebooted()
            rx = Received(msg, None, t_host)
        else:
            rx = Received(msg, self._device_time(msg.t_ms), t_host)
            if isinstance(msg, P.Sample):
                self._check_gap(msg, rx.t_dev_s)
        for listener in list(self._listeners):
            try:
                listener(rx)
            except Exception as exc:  # noqa: BLE001 - surfaced in the caller's thread
                if self._listener_error is None:
                    self._listener_error = exc
        with self._cond:
            if isinstance(msg, P.Sample):
                self.stats.samples += 1
                self._queue.append(rx)
            self._gen += 1
            self._cond.notify_all()

    def _check_gap(self, s: P.Sample, t: float) -> None:
        last = self._last_sample
        self._last_sample = (s.seq, t)
        if last is None:
            return
        seq, t_last = last
        if s.seq == (seq + 1) & 0xFFFFFFFF:
            if self._period_s is not None and t - t_last > 2.5 * self._period_s:
                self.stats.gaps.append(Gap("stall", seq, 0, t_last, t))
        elif s.seq > seq:
            missing = s.seq - seq - 1
            self.stats.lost_samples += missing
            self.stats.gaps.append(Gap("lost", seq, missing, t_last, t))
        else:
            self.stats.gaps.append(Gap("reset", seq, 0, t_last, t))

    def _raise_pending(self) -> None:
        if self._listener_error is not None:
            exc, self._listener_error = self._listener_error, None
            raise exc
        if self._link_error is not None:
            raise RigDisconnected(f"{self.url}: link lost: {self._link_error}")
        if self._ser is None:
            raise RigDisconnected(f"{self.url}: not open")

    def _wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        deadline = self.clock() + max(float(timeout_s), 0.0)
        while True:
            with self._cond:
                self._raise_pending()
                if predicate():
                    return True
                gen, seen = self._gen, self._processed
            now = self.clock()
            if self.reached(deadline):
                return False
            self._maybe_heartbeat(now)
            until = deadline
            if self._heartbeat:
                until = min(until, self._last_tx + self.heartbeat_s)
            if self._virtual and self._reader is None:
                self._ser.pace(until, seen)
                try:
                    self._read_once(self._ser)
                except Exception as exc:  # noqa: BLE001 - any failure of the port ends the link
                    self._link_error = exc
                continue
            if self._virtual:
                self._ser.pace(until, seen)
                wall = 10.0
            else:
                wall = max(min(until - now, 0.05), 0.001)
            with self._cond:
                if self._gen == gen and self._link_error is None and not predicate():
                    woke = self._cond.wait(wall)
                    if not woke and self._virtual and self._gen == gen:
                        raise RigError(f"{self.url}: the virtual rig stopped advancing")

    def _maybe_heartbeat(self, now: float) -> None:
        if self._heartbeat and now >= self._last_tx + self.heartbeat_s - 1e-6:
            cid = self._new_id()
            with self._cond:
                self._fire_and_forget.add(cid)
            self._write(P.format_command("PING", cid))

    def _new_id(self) -> int:
        self._next_cid = self._next_cid % 65535 + 1
        return self._next_cid

    def _write(self, data: bytes) -> None:
        with self._wlock:
            if self._ser is None:
                raise RigDisconnected(f"{self.url}: not open")
            try:
                self._ser.write(data)
            except (serial.SerialException, OSError) as exc:
                with self._cond:
                    if self._link_error is None:
                        self._link_error = exc
                raise RigDisconnected(f"{self.url}: link lost: {exc}") from None
            self._last_tx = self.clock()

    def command(self, verb: str, *args, timeout_s: float | None = None,
                retries: int | None = None) -> P.Reply:
        """Send one command and wait for its ``OK``; ``ERR`` raises :class:`RigError`."""
        if verb == "SET":
            self._check_set_point(args)
        timeout = self.timeout_s if timeout_s is None else float(timeout_s)
        extra = self.retries if retries is None else int(retries)
        attempts = 1 + extra if verb in P.IDEMPOTENT else 1
        for attempt in range(attempts):
            cid = self._new_id()
            line = P.format_command(verb, cid, *args)
            with self._cond:
                self._pending[cid] = None
            try:
                self._write(line)
                got = self._wait(lambda: self._pending.get(cid) is not None, timeout)
            finally:
                with self._cond:
                    reply = self._pending.pop(cid, None)
            if got and reply is not None:
                if not reply.ok:
                    self.stats.refused += 1
                    raise RigError(f"{self.url}: {verb} {list(args)} refused by the rig: {reply.code}")
                return reply
            self.stats.timeouts += 1
            if attempt + 1 < attempts:
                self.stats.retries += 1
        why = "" if verb in P.IDEMPOTENT else " (not retried: not idempotent)"
        raise RigTimeout(f"{self.url}: no reply to {verb} after {attempts} attempt(s) of "
                         f"{timeout:g} s{why}")

    def _check_set_point(self, args: tuple) -> None:
        lo, hi = self.p_range_bar
        try:
            (p,) = args
            p = float(p)
        except (TypeError, ValueError):
            raise UsageError(f"SET {show(list(args))}: expected one set point in bar") from None
        if not (math.isfinite(p) and lo <= p <= hi and P.bar_to_e4(p) <= round(hi * 1e4)):
            why = f"; {self.limit_note}" if self.limit_note else ""
            raise UsageError(f"set point {show(p)} bar refused: outside the range "
                             f"[{lo:g}, {hi:g}] bar{why}")

    def ping(self) -> int:
        """Round trip; returns the device's millisecond clock."""
        return int(self.command("PING").values[0])

    def set_pressure(self, p_bar: float) -> float:
        """Command the regulator set point (bar); returns the value the firmware applied."""
        return P.parse_e4(self.command("SET", float(p_bar)).values[0]) / 10000.0

    def vent(self) -> None:
        self.command("VENT")

    def led(self, on: bool) -> None:
        self.command("LED", bool(on))

    def blink(self, on_ms: int, off_ms: int, count: int) -> None:
        """Blink the sync LED ``count`` times (firmware-timed)."""
        self.command("BLINK", int(on_ms), int(off_ms), int(count))

    def stream(self, on: bool, rate_hz: float = 7.5) -> float:
        """Start or stop the sample stream; returns the rate the firmware set (Hz)."""
        reply = self.command("STREAM", bool(on), rate_hz)
        rate = int(reply.values[1].replace(".", "")) / 1000.0
        if on:
            self._stream_rate_hz = rate
            self._period_s = 1.0 / rate
        else:
            self._stream_rate_hz = None
        return rate

    def stat(self) -> dict:
        """The firmware's counters: lines received and rejected, samples sent, watchdog trips."""
        values = [int(v) for v in self.command("STAT").values]
        return dict(zip(("rx_lines", "rx_bad", "tx_samples", "wdt_trips"), values))

    def add_listener(self, fn: Callable[[Received], None]) -> None:
        """Call ``fn(received)`` from the reader thread for every sample, event and HELLO."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[Received], None]) -> None:
        self._listeners.remove(fn)

    def wait_sample(self, timeout_s: float) -> Received | None:
        """The next sample (oldest first), or ``None`` after ``timeout_s`` on the client clock."""
        if self._wait(lambda: bool(self._queue), timeout_s):
            with self._cond:
                return self._queue.popleft()
        return None

    def sleep(self, duration_s: float) -> None:
        """Wait ``duration_s`` on the client clock, keeping the heartbeat going."""
        self._wait(lambda: False, duration_s)


def _open_failure(url: str, exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    errno = getattr(exc, "errno", None)
    if "exclusively lock" in text or errno in (11, 16):  # EAGAIN on flock, EBUSY
        return (f"{url}: serial port in use by another program (an exclusive lock is held; "
                f"one host per rig)")
    if errno == 2:
        return f"{url}: no such serial port (is the rig plugged in? see --port)"
    if errno == 13:
        return f"{url}: permission denied (add your user to the dialout group)"
    return f"{url}: cannot open the serial port: {text}"


def _usb_id(url: str) -> tuple | None:
    """(vid, pid, serial number) of a local USB serial device, else ``None``."""
    try:
        path = os.path.realpath(url)
    except (TypeError, ValueError):
        return None
    for port in serial.tools.list_ports.comports():
        if os.path.realpath(port.device) == path and port.vid is not None:
            return (port.vid, port.pid, port.serial_number)
    return None
