"""Rig protocol: framing, checksums, message grammar and line splitting (docs/PROTOCOL.md)."""

from functools import reduce

import numpy as np
import pytest

from softact.rig import protocol as P


def xor(body: bytes) -> int:
    """Independent checksum: the XOR of the body bytes."""
    return reduce(lambda a, b: a ^ b, body, 0)


def line(body: str) -> bytes:
    """Independent framing, for building test lines."""
    return b"$" + body.encode() + f"*{xor(body.encode()):02X}\n".encode()


def test_checksum_and_frame_match_an_independent_xor():
    rng = np.random.default_rng(0)
    alphabet = [c for c in range(0x20, 0x7F) if c not in b"$*"]
    for _ in range(200):
        body = bytes(rng.choice(alphabet, int(rng.integers(0, 60))).astype(np.uint8)).decode()
        assert P.checksum(body.encode()) == xor(body.encode())
        assert P.frame(body) == line(body)
        fields, garbage = P.unframe(line(body))
        assert fields == body.split(",") and garbage == 0


def test_published_examples():
    assert P.frame("PING,7") == b"$PING,7*0B\n"
    assert P.format_command("SET", 3, 0.125) == b"$SET,3,0.1250*69\n"
    assert P.format_command("STREAM", 2, True, 7.5) == b"$STREAM,2,1,7.500*1F\n"
    assert P.format_command("VENT", 65535) == line("VENT,65535")
    assert P.format_command("BLINK", 1, 500, 500, 3) == line("BLINK,1,500,500,3")


@pytest.mark.parametrize("raw, reason", [
    (b"PING,7*0B\n", "no '$'"),
    (b"$PING,7\n", "no '*HH' checksum"),
    (b"$PING,7*0b\n", "checksum not two upper-case hex digits"),
    (b"$PING,7*0C\n", "checksum mismatch"),
    (b"$PI\x01NG,7*0A\n", "non-printable or reserved byte"),
    (b"$PI\xc3NG,7*C8\n", "non-printable or reserved byte"),
    (line("A,1,2,3,4,5,6,7,8,9,10,11,12"), "more than 12 fields"),
])
def test_unframe_rejects_with_a_reason(raw, reason):
    with pytest.raises(P.ProtocolError) as err:
        P.unframe(raw)
    assert err.value.reason == reason


REJECTED_FRAMES = [
    (b"$PING,7\n", "no '*HH' checksum"),
    (b"$PING,7*0b\n", "checksum not two upper-case hex digits"),
    (b"$PING,7*0C\n", "checksum mismatch"),
    (b"$PI\x01NG,7*0A\n", "non-printable or reserved byte"),
    (line("A,1,2,3,4,5,6,7,8,9,10,11,12"), "more than 12 fields"),
]


@pytest.mark.parametrize("garbage", [b"xx", b"\x00\xff#", b"$", b"$PING,7*0B", b"*0B"])
@pytest.mark.parametrize("raw, reason", REJECTED_FRAMES)
def test_garbage_does_not_excuse_a_bad_frame(garbage, raw, reason):
    # docs/PROTOCOL.md, Receiving 2-3: bytes before the last '$' are skipped, "the rest must be
    # exactly $BODY*HH with a printable body, two upper-case hex digits and a matching checksum"
    with pytest.raises(P.ProtocolError) as err:
        P.unframe(garbage + raw)
    assert err.value.reason == reason


def test_wrong_checksum_after_garbage_is_rejected():
    assert xor(b"PING,7") == 0x0B                     # so *0C is wrong
    with pytest.raises(P.ProtocolError, match="checksum mismatch"):
        P.unframe(b"xx$PING,7*0C\n")
    assert P.unframe(b"xx$PING,7*0B\n") == (["PING", "7"], 2)


def test_garbage_before_the_last_dollar_is_skipped_and_counted():
    fields, garbage = P.unframe(b"\x00\xff#$OK,1,PING,5*" + f"{xor(b'OK,1,PING,5'):02X}".encode() + b"\r\n")
    assert fields == ["OK", "1", "PING", "5"] and garbage == 3


def test_parse_device_messages():
    assert P.parse_device_line(line("S,4294967295,4294967295,0.3000,1.0693,65535,1,W")) == \
        P.Sample(2**32 - 1, 2**32 - 1, 3000, 10693, 65535, 1, "W")
    hello = P.parse_device_line(line("HELLO,1,hbma_rig,1.0.0,0000BEEF,0.3000,1000"))
    assert hello == P.Hello(1, "hbma_rig", "1.0.0", "0000BEEF", 3000, 1000)
    assert hello.p_max_bar == 0.3
    assert P.parse_device_line(line("OK,7,STREAM,1,7.500")) == P.Reply(True, 7, "STREAM", ("1", "7.500"))
    assert P.parse_device_line(line("OK,8,VENT")) == P.Reply(True, 8, "VENT", ())
    assert P.parse_device_line(line("ERR,9,SET,RANGE")) == P.Reply(False, 9, "SET", (), "RANGE")
    assert P.parse_device_line(line("EV,1234,LED,1")) == P.Event(1234, "LED", 1)
    assert P.parse_device_line(line("EV,99,WDT")) == P.Event(99, "WDT", None)


@pytest.mark.parametrize("body", [
    "S,1,2,0.100,0.1000,1,0,A",       # three decimals
    "S,1,2,0.1000,0.1000,1,0",        # a field missing
    "S,1,2,0.1000,0.1000,65536,0,A",  # ADC beyond 16 bits
    "S,1,2,0.1000,0.1000,1,2,A",      # LED not 0/1
    "S,1,2,0.1000,0.1000,1,0,X",      # unknown state
    "S,-1,2,0.1000,0.1000,1,0,A",     # negative sequence
    "S,4294967296,2,0.1000,0.1000,1,0,A",
    "S,1,2,990.1000,0.1000,1,0,A",
    "OK,1,STREAM,1,7.5",              # rate with one decimal
    "OK,1,SET",                       # value missing
    "OK,0x1,PING,5",
    "ERR,1,SET,NOPE",
    "EV,5,LED",
    "EV,5,BOOM",
    "HELLO,1,HBMA,1.0.0,0000BEEF,0.3000,1000",
    "HELLO,1,hbma_rig,1.0,0000BEEF,0.3000,1000",
    "X,1",
])
def test_parse_is_strict(body):
    with pytest.raises(P.ProtocolError):
        P.parse_device_line(line(body))


def test_parse_command_checks_verb_and_id():
    assert P.parse_command(line("SET,12,0.05")) == P.Command("SET", 12, ("0.05",))
    for body in ("SET", "set,1", "SET,0", "SET,65536", "SET,x", "TOOLONGVB,1"):
        with pytest.raises(P.ProtocolError):
            P.parse_command(line(body))


def test_fixed_point_round_trip():
    for v in range(0, 20001):
        assert P.parse_e4(P.format_e4(v)) == v
    assert P.parse_e4("0.5", strict=False) == 5000
    assert P.parse_e4("12", strict=False) == 120000
    assert P.bar_to_e4(0.12345) == 1234 and P.bar_to_e4(0.12355) == 1236
    for bad in ("0.5", ".5000", "1.00000", "-0.1000", "100.0000"):
        with pytest.raises(P.ProtocolError):
            P.parse_e4(bad)


def test_format_command_validates():
    with pytest.raises(ValueError):
        P.format_command("NOPE", 1)
    with pytest.raises(ValueError):
        P.format_command("PING", 0)
    with pytest.raises(ValueError):
        P.format_command("PING", 1, 5)
    with pytest.raises(ValueError):
        P.format_command("BLINK", 1, 500, 500)


def test_idempotent_set():
    assert "BLINK" not in P.IDEMPOTENT and P.VERBS == P.IDEMPOTENT | {"BLINK"}


def test_splitter_is_independent_of_chunking():
    stream = b"".join(line(f"S,{k},{10 * k},0.0500,0.0497,3046,0,A") for k in range(50))
    stream = b"junk\n" + stream + b"$PART"
    whole = P.LineSplitter().feed(stream)
    rng = np.random.default_rng(1)
    for _ in range(20):
        s, got, i = P.LineSplitter(), [], 0
        while i < len(stream):
            n = int(rng.integers(1, 9))
            got += s.feed(stream[i:i + n])
            i += n
        assert got == whole and s.pending == 5
    assert len(whole) == 51 and whole[0] == b"junk\n"


def test_splitter_overflow_matches_the_firmware_limit():
    s = P.LineSplitter()
    assert s.feed(b"y" * 119 + b"\n") == [b"y" * 119 + b"\n"]   # 120 bytes with '\n': fits
    assert s.feed(b"z" * 120 + b"\n") == [] and s.overflows == 1  # one byte too many
    assert s.feed(b"x" * 300) == [] and s.overflows == 2
    assert s.feed(b"still the long line\n" + line("PING,1")) == [line("PING,1")]
    assert s.overflows == 2
