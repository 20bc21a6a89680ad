"""Feedforward controllers: the MPI inverse keeps its state across commands, the polynomial is
P(H), both clamp out-of-range targets, and models with dips are accepted: unreachable targets are
clamped and counted, multiple roots and command jumps reported."""

import numpy as np
import pytest

from softact import paper
from softact.control.feedforward import FeedforwardPID, MPIFeedforward, PolyFeedforward
from softact.control.pid import PID
from softact.hysteresis.models import MPIModel, Scaling

MONOTONE = MPIModel(r=[0.0, 0.1, 0.3], w=[0.5, 0.3, 0.2], d=[0.0, 0.4], v=[0.1, 0.5],
                    scaling=Scaling(0.0, 0.2, 3.0, 20.0))


@pytest.mark.parametrize("inverse", ["bisection", "exact"])
def test_mpi_feedforward_equals_batched_inverse_and_meets_eps(inverse):
    steps = np.concatenate([np.arange(4.0, 15.0), np.arange(14.0, 3.5, -1.0)])
    ff = MPIFeedforward(MONOTONE, inverse=inverse, eps=0.05, max_iter=64)
    with pytest.warns(UserWarning, match="cannot be reached"):
        p = np.array([ff.command(t) for t in steps])
    batch = MONOTONE.invert(steps, eps=0.05, max_iter=64, method=inverse)
    np.testing.assert_array_equal(p, batch.x)
    assert ff.iterations == batch.iterations.tolist()
    h, _ = MONOTONE.predict(p)            # the model driven by the commands, in order
    ok = batch.converged
    assert np.abs(h - steps)[ok].max() < 0.05
    # 4 mm is below what the deflation branch reaches (it ends at 4.68 mm): clamped to 0 bar
    assert ok[:-1].all() and not ok[-1] and p[-1] == 0.0
    assert ff.unreachable == 1 and ff.clamped == 1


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
    poly = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    with pytest.warns(UserWarning):
        assert poly.command(1.0) == pytest.approx(float(np.clip(paper.hbma_poly()(3.5), 0, 0.25)))
    assert poly.command(12.0) == pytest.approx(float(paper.hbma_poly()(12.0)))


def test_published_model_is_accepted_and_its_dips_reported():
    """Seed 000's model, dips and all: every target along the full-inflation staircase is met
    except the last (below the 4.15 mm floor after the loop), which is clamped and counted."""
    traj = np.concatenate([np.arange(3.5, 20.6, 1.0), np.arange(19.5, 3.4, -1.0)])
    for inverse in ("exact", "bisection"):
        ff = MPIFeedforward(paper.hbma_mpi(), inverse=inverse, eps=0.05, max_iter=64)
        with pytest.warns(UserWarning, match="target 3.5 cannot be reached"):
            p = [ff.command(t) for t in traj]
        h, _ = paper.hbma_mpi().predict(p)
        tol = 1e-9 if inverse == "exact" else 0.05
        assert np.abs(h - traj)[:-1].max() < tol
        assert ff.unreachable == 1 and ff.clamped == 1 and p[-1] == 0.0
    assert ff.report.max_depth * 22.4 == pytest.approx(0.45, abs=0.01)   # computed on demand


def test_exact_controller_reports_multiple_roots_and_jumps():
    """A slow rising sweep across the dead-zone dip of initial loading (4.1-4.2 mm): the target
    has three roots there and the exact command jumps forward over the dip, never back."""
    ff = MPIFeedforward(paper.hbma_mpi())
    targets = np.arange(3.4, 6.0, 0.01)
    p = np.array([ff.command(t) for t in targets])
    assert (np.diff(p) >= 0).all()
    assert ff.multi_root > 0 and ff.max_jump > 0.01            # bar: over the dip
    assert ff.max_jump == pytest.approx(np.abs(np.diff(np.concatenate([[0.0], p]))).max())
    ff.reset()
    assert (ff.multi_root, ff.max_jump, ff.unreachable) == (0, 0.0, 0)


def test_unknown_inverse_refused():
    with pytest.raises(ValueError, match="inverse"):
        MPIFeedforward(MONOTONE, inverse="newton")


def test_feedforward_pid_adds_feedback():
    ff = MPIFeedforward(MONOTONE)
    ctrl = FeedforwardPID(ff, PID(kp=0.01, dt=0.1), p_range=(0.0, 0.25))
    u = ctrl.command(10.0, measurement=9.0)
    ff_only = MPIFeedforward(MONOTONE).command(10.0)
    assert u == pytest.approx(ff_only + 0.01)
    with pytest.raises(ValueError, match="measured position"):
        ctrl.command(10.0)
