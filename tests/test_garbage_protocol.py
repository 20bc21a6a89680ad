"""Generated garbage through the protocol parsers and the firmware's receiver.

Host side: every line, valid or damaged (bit flips, truncation, splices, random bytes, absurd
field values), is either parsed into a message whose fields obey the grammar or rejected with a
:class:`~softact.rig.protocol.ProtocolError` (a :class:`~softact.errors.SoftactError`); the line
splitter never hands out a line longer than the protocol allows. Firmware side (the Python twin
of the C firmware): no byte stream makes it raise, apply a set point above its ``p_max``, or
emit a line the host cannot parse.
"""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from softact import paths
from softact.errors import SoftactError
from softact.rig import protocol as P
from softact.rig.firmware_sim import Firmware

TRANSCRIPTS = sorted((paths.project_root() / "firmware" / "test" / "transcripts").glob("*.txt"))


def _unescape(text: str) -> bytes:
    return text.encode().decode("unicode_escape").encode("latin-1")


#: Every line of the shared test vectors, both directions.
LINES = sorted({(_unescape(ln.split(" ", 1)[1]) + (b"" if ln.startswith("send") else b"\n"))
                for f in TRANSCRIPTS for ln in f.read_text().splitlines()
                if ln.startswith(("send ", "expect "))})
FIELD_VALUES = ["", "0", "-1", "4294967296", "99999999999", "0.30001", "1e3", "nan", "0.3000",
                "99.9999", "00", "A", "W", "ZZZZZZZZZ", "1.2.3", "FFFFFFFF", "\x7f", " ", "65536"]


def test_the_vectors_hold_both_directions():
    kinds = {ln[1:ln.index(b",")] for ln in LINES if b"," in ln}
    assert {b"S", b"OK", b"ERR", b"EV", b"HELLO", b"SET", b"STREAM", b"BLINK"} <= kinds


def reframe(body: bytes) -> bytes:
    """A line with a correct checksum around ``body`` (so the grammar, not the sum, decides)."""
    return b"$" + body + b"*%02X\n" % P.checksum(body)


@st.composite
def damaged_line(draw) -> bytes:
    line = draw(st.sampled_from(LINES))
    how = draw(st.sampled_from(["flip", "truncate", "splice", "random", "field", "field"]))
    if how == "flip":
        data = bytearray(line)
        i = draw(st.integers(0, len(data) - 1))
        data[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    if how == "truncate":
        return line[:draw(st.integers(0, len(line)))]
    if how == "splice":
        i = draw(st.integers(0, len(line)))
        return line[:i] + draw(st.binary(max_size=30)) + line[i:]
    if how == "random":
        return draw(st.binary(max_size=140))
    body = line.strip()[1:-3].split(b",")  # a field replaced, the checksum made to match
    body[draw(st.integers(0, len(body) - 1))] = draw(st.sampled_from(FIELD_VALUES)).encode()
    return reframe(b",".join(body)[:200])


def _fields_valid(msg) -> None:
    if isinstance(msg, P.Sample):
        assert 0 <= msg.seq < 2**32 and 0 <= msg.t_ms < 2**32 and 0 <= msg.adc <= 65535
        assert 0 <= msg.p_cmd_e4 <= 999999 and msg.led in (0, 1) and msg.state in P.STATES
    elif isinstance(msg, P.Reply):
        assert 1 <= msg.id <= 65535 and (msg.ok or msg.code in P.ERROR_CODES)
    elif isinstance(msg, P.Event):
        assert msg.kind in ("LED", "WDT") and 0 <= msg.t_ms < 2**32
    else:
        assert isinstance(msg, P.Hello) and len(msg.boot_id) == 8


@given(line=damaged_line())
def test_device_lines_parse_or_are_refused(line):
    try:
        msg = P.parse_device_line(line)
    except SoftactError as exc:
        assert isinstance(exc, P.ProtocolError) and exc.reason and "\n" not in exc.reason
        return
    _fields_valid(msg)


@given(line=damaged_line())
def test_command_lines_parse_or_are_refused(line):
    try:
        cmd = P.parse_command(line)
    except P.ProtocolError as exc:
        assert exc.reason
        return
    # any VERB spelling may arrive (the firmware answers ERR,VERB); its form is checked here
    assert cmd.verb.isascii() and cmd.verb.isupper() and cmd.verb.isalpha() and len(cmd.verb) <= 8
    assert 1 <= cmd.id <= 65535 and len(cmd.args) <= P.MAX_FIELDS - 2


@given(chunks=st.lists(st.one_of(damaged_line(), st.binary(max_size=300)), max_size=12))
def test_splitter_never_hands_out_an_overlong_line(chunks):
    splitter = P.LineSplitter()
    for chunk in chunks:
        for line in splitter.feed(chunk):
            assert line.endswith(b"\n") and len(line) <= P.MAX_LINE
    assert splitter.pending <= P.MAX_LINE


@given(chunks=st.lists(st.tuples(st.one_of(damaged_line(), st.binary(max_size=200)),
                                 st.integers(0, 3_000_000)), max_size=25))
def test_firmware_survives_any_input_and_keeps_its_limit(chunks):
    outputs = []
    fw = Firmware(0x1234ABCD, read_adc=lambda: 20000, set_output=outputs.append)
    now = 0
    for data, dt in chunks:
        now += dt
        fw.receive(data, now)
        fw.poll(now)
    assert max(outputs) <= Firmware.P_MAX_E4 and fw.setpoint_e4 <= Firmware.P_MAX_E4
    splitter = P.LineSplitter()
    for line in splitter.feed(bytes(fw.out)):
        _fields_valid(P.parse_device_line(line))  # the firmware only ever emits valid lines
    assert splitter.pending == 0
