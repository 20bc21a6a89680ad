"""The rig's serial protocol: framing, checksums and the message grammar (``docs/PROTOCOL.md``).

Every message is one ASCII line ``$BODY*HH\\n``: comma-separated fields, then the XOR of the
body's bytes in hex. Pressures travel as bar with four decimals (integers of 0.1 mbar inside,
``*_e4``), so every implementation produces the same bytes (``firmware/hbma_rig/hbma_proto.h``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import reduce
from operator import xor

from softact.errors import DataError

__all__ = ["PROTOCOL_VERSION", "MAX_LINE", "MAX_FIELDS", "IDEMPOTENT", "VERBS", "ERROR_CODES",
           "ProtocolError", "Sample", "Hello", "Reply", "Event", "Command", "checksum", "frame",
           "unframe", "format_e4", "parse_e4", "bar_to_e4", "format_mhz", "format_command",
           "parse_command", "parse_device_line", "LineSplitter"]

PROTOCOL_VERSION = 1
#: Longest accepted line in bytes, ``$`` to ``\n`` inclusive.
MAX_LINE = 120
#: Most fields a line may carry (the type counts as one).
MAX_FIELDS = 12
#: Commands the host may resend after a timeout (repeating them changes nothing).
IDEMPOTENT = frozenset({"HELLO", "PING", "SET", "VENT", "STREAM", "LED", "STAT"})
VERBS = IDEMPOTENT | {"BLINK"}
ERROR_CODES = frozenset({"ARGS", "RANGE", "BUSY", "VERB"})
#: Sample states: idle since boot, active (set by the host), vented by command, by watchdog.
STATES = frozenset("IAVW")

_BODY_CHARS = re.compile(rb"^[\x20-\x7e]*$")
_HEX2 = re.compile(rb"^[0-9A-F]{2}$")
_UINT = re.compile(r"^[0-9]{1,10}$")
_ID = re.compile(r"^[0-9]{1,5}$")
_VERB = re.compile(r"^[A-Z]{1,8}$")
_E4_OUT = re.compile(r"^[0-9]{1,2}\.[0-9]{4}$")
_E4_IN = re.compile(r"^[0-9]{1,2}(\.[0-9]{1,4})?$")
_RATE_IN = re.compile(r"^[0-9]{1,3}(\.[0-9]{1,3})?$")
_RATE_OUT = re.compile(r"^[0-9]{1,3}\.[0-9]{3}$")
_FW_NAME = re.compile(r"^[a-z0-9_]{1,16}$")
_FW_VERSION = re.compile(r"^[0-9]{1,3}\.[0-9]{1,3}\.[0-9]{1,3}$")
_BOOT_ID = re.compile(r"^[0-9A-F]{8}$")
_UINT32 = 2**32 - 1


class ProtocolError(DataError):
    """A line that breaks the protocol; ``reason`` says which rule."""

    def __init__(self, reason: str, line: bytes = b""):
        super().__init__(f"{reason}: {line[:MAX_LINE]!r}" if line else reason)
        self.reason = reason
        self.line = line


@dataclass(frozen=True)
class Sample:
    """One ``$S`` line (pressures in 0.1 mbar; ``state`` one of :data:`STATES`)."""

    seq: int
    t_ms: int
    p_cmd_e4: int
    p_meas_e4: int
    adc: int
    led: int
    state: str

    @property
    def p_cmd_bar(self) -> float:
        return self.p_cmd_e4 / 10000.0

    @property
    def p_meas_bar(self) -> float:
        return self.p_meas_e4 / 10000.0


@dataclass(frozen=True)
class Hello:
    """The firmware's identity: sent unsolicited at boot and in reply to ``HELLO``."""

    proto: int
    fw_name: str
    fw_version: str
    boot_id: str
    p_max_e4: int
    wdt_ms: int

    @property
    def p_max_bar(self) -> float:
        return self.p_max_e4 / 10000.0

    @classmethod
    def from_fields(cls, fields) -> "Hello":
        return _hello(list(fields))

    def as_dict(self) -> dict:
        return {"proto": self.proto, "fw_name": self.fw_name, "fw_version": self.fw_version,
                "boot_id": self.boot_id, "p_max_bar": self.p_max_bar, "wdt_ms": self.wdt_ms}

    def fields(self) -> tuple[str, ...]:
        return (str(self.proto), self.fw_name, self.fw_version, self.boot_id,
                format_e4(self.p_max_e4), str(self.wdt_ms))


@dataclass(frozen=True)
class Reply:
    """``$OK,id,VERB,values...`` (``ok``) or ``$ERR,id,VERB,CODE``."""

    ok: bool
    id: int
    verb: str
    values: tuple[str, ...] = ()
    code: str | None = None


@dataclass(frozen=True)
class Event:
    """``$EV,t_ms,KIND[,value]``: an LED edge (``LED``, value 0/1) or a watchdog vent (``WDT``)."""

    t_ms: int
    kind: str
    value: int | None = None


@dataclass(frozen=True)
class Command:
    """A host command as the firmware sees it, arguments unparsed."""

    verb: str
    id: int
    args: tuple[str, ...] = ()


def checksum(body: bytes) -> int:
    """XOR of the bytes of ``body`` (the text between ``$`` and ``*``).

    Examples
    --------
    >>> f"{checksum(b'PING,7'):02X}"
    '0B'
    """
    return reduce(xor, body, 0)


def frame(body: str) -> bytes:
    """``$BODY*HH\\n`` for a body of printable ASCII without ``$`` or ``*``."""
    raw = body.encode("ascii")
    if not _BODY_CHARS.match(raw) or b"$" in raw or b"*" in raw:
        raise ProtocolError("body must be printable ASCII without '$' or '*'", raw)
    if len(raw) + 5 > MAX_LINE:
        raise ProtocolError(f"line longer than {MAX_LINE} bytes", raw)
    return b"$" + raw + f"*{checksum(raw):02X}\n".encode("ascii")


def unframe(line: bytes) -> tuple[list[str], int]:
    """Check one line; its body's fields and the count of garbage bytes before the last ``$``."""
    raw = line[:-1] if line.endswith(b"\n") else line
    if raw.endswith(b"\r"):
        raw = raw[:-1]
    start = raw.rfind(b"$")
    if start < 0:
        raise ProtocolError("no '$'", line)
    garbage, raw = start, raw[start:]
    if len(raw) + 1 > MAX_LINE:
        raise ProtocolError("line too long", line)
    if len(raw) < 4 or raw[-3:-2] != b"*":
        raise ProtocolError("no '*HH' checksum", line)
    body, hexsum = raw[1:-3], raw[-2:]
    if not _BODY_CHARS.match(body) or b"*" in body:
        raise ProtocolError("non-printable or reserved byte", line)
    if not _HEX2.match(hexsum):
        raise ProtocolError("checksum not two upper-case hex digits", line)
    if int(hexsum, 16) != checksum(body):
        raise ProtocolError("checksum mismatch", line)
    fields = body.decode("ascii").split(",")
    if len(fields) > MAX_FIELDS:
        raise ProtocolError(f"more than {MAX_FIELDS} fields", line)
    return fields, garbage


def format_e4(value: int) -> str:
    """Fixed-point 0.1 mbar integer as bar with four decimals: ``1234 -> '0.1234'``."""
    if not 0 <= value <= 999999:
        raise ValueError(f"fixed-point pressure out of range: {value}")
    return f"{value // 10000}.{value % 10000:04d}"


def parse_e4(text: str, *, strict: bool = True) -> int:
    """Inverse of :func:`format_e4`; ``strict=False`` also accepts 0-4 decimals (host input).

    Examples
    --------
    >>> parse_e4("0.1234"), parse_e4("0.12", strict=False)
    (1234, 1200)
    """
    if not (_E4_OUT if strict else _E4_IN).match(text):
        raise ProtocolError(f"bad fixed-point pressure {text!r}")
    whole, _, frac = text.partition(".")
    return int(whole) * 10000 + int((frac + "0000")[:4])


def bar_to_e4(p_bar: float) -> int:
    return int(round(float(p_bar) * 10000.0))


def format_mhz(rate_mhz: int) -> str:
    """A rate in mHz as Hz with three decimals: ``7500 -> '7.500'``."""
    return f"{rate_mhz // 1000}.{rate_mhz % 1000:03d}"


def _parse_mhz(text: str, pattern: re.Pattern = _RATE_IN) -> int:
    if not pattern.match(text):
        raise ProtocolError(f"bad rate {text!r}")
    whole, _, frac = text.partition(".")
    return int(whole) * 1000 + int((frac + "000")[:3])


def format_command(verb: str, cid: int, *args) -> bytes:
    """One host command line. Pressures (``SET``) are given in bar, rates (``STREAM``) in Hz.

    Examples
    --------
    >>> format_command("STREAM", 2, 1, 7.5)
    b'$STREAM,2,1,7.500*1F\\n'
    """
    if verb not in VERBS:
        raise ValueError(f"unknown command verb {verb!r}; known: {sorted(VERBS)}")
    if not 1 <= int(cid) <= 65535:
        raise ValueError(f"command id must be 1..65535, got {cid}")
    fields = [verb, str(int(cid))]
    if verb == "SET":
        (p,) = args
        fields.append(format_e4(bar_to_e4(p)))
    elif verb == "STREAM":
        on, rate = args
        fields += [str(int(bool(on))), format_mhz(int(round(float(rate) * 1000)))]
    elif verb == "LED":
        (on,) = args
        fields.append(str(int(bool(on))))
    elif verb == "BLINK":
        fields += [str(int(a)) for a in args]
        if len(args) != 3:
            raise ValueError("BLINK takes on_ms, off_ms, count")
    elif args:
        raise ValueError(f"{verb} takes no arguments")
    return frame(",".join(fields))


def parse_command(line: bytes) -> Command:
    """Parse a host command line (the firmware side); its handler checks the arguments."""
    fields, _ = unframe(line)
    if len(fields) < 2 or not _VERB.match(fields[0]) or not _ID.match(fields[1]):
        raise ProtocolError("command needs VERB,id", line)
    cid = int(fields[1])
    if not 1 <= cid <= 65535:
        raise ProtocolError("command id out of 1..65535", line)
    return Command(fields[0], cid, tuple(fields[2:]))


def _uint(text: str, what: str, hi: int = _UINT32) -> int:
    if not _UINT.match(text) or int(text) > hi:
        raise ProtocolError(f"{what}: expected an integer 0..{hi}, got {text!r}")
    return int(text)


def _flag(text: str, what: str) -> int:
    if text not in ("0", "1"):
        raise ProtocolError(f"{what}: expected 0 or 1, got {text!r}")
    return int(text)


def _hello(fields: list[str]) -> Hello:
    if len(fields) != 6:
        raise ProtocolError(f"HELLO: expected 6 fields, got {len(fields)}")
    proto, name, version, boot, p_max, wdt = fields
    if not _FW_NAME.match(name) or not _FW_VERSION.match(version) or not _BOOT_ID.match(boot):
        raise ProtocolError(f"HELLO: bad firmware name, version or boot id in {fields}")
    return Hello(_uint(proto, "proto", 999), name, version, boot, parse_e4(p_max),
                 _uint(wdt, "wdt_ms", 65535))


_OK_FIELDS = {"HELLO": 6, "PING": 1, "SET": 1, "VENT": 0, "STREAM": 2, "LED": 1, "BLINK": 1,
              "STAT": 4}


def _reply(fields: list[str], ok: bool) -> Reply:
    if len(fields) < 3 or not _ID.match(fields[1]) or not _VERB.match(fields[2]):
        raise ProtocolError("reply needs id,VERB")
    cid, verb, values = int(fields[1]), fields[2], tuple(fields[3:])
    if not 1 <= cid <= 65535:
        raise ProtocolError("reply id out of 1..65535")
    if not ok:
        if len(values) != 1 or values[0] not in ERROR_CODES:
            raise ProtocolError(f"ERR: expected one code of {sorted(ERROR_CODES)}, got {values}")
        return Reply(False, cid, verb, (), values[0])
    if verb not in _OK_FIELDS or len(values) != _OK_FIELDS[verb]:
        raise ProtocolError(f"OK {verb}: unexpected field count {len(values)}")
    if verb == "HELLO":
        _hello(list(values))
    elif verb == "SET":
        parse_e4(values[0])
    elif verb == "STREAM":
        _flag(values[0], "stream")
        _parse_mhz(values[1], _RATE_OUT)
    elif verb == "LED":
        _flag(values[0], "led")
    else:
        for v in values:
            _uint(v, f"OK {verb} value")
    return Reply(True, cid, verb, values)


def parse_device_line(line: bytes) -> Sample | Hello | Reply | Event:
    """Parse one line from the firmware strictly; :class:`ProtocolError` says why it is rejected."""
    fields, _ = unframe(line)
    kind = fields[0]
    try:
        if kind == "S":
            if len(fields) != 8:
                raise ProtocolError(f"S: expected 8 fields, got {len(fields)}")
            _, seq, t_ms, p_cmd, p_meas, adc, led, state = fields
            if state not in STATES:
                raise ProtocolError(f"S: bad state {state!r}")
            return Sample(_uint(seq, "seq"), _uint(t_ms, "t_ms"), parse_e4(p_cmd),
                          parse_e4(p_meas), _uint(adc, "adc", 65535), _flag(led, "led"), state)
        if kind == "OK" or kind == "ERR":
            return _reply(fields, kind == "OK")
        if kind == "HELLO":
            return _hello(fields[1:])
        if kind == "EV":
            if len(fields) == 4 and fields[2] == "LED":
                return Event(_uint(fields[1], "t_ms"), "LED", _flag(fields[3], "led"))
            if len(fields) == 3 and fields[2] == "WDT":
                return Event(_uint(fields[1], "t_ms"), "WDT")
            raise ProtocolError(f"EV: unknown event {fields[2:]}")
        raise ProtocolError(f"unknown message type {kind!r}")
    except ProtocolError as exc:
        raise ProtocolError(exc.reason, line) from None


class LineSplitter:
    """Split a byte stream into lines; a line longer than :data:`MAX_LINE` is discarded whole and
    counted in ``overflows``.

    Examples
    --------
    >>> s = LineSplitter()
    >>> s.feed(b"$PI"), s.feed(b"NG,1*0D\\n$OK")
    ([], [b'$PING,1*0D\\n'])
    >>> s.pending
    3
    """

    def __init__(self, max_line: int = MAX_LINE):
        self.max_line = max_line
        self._buf = bytearray()
        self._skipping = False
        self.overflows = 0

    @property
    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes) -> list[bytes]:
        """Add bytes; return every complete line (with its ``\\n``)."""
        lines = []
        start = 0
        while True:
            nl = data.find(b"\n", start)
            chunk = data[start:] if nl < 0 else data[start:nl + 1]
            if not self._skipping:
                self._buf += chunk
                if len(self._buf) > self.max_line:
                    self.overflows += 1
                    self._buf.clear()
                    self._skipping = nl < 0
            elif nl >= 0:
                self._skipping = False
            if nl < 0:
                return lines
            if self._buf:
                lines.append(bytes(self._buf))
                self._buf.clear()
            start = nl + 1
