"""Actuator twin: regulator lag, MPI core, deadband, creep, sensor and camera."""

import math

import numpy as np
import pytest

from softact import paper
from softact.identify.excitation import staircase
from softact.hysteresis.models import MPIModel, Scaling
from softact.plants.hbma import (CameraStream, FrameCamera, PositionCamera, Twin, TwinParams,
                                 adc_counts)


def rng(seed=0):
    return np.random.default_rng(seed)


def linear_model():
    """h = 10 + 100 * p (mm, bar) over 0..0.2 bar: a single play of threshold 0."""
    return MPIModel(r=[0.0], w=[1.0], scaling=Scaling(0.0, 0.2, 10.0, 30.0))


def test_regulator_is_an_exact_first_order_lag():
    prm = TwinParams(model=linear_model(), reg_tau_s=0.4, creep_fraction=0.0, p_deadband_bar=0.0)
    twin = Twin(prm, rng=rng())
    twin.command(0.1)
    t = np.linspace(0.0, 3.0, 7)
    h = twin.advance(t)
    p = 0.1 * (1 - np.exp(-t / 0.4))
    np.testing.assert_allclose(h, 10 + 100 * p, rtol=1e-12)
    # a coarse and a fine Euler integration converge to the same pressure
    dt = 1e-5
    q = 0.0
    for _ in range(int(3.0 / dt)):
        q += dt * (0.1 - q) / 0.4
    assert twin.p_bar == pytest.approx(q, abs=1e-6)


def test_commands_below_the_regulator_minimum_exhaust_to_zero():
    twin = Twin(TwinParams(), rng=rng())
    twin.command(0.1)
    twin.advance([5.0])
    twin.command(0.005)
    twin.advance([10.0])
    assert twin.target_bar == 0.0 and twin.p_bar < 1e-6


def test_the_default_membrane_file_is_the_published_model():
    """lib/softact/data/hbma_published_mpi.json holds exactly seed 000's Tables II-III model."""
    assert TwinParams().resolved_model() == paper.hbma_mpi()


def test_rate_independent_core_is_the_published_mpi_model():
    """Without creep, a slow staircase gives the published model's output at each dwell end."""
    model = paper.hbma_mpi()
    prm = TwinParams(creep_fraction=0.0, reg_tau_s=0.05, p_deadband_bar=0.0, reg_min_bar=0.0)
    twin = Twin(prm, rng=rng())
    st = staircase(loops=(0.2, 0.12), step=0.005, dwell_s=5.0, peak_dwell_s=5.0)
    ends = np.append(st.t_s[1:], st.duration_s)
    h_twin = []
    for t0, t1, p in zip(st.t_s, ends, st.p_bar):
        twin.command(p)
        h_twin.append(twin.advance(np.linspace(t0, t1, 4)[1:])[-1])
    # the reference: the model fed the (nearly settled) step levels
    p_end = st.p_bar + (np.concatenate([[0.0], st.p_bar[:-1]]) - st.p_bar) * math.exp(-5.0 / 0.05)
    h_ref, _ = model.predict(p_end)
    np.testing.assert_allclose(h_twin, h_ref, atol=1e-9)
    assert max(h_twin) == pytest.approx(25.6, abs=0.2)


def test_evaluation_times_do_not_change_the_result():
    """Exactness of lazy evaluation: coarse and fine evaluation grids agree (no creep)."""
    prm = TwinParams(creep_fraction=0.0)
    coarse, fine = Twin(prm, rng=rng()), Twin(prm, rng=rng())
    for k, p in enumerate([0.05, 0.13, 0.2, 0.09, 0.0, 0.11]):
        coarse.command(p)
        fine.command(p)
        t0, t1 = 4.0 * k, 4.0 * (k + 1)
        h_c = coarse.advance([t1])
        h_f = fine.advance(np.linspace(t0, t1, 200)[1:])
        assert h_c[-1] == pytest.approx(h_f[-1], abs=1e-12)


def test_deadband_holds_the_residual_position():
    twin = Twin(TwinParams(creep_fraction=0.0), rng=rng())
    twin.command(0.2)
    twin.advance([10.0])
    assert twin.h_mm > 20
    twin.command(0.0)
    h = twin.advance([15.0, 20.0])
    assert h == pytest.approx([3.3, 3.3])
    assert TwinParams().h_residual_mm == 3.3 and TwinParams().p_deadband_bar == 0.01
    # through the band the position blends continuously into the MPI output
    prm = TwinParams(model=linear_model(), creep_fraction=0.0, reg_min_bar=0.0, reg_tau_s=1e-3)
    for p, share in ((0.004, 0.0), (0.0075, 0.5), (0.01, 1.0), (0.05, 1.0)):
        t = Twin(prm, rng=rng())
        t.command(p)
        (h,) = t.advance([1.0])
        assert h == pytest.approx(3.3 + share * (10 + 100 * p - 3.3))


def test_creep_step_response_is_the_analytic_one():
    beta, tau = 0.2, 1.5
    prm = TwinParams(model=linear_model(), reg_tau_s=1e-4, creep_fraction=beta, creep_tau_s=tau,
                     p_deadband_bar=0.0)
    twin = Twin(prm, rng=rng())
    twin.command(0.1)
    t = np.concatenate([[1e-3], np.linspace(0.01, 8.0, 800)])
    h = twin.advance(t)
    u0, u1 = 10.0, 20.0
    ref = u1 - beta * (u1 - u0) * np.exp(-t / tau)
    np.testing.assert_allclose(h[5:], ref[5:], atol=2e-3)
    assert h[1] < u1 - 0.9 * beta * (u1 - u0) * math.exp(-0.01 / tau) + 0.1


def test_sensor_counts_noise_and_quantisation():
    prm = TwinParams()
    assert adc_counts([0.0, 0.1, 1.0, 5.0, -1.0], prm).tolist() == [0, 6129, 61290, 65535, 0]
    twin = Twin(TwinParams(sensor_noise_bar=5e-4), rng=rng(3))
    twin.command(0.1)
    twin.advance([20.0])
    counts = np.array([twin.adc() for _ in range(4000)])
    p = counts / 61290.0
    assert p.mean() == pytest.approx(0.1, abs=5e-5)
    assert p.std() == pytest.approx(5e-4, rel=0.05)
    assert np.all(counts == counts.astype(int))


def test_camera_clock_offset_drift_and_rate():
    prm = TwinParams(camera_offset_s=7.0, camera_drift=1e-3, camera_jitter_s=0.0,
                     camera_noise_mm=0.0)
    cs = CameraStream(prm, rng=rng(), phase=0.0)
    t = cs.exposures_until(10.0)
    assert t.size == 301
    np.testing.assert_allclose(np.diff(t), 1 / 30 / 1.001)
    rows = cs.record(t, np.full(t.size, 5.0), np.zeros(t.size, int))
    np.testing.assert_allclose(rows[:, 0], 7.0 + 1.001 * t)
    assert cs.exposures_until(10.0).size == 0  # frames are taken once
    shifted = CameraStream(prm, rng=rng(), phase=0.25).exposures_until(10.0)
    np.testing.assert_allclose(shifted[:3], (np.arange(3) + 0.25) / 30 / 1.001)
    phases = [CameraStream(prm, rng=rng(k)).phase for k in range(50)]
    assert 0 <= min(phases) < 0.1 and 0.9 < max(phases) < 1


def test_frame_camera_plugs_in_a_renderer_and_a_tracker():
    seen = []

    def render(h_mm, led_on, scene, camera, rng_):
        seen.append((h_mm, led_on, scene, camera))
        img = np.zeros((8, 8), np.uint8)
        img[int(round(h_mm)), 0] = 255
        img[0, 7] = 255 if led_on else 0
        return img

    def measure(img):
        return float(np.argmax(img[:, 0])), int(img[0, 7] > 128)

    cam = FrameCamera(render, measure, scene="scene", camera="cam")
    h, led = cam.observe(np.zeros(3), np.array([3.0, 4.2, 6.0]), np.array([0, 1, 0]), rng())
    assert h.tolist() == [3.0, 4.0, 6.0] and led.tolist() == [0, 1, 0]
    assert seen[1] == (4.2, True, "scene", "cam")
    cs = CameraStream(TwinParams(), model=cam, rng=rng())
    assert cs.model is cam


def test_position_camera_noise():
    h, _ = PositionCamera(0.1).observe(np.zeros(5000), np.full(5000, 4.0), np.zeros(5000), rng(1))
    assert h.std() == pytest.approx(0.1, rel=0.05) and h.mean() == pytest.approx(4.0, abs=0.01)


@pytest.mark.parametrize("kw", [{"reg_tau_s": 0}, {"creep_fraction": 1.5}, {"camera_drop": -0.1},
                                {"sensor_noise_bar": float("nan")}, {"camera_drift": 0.5}])
def test_params_are_validated(kw):
    with pytest.raises(ValueError):
        TwinParams(**kw)


def test_params_describe_the_model():
    d = TwinParams().to_dict()
    assert d["model"]["source"] == "seed 000, Tables II and III" and d["reg_tau_s"] == 0.3
