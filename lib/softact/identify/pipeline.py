"""From a log to fit data: excitation, preprocessing, fit window and held-out samples.

A detected staircase (``excitation="auto"``, no setting given) gets two options, seed 000's
preprocessing and every raw sample, because a model fitted to held dwell levels can be far off
on the samples as recorded (noise shifts the extrema the operators remember):
:func:`choose_preprocessing` keeps the lower RMSE on the raw samples of the window.

Examples
--------
>>> import numpy as np
>>> from softact.identify.logs import log_from_arrays
>>> t = np.arange(3000) / 50.0
>>> x = 0.1 - 0.1 * np.cos(2 * np.pi * t / 20)
>>> setup = prepare_fits(log_from_arrays(t, x, 20 * x + 3), validate_last=0.25)
>>> setup.excitation.kind, [o.label for o in setup.options], round(setup.cut_s, 1)
('continuous', ['every raw sample'], 40.0)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from softact.identify.fitdata import FitData
from softact.identify.logs import Log
from softact.identify.preprocess import (EXCITATIONS, Excitation, PreprocessConfig, Prepared,
                                         detect_excitation, preprocess)
from softact.identify.scoring import RawSamples, validation_cut, window_mask

__all__ = ["Option", "FitPlan", "prepare_fits", "choose_preprocessing", "LABELS"]

#: label of the preprocessing of each excitation kind
LABELS = {"staircase": "seed 000 staircase preprocessing", "continuous": "every raw sample"}


@dataclass(frozen=True)
class Option:
    """One preprocessing to fit with: the preprocessed log and fit rows, or why it failed."""

    label: str
    config: PreprocessConfig
    prep: Prepared | None
    data: FitData | None
    error: str = ""

    @property
    def usable(self) -> bool:
        return self.data is not None

    def describe(self) -> str:
        """``label (flags)``."""
        return f"{self.label} ({self.config.flags()})"


@dataclass(frozen=True)
class FitPlan:
    """What :func:`prepare_fits` found: the excitation detected (``None`` when given), the kind
    followed and why, the options, the fit window, the held-out samples and where
    ``validate_last`` cut, and whether the options are compared on the raw samples."""

    log: Log
    excitation: Excitation | None
    kind: str
    reason: str
    options: list = field(default_factory=list)
    window: tuple = (None, None)
    validation: RawSamples | None = None
    cut_s: float | None = None
    check: bool = False

    def usable(self) -> list[Option]:
        return [o for o in self.options if o.usable]


def _option(log: Log, label: str, config: PreprocessConfig, window, found) -> Option:
    try:
        prep = preprocess(log, config)
        if found is not None:
            prep = replace(prep, excitation=found)
        data = FitData.from_prepared(prep, window=window)
    except ValueError as exc:
        return Option(label, config, None, None, str(exc))
    return Option(label, config, prep, data)


def prepare_fits(log: Log, *, excitation: str = "auto", settings: dict | None = None,
                 fit_from: float | None = None, fit_to: float | None = None,
                 validate: Log | None = None, validate_last: float | None = None) -> FitPlan:
    """The fit window, held-out samples and preprocessing options for one log.

    ``settings`` are ``PreprocessConfig`` fields given explicitly, on top of the excitation's
    preprocessing (then the only option). Held out are a second log ``validate`` or the last
    ``validate_last`` of the window, cut at a turning point. ValueErrors name the flags that fit.
    """
    if excitation not in EXCITATIONS:
        raise ValueError(f"--excitation: expected one of {', '.join(EXCITATIONS)}, got "
                         f"{excitation!r}")
    if validate is not None and validate_last is not None:
        raise ValueError("give either --validate LOG or --validate-last FRACTION, not both")
    if fit_from is not None and fit_to is not None and fit_to <= fit_from:
        raise ValueError(f"--fit-to ({fit_to:g} s) must be after --fit-from ({fit_from:g} s)")
    span = window_mask(log.t, (fit_from, fit_to))
    if span.sum() < 2:
        raise ValueError(f"{log.source}: no samples between --fit-from {fit_from} and --fit-to "
                         f"{fit_to} (the log spans {log.t[0]:.6g} to {log.t[-1]:.6g} s)")
    cut = validation = None
    if validate_last is not None:
        idx = np.flatnonzero(span)
        cut = validation_cut(log.t[idx], log.x[idx], validate_last)
        before = log.t[(log.t < cut) & span]
        validation = RawSamples.from_log(log, window=(cut, fit_to),
                                         label=f"last {validate_last:.0%} of the window of "
                                               f"{log.source}, from the turning point at "
                                               f"{cut:.6g} s")
        fit_to = float(before[-1])
    elif validate is not None:
        validation = RawSamples.from_log(validate, label=f"all {validate.n} samples of "
                                                         f"{validate.source}")
    window = (fit_from, fit_to)
    settings = dict(settings or {})
    found = detect_excitation(log) if excitation == "auto" else None
    kind = found.kind if found else excitation
    reason = found.reason if found else f"--excitation {excitation}"
    check = excitation == "auto" and kind == "staircase" and not settings
    if check:
        pairs = [("staircase", PreprocessConfig.staircase()),
                 ("continuous", PreprocessConfig.continuous())]
        reason += ("; seed 000's preprocessing is checked against every raw sample on the raw "
                   "samples of the window")
    else:
        pairs = [(kind, PreprocessConfig.for_excitation(kind, **settings))]
    options = [_option(log, LABELS[k], cfg, window, found) for k, cfg in pairs]
    if not any(o.usable for o in options):
        raise ValueError(options[0].error if len(options) == 1 else
                         "; ".join(f"{o.label}: {o.error}" for o in options))
    return FitPlan(log, found, kind, reason, options, window, validation, cut, check)


def choose_preprocessing(setup: FitPlan, fit) -> tuple[Option, list[tuple[Option, object]], str]:
    """Fit every usable option with ``fit(data) -> FitResult``: the one with the lowest raw
    RMSE, ``(option, result)`` of every one, and a sentence why."""
    results = [(o, fit(o.data)) for o in setup.usable()]
    if len(results) == 1:
        option = results[0][0]
        return option, results, f"{option.describe()}: {setup.reason}"
    best = min(results, key=lambda pair: (not np.isfinite(pair[1].raw_rmse), pair[1].raw_rmse))
    option = best[0]
    why = (f"{option.describe()}, the lower RMSE on the raw samples of the window "
           f"({'; '.join(f'{o.label} {r.raw_rmse:.4g}' for o, r in results)}); "
           f"--excitation {'continuous' if option.config.raw else 'staircase'} fits with it "
           f"alone")
    return option, results, why
