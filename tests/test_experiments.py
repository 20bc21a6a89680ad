"""Seed 000 position-control experiments: trajectories, trials through the rig client on sim:// and
a real pseudo-terminal, command logs, lost links, models fitted from data, the CLI."""

import json
import math

import numpy as np
import pytest

from softact import cli, metrics, paper
from softact.protocols import seed000 as ex
from softact.control.feedforward import FeedforwardPID, MPIFeedforward, PolyFeedforward
from softact.control.pid import PID
from softact.identify.preprocess import PreprocessConfig
from softact.rig.characterise import characterise
from softact.rig.run_folder import load_run
from softact.rig.virtual_rig import VirtualRig
from softact.protocols import trials as runner

FAST = {"progress": False, "settle_s": 0.5, "blink": (100, 100, 2)}


# --------------------------------------------------------------------------- trajectories
def test_seed000_trajectories():
    full, half = ex.seed000_full(), ex.seed000_half()
    assert full.targets.tolist() == [3.5 + k for k in range(18)] + [19.5 - k for k in range(17)]
    assert (full.n_steps, full.duration_s, full.range_mm) == (35, 175.0, (3.5, 20.5))
    assert half.targets.max() == 10.5 and half.n_steps == 15 and half.targets[-1] == 3.5
    assert (half.phases == "inflation").sum() == 8
    assert full.t_start_s[:3].tolist() == [0.0, 5.0, 10.0]
    assert full.target_at([0.0, 4.99, 5.0, 174.0, 999.0]).tolist() == [3.5, 3.5, 4.5, 3.5, 3.5]
    sched = full.to_schedule()
    assert sched.p_cmd_bar is None and sched.duration_s == 175.0
    assert sched.labels["h_target_mm"].tolist() == full.targets.tolist()


def test_step_trajectory_and_validation():
    traj = runner.step_trajectory(2.0, 3.0, 0.5, dwell_s=1.5)
    assert traj.targets.tolist() == [2.0, 2.5, 3.0, 2.5, 2.0] and traj.duration_s == 7.5
    with pytest.raises(ValueError, match="not a multiple"):
        runner.step_trajectory(3.5, 10.0, 1.0)
    with pytest.raises(ValueError, match="start < peak"):
        runner.step_trajectory(5.0, 5.0)
    with pytest.raises(ValueError, match=r"dwell_s\[1\] = 0.0 must be > 0"):
        runner.Trajectory([1.0, 2.0], [1.0, 0.0])
    with pytest.raises(ValueError, match=r"targets\[0\] is not finite"):
        runner.Trajectory([math.nan], 1.0)
    with pytest.raises(ValueError, match="name"):
        runner.Trajectory([1.0], 1.0, name="a b/c")


def test_trajectory_csv_round_trip(tmp_path):
    traj = runner.Trajectory([4.0, 7.25, 5.0], [5.0, 2.5, 5.0], name="custom")
    path = runner.write_trajectory(traj, tmp_path / "my steps.csv")
    back = ex.get_trajectory(str(path))
    assert back.name == "my_steps"
    assert back.targets.tolist() == traj.targets.tolist()
    assert back.dwell_s.tolist() == traj.dwell_s.tolist()


@pytest.mark.parametrize("text, match", [
    ("h_mm,dwell_s\n4,5\n", r"line 1 \(header\): missing column\(s\) \['h_target_mm'\]"),
    ("h_target_mm,dwell_s\n4,5\n5,five\n", r"line 3, column 'dwell_s': not a finite number: 'five'"),
    ("h_target_mm,dwell_s\n4,5\n,5\n", r"line 3, column 'h_target_mm': empty"),
    ("h_target_mm,dwell_s\n4,5\ninf,5\n", r"line 3, column 'h_target_mm': not a finite number"),
    ("h_target_mm,dwell_s\n4,5\n5,0\n", r"line 3, column 'dwell_s': dwell must be > 0"),
    ("h_target_mm,dwell_s\n", "no steps after the header"),
])
def test_read_trajectory_rejects_bad_files_naming_file_line_and_column(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        runner.read_trajectory(path)
    assert str(path) in str(info.value)


def test_read_trajectory_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such trajectory file"):
        runner.read_trajectory(tmp_path / "none.csv")


def test_trial_urls_carry_the_noise_seed():
    assert runner.trial_url("sim://", 3) == "sim://?seed=3"
    assert runner.trial_url("sim://?seed=1&drop=0.1", 4) == "sim://?seed=4&drop=0.1"
    assert runner.trial_url("/dev/ttyACM0", 3) == "/dev/ttyACM0"
    assert runner.trial_url("sim://?stall=5:2", None) == "sim://?stall=5:2"
    ctrl = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    with pytest.raises(ValueError, match="conflicts"):
        ex.run_trials(ctrl, ex.seed000_half(), "sim://?seed=2", seed=3, out_dir="unused")


# --------------------------------------------------------------------------- trials on sim://
def test_feedforward_trials_log_target_commands_pressures_and_position(tmp_path):
    poly = paper.hbma_poly()
    ctrl = PolyFeedforward(poly, h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    traj = runner.step_trajectory(3.5, 5.5, dwell_s=2.0)
    exp = ex.run_trials(ctrl, traj, "sim://", trials=2, seed=5, out_dir=tmp_path, label="poly",
                        **FAST)
    assert [t.status for t in exp.trials] == ["complete", "complete"]
    assert [t.seed for t in exp.trials] == [5, 6] and len(exp.complete) == 2
    a, b = exp.trials
    # one command per step, P(H) of the target, identical in both trials
    assert a.commands["step"].tolist() == list(range(traj.n_steps))
    assert a.commands["p_cmd_bar"].to_numpy() == pytest.approx(poly(traj.targets), abs=1e-6)
    assert a.commands["p_cmd_bar"].tolist() == b.commands["p_cmd_bar"].tolist()
    assert a.commands["iterations"].isna().all() and a.clamped == 0
    # the rig applied each command (0.1 mbar resolution) by the end of its step
    last = a.log.groupby("step").tail(1)
    assert last["p_cmd_bar"].to_numpy() == pytest.approx(poly(traj.targets), abs=6e-5)
    assert last["h_target_mm"].tolist() == traj.targets.tolist()
    assert a.log["t_s"].iloc[0] == pytest.approx(0.0, abs=0.2)
    assert a.log["t_s"].iloc[-1] == pytest.approx(traj.duration_s, abs=0.3)
    # the measured pressure follows the command; the noise differs between the trials' seeds
    assert last["p_meas_bar"].to_numpy() == pytest.approx(last["p_cmd_bar"].to_numpy(), abs=3e-3)
    assert np.isfinite(a.log["h_mm"]).all()
    assert not np.allclose(a.log["h_mm"], b.log["h_mm"][:len(a.log)])
    meta = json.loads((a.path / "run.json").read_text())
    assert meta["settings"]["controller"] == "poly" and meta["settings"]["seed"] == 5
    assert meta["status"] == "complete" and meta["runner"]["policy"] == "PolyFeedforward"
    assert (a.path / "commands.csv").read_text().splitlines()[0] == ",".join(runner.COMMAND_COLUMNS)
    ss = a.steady(settle_s=1.0)
    assert len(ss.steps) == traj.n_steps and [s.phase for s in ss.steps] == traj.phases.tolist()
    assert exp.summary(settle_s=1.0).loc["all", "trials"] == 2


def test_targets_outside_the_model_range_are_clamped_and_counted(tmp_path):
    ctrl = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 4.5), p_range=(0.0, 0.25))
    traj = runner.step_trajectory(3.5, 5.5, dwell_s=1.0)
    with pytest.warns(UserWarning, match="1 target.s. clamped, outside the model's range or out of its reach"):
        trial = ex.run_trials(ctrl, traj, "sim://", trials=1, out_dir=tmp_path, **FAST).trials[0]
    assert trial.commands["clamped"].tolist() == [0, 0, 1, 1, 1]   # only 5.5 mm is outside
    assert trial.clamped == 1
    assert trial.commands["p_cmd_bar"].iloc[2] == pytest.approx(paper.hbma_poly()(4.5), abs=1e-6)


@pytest.mark.parametrize("inverse", ["bisection", "exact"])
def test_mpi_trial_logs_the_inverse(tmp_path, inverse):
    ff = MPIFeedforward(paper.hbma_mpi(), inverse=inverse, eps=0.05, max_iter=64)
    traj = runner.step_trajectory(3.5, 6.5, dwell_s=1.0)
    with pytest.warns(UserWarning, match="1 target.s. clamped, outside the model's range or out of its reach"):
        trial = ex.run_trials(ff, traj, "sim://", trials=1, out_dir=tmp_path, **FAST).trials[0]
    assert trial.complete and trial.iterations.size == traj.n_steps
    # the inverse's play states carry over between commands: same as inverting the sequence
    ref = paper.hbma_mpi().invert(traj.targets, eps=0.05, max_iter=64, method=inverse)
    assert trial.commands["p_cmd_bar"].to_numpy() == pytest.approx(ref.x, abs=1e-6)
    assert trial.iterations.tolist() == ref.iterations.tolist()
    assert trial.commands["converged"].tolist() == ref.converged.astype(int).tolist()
    # the published model returns to 4.15 mm at 0 bar: 3.5 mm on the way down is out of reach,
    # and the controller counts it as clamped
    assert not ref.converged[-1] and ref.converged[:-1].all()
    assert trial.commands["clamped"].tolist() == [0] * (traj.n_steps - 1) + [1]


def test_feedback_controller_is_asked_every_sample_with_the_camera_position(tmp_path):
    ff = MPIFeedforward(paper.hbma_mpi())
    ctrl = FeedforwardPID(ff, PID(0.0, 0.002, dt=1 / 7.5, u_min=-0.05, u_max=0.05),
                          p_range=(0.0, 0.25))
    traj = runner.step_trajectory(3.5, 4.5, dwell_s=2.0)
    trial = ex.run_trials(ctrl, traj, "sim://", trials=1, out_dir=tmp_path, **FAST).trials[0]
    cmds = trial.commands
    assert trial.complete and len(cmds) > 5 * traj.n_steps
    assert np.isfinite(cmds["h_feedback_mm"]).all() and cmds["iterations"].notna().all()
    assert cmds["seq"].is_monotonic_increasing


def test_lost_connection_ends_the_run_vented_with_the_log_kept(tmp_path):
    ctrl = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    traj = runner.step_trajectory(3.5, 6.5, dwell_s=2.0)
    exp = ex.run_trials(ctrl, traj, "sim://?disconnect=12:30", trials=3, out_dir=tmp_path, **FAST)
    assert len(exp.trials) == 1 and exp.complete == []
    trial = exp.trials[0]
    assert trial.status == "error" and "link lost" in trial.message
    run = load_run(trial.path)
    assert run.meta["vented"] is True and run.meta["status"] == "error"
    assert run.events["kind"].tolist()[-1] == "VENT"
    assert 0 < len(trial.commands) < traj.n_steps and len(trial.log) > 0
    assert not (tmp_path / "trial_1").exists()
    with pytest.raises(ValueError, match="no complete trial"):
        exp.summary()


def test_trial_over_a_real_pseudo_terminal(tmp_path, served):
    camera_csv = tmp_path / "camera_program.csv"
    server = served(VirtualRig(seed=8), camera_csv=camera_csv)
    ctrl = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    traj = runner.Trajectory([6.0, 8.0], 1.0, name="pty")
    exp = ex.run_trials(ctrl, traj, server.path, trials=2, seed=None, out_dir=tmp_path / "runs",
                        camera=camera_csv, **FAST)
    server.unplug()
    for trial in exp.trials:   # one camera log open across both trials: each syncs on its own
        assert trial.status == "complete" and trial.seed is None and trial.port == server.path
        assert trial.commands["p_cmd_bar"].to_numpy() == pytest.approx(
            paper.hbma_poly()([6.0, 8.0]), abs=1e-6)
        assert load_run(trial.path).meta["sync"]["n_blinks"] == 4
        assert np.isfinite(trial.log["h_mm"]).sum() > 5
        assert trial.log["h_mm"].max() > 4.0     # the membrane moved under the commanded pressure


# --------------------------------------------------------------------------- models from data
@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """Models identified from seed 000's six loops (3 s dwell) recorded on the virtual rig. The
    lowest-RMSE candidate is a 28 x 30 model whose branches dip by more than 0.05 mm: it is taken
    as it is: dips are reported, not refused."""
    folder = tmp_path_factory.mktemp("characterisation")
    res = characterise("sim://?seed=21", loops=(0.2, 0.15, 0.13, 0.12, 0.11, 0.08), step=0.005,
                       dwell_s=3.0, out_dir=folder, progress=False, settle_s=0.5,
                       blink=(100, 100, 2))
    assert res.status == "complete"
    models = ex.fit_controller_models(folder,
                                      candidates=((28, 30, 1e-3), (15, 10, 1e-3), (10, 5, 1e-3)),
                                      preprocess_config=PreprocessConfig(settle_s=1.5))
    return folder, models


def best_dip(table):
    return float(table.loc[table["rmse_mm"].idxmin(), "dip_mm"])


def test_fitted_models_are_the_lowest_rmse_candidate_with_dips_reported(fitted):
    folder, models = fitted
    table = models.details["candidates"]
    ok = table[table["success"]]
    assert models.details["mpi_rmse_mm"] == pytest.approx(ok["rmse_mm"].min())
    assert (models.mpi.n_p, models.mpi.n_d) == tuple(ok.loc[ok["rmse_mm"].idxmin(), ["n_p", "n_d"]])
    # every candidate's deepest dip is reported, from its own invertibility report
    for row in ok.itertuples():
        assert row.dip_mm >= 0 and row.max_roots >= 1
    assert (models.mpi.n_p, models.mpi.n_d) == (28, 30) and best_dip(table) > 0.05
    rep = models.mpi.invertibility(eps=0.05, max_iter=64, n_grid=20, n_random=0)
    best = ok.loc[ok["rmse_mm"].idxmin()]
    assert best["dip_mm"] == pytest.approx(rep.max_depth * models.mpi.scaling.y_span)
    assert models.poly.degree == 6 and models.poly.input_unit == "mm"
    assert models.h_range[0] < 3.5 and models.h_range[1] > 19.5


def test_mpi_feedforward_halves_the_polynomial_error_in_both_phases(fitted, tmp_path):
    """Seed 000's claim on the virtual rig, controllers built from identified models only."""
    _, models = fitted
    traj = runner.step_trajectory(3.5, 19.5, 2.0, dwell_s=3.0)
    summary = {}
    for kind in ("poly", "mpi"):
        ctrl = ex.make_controller(kind, models, target_range=traj.range_mm)
        exp = ex.run_trials(ctrl, traj, "sim://", trials=1, seed=3, out_dir=tmp_path / kind,
                            label=kind, **FAST)
        summary[kind] = exp.summary(settle_s=1.5)
    for phase in metrics.PHASES:
        gain = metrics.improvement_pct(summary["poly"].loc[phase, "mean_abs_mm"],
                                       summary["mpi"].loc[phase, "mean_abs_mm"])
        assert gain >= 50.0, (phase, gain)


def test_make_controller_and_model_files(fitted, tmp_path):
    _, models = fitted
    mpi_path, poly_path = models.save(tmp_path / "models")
    back = ex.load_controller_models(mpi_path, poly_path)
    assert back.h_range == pytest.approx((models.mpi.scaling.y_min, models.mpi.scaling.y_max))
    assert np.allclose(back.poly.coef, models.poly.coef) and np.allclose(back.mpi.w, models.mpi.w)
    assert isinstance(ex.make_controller("poly", back), PolyFeedforward)
    assert isinstance(ex.make_controller("mpi+pid", back, target_range=(3.5, 19.5)),
                      FeedforwardPID)
    with pytest.raises(ValueError, match="expected an MPI or PI model"):
        ex.load_controller_models(poly_path, poly_path)
    with pytest.raises(ValueError, match="controller kind"):
        ex.make_controller("fuzzy", back)
    # the published model (dips up to 0.45 mm) is accepted, with either inverse
    published = ex.ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "paper")
    for inverse in ("exact", "bisection"):
        ctrl = ex.make_controller("mpi", published, target_range=(3.5, 20.5), inverse=inverse)
        assert isinstance(ctrl, MPIFeedforward) and ctrl.inverse == inverse
    with pytest.raises(ValueError, match="inverse"):
        ex.make_controller("mpi", published, inverse="newton")


def test_cli_run_controller(fitted, tmp_path, capsys):
    _, models = fitted
    mpi_path, poly_path = models.save(tmp_path / "models")
    traj = runner.write_trajectory(runner.Trajectory([5.0, 9.0, 6.0], 2.0), tmp_path / "steps.csv")
    rc = cli.main(["run-controller", "--trajectory", str(traj), "--controller", "poly", "mpi",
                   "--mpi-model", str(mpi_path), "--poly-model", str(poly_path), "--trials", "2",
                   "--seed", "4", "--settle-s", "1.0", "--out", str(tmp_path / "out"),
                   "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "poly trial 1: complete" in out and "mpi trial 1: complete" in out
    assert "inflation" in out and "repeatability_mm" in out
    assert (tmp_path / "out" / "steps" / "mpi" / "trial_0" / "merged.csv").is_file()
    rc = cli.main(["run-controller", "--out", str(tmp_path / "x")])
    assert rc == 1 and "give --mpi-model and --poly-model" in capsys.readouterr().err


def test_cli_run_controller_one_trial_has_no_repeatability(fitted, tmp_path, capsys):
    _, models = fitted
    mpi_path, poly_path = models.save(tmp_path / "models")
    traj = runner.write_trajectory(runner.Trajectory([5.0, 9.0, 6.0], 2.0), tmp_path / "steps.csv")
    rc = cli.main(["run-controller", "--trajectory", str(traj), "--controller", "mpi",
                   "--mpi-model", str(mpi_path), "--poly-model", str(poly_path), "--trials", "1",
                   "--settle-s", "1.0", "--out", str(tmp_path / "out"), "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0 and "mean_abs_mm" in out
    assert "repeatability_mm" not in out and "repeatability: none from 1 complete trial" in out


def test_cli_run_controller_records_the_models_it_fitted(fitted, tmp_path, capsys):
    """--characterisation: the fitted models are printed (n_p, n_d, RMSE, dips) and saved, and
    every trial's run.json names their files and hashes."""
    import hashlib

    folder, _ = fitted
    traj = runner.write_trajectory(runner.Trajectory([5.0, 8.0], 2.0), tmp_path / "steps.csv")
    rc = cli.main(["run-controller", "--trajectory", str(traj), "--controller", "poly", "mpi",
                   "--characterisation", str(folder), "--trials", "1", "--settle-s", "1.0",
                   "--out", str(tmp_path / "out"), "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0
    record = json.loads((tmp_path / "out" / "models" / "models.json").read_text())
    assert record["schema_version"] == 1 and record["source"].startswith("fitted to ")
    mpi = record["mpi"]
    assert f"MPI: n_p = {mpi['n_p']}, n_d = {mpi['n_d']}, RMSE {mpi['rmse_mm']:.4g} mm" in out
    assert f"P(H): degree 6, RMSE {record['poly']['rmse_bar']:.4g} bar" in out
    assert "rmse_mm" in out and "dip_mm" in out              # the candidates tried
    assert record["invertibility"]["summary"].splitlines()[0] in out
    assert (record["invertibility"]["deepest_dip_mm"] > 0) == ("deepest dip" in out)
    for kind in ("poly", "mpi"):
        run = json.loads((tmp_path / "out" / "steps" / kind / "trial_0" / "run.json").read_text())
        used = run["settings"]["models"]
        for name in ("mpi", "poly"):
            path = used[name]["file"]
            assert hashlib.sha256(open(path, "rb").read()).hexdigest() == used[name]["sha256"]
            assert used[name]["sha256"] == record[name]["sha256"]
        assert used["mpi"]["n_p"] == mpi["n_p"] and "summary" not in used["invertibility"]
    loaded = ex.load_controller_models(record["mpi"]["file"], record["poly"]["file"])
    assert loaded.mpi.n_p == mpi["n_p"]


def test_resolve_models_from_files(fitted, tmp_path):
    _, models = fitted
    mpi_path, poly_path = models.save(tmp_path / "models")
    got = ex.resolve_models("files", folder=tmp_path, mpi_file=mpi_path, poly_file=poly_path)
    assert np.allclose(got.mpi.w, models.mpi.w) and "loaded from" in got.source
    with pytest.raises(ValueError, match="needs mpi_file and poly_file"):
        ex.resolve_models("files", folder=tmp_path)
    with pytest.raises(ValueError, match="model source"):
        ex.resolve_models("notebook02", folder=tmp_path)
    # "auto" takes the files when both are given (make run passes notebook 02's)
    got = ex.resolve_models("auto", folder=tmp_path, mpi_file=mpi_path, poly_file=poly_path)
    assert got.source.startswith("loaded from") and not (tmp_path / "characterisation").exists()
    # a model with deep dips (the published one) is taken as it is
    from softact.hysteresis.models import save_model
    save_model(paper.hbma_mpi(), mpi_path)
    got = ex.resolve_models("auto", folder=tmp_path, mpi_file=mpi_path, poly_file=poly_path)
    assert got.mpi == paper.hbma_mpi()


def test_resolve_models_from_the_bundled_characterisation(tmp_path):
    from softact.protocols.seed000 import bundled_runs

    if not bundled_runs():
        pytest.skip("no bundled characterisation run in data/runs/")
    got = ex.resolve_models("bundled", folder=tmp_path, candidates=((10, 5, 1e-3),))
    assert got.source.startswith("identified from the bundled run")
    assert (got.mpi.n_p, got.mpi.n_d) == (10, 5) and got.poly.degree == 6
    with pytest.raises(ValueError, match="no bundled run"):
        ex.resolve_models("bundled", folder=tmp_path, bundled_run="no_such_run")


# --------------------------------------------------------------------------- notebook 03's tables
def test_run_plan_labels_every_inverse_and_the_published_model():
    m = ex.ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "published")
    plan = ex.run_plan(["poly", "mpi", "mpi+pid"], ["bisection", "exact"], m, published=m)
    assert [(label, kind, inverse) for label, kind, _, inverse in plan] == [
        ("poly", "poly", None), ("mpi", "mpi", "bisection"), ("mpi exact", "mpi", "exact"),
        ("mpi+pid", "mpi+pid", "bisection"), ("mpi+pid exact", "mpi+pid", "exact"),
        ("published mpi", "mpi", "bisection"), ("published mpi exact", "mpi", "exact")]
    assert [p[0] for p in ex.run_plan(["poly"], ["exact"], m, published=m)] == ["poly"]


def test_steady_tables_improvements_and_comparison_agree_with_the_saved_tables(tmp_path):
    m = ex.ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "published")
    traj = runner.step_trajectory(3.5, 7.5, 2.0, dwell_s=2.0, name="full")
    plan = ex.run_plan(["poly", "mpi"], ["bisection"], m)
    runs = {}
    for label, kind, models, inverse in plan:
        ctrl = ex.make_controller(kind, models, target_range=traj.range_mm, inverse=inverse or "exact")
        runs["full", label] = ex.run_trials(ctrl, traj, "sim://", trials=2, seed=3,
                                            out_dir=tmp_path / "full" / label, label=label, **FAST)
    text = ex.trials_summary("full", "mpi", runs["full", "mpi"], "bisection")
    assert text.startswith(" full mpi                 : 2/2 complete") and "bisection iterations" in text
    tables = ex.steady_tables(runs, 1.0, tmp_path)
    assert set(tables.summary) == {("full", "poly"), ("full", "mpi")}
    assert len(tables.steps) == 2 * 2 * traj.n_steps and (tmp_path / "steps.csv").is_file()
    per = ex.step_table(tables.steps, "full", "mpi")
    assert per.target.tolist() == traj.targets.tolist()
    imp = ex.improvements(tables.steady, "full")
    for phase in metrics.PHASES:
        assert imp[phase] == pytest.approx([
            metrics.improvement_pct(p.phases[phase].mean_abs, q.phases[phase].mean_abs)
            for p, q in zip(tables.steady["full", "poly"], tables.steady["full", "mpi"])])
    assert ex.improvements(tables.steady, "half") == {}
    lines = ex.improvement_lines(tables.steady, ["full"], ["poly", "mpi"])
    assert lines[0].startswith(f"full mpi over poly, inflation: mean {imp['inflation'].mean():.1f} %")
    rows = ex.mpi_comparison(tables, runs, ["poly", "mpi"]).splitlines()
    assert len(rows) == 2 and rows[1].startswith("mpi ") and " n/a " in rows[1]
    assert f"({imp['inflation'].mean():.3g} / {imp['deflation'].mean():.3g} %)" in rows[1]
    saved = ex.trial_phase("inflation", tmp_path)
    assert saved["improvements"] == pytest.approx(imp["inflation"], rel=1e-6)
