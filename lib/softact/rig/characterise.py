"""A characterisation of the rig recorded into a run folder (``softact characterise``): seed
000's staircase protocol (II-B) or a continuous excitation of :mod:`softact.identify.excitation`."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from softact.identify.excitation import Waveform, waveform
from softact.rig.client import RigClient
from softact.rig.run_folder import RecordedRun
from softact.rig.sequence import Schedule, run_sequence
from softact.rig.transport import parse_sim_url

__all__ = ["characterise"]


def _with_seed(port: str, seed: int | None) -> str:
    parts = urlsplit(port)
    if parts.scheme.lower() != "sim" or seed is None:
        return port
    query = parse_qs(parts.query, keep_blank_values=True)
    if "seed" in query and int(query["seed"][-1]) != seed:
        raise ValueError(f"seed {seed} conflicts with the seed in {port!r}")
    if "seed" in query:
        return port
    q = f"seed={seed}" + (f"&{parts.query}" if parts.query else "")
    return f"{parts.scheme}://{parts.netloc}{parts.path}?{q}"


def characterise(port: str, *, loops=None, step: float | None = None,
                 dwell_s: float | None = None, peak_dwell_s: float | None = None,
                 out_dir: str | Path, seed: int | None = None,
                 camera="auto", progress: bool = True, p_max_bar: float = 0.25,
                 wave: str | Waveform = "staircase", wave_params: dict | None = None,
                 **runner) -> RecordedRun:
    """A characterisation through ``port``, recorded into ``out_dir``.

    The staircase (default) takes ``loops``, ``step``, ``dwell_s`` and ``peak_dwell_s`` as
    :func:`softact.identify.excitation.staircase` does (seed 000's: ``seed000.SETUP``); other
    waves take ``wave_params``, or pass a :class:`~softact.identify.excitation.Waveform`. Set
    points must lie in ``[0, p_max_bar]``. ``seed`` goes into a ``sim://`` URL that has none;
    further keywords go to :func:`~softact.rig.sequence.run_sequence`.

    Examples
    --------
    >>> import tempfile
    >>> res = characterise("sim://?seed=3", loops=(0.02,), step=0.01, dwell_s=1.0,
    ...                    out_dir=tempfile.mkdtemp(), progress=False, blink=(100, 100, 2),
    ...                    settle_s=0.5)
    >>> res.status, list(res.merged.columns[:5]), float(res.merged["p_cmd_bar"].max())
    ('complete', ['t_s', 'p_cmd_bar', 'p_meas_bar', 'h_mm', 'led'], 0.02)
    """
    if isinstance(wave, Waveform):
        wf = wave
        wf.check_limits(0.0, p_max_bar)
    elif wave == "staircase":
        if loops is None or step is None or dwell_s is None:
            raise ValueError("a staircase needs loops, step and dwell_s (seed 000's: "
                             "softact.protocols.seed000.SETUP)")
        peak = dwell_s if peak_dwell_s is None else peak_dwell_s
        wf = waveform("staircase", p_max=p_max_bar, loops=tuple(loops), step=step,
                      dwell_s=dwell_s, peak_dwell_s=peak)
    else:
        wf = waveform(wave, p_max=p_max_bar, **(wave_params or {}))
    url = _with_seed(port, seed)
    if urlsplit(url).scheme.lower() == "sim":
        seed = parse_sim_url(url)[0]
    if wf.kind == "staircase":  # the keys (and their order) of seed 000's runs
        settings = {"loops": wf.settings["loops"], "step_bar": wf.settings["step"],
                    "dwell_s": wf.settings["dwell_s"], "peak_dwell_s": wf.settings["peak_dwell_s"]}
    else:
        settings = {"waveform": wf.kind, **wf.settings}
    settings.update(seed=seed, p_max_bar=p_max_bar)
    with RigClient(url, p_range_bar=(0.0, p_max_bar)) as client:
        return run_sequence(client, Schedule.from_waveform(wf), out_dir, camera=camera,
                            progress=progress, kind="characterisation", settings=settings,
                            **runner)
