"""Feedforward controllers: the MPI inverse keeps its state across commands, the polynomial is
P(H), both clamp out-of-range targets, and non-invertible models are refused."""

import numpy as np
import pytest

from softact import paper
from softact.control.feedforward import (FeedforwardPID, MPIFeedforward, NotInvertibleError,
                                         PolyFeedforward)
from softact.control.pid import PID
from softact.models import MPIModel, Scaling

MONOTONE = MPIModel(r=[0.0, 0.1, 0.3], w=[0.5, 0.3, 0.2], d=[0.0, 0.4], v=[0.1, 0.5],
                    scaling=Scaling(0.0, 0.2, 3.0, 20.0))


def test_mpi_feedforward_equals_batched_inverse_and_meets_eps():
    steps = np.concatenate([np.arange(4.0, 15.0), np.arange(14.0, 3.5, -1.0)])
    ff = MPIFeedforward(MONOTONE, eps=0.05)
    p = np.array([ff.command(t) for t in steps])
    batch = MONOTONE.invert(steps, eps=0.05)
    np.testing.assert_array_equal(p, batch.x)
    assert ff.iterations == batch.iterations.tolist()
    h, _ = MONOTONE.predict(p)            # the model driven by the commands, in order
    ok = batch.converged
    assert np.abs(h - steps)[ok].max() < 0.05
    # 4 mm is below what the deflation branch reaches (it ends at 4.68 mm): clamped to 0 bar
    assert ok[:-1].all() and not ok[-1] and p[-1] == 0.0


def test_mpi_feedforward_reset_restores_demagnetised_state():
    ff = MPIFeedforward(MONOTONE)
    first = [ff.command(t) for t in (8.0, 12.0, 6.0)]
    ff.reset()
    assert [ff.command(t) for t in (8.0, 12.0, 6.0)] == first and len(ff.iterations) == 3


def test_hysteresis_memory_changes_the_command():
    ff = MPIFeedforward(MONOTONE)
    up = ff.command(10.0)
    ff.command(18.0)
    down = ff.command(10.0)
    assert down < up   # the same position needs less pressure on the deflation branch


def test_out_of_range_targets_are_clamped_and_counted():
    ff = MPIFeedforward(MONOTONE)
    with pytest.warns(UserWarning, match="clamped"):
        ff.command(50.0)
    assert ff.clamped == 1
    poly = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7))
    with pytest.warns(UserWarning):
        assert poly.command(1.0) == pytest.approx(float(np.clip(paper.hbma_poly()(3.5), 0, 0.25)))
    assert poly.command(12.0) == pytest.approx(float(paper.hbma_poly()(12.0)))


def test_non_invertible_model_refused_unless_overridden():
    with pytest.raises(NotInvertibleError, match="not invertible within 0.05 mm"):
        MPIFeedforward(paper.hbma_mpi())
    ff = MPIFeedforward(paper.hbma_mpi(), allow_non_invertible=True)
    assert ff.non_invertible_dips


def test_dips_outside_the_requested_range_are_accepted():
    # PI with a dip on initial loading for x in (0.3, 0.5) -> outputs around 0.3..0.2 normalised
    model = MPIModel(r=[0.0, 0.3, 0.5], w=[1.0, -1.2, 1.5], scaling=Scaling.identity())
    rep = model.invertibility(eps=0.01)
    dip_top = max(d.y_high for d in rep.dips if d.depth > 0.01)
    with pytest.raises(NotInvertibleError):
        MPIFeedforward(model, eps=0.01, target_range=(0.0, 1.0))
    MPIFeedforward(model, eps=0.01, target_range=(dip_top + 0.01, 1.0))


def test_feedforward_pid_adds_feedback():
    ff = MPIFeedforward(MONOTONE)
    ctrl = FeedforwardPID(ff, PID(kp=0.01, dt=0.1))
    u = ctrl.command(10.0, measurement=9.0)
    ff_only = MPIFeedforward(MONOTONE).command(10.0)
    assert u == pytest.approx(ff_only + 0.01)
    with pytest.raises(ValueError, match="measured position"):
        ctrl.command(10.0)
