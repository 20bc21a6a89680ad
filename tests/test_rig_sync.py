"""Clock sync from LED blinks: blink detection in both streams and the offset/drift fit."""

import numpy as np
import pytest

from softact.rig.virtual_rig import VirtualRig
from softact.rig import protocol as P
from softact.rig.sync import ClockMap, event_blink_times, fit_clock, sampled_blink_times
from softact.plants.hbma import TwinParams

RIG_BLINKS = np.array([3.0, 4.0, 5.0, 1603.0, 1604.0, 1605.0])


def test_fit_recovers_offset_and_drift_from_noisy_blinks():
    rng = np.random.default_rng(0)
    offset, drift = -812.25, 150e-6  # t_rig = offset + (1 + drift) t_cam
    cam = (RIG_BLINKS - offset) / (1 + drift) + rng.normal(0, 0.005, RIG_BLINKS.size)
    cm = fit_clock(RIG_BLINKS, cam)
    assert cm.drift == pytest.approx(drift, abs=1e-5)
    assert cm.to_rig(cam[0]) == pytest.approx(RIG_BLINKS[0], abs=0.01)
    assert cm.rms_s < 0.01 and cm.n == 6
    # independent reference: ordinary least squares by the normal equations
    A = np.column_stack([np.ones_like(cam), cam])
    a, b = np.linalg.solve(A.T @ A, A.T @ RIG_BLINKS)
    assert cm.offset_s == pytest.approx(a, abs=1e-6) and 1 + cm.drift == pytest.approx(b, rel=1e-12)
    np.testing.assert_allclose(cm.to_cam(cm.to_rig(cam)), cam)
    assert set(cm.as_dict()) == {"offset_s", "drift", "n_blinks", "residual_rms_s", "residual_max_s"}


def test_missing_blink_is_a_clear_error():
    cam = RIG_BLINKS + 100.0
    with pytest.raises(ValueError, match="blink missing: the rig saw 6 blinks and the camera 5") as err:
        fit_clock(RIG_BLINKS, np.delete(cam, 4))
    assert "intervals" in str(err.value) and "1598.0" in str(err.value)


def test_blinks_that_do_not_pair_up_are_rejected():
    cam = RIG_BLINKS + 100.0
    cam = np.sort(np.append(np.delete(cam, 1), 1200.0))  # one lost, one spurious
    with pytest.raises(ValueError, match="do not line up"):
        fit_clock(RIG_BLINKS, cam)


@pytest.mark.parametrize("rig, cam, match", [
    ([1.0], [2.0], "at least two"),
    ([1.0, 1.0], [2.0, 3.0], "must increase"),
    ([1.0, np.nan], [2.0, 3.0], "not a finite time"),
])
def test_bad_blink_lists(rig, cam, match):
    with pytest.raises(ValueError, match=match):
        fit_clock(rig, cam)


def test_sampled_blinks_at_30_hz_are_within_a_frame():
    rng = np.random.default_rng(2)
    truth = np.array([2.0, 3.0, 4.0, 50.0, 51.0, 52.0])
    for phase in rng.uniform(0, 1 / 30, 10):
        t = phase + np.arange(0, 60, 1 / 30)
        on = np.zeros(t.size, bool)
        for c in truth:
            on |= np.abs(t - c) < 0.25
        got = sampled_blink_times(t, on)
        assert got.size == 6
        assert np.max(np.abs(got - truth)) <= 1 / 60 + 1e-9


def test_sampled_blinks_skip_cut_off_and_short_pulses():
    t = np.arange(12) * 0.1
    on = [1, 1, 0, 0, 1, 0, 0, 1, 1, 1, 0, 1]
    assert sampled_blink_times(t, on).round(3).tolist() == [0.4, 0.8]
    assert sampled_blink_times(t, on, min_on_s=0.2).round(3).tolist() == [0.8]
    with pytest.raises(ValueError):
        sampled_blink_times(t, on[:-1])


def test_event_blinks_survive_a_lost_edge():
    t = [1.0, 1.5, 2.5, 3.0, 3.5, 4.0, 4.5]
    v = [1, 0, 1, 1, 0, 1, 0]  # the off edge after 2.5 was lost
    assert event_blink_times(t, v).tolist() == [1.25, 3.25, 4.25]


def test_virtual_camera_clock_is_recovered_from_its_frames():
    """The rig's LED events and the virtual camera's frames give back the twin's clock."""
    prm = TwinParams(camera_offset_s=42.0, camera_drift=3e-4)
    rig = VirtualRig(prm, seed=5)
    rig.take_output()
    edges, cid = [], 1
    for at in (1.0, 1501.0):
        rig.run_until(int(at * 1e6), stop_on_output=False)
        rig.receive(P.format_command("BLINK", cid, 500, 500, 3))
        cid += 1
        rig.run_until(int((at + 3.5) * 1e6), stop_on_output=False)
        rig.receive(P.format_command("PING", cid))  # keep the watchdog quiet
        cid += 1
        for raw in P.LineSplitter().feed(rig.take_output()):
            msg = P.parse_device_line(raw)
            if isinstance(msg, P.Event) and msg.kind == "LED":
                edges.append((msg.t_ms / 1000, msg.value))
    t, v = np.array(edges).T
    cam = rig.poll_camera()
    cm = fit_clock(event_blink_times(t, v), sampled_blink_times(cam[:, 0], cam[:, 2]))
    assert isinstance(cm, ClockMap)
    # each camera blink time is within half a frame; over 1500 s that bounds the drift error
    assert cm.drift == pytest.approx(1 / (1 + 3e-4) - 1, abs=2 * (1 / 60) / 1500)
    assert cm.to_rig(42.0) == pytest.approx(0.0, abs=1 / 60)
