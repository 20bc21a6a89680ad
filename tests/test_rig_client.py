"""Host client on the virtual rig: exact transcripts, heartbeat, safety, retries, reconnect."""

from dataclasses import asdict
from functools import reduce

import pytest
import serial

from softact.rig import protocol as P
from softact.rig.client import RigClient, RigDisconnected, RigReconnectFailed, RigTimeout
from softact.rig.faults import Faults
from softact.rig.transport import SimSerial
from softact.rig.virtual_rig import VirtualRig


def line(body: str) -> bytes:
    return b"$" + body.encode() + f"*{reduce(lambda a, b: a ^ b, body.encode(), 0):02X}\n".encode()


@pytest.fixture
def spy(monkeypatch):
    """Every byte written to and read from any sim:// port, in order."""
    log = []
    read, write = SimSerial.read, SimSerial.write

    def spy_read(self, size=1):
        data = read(self, size)
        if data:
            log.append(("<", data))
        return data

    def spy_write(self, data):
        log.append((">", bytes(data)))
        return write(self, data)

    monkeypatch.setattr(SimSerial, "read", spy_read)
    monkeypatch.setattr(SimSerial, "write", spy_write)
    return log


def sent(log):
    return [d for k, d in log if k == ">"]


def received(log):
    return b"".join(d for k, d in log if k == "<")


def boot_id(seed):
    return f"{VirtualRig(seed=seed).firmware.boot_id:08X}"


def test_session_transcript_is_exact(spy):
    with RigClient("sim://?seed=11") as rig:
        truth = rig.virtual_rig.truth
        assert rig.stream(True, 7.5) == 7.5
        assert rig.set_pressure(0.05) == 0.05
        first = rig.wait_sample(1.0)
    boot = boot_id(11)
    assert sent(spy) == [line("HELLO,1"), line("STREAM,2,1,7.500"), line("SET,3,0.0500"),
                         line("VENT,4"), line("STREAM,5,0,7.500")]
    sample0 = next(t for t in truth if t.startswith(b"$S,0,"))
    assert received(spy) == (line(f"OK,1,HELLO,1,hbma_rig,1.0.0,{boot},0.3000,1000")
                             + line("OK,2,STREAM,1,7.500") + sample0 + line("OK,3,SET,0.0500")
                             + line("OK,4,VENT") + line("OK,5,STREAM,0,7.500"))
    assert first.msg == P.parse_device_line(sample0) and first.t_dev_s == 0.0


def test_heartbeat_keeps_the_watchdog_quiet(spy):
    with RigClient("sim://?seed=12", heartbeat_s=0.3) as rig:
        rig.stream(True, 7.5)
        rig.set_pressure(0.1)
        rig.sleep(3.0)
        samples = []
        while (rx := rig.wait_sample(0.0)) is not None:
            samples.append(rx.msg)
        assert rig.clock() == pytest.approx(3.0)
    pings = [d for d in sent(spy) if d.startswith(b"$PING")]
    assert pings == [line(f"PING,{k}") for k in range(4, 13)]  # at 0.3, 0.6, ... 2.7 s
    assert samples[0].state == "I" and {s.state for s in samples[1:]} == {"A"}
    assert len(samples) == 23
    assert [s.seq for s in samples] == list(range(23))
    assert samples[-1].p_meas_bar == pytest.approx(0.1, abs=0.002)


def test_firmware_watchdog_vents_a_silent_host():
    port = serial.serial_for_url("sim://?seed=13", timeout=0.25)  # plain pyserial, no client
    port.write(line("SET,1,0.12"))
    port.write(line("STREAM,2,1,10"))
    out = b""
    while b"WDT" not in out:
        out += port.read(4096)
        assert port.rig.now_s < 3.0
    rig = port.rig
    port.read(4096)
    assert P.parse_device_line(out[out.index(b"$EV"):].split(b"\n")[0] + b"\n") == P.Event(1000, "WDT")
    assert rig.firmware.setpoint_e4 == 0 and rig.firmware.state == "W" and rig.twin.target_bar == 0.0
    assert rig.effects[-1] == (1_000_000, "OUT", 0) and (0, "OUT", 1200) in rig.effects
    while rig.now_s < 3.0:
        port.read(4096)
    assert rig.twin.pressure_at(rig.now_s) < 0.01
    port.close()


def test_threaded_and_inline_reading_give_the_same_records(spy):
    def session(threaded):
        spy.clear()
        with RigClient("sim://?seed=14&garbage=0.05&split=1", reader_thread=threaded) as rig:
            rig.stream(True, 7.5)
            rig.set_pressure(0.08)
            got = [rig.wait_sample(1.0).msg for _ in range(40)]
            rig.blink(100, 100, 2)
            rig.sleep(1.0)
            stats = asdict(rig.stats)
        return got, list(spy), stats

    inline, threaded = session(False), session(True)
    assert inline[0] == threaded[0]
    assert sent(inline[1]) == sent(threaded[1]) and received(inline[1]) == received(threaded[1])
    assert inline[2] == threaded[2] and inline[2]["lines_corrupt"] > 0


def test_host_refuses_unsafe_settings(spy):
    with pytest.raises(ValueError, match="1200"):
        RigClient("sim://", baudrate=1200)
    with pytest.raises(ValueError, match="p_range_bar"):
        RigClient("sim://", p_range_bar=(0.1, 0.05))
    with RigClient("sim://?seed=15") as rig:
        for bad in (0.26, -0.01, float("nan"), float("inf")):
            with pytest.raises(ValueError, match="refused"):
                rig.set_pressure(bad)
        for args in ((0.3,), (0.2501,), ("0.3",), (0.26, 1), ()):  # the raw command API too
            with pytest.raises(ValueError):
                rig.command("SET", *args)
        assert rig.command("SET", 0.25).values == ("0.2500",)
    sets = [d for d in sent(spy) if d.startswith(b"$SET")]
    assert len(sets) == 1 and b",0.2500*" in sets[0]


def test_host_limit_is_the_lower_of_the_users_and_the_firmwares(spy):
    """--p-max above the firmware's p_max (0.3 bar in its HELLO): the firmware's limit holds,
    on the host, and the client says so; below it, the user's limit holds."""
    with RigClient("sim://?seed=15", p_range_bar=(0.0, 1.0)) as rig:
        assert rig.p_range_bar == (0.0, 0.3) and rig.p_range_requested == (0.0, 1.0)
        assert "above the firmware's p_max 0.3 bar" in rig.limit_note
        for p in (0.5, 0.31, 0.30004):
            with pytest.raises(ValueError, match="limited to 0.3 bar"):
                rig.set_pressure(p)
        assert rig.set_pressure(0.3) == 0.3
        assert rig.stats.refused == 0  # nothing reached the firmware's own check
    with RigClient("sim://?seed=15", p_range_bar=(0.0, 0.29)) as rig:
        assert rig.p_range_bar == (0.0, 0.29) and rig.limit_note == ""
        with pytest.raises(ValueError, match=r"outside the range \[0, 0.29\] bar"):
            rig.command("SET", 0.295)
    assert not any(d.startswith(b"$SET,") and b"0.3000" not in d for d in sent(spy))


def test_only_idempotent_commands_are_retried(spy):
    with RigClient("sim://?seed=16&txdrop=0.3", retries=8) as rig:
        for _ in range(20):
            rig.ping()
        assert rig.stats.retries > 0 and rig.stats.timeouts == rig.stats.retries
        rig._ser._link.faults = Faults(txdrop=1.0)  # now every host line is lost
        spy.clear()
        with pytest.raises(RigTimeout, match="not retried: not idempotent"):
            rig.blink(100, 100, 1)
        assert sum(d.startswith(b"$BLINK") for d in sent(spy)) == 1
        with pytest.raises(RigTimeout, match="after 9 attempt"):
            rig.command("PING", timeout_s=0.2)
        rig._ser._link.faults = Faults()


def test_reconnect_after_unplug_records_the_gap():
    url = "sim://?seed=17&disconnect=2:1.5"
    with RigClient(url) as rig:
        rig.stream(True, 7.5)
        rig.set_pressure(0.06)
        device = rig.virtual_rig
        with pytest.raises(RigDisconnected, match="device reports readiness to read"):
            rig.sleep(5.0)
        hello = rig.reconnect(timeout_s=5.0)
        assert hello.boot_id == f"{device.firmware.boot_id:08X}" and rig.virtual_rig is device
        rig.sleep(1.0)
        seqs = []
        while (rx := rig.wait_sample(0.0)) is not None:
            seqs.append(rx.msg.seq)
        states = {s for s in device.truth if s.startswith(b"$S,")}
        assert rig.stats.reconnects == 1
        (gap,) = rig.stats.gaps
        assert gap.kind == "lost" and gap.missing == seqs[seqs.index(gap.after_seq) + 1] - gap.after_seq - 1
        assert gap.missing == pytest.approx(1.5 * 7.5, abs=2)
        assert device.firmware.wdt_trips == 1  # vented while nobody was listening
        assert any(b",W*" in s for s in states)


def test_usb_port_is_found_again_by_its_usb_id(monkeypatch):
    class Port:
        def __init__(self, device, vid, pid, serial_number):
            self.device, self.vid, self.pid, self.serial_number = device, vid, pid, serial_number

    ports = [Port("/dev/ttyACM0", 0x2341, 0x025F, "PMC1")]
    monkeypatch.setattr(serial.tools.list_ports, "comports", lambda: ports)
    from softact.rig.client import _usb_id
    assert _usb_id("/dev/ttyACM0") == (0x2341, 0x025F, "PMC1")
    rig = RigClient("/dev/ttyACM0")
    rig._usb_id = (0x2341, 0x025F, "PMC1")
    ports[:] = [Port("/dev/ttyUSB3", 0x0403, 0x6001, "X"), Port("/dev/ttyACM1", 0x2341, 0x025F, "PMC1")]
    assert rig._locate_port() == "/dev/ttyACM1"
    ports[:] = []
    with pytest.raises(serial.SerialException, match="no port with USB id"):
        rig._locate_port()


def test_stall_shows_as_a_time_gap():
    with RigClient("sim://?seed=18&stall=1:2.5") as rig:
        rig.stream(True, 7.5)
        rig.sleep(5.0)
        (gap,) = rig.stats.gaps
        assert gap.kind == "stall" and gap.missing == 0
        assert gap.t_to_s - gap.t_from_s == pytest.approx(2.5, abs=0.3)
        assert rig.ping() > 4900


def test_waits_end_at_times_a_float_rounding_past_a_clock_tick():
    """Deadlines one ulp above a microsecond tick are reached (no busy loop waiting for them)."""
    import math
    with RigClient("sim://?seed=19") as rig:
        rig.stream(True, 7.5)
        rig.sleep(0.5)
        while rig.wait_sample(0.0) is not None:
            pass
        now = rig.clock()
        for until in (math.nextafter(now, math.inf), now + 1e-8, now + 9e-8):
            assert rig.reached(until)
            assert rig.wait_sample(until - rig.clock()) is None and rig.clock() == now
        assert not rig.reached(now + 1e-6)
        rig.sleep(1e-6)
        assert rig.clock() == pytest.approx(now + 1e-6)


class _Clock:
    """A monotonic clock that only ``sleep`` advances."""

    def __init__(self):
        self.now, self.sleeps = 0.0, []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def test_reconnect_gives_up_at_its_deadline(tmp_path, monkeypatch):
    """A port that never comes back (a real open of a missing device each time): attempts
    0.2 s apart, none after ``reconnect_timeout_s``, and the error says how long it tried."""
    import softact.rig.client as client_module

    clock = _Clock()
    monkeypatch.setattr(client_module, "time", clock)
    client = RigClient(str(tmp_path / "ttyACM9"), reconnect_timeout_s=1.5)
    with pytest.raises(RigReconnectFailed) as info:
        client.reconnect()
    assert clock.now == pytest.approx(1.5) and all(0 < s <= 0.2 for s in clock.sleeps)
    n = len(clock.sleeps)
    assert n in (8, 9)  # 0, 0.2, ..., 1.4 s (and a last at 1.5 s minus float rounding)
    message = str(info.value)
    assert f"could not reconnect within 1.5 s ({n} attempt(s) in 1.5 s; last: " in message
    assert "no such serial port" in message or "No such file" in message
