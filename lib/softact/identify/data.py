"""Data to identify from: the bundled characterisation run, or one made from a known model.

Examples
--------
>>> frame = published_model_log(seed=1)
>>> list(frame.columns)
['t_s', 'p_cmd_bar', 'p_meas_bar', 'h_mm', 'loop']
>>> len(frame), round(float(frame.h_mm.max()), 1)
(12300, 25.8)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from softact import excitation, paper, paths
from softact.errors import DataError, MissingFileError
from softact.models import MPIModel

__all__ = ["published_model_log", "twin_log", "find_run_csv", "bundled_runs",
           "characterisation_csv"]


def published_model_log(model: MPIModel | None = None, *, rate_hz: float = 7.5,
                        noise_p_bar: float = 0.0005, noise_h_mm: float = 0.1, seed: int = 0,
                        loops=excitation.SEED000_LOOPS, step: float = 0.005,
                        dwell_s: float = 5.0) -> pd.DataFrame:
    """A characterisation log made by driving a known MPI model through seed 000's protocol.

    The staircase of :func:`softact.excitation.staircase` is sampled at ``rate_hz`` (seed 000:
    about 7.5 Hz); the model (default :func:`softact.paper.hbma_mpi`) turns the commanded
    pressure into the position; seeded Gaussian sensor noise is added to both measured columns.

    Parameters
    ----------
    model : MPIModel, optional
        Pressure (bar) to position (mm) model; default the published one.
    rate_hz : float
        Sampling rate.
    noise_p_bar, noise_h_mm : float
        Standard deviations of the pressure-sensor and position noise.
    seed : int
        Seed of the noise.
    loops, step, dwell_s : optional
        Protocol, as in :func:`softact.excitation.staircase`.

    Returns
    -------
    pandas.DataFrame
        Columns ``t_s, p_cmd_bar, p_meas_bar, h_mm, loop``.
    """
    if not (noise_p_bar >= 0 and noise_h_mm >= 0):
        raise ValueError(f"noise levels must be >= 0, got {noise_p_bar!r} and {noise_h_mm!r}")
    model = paper.hbma_mpi() if model is None else model
    stairs = excitation.staircase(loops=loops, step=step, dwell_s=dwell_s, peak_dwell_s=dwell_s)
    t, p, loop = stairs.sample(rate_hz)
    h, _ = model.predict(p)
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"t_s": t, "p_cmd_bar": p,
                         "p_meas_bar": p + noise_p_bar * rng.standard_normal(t.size),
                         "h_mm": h + noise_h_mm * rng.standard_normal(t.size),
                         "loop": loop})


def twin_log(wave: excitation.Waveform, *, rate_hz: float = 50.0, seed: int = 0,
             params=None) -> pd.DataFrame:
    """A log of the virtual rig's actuator twin driven by ``wave``, sampled at ``rate_hz``.

    The twin (:class:`softact.rig.twin.Twin`: regulator lag, deadband, creep, the published
    membrane) is driven directly, without the serial link, so the rate is not limited to the
    firmware's 50 Hz: the pressure as the firmware reports it (sensor noise, 16-bit counts,
    0.1 mbar steps) and the position with the camera's noise, both at every sample.
    ``softact characterise`` on ``sim://`` records the same twin through the whole rig.

    Returns
    -------
    pandas.DataFrame
        ``t_s, p_cmd_bar, p_meas_bar, h_mm, cycle``.

    Examples
    --------
    >>> frame = twin_log(excitation.sine(freq_hz=0.5, cycles=2), rate_hz=20.0, seed=1)
    >>> len(frame), round(float(frame.p_meas_bar.max()), 2)
    (80, 0.2)
    """
    from softact.rig.sim import Firmware
    from softact.rig.twin import Twin, TwinParams

    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: expected > 0, got {rate_hz!r}")
    prm = params if params is not None else TwinParams()
    rng = np.random.default_rng(seed)
    twin = Twin(prm, rng=rng)
    t, p_cmd, cycle = wave.sample(rate_hz)
    h = np.empty(t.size)
    counts = np.empty(t.size, dtype=np.int64)
    changes = np.flatnonzero(np.concatenate([[True], p_cmd[1:] != p_cmd[:-1]]))
    bounds = np.concatenate([changes, [t.size]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        twin.command(float(p_cmd[a]))
        for k in range(a, b):  # the sensor is read at each sample's time
            h[k] = twin.advance([t[k]])[0]
            counts[k] = twin.adc()
    p_meas = ((counts * Firmware.ADC_NUM + Firmware.ADC_DEN // 2) // Firmware.ADC_DEN) / 1e4
    h_meas = h + rng.normal(0.0, prm.camera_noise_mm, t.size)
    return pd.DataFrame({"t_s": np.round(t, 6), "p_cmd_bar": p_cmd, "p_meas_bar": p_meas,
                         "h_mm": h_meas, "cycle": cycle})


def bundled_runs() -> list[Path]:
    """Run folders under ``data/runs/`` that hold a ``run.json``, sorted by name."""
    root = paths.runs_dir()
    return sorted(p for p in root.iterdir() if (p / "run.json").is_file()) if root.is_dir() else []


def find_run_csv(path: str | Path, columns: tuple[str, ...] = ("t_s", "p_meas_bar", "h_mm")
                 ) -> Path:
    """The CSV to identify from: ``path`` itself, or the file in a run folder with ``columns``.

    In a run folder, a CSV named in ``run.json`` (any string value ending in ``.csv``) comes
    first, then the folder's other CSV files; the first whose header has all ``columns`` wins.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If no CSV in the folder has the columns, its ``run.json`` is not valid JSON, or it is
        a recorded run (``run.json`` with a ``status``) that :func:`softact.rig.runs.load_run`
        refuses.
    """
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise MissingFileError(f"{path}: no such file or run folder")
    named: list[Path] = []
    meta = path / "run.json"
    if meta.is_file():
        from softact.files import read_json
        from softact.rig.runs import load_run

        doc = read_json(meta, "run.json")
        if isinstance(doc, dict) and "status" in doc:  # a recorded run: validate it whole
            doc = load_run(path).meta

        def walk(node):
            if isinstance(node, dict):
                for value in node.values():
                    walk(value)
            elif isinstance(node, list):
                for value in node:
                    walk(value)
            elif isinstance(node, str) and node.endswith(".csv") and (path / node).is_file():
                named.append(path / node)
        walk(doc)
    candidates = named + sorted(p for p in path.glob("*.csv") if p not in named)
    for csv in candidates:
        with csv.open(encoding="utf-8", errors="replace") as fh:
            header = fh.readline().strip().split(",")
        if all(c in header for c in columns):
            return csv
    raise DataError(f"{path}: no CSV file with columns {list(columns)} "
                    f"(looked at {[c.name for c in candidates]})")


def characterisation_csv(source: str = "auto", run: str = "", *, folder: str | Path | None = None,
                         columns: tuple[str, ...] = ("t_s", "p_meas_bar", "h_mm"),
                         **generate) -> tuple[Path, str]:
    """The characterisation log to identify from, and a sentence saying where it came from.

    Parameters
    ----------
    source : {"auto", "bundled", "generated"}
        ``"bundled"``: a run folder of ``data/runs/`` (``run``, or the first one with a CSV that
        has ``columns``); ``"generated"``: :func:`published_model_log` written to
        ``folder/published_model_characterisation.csv``; ``"auto"``: bundled when there is
        such a run, else generated.
    run : str
        Name of the bundled run folder ("" for the first suitable one).
    folder : path, optional
        Where a generated log is written (default ``build/identify``).
    columns : tuple of str
        Columns the log must have.
    **generate
        Arguments of :func:`published_model_log` (noise levels, seed, ...).

    Raises
    ------
    ValueError
        If ``source="bundled"`` and no suitable run exists, or ``source`` is unknown.

    Examples
    --------
    >>> import tempfile
    >>> path, origin = characterisation_csv("generated", folder=tempfile.mkdtemp(), seed=4)
    >>> path.name, origin.startswith("generated")
    ('published_model_characterisation.csv', True)
    """
    if source not in ("auto", "bundled", "generated"):
        raise ValueError(f"source: expected 'auto', 'bundled' or 'generated', got {source!r}")
    if source in ("auto", "bundled"):
        runs = [paths.runs_dir() / run] if run else bundled_runs()
        problems = []
        for folder_run in runs:
            try:
                return find_run_csv(folder_run, columns), f"bundled run {folder_run.name}"
            except (ValueError, FileNotFoundError) as exc:
                problems.append(str(exc))
        if source == "bundled":
            raise ValueError(f"no bundled run with columns {list(columns)} in "
                             f"{paths.runs_dir()}" + (f": {'; '.join(problems)}" if problems
                                                      else ""))
    out = Path(folder) if folder is not None else paths.build_dir() / "identify"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "published_model_characterisation.csv"
    published_model_log(**generate).to_csv(path, index=False)
    settings = ", ".join(f"{k}={v}" for k, v in sorted(generate.items()))
    return path, ("generated from the published model (seed 000 Tables II-III) through the "
                  "seed 000 protocol" + (f" ({settings})" if settings else ""))
