"""The rig firmware in Python: for the same input bytes, times and sensor readings, the same
output bytes as ``firmware/hbma_rig/hbma_device.h`` (tested on shared transcripts). The virtual
rig (:mod:`softact.rig.virtual_rig`) gives it bytes, times, the sensor and the regulator.
"""

from __future__ import annotations

import re
from typing import Callable

from softact.rig import protocol as P

__all__ = ["Firmware"]

_UINT32 = 0xFFFFFFFF
_ARG_UINT5 = re.compile(r"^[0-9]{1,5}$")


class Firmware:
    """The rig firmware's logic; the bytes it wrote to the serial port and not yet taken are in
    :attr:`out`. ``read_adc()`` returns the raw sensor counts (0..65535) now; ``set_output(p_e4)``
    sets the regulator (0.1 mbar).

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
            if not (lo <= on_ms <= hi and lo <= off_ms <= hi
                    and 1 <= count <= self.BLINK_MAX_COUNT):
                return self._err(cmd, "RANGE")
            if self.blink_edges_left > 0 or self.led:
                return self._err(cmd, "BUSY")
            self._ok(cmd, str(count))
            self.blink_on_ms, self.blink_off_ms = on_ms, off_ms
            self.blink_edges_left = 2 * count - 1
            self.next_edge_us = self.now_us + 1000 * on_ms
            return self._led(1)
        return self._err(cmd, "VERB")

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

