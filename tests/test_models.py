"""Model dataclasses, JSON round trips and validation; the published models."""

import json

import numpy as np
import pytest

from softact.hysteresis import models
from softact import paper
from softact.hysteresis.models import MPIModel, PIModel, PolyModel, Scaling


def test_round_trip_every_kind(tmp_path):
    sc = Scaling(0.0, 0.2, 3.3, 25.7)
    for model in (PolyModel([1.0, -2.0, 0.5], "h", "p", "mm", "bar", {"fit": "test"}),
                  PIModel(r=[0.0, 0.3], w=[0.6, 0.4], scaling=sc),
                  MPIModel(r=[0.0, 0.3], w=[0.6, 0.4], d=[0.0, 0.5], v=[0.1, 0.2], scaling=sc,
                           provenance={"sha256": "abc"})):
        path = tmp_path / f"{type(model).__name__}.json"
        models.save_model(model, path)
        back = models.load_model(path)
        assert back == model and type(back) is type(model)


def test_published_model_round_trip_predicts_identically(tmp_path):
    m = paper.hbma_mpi()
    models.save_model(m, tmp_path / "m.json")
    back = models.load_model(tmp_path / "m.json")
    p = np.linspace(0, 0.2, 50)
    np.testing.assert_array_equal(back.predict(p)[0], m.predict(p)[0])


def test_scaling_round_trip_and_eps_conversion():
    sc = paper.HBMA_SCALING
    assert 0.05 / sc.y_span == pytest.approx(0.0022, abs=0.0001)  # seed 000: 0.05 mm ~ 0.0022
    x = np.array([0.0, 0.05, 0.2])
    np.testing.assert_allclose(sc.x_from_n(sc.x_to_n(x)), x)


def test_table1_polynomial():
    p = paper.hbma_poly()
    assert p.degree == 6
    assert p.coef[6] == pytest.approx(5.537e-8) and p.coef[0] == pytest.approx(-9.599e-2)
    assert "Table I" in paper.source("seed000_table1")


def _write(tmp_path, doc):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.update(schema_version=99), "unknown schema_version 99"),
    (lambda d: d.pop("schema_version"), "missing field 'schema_version'"),
    (lambda d: d.pop("w"), "missing field 'w'"),
    (lambda d: d.update(kind="spline"), "unknown model kind"),
    (lambda d: d.update(w=[1.0]), "w: 1 weights for 2 thresholds"),
    (lambda d: d.update(r=[0.3, 0.0]), "sorted ascending"),
    (lambda d: d["scaling"].pop("y_max"), "scaling: missing field 'y_max'"),
    (lambda d: d["scaling"].update(y_max=0.0), "y_max"),
])
def test_load_rejects_bad_files(tmp_path, mutate, match):
    model = MPIModel(r=[0.0, 0.3], w=[0.6, 0.4], d=[0.0], v=[0.1], scaling=Scaling.identity())
    doc = {"schema_version": models.MODEL_SCHEMA_VERSION, **models.model_to_dict(model)}
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(ValueError, match=match) as info:
        models.load_model(path)
    assert str(path) in str(info.value)


def test_load_rejects_invalid_json(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"schema_version": 1,')
    with pytest.raises(ValueError, match="not valid JSON"):
        models.load_model(path)


def test_invert_uses_physical_units():
    m = paper.hbma_mpi()
    res = m.invert([5.0, 12.0, 20.0, 8.0], eps=0.05)
    h, _ = m.predict(res.x)
    ok = res.converged
    assert ok.sum() >= 3
    assert np.all(np.abs(h[ok] - np.array([5.0, 12.0, 20.0, 8.0])[ok]) < 0.05)
    assert np.all((res.x >= 0) & (res.x <= 0.2))
