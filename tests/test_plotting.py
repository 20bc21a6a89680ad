"""Figures are byte-stable: reruns, and inputs that differ in their last bits."""

import hashlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from softact import plotting  # noqa: E402


def _figure(scale):
    """A figure with every kind of plotted data the notebooks use, from inputs times ``scale``
    (an array of factors near 1, one per input value)."""
    rng = np.random.default_rng(11)
    k = iter(scale)

    def v(a):
        a = np.asarray(a, dtype=float)
        return a * np.array([next(k) for _ in range(a.size)]).reshape(a.shape)

    plotting.style()
    fig = plt.figure(figsize=(9, 6))
    ax = fig.add_subplot(2, 3, 1)
    t = np.linspace(0, 10, 200)
    ax.plot(t, v(np.sin(t) * 3 + 0.1 * rng.standard_normal(t.size)), label="line")
    ax.scatter(v(rng.uniform(0, 10, 40)), v(rng.uniform(-3, 3, 40)), s=8)
    ax.axhline(float(v([1.2345])[0]), ls="--")
    ax.axhspan(float(v([-1.0])[0]), float(v([-0.5])[0]), color="0.9")
    ax.annotate("peak", (float(v([3.3])[0]), float(v([2.9])[0])), fontsize=6)
    ax.legend()
    inset = ax.inset_axes([0.6, 0.6, 0.35, 0.35])
    inset.plot(t[:50], v(np.cos(t[:50])))
    ax = fig.add_subplot(2, 3, 2)
    ax.bar(np.arange(8), v(rng.uniform(1, 5, 8)), yerr=v(rng.uniform(0.1, 0.5, 8)))
    ax.fill_between(np.arange(8), v(rng.uniform(0, 1, 8)), v(rng.uniform(1, 2, 8)), alpha=0.3)
    ax = fig.add_subplot(2, 3, 3)
    ax.semilogy(t, v(np.exp(t / 3)))
    ax = fig.add_subplot(2, 3, 4)
    mesh = ax.pcolormesh(np.arange(11), np.arange(11), v(rng.uniform(0.01, 1, (10, 10))),
                         norm=matplotlib.colors.LogNorm())
    fig.colorbar(mesh, ax=ax)
    ax = fig.add_subplot(2, 3, 5)
    ax.imshow(v(rng.uniform(0, 1, (6, 6))))
    ax.inset_axes([0.6, 0.6, 0.35, 0.35]).imshow(v(rng.uniform(0, 1, (6, 6, 3))))  # float RGB
    ax = fig.add_subplot(2, 3, 6, projection="3d")
    ax.plot(*v(rng.uniform(0, 1, (3, 30))))
    return fig


def _bytes(fig, folder, name):
    paths = plotting.savefig(fig, name, directory=folder)
    plt.close(fig)
    return {p.suffix: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


N = 2000


def test_inputs_perturbed_at_1e_9_give_the_same_bytes(tmp_path):
    u = np.random.default_rng(5).uniform(-1, 1, N)
    exact = _bytes(_figure(np.ones(N)), tmp_path, "exact")
    perturbed = _bytes(_figure(1 + 1e-9 * u), tmp_path, "perturbed")
    assert perturbed == exact
    assert _bytes(_figure(np.ones(N)), tmp_path, "again") == exact


def test_without_snapping_the_same_perturbation_changes_the_pdf(tmp_path):
    u = np.random.default_rng(5).uniform(-1, 1, N)
    out = []
    for scale in (np.ones(N), 1 + 1e-9 * u):
        fig = _figure(scale)
        fig.savefig(tmp_path / "raw.pdf", metadata={"CreationDate": None, "ModDate": None,
                                                   "Producer": None, "Creator": None})
        plt.close(fig)
        out.append((tmp_path / "raw.pdf").read_bytes())
    assert out[0] != out[1]


def test_snapping_moves_data_by_less_than_a_tenth_of_a_pixel():
    fig = _figure(np.ones(N))
    ax = fig.axes[0]
    before = ax.lines[0].get_ydata().copy()
    span = np.ptp(ax.dataLim.intervaly)
    plotting.snap(fig)
    after = ax.lines[0].get_ydata()
    height_px = ax.get_window_extent().height * 150 / fig.dpi
    assert np.abs(after - before).max() <= 0.5 * 2.0 ** -plotting.SNAP_BITS * 2 * span
    assert np.abs(after - before).max() / np.diff(ax.get_ylim())[0] * height_px < 0.1
    plt.close(fig)


@pytest.mark.parametrize("values", [[0.0, np.nan, 1.0], [1e-300, 1e300]])
def test_snap_keeps_nan_and_extreme_values(values):
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2][:len(values)], values)
    plotting.snap(fig)
    got = ax.lines[0].get_ydata()
    assert np.isnan(got).tolist() == np.isnan(values).tolist() and np.isfinite(got[~np.isnan(got)]).all()
    plt.close(fig)


def _rgb_figure(level):
    fig, ax = plt.subplots(figsize=(2, 2))
    rgb = np.linspace(0.0, 1.0, 48).reshape(4, 4, 3)
    rgb[1, 2] = level
    ax.imshow(rgb)
    return fig


@pytest.mark.parametrize("snapped", [True, False])
def test_float_rgb_pixels_at_a_byte_boundary(tmp_path, snapped):
    """A float RGB pixel 1e-12 below a step of matplotlib's float -> byte conversion: the same
    bytes once snapped, different bytes without (so the check above can fail)."""
    out = []
    for level in (100 / 255, 100 / 255 - 1e-12):
        fig = _rgb_figure(level)
        if snapped:
            out.append(_bytes(fig, tmp_path, "rgb"))
        else:
            fig.savefig(tmp_path / "raw.png", metadata={"Software": None})
            plt.close(fig)
            out.append((tmp_path / "raw.png").read_bytes())
    assert (out[0] == out[1]) is snapped
