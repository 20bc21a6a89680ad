"""End to end over a real pseudo-terminal: ``softact rig-sim --pty`` in its own process, the
client on the tty through pyserial, the camera log tailed from the file the simulator writes."""

import subprocess
import sys

import numpy as np
import pytest

from softact import paths
from softact.rig.client import RigClient
from softact.rig.runs import characterise


@pytest.fixture(scope="module")
def pty_rig(tmp_path_factory):
    camera = tmp_path_factory.mktemp("pty") / "camera_log.csv"
    proc = subprocess.Popen([sys.executable, "-m", "softact", "rig-sim", "--pty", "--seed", "5",
                             "--camera-csv", str(camera), "--duration", "60"],
                            cwd=paths.project_root(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        if not path.startswith("/dev/"):
            pytest.fail(f"rig-sim did not print a device path: {path!r} {proc.stderr.read()}")
        yield path, camera
    finally:
        proc.terminate()
        try:
            assert proc.wait(10) == 0
        finally:
            if proc.poll() is None:
                proc.kill()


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
    assert res.meta["sync"]["n_blinks"] == 4 and res.meta["camera"]["kind"] == "file"
    assert res.merged["h_mm"].notna().mean() > 0.95
    assert sorted(set(res.merged["p_cmd_bar"].round(4))) == [0.0, 0.01, 0.02]


def test_exclusive_open_and_plain_pyserial(pty_rig):
    path, _ = pty_rig
    with RigClient(path) as rig:
        assert rig.hello.fw_name == "hbma_rig" and not rig.is_virtual
        with pytest.raises(Exception):
            RigClient(path).open()  # exclusive: a second host cannot grab the port
        assert rig.ping() >= 0


def test_cli_without_a_camera_says_what_to_pass(pty_rig, tmp_path, capsys):
    from softact import cli
    path, _ = pty_rig
    rc = cli.main(["characterise", "--port", path, "--loops", "0.02", "--step", "0.01",
                   "--dwell", "0.4", "--out", str(tmp_path / "run"), "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0 and "0 camera frames" in out
    assert "only sim:// has a built-in camera. On a serial port pass --camera FILE" in out
    assert "rig-sim --pty`, start it with --camera-csv FILE" in out
