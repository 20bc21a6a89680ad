"""The explorers' callbacks: the MPI view against dense plain-numpy sampling, the trial replay
against the trials run_trials returns in memory, and the widget wiring with real ipywidgets."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from softact.protocols import seed000 as experiments
from softact import explore, paper, paths
from softact import hysteresis as ops
from softact.protocols import trials as runner

PUB = paper.hbma_mpi()
SC = PUB.scaling
TRAJ = "steps_3p5_5p5"      # the name step_trajectory gives 3.5 -> 5.5 mm


def static_map(model, s, x):
    """Normalised output from play states s for every normalised trial input x (plain numpy)."""
    play = np.clip(s[None, :], x[:, None] - model.r[None, :], x[:, None] + model.r[None, :])
    z = play @ model.w
    return z + ops.dead_zone(z, model.d) @ model.v


def random_path(rng, n):
    return rng.uniform(SC.x_min, SC.x_max, n)


# ------------------------------------------------------------------ turning points
def test_turning_points_keep_the_state_of_the_whole_path():
    rng = np.random.default_rng(1)
    for _ in range(300):
        path = random_path(rng, int(rng.integers(1, 9)))
        kept = ops.reversal_memory(path, start=SC.x_min)
        _, s_path = PUB.predict(path)
        _, s_kept = PUB.predict(np.array(kept)) if kept else (None, PUB.initial_state())
        np.testing.assert_array_equal(s_kept, s_path)
        # what is kept alternates and its swings shrink (older loops enclose the newer ones)
        pts = np.array([SC.x_min, *kept])
        dx = np.diff(pts)
        assert (dx[0] > 0) and (np.sign(dx[1:]) != np.sign(dx[:-1])).all()
        assert (np.abs(dx[1:]) < np.abs(dx[:-1])).all()


def test_turning_points_rejects_non_finite_input():
    with pytest.raises(ValueError, match="non-finite"):
        ops.reversal_memory([0.1, float("nan")])


# ------------------------------------------------------------------ branch from a state
@pytest.mark.parametrize("history", [(), (0.2,), (0.192, 0.0), (0.15, 0.05, 0.12, 0.02),
                                     (0.11, 0.03, 0.09)])
def test_branch_vertices_interpolate_the_dense_static_map_exactly(history):
    _, s = PUB.predict(np.array(history)) if history else (None, PUB.initial_state())
    x0 = SC.x_to_n(history[-1]) if history else 0.0
    xv, yv = ops.mpi_branch(PUB.r, PUB.w, PUB.d, PUB.v, s, x_prev=float(x0))
    assert (np.diff(xv) >= 0).all() and xv[0] == 0.0 and xv[-1] == 1.0 and x0 in xv
    grid = np.linspace(0.0, 1.0, 20001)
    np.testing.assert_allclose(np.interp(grid, xv, yv), static_map(PUB, s, grid), atol=1e-12)


def test_branch_of_a_random_model_from_random_states():
    rng = np.random.default_rng(4)
    for _ in range(20):
        r = np.concatenate([[0.0], np.sort(rng.uniform(0, 0.9, 7))])
        w = rng.normal(0.3, 0.5, 8)
        d = np.sort(np.concatenate([[0.0], rng.uniform(-0.3, 0.9, 5)]))
        v = rng.normal(0.0, 0.4, 6)
        m = type(PUB)(r=r, w=w, d=d, v=v)
        hist = ops.reversal_memory(rng.uniform(0, 1, 5))
        _, s = m.predict_n(np.array(hist)) if hist else (None, m.initial_state())
        xv, yv = ops.mpi_branch(r, w, d, v, s, x_prev=hist[-1] if hist else 0.0)
        grid = np.linspace(0.0, 1.0, 5001)
        np.testing.assert_allclose(np.interp(grid, xv, yv), static_map(m, s, grid), atol=1e-12)


# ------------------------------------------------------------------ MPI view
def dense_dips(view, n=40001):
    """Per side: the largest lag of the output behind its running extreme, and the inputs where
    it lags, from the plain-numpy static map on a dense grid (plus the view's vertices, so that
    the extremes are sampled; their outputs are evaluated here)."""
    x0 = SC.x_to_n(view.x0_bar)
    xv = SC.x_to_n(view.branch_bar)
    out = {}
    for side, grid in (("inflation", np.union1d(np.linspace(x0, 1.0, n), xv[xv >= x0])),
                       ("deflation", np.union1d(np.linspace(0.0, x0, n), xv[xv <= x0])[::-1])):
        y = static_map(PUB, view.state, grid)
        run = np.maximum.accumulate(y) if side == "inflation" else np.minimum.accumulate(y)
        lag = np.abs(run - y)
        out[side] = (lag.max(), grid[lag > 1e-9])
    return out


@pytest.mark.parametrize("history", [(), (0.2,), (0.192, 0.0), (0.15, 0.05, 0.12, 0.02)])
def test_view_dips_match_dense_sampling(history):
    view = explore.mpi_view(PUB, history, target_mm=10.0)
    for side, (depth, lagging) in dense_dips(view).items():
        dips = [d for d in view.dips if d.direction == side]
        assert max((d.depth for d in dips), default=0.0) == pytest.approx(depth, abs=1e-12)
        inside = np.zeros(lagging.size, bool)
        for d in dips:
            inside |= (lagging >= d.x_start - 1e-9) & (lagging <= d.x_end + 1e-9)
            assert d.y_high - d.y_low == pytest.approx(d.depth)
        assert inside.all()


def test_view_of_the_deepest_state_finds_the_reports_deepest_dip():
    rep = ops.invertibility(PUB.r, PUB.w, PUB.d, PUB.v, tol=0.0022, max_iter=64, n_grid=25,
                            n_random=0)
    deep = rep.deepest
    view = explore.mpi_view(PUB, SC.x_from_n(np.array(deep.history)), target_mm=10.0)
    mine = max(view.dips, key=lambda d: d.depth)
    assert mine.direction == deep.direction
    assert mine.depth == pytest.approx(deep.depth, abs=1e-12)
    assert mine.x_deepest == pytest.approx(deep.x_deepest, abs=1e-12)


def count_crossings(y, t):
    f = y - t
    return int(((f[:-1] < 0) != (f[1:] < 0)).sum())


@pytest.mark.parametrize("history,target", [((0.192, 0.0), 20.2867), ((), 5.0), ((0.2,), 12.0),
                                            ((0.15, 0.05, 0.12, 0.02), 4.2)])
def test_view_roots_and_both_commands(history, target):
    view = explore.mpi_view(PUB, history, target_mm=target, eps_mm=0.05)
    grid = np.linspace(0.0, 1.0, 200001)
    y = SC.y_from_n(static_map(PUB, view.state, grid))
    assert view.roots_bar.size == count_crossings(y, target)
    for root in view.roots_bar:
        h, _ = PUB.predict([root], view.state)
        assert abs(h[0] - target) < 1e-9
    # the exact inverse: met, on the root nearest the previous input on the side of travel
    assert view.exact_met and abs(view.exact_mm - target) < 1e-9
    start_mm = SC.y_from_n(static_map(PUB, view.state, np.array([SC.x_to_n(view.x0_bar)])))[0]
    ahead = view.roots_bar[view.roots_bar >= view.x0_bar] if target > start_mm else \
        view.roots_bar[view.roots_bar <= view.x0_bar]
    if ahead.size:
        nearest = ahead[np.argmin(np.abs(ahead - view.x0_bar))]
        assert view.exact_bar == pytest.approx(nearest, abs=1e-12)
    # the bisection: within its tolerance, and its command gives the output it reports
    assert view.bisection_met and abs(view.bisection_mm - target) < 0.05
    h, _ = PUB.predict([view.bisection_bar], view.state)
    assert h[0] == pytest.approx(view.bisection_mm, abs=1e-9)


def test_view_out_of_reach_target_is_clamped_and_described():
    view = explore.mpi_view(PUB, [0.2], target_mm=3.5)     # below the deflation branch's floor
    assert view.roots_bar.size == 0 and not view.exact_met
    assert view.exact_mm == pytest.approx(view.floor_mm, abs=1e-9)
    assert view.target_mm < view.floor_mm
    text = explore.describe_mpi_view(view)
    assert "out of reach" in text and "clamped" in text


def test_view_clips_the_history_into_the_input_range():
    view = explore.mpi_view(PUB, [0.5, -1.0], target_mm=10.0)
    assert view.history_bar == (0.2, 0.0)


def test_plot_draws_the_views_data():
    view = explore.mpi_view(PUB, [0.192, 0.0], target_mm=20.2867)
    fig = explore.plot_mpi_view(view)
    lines = {ln.get_label(): ln.get_xydata() for ln in fig.axes[0].lines}
    up = view.branch_bar >= view.x0_bar
    np.testing.assert_array_equal(lines["loading branch (inflate from the state)"],
                                  np.column_stack([view.branch_bar[up], view.branch_mm[up]]))
    np.testing.assert_array_equal(lines[f"{view.roots_bar.size} root(s)"][:, 0], view.roots_bar)
    assert view.roots_bar.size == 3
    assert len(fig.axes[0].patches) == len(view.dips) == 2


# ------------------------------------------------------------------ trial replay
@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two controllers on a short trajectory through the virtual rig, recorded to folders."""
    out = tmp_path_factory.mktemp("runs")
    traj = runner.step_trajectory(3.5, 5.5, dwell_s=2.0)
    assert traj.name == TRAJ
    models = experiments.ControllerModels(PUB, paper.hbma_poly(), (3.3, 25.7), "published")
    runs = {}
    for label, kind, trials in (("poly", "poly", 2), ("mpi exact", "mpi", 1)):
        ctrl = experiments.make_controller(kind, models, target_range=(3.5, 5.5), inverse="exact")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")           # clamped targets are warned about
            runs[label] = experiments.run_trials(ctrl, traj, "sim://", trials=trials, seed=3,
                                                 out_dir=out / TRAJ / label.replace(" ", "_"),
                                                 label=label, progress=False)
    return out, runs


def test_find_trials_lists_every_recorded_trial(recorded):
    out, runs = recorded
    table = explore.find_trials(out)
    assert table[["trajectory", "controller", "trial"]].values.tolist() == [
        [TRAJ, "mpi exact", 0], [TRAJ, "poly", 0], [TRAJ, "poly", 1]]
    assert (table.status == "complete").all()
    assert (table.duration_s == runs["poly"].trajectory.duration_s).all()
    assert table.path.iloc[0] == runs["mpi exact"].trials[0].path
    assert explore.pick_trial(table, "poly").path == runs["poly"].trials[0].path
    assert explore.pick_trial(table, "mpi").controller == "mpi exact"    # no "mpi": the first


def test_replay_log_is_the_trials_log(recorded):
    out, runs = recorded
    for label, exp in runs.items():
        for trial in exp.trials:
            rp = explore.load_replay(trial.path)
            assert (rp.controller, rp.trajectory, rp.trial) == (label, TRAJ, trial.index)
            pd.testing.assert_frame_equal(rp.log.drop(columns="error_mm"), trial.log)
            np.testing.assert_allclose(rp.log.error_mm, trial.log.h_mm - trial.log.h_target_mm)
            pd.testing.assert_frame_equal(rp.commands, trial.commands)
            assert rp.duration_s == pytest.approx(trial.log.t_s.iloc[-1])


def test_replay_at_picks_the_last_sample_and_the_command_in_force(recorded):
    _, runs = recorded
    trial = runs["mpi exact"].trials[0]
    rp = explore.load_replay(trial.path)
    log, cmds = trial.log, trial.commands
    for t in (-5.0, 0.0, 1.234, 4.0, 7.9, 1e6):
        pt = explore.replay_at(rp, t)
        k = max(int((log.t_s <= t).sum()) - 1, 0)
        assert pt.t_s == log.t_s.iloc[k] and pt.h_mm == log.h_mm.iloc[k]
        assert pt.target_mm == log.h_target_mm.iloc[k]
        assert pt.error_mm == pytest.approx(log.h_mm.iloc[k] - log.h_target_mm.iloc[k])
        given = cmds[cmds.t_s <= pt.t_s]
        assert pt.iterations == given.iterations.iloc[-1] and pt.clamped == given.clamped.iloc[-1]
        # a few samples after it, the command in force is the set point the rig applies
        if pt.t_s - given.t_s.iloc[-1] > 0.5:
            assert pt.p_cmd_bar == pytest.approx(given.p_cmd_bar.iloc[-1], abs=1e-4)
    worst = explore.replay_at(rp, rp.t_worst_s)
    assert abs(worst.error_mm) == pytest.approx(np.nanmax(np.abs(log.h_mm - log.h_target_mm)))


def test_replay_at_and_its_description_on_a_small_log():
    log = pd.DataFrame({"t_s": [0.0, 0.5, 1.0], "step": [0, 0, 1],
                        "h_target_mm": [3.5, 3.5, 4.5], "p_cmd_bar": [0.02, 0.02, 0.04],
                        "p_meas_bar": [0.0, 0.02, 0.03], "h_mm": [3.3, 3.6, 3.9],
                        "error_mm": [-0.2, 0.1, -0.6]})
    cmds = pd.DataFrame({"t_s": [0.0, 1.0], "iterations": [9.0, 2.0],
                         "converged": [1.0, 1.0], "clamped": [0, 0]})
    rp = explore.Replay("mpi", "full", 0, "complete", paths.project_root(), log, cmds)
    pt = explore.replay_at(rp, 0.7)
    assert (pt.t_s, pt.target_mm, pt.error_mm, pt.iterations) == (0.5, 3.5, 0.1, 9.0)
    assert explore.describe_replay(rp, 5) == (
        "full / mpi, trial 0 at 1.0 s (step 1): target 4.50 mm, measured 3.90 mm, error -0.60 mm, "
        "command 0.0400 bar, measured 0.0300 bar; inverse 2 iteration(s)/pieces, met, 0 clamped")


def test_replay_renderer_draws_and_names_what_was_recorded(recorded):
    out, _ = recorded
    render = explore.replay_renderer(explore.find_trials(out))
    fig, text = render(TRAJ, "poly", 1, 3.0)
    assert text.startswith(f"{TRAJ} / poly, trial 1 at ") and len(fig.axes) == 3
    measured = fig.axes[0].lines[2].get_xydata()        # solid part: up to the cursor
    assert np.nanmax(measured[:, 0][np.isfinite(measured[:, 1])]) <= 3.0
    with pytest.raises(ValueError,
                       match=r"no trial 1 of 'mpi exact' on 'steps_3p5_5p5'; recorded: \[0\]"):
        render(TRAJ, "mpi exact", 1, 3.0)


def test_find_trials_errors_name_the_folder_and_file(tmp_path):
    with pytest.raises(ValueError, match="no controller trial found"):
        explore.find_trials(tmp_path)
    bad = tmp_path / "x" / "run.json"
    bad.parent.mkdir()
    bad.write_text("{ not json")
    with pytest.raises(ValueError, match=r"x/run.json: row 1: not valid JSON"):
        explore.find_trials(tmp_path)
    bad.write_text(json.dumps({"kind": "controller run", "settings": {"controller": "poly"}}))
    with pytest.raises(ValueError, match=r"settings lack \['trajectory', 'trial'\]"):
        explore.find_trials(tmp_path)


def test_load_replay_refuses_a_characterisation_run():
    with pytest.raises(ValueError, match="expected 'controller run'"):
        explore.load_replay(next(p.parent for p in paths.runs_dir().rglob("run.json")))


# ------------------------------------------------------------------ widget wiring
def test_explorer_redraws_on_every_change_and_reports_errors():
    widgets = pytest.importorskip("ipywidgets")
    from matplotlib.figure import Figure

    calls = []

    def render(a, b):
        calls.append((a, b))
        if a < 0:
            raise ValueError("a must be >= 0")
        fig = Figure()
        fig.subplots().plot([0, 1], [a, b])
        return fig, f"a={a}, b={b}"

    controls = {"a": widgets.FloatSlider(value=1.0, min=-1, max=2), "b": widgets.IntSlider(value=3)}
    button = widgets.Button()
    box = explore.explorer(render, controls, name="demo", rows=[["a"], [button, "b"]])
    assert calls == [(1.0, 3)] and "softact-explorer-demo" in box._dom_classes
    assert box.children[1].children == (button, controls["b"])
    state = box.children[2]
    assert explore.STATE_CLASS in state._dom_classes and 'data-count="1"' in state.value
    first = box.digest
    controls["b"].value = 5
    assert calls[-1] == (1.0, 5) and box.last == {"a": 1.0, "b": 5}
    assert box.digest != first and f'data-digest="{box.digest}"' in state.value
    assert "a=1.0, b=5" in state.value and 'data-count="2"' in state.value
    controls["a"].value = -0.5
    assert "cannot draw: a must be &gt;= 0" in state.value and box.digest == ""
    assert box.children[3].value == b""              # no stale figure beside the error
    controls["a"].value = 1.0
    assert box.digest == explore.figure_digest(render(1.0, 5)[0])


def _widgets_below(widget):
    yield widget
    for child in getattr(widget, "children", ()):
        yield from _widgets_below(child)


def test_explorer_shows_the_figure_as_an_image_and_holds_no_output_widget():
    """The figure is PNG state of an Image widget; an Output widget would make batch clients
    (papermill, nbclient) write to the kernel while they wait for the cell's reply."""
    widgets = pytest.importorskip("ipywidgets")
    import cv2
    from matplotlib.figure import Figure

    def render(a):
        fig = Figure(figsize=(2, 1.5), dpi=50)
        fig.subplots().plot([0, 1], [0, a])
        return fig, f"a={a}"

    slider = widgets.IntSlider(value=1, max=5)
    box = explore.explorer(render, {"a": slider}, name="png")
    image = box.children[-1]
    assert isinstance(image, widgets.Image) and image.format == "png"
    assert not any(isinstance(w, widgets.Output) for w in _widgets_below(box))
    first = image.value
    decoded = cv2.imdecode(np.frombuffer(first, np.uint8), cv2.IMREAD_COLOR)
    assert decoded is not None and decoded.shape[0] > 20 and decoded.shape[1] > 20
    slider.value = 4
    assert image.value != first
    assert cv2.imdecode(np.frombuffer(image.value, np.uint8), cv2.IMREAD_COLOR) is not None


# ------------------------------------------------------------------ grid cell (notebook 02)
@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """A small grid search over data from a known MPI model, as grid_search writes it."""
    from softact.identify.fit import FitData
    from softact.identify.grid import GridSpec, grid_search, read_results
    from softact.hysteresis.models import Scaling

    scaling = Scaling(0.0, 0.2, 3.3, 25.7)
    truth = ([0.0, 0.2, 0.5], [0.6, 0.25, 0.15], [0.0, 0.4], [0.05, 0.5])
    x = np.repeat([0.0, 0.4, 0.8, 1.0, 0.6, 0.2, 0.0, 0.5, 0.3, 0.9, 0.1], 5)
    y, _ = ops.mpi(x, *truth)
    xv = np.repeat([0.0, 0.7, 0.35, 0.95, 0.05, 0.6, 0.0], 4)
    yv, _ = ops.mpi(xv, *truth)
    spec = GridSpec(n_p=(1, 3), n_d=(0, 2), r_schemes=("uniform",), d_schemes=("power:0.5",),
                    lam_play=(1e-6,), lam_dz=(1e-6,), starts=2)
    out = tmp_path_factory.mktemp("grid")
    grid_search(FitData.from_arrays(x, y, scaling), spec, out, progress=False)
    series = {"train": (np.arange(x.size) * 0.5, scaling.x_from_n(x), scaling.y_from_n(y)),
              "validation": (np.arange(xv.size) * 0.5, scaling.x_from_n(xv), scaling.y_from_n(yv))}
    return read_results(out / "results.csv"), out, series, scaling


def test_grid_cell_train_rmse_is_the_tables(grid):
    table, _, series, scaling = grid
    for _, row in table.iterrows():
        view = explore.grid_cell_view(table, row.n_p, row.n_d, row.start_index, series, scaling)
        assert view.rmse["train"] == pytest.approx(row.rmse, rel=1e-9, abs=1e-12)
        frame = view.series["validation"]
        np.testing.assert_allclose(frame.residual, frame.y_model - frame.y)
        assert view.rmse["validation"] == pytest.approx(np.sqrt(np.mean(frame.residual ** 2)))


def test_grid_cell_of_the_best_fit_is_the_saved_model(grid):
    from softact.identify.grid import select_best
    from softact.hysteresis.models import load_model

    table, out, series, scaling = grid
    best = select_best(table)
    view = explore.grid_cell_view(table, best.n_p, best.n_d, best.start_index, series, scaling)
    saved = load_model(out / "best_model.json")
    for name in "rwdv":
        np.testing.assert_array_equal(getattr(view.model, name), getattr(saved, name))
    assert view.model.scaling == saved.scaling
    worst = table.loc[table.rmse.idxmax()]
    other = explore.grid_cell_view(table, worst.n_p, worst.n_d, worst.start_index, series, scaling)
    assert view.rmse["validation"] < other.rmse["validation"]
    assert "candidate" in explore.describe_grid_cell(view)


def test_grid_heat_is_the_lowest_rmse_per_cell(grid):
    table = grid[0]
    heat = explore.grid_heat(table)
    for n_p in (1, 3):
        for n_d in (0, 2):
            values = [r for a, b, r in zip(table.n_p, table.n_d, table.rmse)
                      if a == n_p and b == n_d and np.isfinite(r)]
            assert heat.loc[n_p, n_d] == min(values)


def test_grid_cell_plot_boxes_the_cell(grid):
    table, _, series, scaling = grid
    view = explore.grid_cell_view(table, 3, 0, 1, series, scaling)
    fig = explore.plot_grid_cell(view)
    box = fig.axes[1].patches[-1]
    assert box.get_xy() == (1 - 0.5, 0 - 0.5)           # n_p = 3 across (2nd), n_d = 0 up (1st)
    # n_p across and n_d up, as notebook 02's heat map; only candidates coloured
    image = np.ma.filled(fig.axes[1].images[0].get_array(), np.nan)
    cand = table[table.candidate].groupby(["n_d", "n_p"]).rmse.min().unstack()
    np.testing.assert_array_equal(image, cand.reindex(index=[0, 2], columns=[1, 3]).to_numpy())
    other = explore.plot_grid_cell(explore.grid_cell_view(table, 1, 2, 0, series, scaling))
    assert other.axes[1].patches[-1].get_xy() == (0 - 0.5, 1 - 0.5)


def test_grid_cell_errors_name_what_is_there(grid):
    table, _, series, scaling = grid
    with pytest.raises(ValueError, match=r"no fit with n_p = 2, n_d = 0, start 0 .*\(1, 0\), "
                                         r"\(1, 2\), \(3, 0\), \(3, 2\)"):
        explore.grid_cell_view(table, 2, 0, 0, series, scaling)
    broken = table.copy()
    sel = (broken.n_p == 1) & (broken.n_d == 0) & (broken.start_index == 0)
    broken.loc[sel, ["rmse", "status", "message"]] = [np.nan, "failed", "LinAlgError: singular"]
    with pytest.raises(ValueError, match="failed: LinAlgError: singular"):
        explore.grid_cell_view(broken, 1, 0, 0, series, scaling)


def plain_mpi(model, x_phys):
    """The model's output over an input path from the demagnetised state, in plain numpy."""
    sc = model.scaling
    x = (np.asarray(x_phys, dtype=float) - sc.x_min) / (sc.x_max - sc.x_min)
    play, out = np.zeros(model.n_p), []
    for u in x:
        play = np.minimum(np.maximum(play, u - model.r), u + model.r)
        z = play @ model.w
        out.append(z + sum(v * np.sign(z) * max(abs(z) - d, 0.0) for d, v in zip(model.d, model.v)))
    return sc.y_min + np.array(out) * (sc.y_max - sc.y_min)


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    """A grid fitted on the first part of one log and scored on the rest, as notebook 02's
    held-out grid: each set is the whole log with its samples marked."""
    from softact.identify.fit import FitData
    from softact.identify.grid import GridSpec, grid_search, read_results
    from softact.identify.scoring import RawSamples
    from softact.hysteresis.models import Scaling

    scaling = Scaling(0.0, 0.2, 3.3, 25.7)
    truth = ([0.0, 0.15, 0.45], [0.55, 0.3, 0.15], [0.0, 0.35], [0.05, 0.6])
    xn = 0.5 + 0.45 * np.sin(np.linspace(0, 9 * np.pi, 300)) * np.linspace(1.0, 0.3, 300)
    yn, _ = ops.mpi(xn, *truth)
    yn = yn + np.random.default_rng(5).normal(0.0, 0.01, xn.size)
    t, x, y = np.arange(xn.size) * 0.1, scaling.x_from_n(xn), scaling.y_from_n(yn)
    first = t < 20.0
    raw = RawSamples(t, x, y, first, "fitted")
    val = RawSamples(t, x, y, ~first, "held out")
    data = FitData.from_arrays(xn[first], yn[first], scaling, raw=raw)
    spec = GridSpec(n_p=(2, 6), n_d=(0, 3), r_schemes=("uniform",), d_schemes=("power:0.5",),
                    lam_play=(1e-6,), lam_dz=(1e-6,), starts=2)
    out = tmp_path_factory.mktemp("held")
    res = grid_search(data, spec, out, progress=False, validation=val)
    table = read_results(out / "results.csv")
    return explore.GridSource(table, {"fitted": raw, "held out": val}, scaling, "val_rmse"), res


def test_held_out_sets_keep_the_history_and_score_like_the_grid(held_out):
    src, _ = held_out
    fitted, val = src.series["fitted"], src.series["held out"]
    for _, row in src.table.iterrows():
        view = explore.grid_cell_view(src.table, row.n_p, row.n_d, row.start_index, src.series,
                                      src.scaling, heat_by="val_rmse")
        # recomputed by hand: the whole log from its first sample, scored on each set's samples
        y = plain_mpi(view.model, fitted.x)
        for name, samples, column in (("fitted", fitted, "raw_rmse"), ("held out", val,
                                                                       "val_rmse")):
            err = y[samples.mask] - samples.y[samples.mask]
            assert view.rmse[name] == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-9)
            assert view.rmse[name] == pytest.approx(row[column], rel=1e-9)
            np.testing.assert_array_equal(view.series[name].t_s, samples.t[samples.mask])
    one = explore.grid_cell_view(src.table, 2, 0, 0, src.series, src.scaling)
    other = explore.grid_cell_view(src.table, 6, 3, 0, src.series, src.scaling)
    assert np.abs(one.series["held out"].y_model - other.series["held out"].y_model).max() > 0.1
    # starting the held-out part from the demagnetised state instead gives other errors
    cut = explore.grid_cell_view(src.table, 6, 3, 0,
                                 {"held out": (val.t[val.mask], val.x[val.mask], val.y[val.mask])},
                                 src.scaling)
    assert cut.rmse["held out"] != pytest.approx(other.rmse["held out"], rel=1e-6)


def test_grid_source_best_is_the_grid_searchs_selection(held_out):
    src, res = held_out
    assert src.best() == (res.best.n_p, res.best.n_d, res.best.start_index)
    train = explore.GridSource(src.table, src.series, src.scaling, "rmse")
    assert train.best() == (res.best_train.n_p, res.best_train.n_d, res.best_train.start_index)
    assert src.values("n_p") == [2, 6] and src.values("start_index") == [0, 1]


def test_grid_renderer_marks_the_chosen_cell_of_the_chosen_grid(held_out, grid):
    src, _ = held_out
    table, _, series, scaling = grid
    render = explore.grid_renderer({"held-out": src,
                                    "small": explore.GridSource(table, series, scaling)})
    fig, text = render("held-out", 6, 0, 1)
    assert fig.axes[1].patches[-1].get_xy() == (1 - 0.5, 0 - 0.5)
    assert text.startswith("held-out: n_p = 6, n_d = 0, start 1 (random)")
    assert "fitted RMSE" in text and "held out RMSE" in text
    assert "held-out samples" in fig.axes[-1].get_ylabel()          # the colour bar's column
    fig2, text2 = render("small", 3, 2, 0)
    assert text2.startswith("small: n_p = 3, n_d = 2") and "validation RMSE" in text2
    assert explore.figure_digest(fig2) != explore.figure_digest(fig)
    with pytest.raises(ValueError, match=r"no fit with n_p = 4, n_d = 0, start 0"):
        render("held-out", 4, 0, 0)
    with pytest.raises(ValueError, match="no grid 'other'"):
        render("other", 2, 0, 0)


def test_grid_explorer_widgets(held_out, grid):
    src, _ = held_out
    table, _, series, scaling = grid
    small = explore.GridSource(table, series, scaling)
    box = explore.grid_explorer({"held-out": src, "small": small}, name="grid")
    controls = {w.description: w for hbox in box.children[:2] for w in hbox.children
                if w.layout.display != "none"}
    assert controls["grid"].value == "held-out" and box.count == 1
    assert (controls["n_p"].value, controls["n_d"].value, controls["start"].value) == src.best()
    first = box.digest
    controls["n_p"].value = 2 if controls["n_p"].value == 6 else 6
    assert box.count == 2 and box.digest != first
    assert box.last["held-out/n_p"] == controls["n_p"].value
    controls["grid"].value = "small"                 # one redraw, at the small grid's best
    assert box.count == 3 and box.last["grid"] == "small"
    shown = [w for hbox in box.children[:2] for w in hbox.children if w.layout.display != "none"]
    assert [w.description for w in shown] == ["grid", "start", "n_p", "n_d"]
    assert (shown[2].value, shown[3].value, shown[1].value) == small.best()
    assert shown[2].options == (1, 3)
    state = box.children[2].value
    assert "small: n_p = " in state and "cannot draw" not in state


def test_inverse_sweep_walks_the_branch_and_counts_each_inverse_reversals():
    mpi = paper.hbma_mpi()
    targets, commands = explore.inverse_sweep(mpi, [0.2], -1, 0.05)
    assert targets[0] < mpi.predict([0.2])[0][0] and np.all(np.diff(targets) < 0)
    for method in ("bisection", "exact"):
        x, reversals = commands[method]
        assert x.shape == targets.shape and reversals >= 0
        assert np.all((x >= 0.0) & (x <= 0.2))
    assert commands["exact"][1] <= commands["bisection"][1]
