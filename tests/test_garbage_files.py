"""Generated garbage through every file loader: the only outcomes are success or a SoftactError.

Each test starts from a valid file the project writes (or ships), then lets hypothesis damage
it: truncate it, overwrite it with random bytes, flip bits, insert or delete bytes, or put an
extreme value (1e308, inf, nan, a 400-digit number, an empty cell, a unicode digit...) into a
cell or a JSON field. A loader must then either load something usable (finite numbers whose
sums of squares are finite) or raise the project's own error with a one-line message naming
the file (never a bare numpy repr such as ``np.float64(0.1)``).

Bounded: the ``ci`` hypothesis profile (tests/conftest.py) fixes the example count and
derandomises, so ``make test`` runs the same inputs every time, in a few seconds per loader.
"""

from __future__ import annotations

import copy
import json
import math
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softact import paths
from softact.errors import SoftactError
from softact.protocols.trials import read_trajectory
from softact.protocols.seed000 import published_model_log
from softact.materials.yeoh import read_test
from softact.hysteresis.models import MPIModel, PolyModel, Scaling, load_model, save_model
from softact.identify.preprocess import read_log
from softact.rig.characterise import characterise
from softact.rig.run_folder import load_run
from softact.vision.calibrate import Intrinsics, PlaneScale, load_camera, save_camera

#: Cell values that have broken loaders somewhere: extremes, non-numbers, look-alikes.
NASTY_CELLS = ["inf", "-inf", "nan", "NaN", "1e308", "-1e308", "1e309", "-1e400", "5e-324",
               "1.7976931348623157e308", "0", "-0", "", " ", "9" * 400, "0x10", "1_000", "1e",
               "\u22121", "\u0661", "\x00", '"', "'", "true", "None", "1.0.0", "+", "e5",
               "123456789012345678901234567890", "-1", "1e-400", ";"]
#: JSON values for fields: extremes, wrong types, deep nesting.
NASTY_JSON = [1e308, -1e308, 0, -1, 10**400, 2**63, True, None, "", "x", [], {}, [1e308] * 3,
              [[[]]], {"a": 1}, -0.0, 5e-324, "NaN"]
NASTY_TOKENS = ["NaN", "Infinity", "-Infinity", "1e999", "1" * 5000, "[" * 5000]


def _one_line(exc: BaseException, name: str) -> None:
    text = str(exc)
    assert text.strip(), f"{type(exc).__name__} without a message"
    assert "\n" not in text, f"message on more than one line: {text!r}"
    assert "np.float64" not in text and "np.int64" not in text, text
    assert name in text, f"message does not name the file {name!r}: {text!r}"


def _check(load, path, name=None):
    """Call ``load(path)``: success, or a SoftactError with a one-line message naming the file."""
    try:
        return load(path)
    except SoftactError as exc:
        _one_line(exc, name or path.name)
        return None


@st.composite
def damaged_bytes(draw, valid: bytes) -> bytes:
    """``valid`` truncated, replaced, bit-flipped, spliced or trimmed."""
    how = draw(st.sampled_from(["truncate", "random", "flip", "insert", "delete", "empty"]))
    n = len(valid)
    if how == "truncate":
        return valid[:draw(st.integers(0, n))]
    if how == "random":
        return draw(st.binary(max_size=400))
    if how == "empty":
        return b""
    if how == "flip":
        data = bytearray(valid)
        for _ in range(draw(st.integers(1, 6))):
            i = draw(st.integers(0, n - 1))
            data[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    i = draw(st.integers(0, n))
    if how == "insert":
        return valid[:i] + draw(st.binary(min_size=1, max_size=40)) + valid[i:]
    j = draw(st.integers(i, min(n, i + 60)))
    return valid[:i] + valid[j:]


@st.composite
def damaged_table(draw, valid: str, sep: str = ",") -> bytes:
    """A CSV/TSV text with cells replaced by nasty values, rows dropped, duplicated or cut,
    or the file damaged as bytes."""
    if draw(st.booleans()):
        return draw(damaged_bytes(valid.encode()))
    lines = valid.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        how = draw(st.sampled_from(["cell", "cell", "float", "drop_row", "dup_row", "header",
                                    "extra_field", "short_row"]))
        i = draw(st.integers(0, len(lines) - 1))
        cells = lines[i].split(sep)
        if how in ("cell", "float"):
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = (draw(st.sampled_from(NASTY_CELLS)) if how == "cell" else
                        repr(draw(st.floats(allow_nan=True, allow_infinity=True))))
            lines[i] = sep.join(cells)
        elif how == "drop_row" and len(lines) > 1:
            del lines[i]
        elif how == "dup_row":
            lines.insert(i, lines[i])
        elif how == "header":
            head = lines[0].split(sep)
            head[draw(st.integers(0, len(head) - 1))] = draw(st.sampled_from(
                ["", "x", head[0], head[-1], "t_s", "h_mm", "p_meas_bar", "\u00e9"]))
            lines[0] = sep.join(head)
        elif how == "extra_field":
            lines[i] += sep + draw(st.sampled_from(NASTY_CELLS))
        elif how == "short_row":
            lines[i] = sep.join(cells[:-1])
    return ("\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n"]))).encode("utf-8", "replace")


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list) and node:
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))
    yield path


@st.composite
def damaged_json(draw, doc) -> bytes:
    """A JSON document with a field replaced, removed or retyped; a non-JSON token spliced in;
    or the text damaged as bytes."""
    how = draw(st.sampled_from(["field", "field", "field", "delete", "token", "bytes", "top"]))
    text = json.dumps(doc, indent=1)
    if how == "bytes":
        return draw(damaged_bytes(text.encode()))
    if how == "top":
        return json.dumps(draw(st.sampled_from(NASTY_JSON))).encode()
    doc = copy.deepcopy(doc)
    where = draw(st.sampled_from([p for p in _leaves(doc) if p]))
    parent = doc
    for key in where[:-1]:
        parent = parent[key]
    if how == "delete":
        del parent[where[-1]]
        return json.dumps(doc).encode()
    if how == "token":
        parent[where[-1]] = "@@TOKEN@@"
        token = draw(st.sampled_from(NASTY_TOKENS))
        return json.dumps(doc).replace('"@@TOKEN@@"', token).encode()
    parent[where[-1]] = draw(st.one_of(st.sampled_from(NASTY_JSON),
                                       st.floats(allow_nan=False, allow_infinity=False),
                                       st.integers(), st.text(max_size=8)))
    return json.dumps(doc).encode()


def _finite_columns(*arrays) -> None:
    for a in arrays:
        if a is None:
            continue
        a = np.asarray(a, dtype=float)
        assert np.isfinite(a).all() and np.isfinite(np.sum(np.square(a - a.mean())))


# ----------------------------------------------------------------------------- log CSV
LOG_CSV = published_model_log(seed=2, loops=(0.05,), step=0.01, dwell_s=1.0).round(6).to_csv(
    index=False)


@given(data=damaged_table(LOG_CSV))
def test_log_csv(tmp_path, data):
    path = tmp_path / "log.csv"
    path.write_bytes(data)
    log = _check(read_log, path)
    if log is not None:
        _finite_columns(log.t, log.x, log.y, log.step)
        assert (np.diff(log.t) > 0).all() and np.ptp(log.x) > 0


# ----------------------------------------------------------------------------- trajectory CSV
TRAJECTORY = "h_target_mm,dwell_s\n4,5\n6,5\n8.5,2.5\n4,5\n"


@given(data=damaged_table(TRAJECTORY))
def test_trajectory_csv(tmp_path, data):
    path = tmp_path / "steps.csv"
    path.write_bytes(data)
    traj = _check(read_trajectory, path)
    if traj is not None:
        _finite_columns(traj.targets, traj.dwell_s)
        assert (traj.dwell_s > 0).all() and math.isfinite(traj.duration_s)


# ----------------------------------------------------------------------------- Yeoh test data
TRELOAR = (paths.project_root() / "data" / "treloar" / "UT.tsv").read_text()
TENSILE = "force_N,displacement_mm\n0,0\n0.5,2\n1.1,5\n2.0,10\n3.2,20\n"


@given(data=st.one_of(damaged_table(TRELOAR, sep="\t"), damaged_table(TENSILE)),
       suffix=st.sampled_from([".tsv", ".csv"]))
def test_yeoh_data(tmp_path, data, suffix):
    path = tmp_path / f"test{suffix}"
    path.write_bytes(data)
    got = _check(read_test, path)
    if got is not None:
        lam, stress = got
        _finite_columns(lam, stress)
        assert (lam > 0).all()


# ----------------------------------------------------------------------------- model JSON
def _model_docs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    models = [MPIModel(r=[0.0, 0.3, 0.6], w=[1.0, 0.4, 0.2], d=[0.0, 0.5], v=[0.2, 0.1],
                       scaling=Scaling(0.0, 0.2, 3.3, 25.7), provenance={"fit": "test"}),
              PolyModel([0.01, 0.02, -0.001], input_name="h", output_name="p",
                        input_unit="mm", output_unit="bar")]
    docs = []
    for i, model in enumerate(models):
        save_model(model, folder / f"m{i}.json")
        docs.append(json.loads((folder / f"m{i}.json").read_text()))
    return docs


@pytest.fixture(scope="module")
def model_docs(tmp_path_factory):
    return _model_docs(tmp_path_factory)


@given(data=st.data())
def test_model_json(tmp_path, model_docs, data):
    path = tmp_path / "model.json"
    path.write_bytes(data.draw(damaged_json(data.draw(st.sampled_from(model_docs)))))
    model = _check(load_model, path)
    if isinstance(model, MPIModel):
        y, _ = model.predict(np.linspace(model.scaling.x_min, model.scaling.x_max, 7))
        assert np.isfinite(y).all()
        save_model(model, tmp_path / "again.json")  # what was loaded can be written back


# ----------------------------------------------------------------------------- camera JSON
@pytest.fixture(scope="module")
def camera_doc(tmp_path_factory):
    path = tmp_path_factory.mktemp("camera") / "camera.json"
    plane = PlaneScale(rvec=(3.1, 0.01, -0.02), tvec=(1.0, -2.0, 120.0), method="checkerboard",
                       rel_uncertainty=0.003, source="plane.png")
    save_camera(path, Intrinsics(), None, plane)
    return json.loads(path.read_text())


@given(data=st.data())
def test_camera_json(tmp_path, camera_doc, data):
    path = tmp_path / "camera.json"
    path.write_bytes(data.draw(damaged_json(camera_doc)))
    cam = _check(load_camera, path)
    if cam is not None:
        k = cam.intrinsics
        _finite_columns([k.fx, k.fy, k.cx, k.cy], k.dist)
        if cam.plane is not None:
            assert math.isfinite(cam.plane.px_per_mm(k)) and cam.plane.px_per_mm(k) > 0


# ----------------------------------------------------------------------------- run folder
@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "good"
    res = characterise("sim://?seed=40", loops=(0.02,), step=0.01, dwell_s=0.5, out_dir=out,
                       blink=(100, 100, 2), settle_s=0.3, progress=False)
    assert res.status == "complete"
    return {p.name: p.read_bytes() for p in out.iterdir()}


RUN_NAMES = ["run.json", "pressure.csv", "camera.csv", "events.csv", "merged.csv"]


@settings(max_examples=80)
@given(data=st.data())
def test_run_folder(tmp_path, run_folder, data):
    folder = tmp_path / "run"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    for name, raw in run_folder.items():
        (folder / name).write_bytes(raw)
    name = data.draw(st.sampled_from(RUN_NAMES + ["remove"]))
    if name == "remove":
        (folder / data.draw(st.sampled_from(RUN_NAMES))).unlink()
    elif name == "run.json":
        (folder / name).write_bytes(data.draw(damaged_json(json.loads(run_folder[name]))))
    else:  # keep the damage in the first rows, where the loaders look hardest
        text = run_folder[name].decode()
        head, tail = "\n".join(text.splitlines()[:12]) + "\n", "\n".join(text.splitlines()[12:])
        (folder / name).write_bytes(data.draw(damaged_table(head)) + tail.encode())
    run = _check(load_run, folder, "run")
    if run is not None:
        p = run.pressure
        _finite_columns(p["t_s"], p["p_cmd_bar"], p["p_meas_bar"], run.camera["t_cam_s"])
        assert p["led"].isin([0, 1]).all() and (p["seq"] >= 0).all()
        if run.merged is not None:
            h = run.merged["h_mm"].to_numpy(float)
            _finite_columns(run.merged["t_s"], h[~np.isnan(h)])
