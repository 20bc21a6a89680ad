"""The command line's one error path: every expected failure is one line naming the file or
argument and the reason, with a non-zero exit code; ``--debug`` adds the traceback. Output
paths are checked before any work; interrupted and killed commands leave nothing running."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import types

import cv2
import numpy as np
import pandas as pd
import psutil
import pytest

from softact import cli, paths
from softact.protocols.seed000 import published_model_log
from softact.rig.client import RigClient
from softact.rig.faults import HOLD_NOTICE
from softact.rig.virtual_rig import VirtualRig
from softact.vision import render

BUNDLED = paths.runs_dir() / "virtual_characterisation_seed7"


def run(args, capsys):
    """``softact ARGS`` in this process: (exit code, stdout, stderr)."""
    rc = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def one_error_line(err: str, *needles: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line, got: {err!r}"
    assert lines[0].startswith("softact ") and ": error: " in lines[0], lines[0]
    for needle in needles:
        assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"
    assert "Traceback" not in err and "np.float64" not in err
    return lines[0]


@pytest.fixture(scope="module")
def log_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "log.csv"
    published_model_log(seed=3, loops=(0.2, 0.1)).to_csv(path, index=False)
    return path


@pytest.fixture
def pty_rig(served):
    """A virtual rig on a pseudo-terminal, served from a thread of this process."""
    return served(VirtualRig(seed=61))


# ----------------------------------------------------------------------------- serial ports
def test_a_missing_port_is_one_line(tmp_path, capsys):
    rc, _, err = run(["characterise", "--port", "/dev/pts/999", "--out", tmp_path / "r",
                      "--no-progress"], capsys)
    assert rc == 1
    one_error_line(err, "/dev/pts/999", "no such serial port")
    assert not (tmp_path / "r").exists()


def test_a_port_held_by_another_host_is_one_line(pty_rig, tmp_path, capsys):
    with RigClient(pty_rig.path) as holder:
        rc, _, err = run(["characterise", "--port", pty_rig.path, "--out", tmp_path / "r",
                          "--no-progress"], capsys)
        assert holder.ping() >= 0  # the first host keeps its rig
    assert rc == 1
    one_error_line(err, pty_rig.path, "in use by another program")


def test_no_traceback_reaches_the_terminal_and_debug_shows_it(tmp_path):
    cmd = [sys.executable, "-m", "softact", "characterise", "--port", "/dev/pts/999", "--out",
           str(tmp_path / "r")]
    plain = subprocess.run(cmd, capture_output=True, text=True, cwd=paths.project_root())
    assert plain.returncode == 1
    one_error_line(plain.stderr, "no such serial port")
    debug = subprocess.run(cmd + ["--debug"], capture_output=True, text=True,
                           cwd=paths.project_root())
    assert debug.returncode == 1 and "Traceback" in debug.stderr
    assert debug.stderr.strip().splitlines()[-1] == plain.stderr.strip()


def test_a_bug_is_one_line_too(monkeypatch, capsys):
    module = types.ModuleType("softact_test_bug")

    def cli_bug(parser):
        parser.set_defaults(func=lambda args: {}["missing key"])

    module.cli_bug = cli_bug
    monkeypatch.setitem(sys.modules, "softact_test_bug", module)
    monkeypatch.setitem(cli.COMMANDS, "bug", ("softact_test_bug", "raise a KeyError"))
    rc, _, err = run(["bug"], capsys)
    assert rc == 70 and "internal error (a bug; rerun with --debug" in err
    assert "KeyError" in err and len(err.strip().splitlines()) == 1


def test_ctrl_c_ends_a_run_with_one_line_and_an_interrupted_run_folder(tmp_path):
    """Ctrl-C in the middle of a run: the virtual rig holds the run at rig time 20.05 s
    (between two samples) and says so on stderr, until the signal comes: it lands mid-run. The
    run gets Ctrl-C as at a terminal, whatever the test inherited (a shell ignores SIGINT in
    what it starts in the background, and so would Python and the run)."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "softact", "characterise", "--port",
                             "sim://?seed=62&hold=20.05", "--out", str(out), "--no-progress"],
                            cwd=paths.project_root(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stderr.readline() == HOLD_NOTICE.format(20.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and err.strip() == "softact characterise: interrupted"
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["vented"] is True
    assert meta["virtual_rig"]["faults"]["hold_at_s"] == 20.05
    pressure = pd.read_csv(out / "pressure.csv")
    assert 0 < pressure["t_s"].max() <= 20.05 < meta["schedule"]["duration_s"]


# ----------------------------------------------------------------------------- output paths
def _refusals(tmp_path):
    """Commands with an output path that cannot be written; every input they name is missing,
    so a command that read its input before checking its output would say so instead."""
    folder = tmp_path / "a_folder"
    folder.mkdir()
    a_file = tmp_path / "a_file.json"
    a_file.write_text("{}")
    missing = tmp_path / "missing_input"
    return [
        (["fit-poly", missing, "--out", folder], "is a folder"),
        (["fit-poly", missing, "--out", a_file / "poly.json"], "is a file, not a folder"),
        (["fit-mpi", missing, "--out", folder], "is a folder"),
        (["fit-mpi", missing, "--out", a_file / "m.json"], "is a file, not a folder"),
        (["grid-search", missing, "--out", a_file, "--np", "1:3", "--nd", "0"],
         "is a file, not a folder"),
        (["export-c", missing, "--out", a_file], "is a file, not a folder"),
        (["track", missing, "--camera", missing, "--roi", "1,1,5,5", "--out", folder],
         "is a folder"),
        (["fit-yeoh", missing, "--json", folder], "is a folder"),
        (["calibrate", missing, "--square-mm", "5", "--out", folder], "is a folder"),
        (["characterise", "--out", a_file, "--no-progress"], "is a file, not a folder"),
    ]


def test_output_paths_are_refused_before_any_work(tmp_path, capsys):
    for args, why in _refusals(tmp_path):
        before = sorted(p.name for p in tmp_path.rglob("*"))
        rc, out, err = run(args, capsys)
        assert rc == 1, args
        flag = "--json" if "--json" in args else "--out"
        line = one_error_line(err, flag, why)
        assert "missing_input" not in line  # the output was checked before any input was read
        assert out == ""  # not a line of work (grid-search prints its plan first thing)
        assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def test_output_files_are_replaced_whole(tmp_path, log_csv, capsys):
    out = tmp_path / "poly.json"
    out.write_text("old")
    rc, _, _ = run(["fit-poly", log_csv, "--out", out], capsys)
    assert rc == 0 and json.loads(out.read_text())["kind"] == "poly"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["poly.json"]  # no temporary file left


# ----------------------------------------------------------------------------- bad data
def test_an_absurd_value_in_a_log_is_refused_by_every_fit(tmp_path, log_csv, capsys):
    frame = pd.read_csv(log_csv)
    frame.loc[40, "p_meas_bar"] = 1e308
    bad = tmp_path / "bad.csv"
    frame.to_csv(bad, index=False)
    for args in (["fit-poly", bad, "--out", tmp_path / "p.json"],
                 ["fit-mpi", bad, "--out", tmp_path / "m.json", "--starts", "1"],
                 ["grid-search", bad, "--out", tmp_path / "g", "--np", "1:2", "--nd", "0"]):
        rc, _, err = run(args, capsys)
        assert rc == 1
        one_error_line(err, "bad.csv: row 41 (line 42), column 'p_meas_bar'", "too large", "1e+308")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_messages_show_numbers_not_numpy_reprs(tmp_path, log_csv, capsys):
    frame = pd.read_csv(log_csv)
    frame.loc[5, "t_s"] = 0.75
    frame.loc[6, "t_s"] = 0.5
    bad = tmp_path / "time.csv"
    frame.to_csv(bad, index=False)
    rc, _, err = run(["fit-poly", bad, "--out", tmp_path / "p.json"], capsys)
    assert rc == 1
    one_error_line(err, "row 7 (line 8), column 't_s': time not increasing (0.5 after 0.75)")


def test_export_c_names_a_bad_file_once(tmp_path, capsys):
    model = tmp_path / "model.json"
    model.write_text(json.dumps({"schema_version": 1, "kind": "mpi", "r": [0], "w": [1],
                                 "d": [], "v": []}))
    rc, _, err = run(["export-c", model, "--out", tmp_path / "c"], capsys)
    assert rc == 1
    line = one_error_line(err, "missing field 'scaling'")
    assert line.count("model.json") == 1


def test_fits_refuse_a_run_folder_that_load_run_refuses(tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(BUNDLED, run_dir)
    meta = json.loads((run_dir / "run.json").read_text())
    meta["schema_version"] = 99
    (run_dir / "run.json").write_text(json.dumps(meta))
    for cmd in ("fit-poly", "fit-mpi"):
        rc, _, err = run([cmd, run_dir, "--out", tmp_path / "m.json"], capsys)
        assert rc == 1
        one_error_line(err, "run.json: schema_version 99 not supported")


def test_calibrate_says_missing_for_a_missing_image(tmp_path, capsys):
    rng = np.random.default_rng(63)
    cam = render.CameraModel().intrinsics
    boards = []
    for i, pose in enumerate(render.checkerboard_views(cam, 2, rng)):
        boards.append(tmp_path / f"board_{i}.png")
        cv2.imwrite(str(boards[-1]), render.render_checkerboard(cam, pose, rng))
    rc, _, err = run(["calibrate", *boards, "--square-mm", "5", "--out", tmp_path / "c.json",
                      "--no-progress"], capsys)
    assert rc == 1
    line = one_error_line(err, "at least 3 images, found it in 2 of 2")
    assert "no images given" not in line
    rc, _, err = run(["calibrate", *boards, tmp_path / "nosuch.png", "--square-mm", "5",
                      "--out", tmp_path / "c.json", "--no-progress"], capsys)
    assert rc == 1
    one_error_line(err, "found it in 2 of 3", "nosuch.png: missing (no such file)")


def test_rig_sim_faults_are_checked(capsys):
    rc, _, err = run(["rig-sim", "--pty", "--faults", "tx_drop=1"], capsys)
    assert rc == 1
    one_error_line(err, "--faults 'tx_drop=1': unknown fault(s) ['tx_drop']")


# ----------------------------------------------------------------------------- processes
def test_grid_search_workers_end_when_it_is_killed(tmp_path, log_csv, held_grid):
    """kill -9 of ``softact grid-search --jobs 2`` while its workers are busy (held after its
    first row of results): the workers end too."""
    script = held_grid(1, "sys.exit(__import__('softact.cli').cli.main(sys.argv[1:]))")
    proc = subprocess.Popen([sys.executable, str(script), "grid-search", str(log_csv),
                             "--out", str(tmp_path / "g"), "--np", "1:4", "--nd", "0:3",
                             "--jobs", "2", "--no-progress"],
                            cwd=paths.project_root(), stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert "held after row 1\n" in iter(proc.stdout.readline, "")
        children = psutil.Process(proc.pid).children(recursive=True)
        assert len(children) >= 2, "the workers did not start"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(60)
        gone, alive = psutil.wait_procs(children, timeout=30)
        assert alive == [], f"orphaned workers: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
        for child in psutil.Process().children(recursive=True):
            if child.pid != proc.pid:
                child.kill()
