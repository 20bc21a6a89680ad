"""End to end over a real pseudo-terminal: ``softact rig-sim --pty`` in its own process, the
client on the tty through pyserial, the camera log tailed from the file the simulator writes."""

import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from softact import paths
from softact.identify.excitation import staircase
from softact.rig import protocol as P
from softact.rig.client import RigClient, RigTimeout
from softact.rig.characterise import characterise
from softact.rig.sequence import Schedule, run_sequence
from softact.rig.faults import Faults
from softact.rig.virtual_rig import VirtualRig


def test_characterisation_over_a_pty(pty_rig, tmp_path):
    path, camera = pty_rig
    res = characterise(path, loops=(0.02,), step=0.01, dwell_s=0.4, out_dir=tmp_path / "run",
                       camera=camera, blink=(300, 300, 2), settle_s=0.3, progress=False)
    assert res.status == "complete", res.meta["message"]
    c = res.meta["counts"]
    assert c["lines_corrupt"] == 0 and c["lost_samples"] == 0 and c["watchdog_events"] == 0
    assert res.meta["virtual"] is False and res.meta["firmware"]["fw_name"] == "hbma_rig"
    period_ms = np.diff(res.pressure["t_dev_ms"].to_numpy())
    assert np.all((period_ms == 133) | (period_ms == 134))  # 7.5 Hz on the device clock
    assert res.meta["sync"].get("n_blinks") == 4, res.meta["sync"]
    assert res.meta["camera"]["kind"] == "file"
    assert res.merged["h_mm"].notna().mean() > 0.95
    assert sorted(set(res.merged["p_cmd_bar"].round(4))) == [0.0, 0.01, 0.02]


def test_exclusive_open_and_plain_pyserial(pty_rig):
    path, _ = pty_rig
    with RigClient(path) as rig:
        assert rig.hello.fw_name == "hbma_rig" and not rig.is_virtual
        with pytest.raises(Exception):
            RigClient(path).open()  # exclusive: a second host cannot grab the port
        assert rig.ping() >= 0


# ----------------------------------------------------------------------------- hardening
def test_host_to_device_faults_apply_on_a_pty():
    proc = subprocess.Popen([sys.executable, "-m", "softact", "rig-sim", "--pty", "--seed", "3",
                             "--faults", "txdrop=1.0", "--duration", "30"],
                            cwd=paths.project_root(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        with pytest.raises(RigTimeout, match="no reply to HELLO"):
            RigClient(path, timeout_s=0.2).open()
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert re.search(r"faults injected: txdrop [1-9]", err)


def test_reconnect_gives_up_within_the_stated_time(served, tmp_path):
    """The device vanishes for good at rig time 2.5 s (its tty is removed): the run ends in an
    error saying the client tried for 1.5 s, never less (the deadline itself, on a clock the
    test sets, is tests/test_rig_client.py::test_reconnect_gives_up_at_its_deadline)."""
    server = served(VirtualRig(seed=71), unplug_at_s=2.5)
    with RigClient(server.path, reconnect_timeout_s=1.5) as client:
        res = run_sequence(client, Schedule.from_staircase(staircase(loops=(0.03,), step=0.01,
                                                                     dwell_s=1.0,
                                                                     peak_dwell_s=5.0)),
                           tmp_path / "run", blink=(200, 200, 2), settle_s=0.3, progress=False)
    assert server.unplugged.is_set() and res.status == "error"
    tried = re.search(r"could not reconnect within 1.5 s \((\d+) attempt\(s\) in (\d+\.\d) s",
                      res.meta["message"])
    assert tried and int(tried[1]) >= 1 and float(tried[2]) >= 1.5, res.meta["message"]
    assert res.meta["counts"]["reconnects"] == 0 and (res.pressure["seq"].diff().dropna() == 1).all()


def test_run_json_follows_the_run_and_a_killed_host_leaves_a_vented_rig(served, tmp_path):
    """``softact characterise`` on the pty, stopped (SIGSTOP) once the rig has its first set
    point: run.json says "running" and counts what pressure.csv holds; then kill -9: the
    firmware vents exactly 1.000 s (rig time) after the last command it received."""
    server = served(VirtualRig(seed=72))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "softact", "characterise", "--port",
                             server.path, "--out", str(out), "--no-progress"],
                            cwd=paths.project_root(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        assert server.wait_for(lambda s: any(kind == "OUT" and value > 0
                                             for _, kind, value in s.rig.effects), 60)
        os.kill(proc.pid, signal.SIGSTOP)
        os.waitpid(proc.pid, os.WUNTRACED)      # stopped: its files hold still while read
        meta = json.loads((out / "run.json").read_text())
        rows = (out / "pressure.csv").read_text().count("\n") - 1
        assert meta["status"] == "running"
        assert 0 < meta["counts"]["samples_recorded"] <= rows  # rewritten as the run went
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(60)
        killed = server.rig.now_us
    finally:
        if proc.poll() is None:
            proc.kill()
    assert server.wait_for(lambda s: s.rig.firmware.wdt_trips >= 1, 30), "never vented"
    fw = server.rig.firmware
    assert fw.wdt_trips == 1 and fw.state == "W" and fw.setpoint_e4 == 0
    vent = [t for t, kind, value in server.rig.effects if kind == "OUT" and t > fw.last_rx_us]
    assert vent == [fw.last_rx_us + 1_000_000] and fw.last_rx_us <= killed  # 1.000 s after


def test_fault_injection_at_the_pty_counts_exactly(served, tmp_path):
    """Drops, bit flips, split writes, junk between lines, a stall and a cut cable, through a
    real pseudo-terminal: run.json counts exactly the faults injected, every CSV row is the
    device's sample, and after the cut the firmware vents 1.000 s after the last command."""
    faults = Faults(drop=0.08, flip=0.08, junk=0.08, split=True, stall_at_s=3.0, stall_s=1.0,
                    cut_at_s=8.0)
    server = served(VirtualRig(seed=74, faults=faults))
    with RigClient(server.path, retries=6) as client:  # a lossy link: commands retried more
        res = run_sequence(client, Schedule.from_staircase(staircase(loops=(0.04,), step=0.01,
                                                                     dwell_s=0.8,
                                                                     peak_dwell_s=5.0)),
                           tmp_path / "run", blink=(200, 200, 2), settle_s=0.3,
                           stall_abort_s=3.0, progress=False)
        client.retries = 0  # the cable is cut: no point waiting long for the closing commands
    rig, log = server.rig, server.fault_log
    applied = server.faults_applied
    assert applied["drop"] >= 3 and applied["flip"] >= 3 and applied["junk"] >= 3
    flipped = {line for kind, line, _ in log if kind == "flip"}
    damaged = flipped | {line for kind, line, _ in log if kind == "drop"}
    c = res.meta["counts"]
    assert c["lines_corrupt"] == len(flipped)
    assert c["garbage_bytes"] == sum(n for kind, line, n in log if kind == "junk" and line not in flipped)
    assert c["overlong_lines"] == 0
    truth = {}
    for raw in rig.truth:
        if raw.startswith(b"$S,"):
            truth[P.parse_device_line(raw).seq] = raw
    rows = res.pressure
    first, last = int(rows["seq"].iloc[0]), int(rows["seq"].iloc[-1])
    lost = {seq for seq in range(first, last + 1) if truth[seq] in damaged}
    assert set(rows["seq"]) == set(range(first, last + 1)) - lost
    assert c["lost_samples"] == len(lost) and len(lost) >= 3
    for r in rows.itertuples():
        s = P.parse_device_line(truth[r.seq])
        assert (r.t_dev_ms, P.bar_to_e4(r.p_cmd_bar), P.bar_to_e4(r.p_meas_bar), r.adc_counts,
                r.led, r.state) == (s.t_ms, s.p_cmd_e4, s.p_meas_e4, s.adc, s.led, s.state)
    stall = [g for g in res.meta["gaps"] if g["t_to_s"] - g["t_from_s"] >= 0.9]
    assert len(stall) == 1 and stall[0]["kind"] in ("stall", "lost")
    silent = re.match(r"no samples for (\d+\.\d) s", res.meta["message"])
    assert res.status == "error" and silent and float(silent[1]) >= 3.0, res.meta["message"]
    assert res.meta["vented"] != True  # noqa: E712 - the link is cut: not confirmed
    fw = rig.firmware
    assert fw.wdt_trips == 1 and fw.state == "W" and fw.setpoint_e4 == 0
    vent = [t for t, kind, value in rig.effects if kind == "OUT" and t > fw.last_rx_us]
    assert vent == [fw.last_rx_us + 1_000_000] and fw.last_rx_us <= 8_000_000


def test_cli_without_a_camera_says_what_to_pass(pty_rig, tmp_path, capsys):
    from softact import cli
    path, _ = pty_rig
    rc = cli.main(["characterise", "--port", path, "--loops", "0.02", "--step", "0.01",
                   "--dwell", "0.4", "--out", str(tmp_path / "run"), "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0 and "0 camera frames" in out
    assert "only sim:// has a built-in camera. On a serial port pass --camera FILE" in out
    assert "rig-sim --pty`, start it with --camera-csv FILE" in out


def test_a_late_step_pauses_the_rig_instead_of_tripping_its_watchdog():
    """The server's thread runs a step 1.5 s late (the machine busy) while a set point the host
    sent in time waits on the tty: the rig's clock pauses for what is past ``MAX_STEP_S``, the
    firmware takes the command, and its 1 s watchdog does not trip on a host that was not
    silent; a host silent for a second of rig time still trips it. The steps are called by
    hand, at given real times: no thread, no clock."""
    from softact.rig.transport import PtyServer

    server = PtyServer(VirtualRig(seed=76))
    fw = server.rig.firmware
    try:
        host = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(host, P.format_command("HELLO", 1))
            server._step(0.1)
            os.write(host, P.format_command("SET", 2, 0.1))
            server._step(1.6)
            assert (fw.wdt_trips, fw.state, fw.setpoint_e4) == (0, "A", 1000)
            assert server.rig.now_s == pytest.approx(0.1 + PtyServer.MAX_STEP_S)
            assert server.paused_s == pytest.approx(1.6 - 0.1 - PtyServer.MAX_STEP_S)
            for real_s in np.arange(1.7, 2.65, 0.1):      # on time, and the host silent
                server._step(real_s)
        finally:
            os.close(host)
        assert (fw.wdt_trips, fw.state, fw.setpoint_e4) == (1, "W", 0)
        assert fw.last_rx_us == 100_000 and server.rig.now_s > 1.1
    finally:
        server.close()


def test_a_closed_server_closes_nothing_else_when_closed_again():
    """PtyServer.close twice (the fixture's unplug after the server unplugged itself): the
    second call must not close descriptors the process has opened since."""
    from softact.rig.transport import PtyServer

    server = PtyServer(VirtualRig(seed=75))
    server.close()
    fd = os.open(os.devnull, os.O_RDONLY)        # takes the lowest free number: a tty's old one
    try:
        server.close()
        os.fstat(fd)
    finally:
        os.close(fd)
