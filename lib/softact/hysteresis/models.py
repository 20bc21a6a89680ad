"""Model dataclasses and their one versioned JSON format. Hysteresis models work in normalised
units (seed 000 Eq. 2) and carry the :class:`Scaling` to and from physical ones.

A model file is one JSON object with ``schema_version`` (:data:`MODEL_SCHEMA_VERSION`), a
``kind`` and the kind's fields (a scaling under ``x_min, x_max, y_min, y_max``);
:func:`save_model` writes and :func:`load_model` reads every kind:

=============  ===============================================================================
``poly``       :class:`PolyModel`, e.g. seed 000's P(H)
``pi``         :class:`PIModel`
``mpi``        :class:`MPIModel`, seed 000 Eq. 3
``pcpi``       :class:`PCPIModel`, seed 001 Eq. 8-9
``workspace``  :class:`~softact.hysteresis.workspace.Workspace`, seed 001 Eq. 2
``sbpsa``      :class:`SBPSAModel`: a workspace and a PC-PI model (seed 001 Fig. 2)
=============  ===============================================================================

>>> import tempfile, pathlib
>>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], d=[0.0], v=[0.1],
...              scaling=Scaling(0.0, 0.2, 3.3, 25.7))
>>> path = pathlib.Path(tempfile.mkdtemp()) / "model.json"
>>> _ = save_model(m, path)
>>> load_model(path) == m
True
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from softact.errors import DataError
from softact.files import read_json, unusable, write_json
from softact.hysteresis import operators as ops
from softact.hysteresis.inverses import (InverseResult, PCPIInverse, mpi_inverse,
                                         mpi_inverse_exact, mpi_roots, pcpi_inverse)
from softact.hysteresis.invertibility import InvertibilityReport, invertibility
from softact.hysteresis.workspace import Workspace

__all__ = ["Scaling", "PolyModel", "PIModel", "MPIModel", "PCPIModel", "SBPSAModel", "KINDS",
           "save_model", "load_model", "model_from_dict", "model_to_dict", "MODEL_SCHEMA_VERSION"]

#: Version of the model file format (every kind).
MODEL_SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Scaling:
    """Min-max normalisation of input ``x`` and output ``y`` (seed 000 Eq. 2).

    >>> s = Scaling(0.0, 0.2, 3.3, 25.7)
    >>> float(s.x_to_n(0.1)), float(s.y_from_n(1.0))
    (0.5, 25.7)
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self) -> None:
        for name in ("x_min", "x_max", "y_min", "y_max"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ValueError(f"Scaling.{name}: expected a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not self.x_max > self.x_min:
            raise ValueError(f"Scaling: x_max ({self.x_max}) must exceed x_min ({self.x_min})")
        if not self.y_max > self.y_min:
            raise ValueError(f"Scaling: y_max ({self.y_max}) must exceed y_min ({self.y_min})")

    @classmethod
    def identity(cls) -> "Scaling":
        """Input and output already normalised."""
        return cls(0.0, 1.0, 0.0, 1.0)

    @classmethod
    def from_data(cls, x, y, *, from_zero: bool = False) -> "Scaling":
        """The ranges of measured input and output arrays: min to max, or 0 to max with
        ``from_zero`` (gauge and effective pressures, so that 0 maps to 0).

        >>> Scaling.from_data([0.1, 0.3], [2.0, 5.0]).x_min
        0.1
        >>> Scaling.from_data([0.1, 0.3], [2.0, 5.0], from_zero=True).y_min
        0.0
        """
        x, y = np.asarray(x, float), np.asarray(y, float)
        if from_zero:
            return cls(0.0, float(np.max(x)), 0.0, float(np.max(y)))
        return cls(float(np.min(x)), float(np.max(x)), float(np.min(y)), float(np.max(y)))

    @property
    def y_span(self) -> float:
        """``y_max - y_min``: converts normalised output errors to physical units."""
        return self.y_max - self.y_min

    def x_to_n(self, x):
        return (np.asarray(x, float) - self.x_min) / (self.x_max - self.x_min)

    def x_from_n(self, xn):
        return self.x_min + np.asarray(xn, float) * (self.x_max - self.x_min)

    def y_to_n(self, y):
        return (np.asarray(y, float) - self.y_min) / self.y_span

    def y_from_n(self, yn):
        return self.y_min + np.asarray(yn, float) * self.y_span


def _array(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if not np.isfinite(arr).all():
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"{name}: non-finite value at index {i}")
    arr.setflags(write=False)
    return arr


def _eq_arrays(a, b, names) -> bool:
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in names)


@dataclass(frozen=True, eq=False)
class PolyModel:
    """A polynomial ``y = sum_n coef[n] x^n`` (coefficients ascending), e.g. seed 000 P(H).

    >>> p = PolyModel([1.0, 2.0], input_name="h", output_name="p", input_unit="mm",
    ...               output_unit="bar")
    >>> float(p(3.0)), p.degree
    (7.0, 1)
    """

    coef: np.ndarray
    input_name: str = "x"
    output_name: str = "y"
    input_unit: str = ""
    output_unit: str = ""
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        coef = _array(self.coef, "coef")
        if coef.size == 0:
            raise ValueError("coef: a polynomial needs at least one coefficient")
        object.__setattr__(self, "coef", coef)

    @property
    def degree(self) -> int:
        return self.coef.size - 1

    def __call__(self, x):
        return np.polynomial.polynomial.polyval(np.asarray(x, float), self.coef)

    def __eq__(self, other: object) -> bool:
        return (type(other) is PolyModel and _eq_arrays(self, other, ["coef"])
                and (self.input_name, self.output_name, self.input_unit, self.output_unit,
                     self.provenance) == (other.input_name, other.output_name, other.input_unit,
                                          other.output_unit, other.provenance))


@dataclass(frozen=True, eq=False)
class MPIModel:
    """Modified Prandtl-Ishlinskii model (seed 000 Eq. 3) in normalised units plus its scaling.

    Play thresholds ``r`` (ascending, >= 0) and weights ``w``, dead-zone thresholds ``d``
    (ascending) and weights ``v`` (empty: a PI model); ``provenance`` says where it came from.

    >>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], scaling=Scaling(0.0, 0.2, 0.0, 10.0))
    >>> h, state = m.predict([0.0, 0.2, 0.0])
    >>> h.round(3).tolist(), m.n_p, m.n_d
    ([0.0, 12.5, 2.5], 2, 0)
    """

    r: np.ndarray
    w: np.ndarray
    d: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scaling: Scaling = field(default_factory=Scaling.identity)
    provenance: dict = field(default_factory=dict)

    kind = "mpi"

    def __post_init__(self) -> None:
        r, w, d, v = ops._mpi_args(self.r, self.w, self.d, self.v)
        for name, arr in zip("rwdv", (r, w, d, v)):
            object.__setattr__(self, name, _array(arr, name))
        if not isinstance(self.scaling, Scaling):
            raise ValueError(f"scaling: expected a Scaling, got {type(self.scaling).__name__}")

    @property
    def n_p(self) -> int:
        return self.r.size

    @property
    def n_d(self) -> int:
        return self.d.size

    def initial_state(self) -> np.ndarray:
        """Demagnetised play states (all zeros)."""
        return np.zeros(self.n_p)

    def predict_n(self, xn, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Normalised output for a normalised input series; returns ``(y_n, state)``."""
        return ops.mpi(xn, self.r, self.w, self.d, self.v, state)

    def predict(self, x, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Physical output for a physical input series; returns ``(y, state)``."""
        yn, s = self.predict_n(self.scaling.x_to_n(x), state)
        return self.scaling.y_from_n(yn), s

    def invert(self, y_target, state=None, eps: float | None = None, max_iter: int | None = None,
               method: str = "exact", x_prev=None, count_roots: bool = False
               ) -> InverseResult:
        """Stateful inverse in physical units: the input sequence that drives the model along
        ``y_target`` from ``state``, over the model's input range.

        ``method="exact"``: :func:`~softact.hysteresis.inverses.mpi_inverse_exact` (``x_prev``,
        the previous command, physical; ``count_roots``). ``method="bisection"``: seed 000's
        :func:`~softact.hysteresis.inverses.mpi_inverse`, tolerance ``eps`` in output units and
        ``max_iter`` both required (seed 000's: :data:`softact.protocols.seed000.SETUP`).

        >>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], scaling=Scaling(0.0, 0.2, 0.0, 10.0))
        >>> res = m.invert([5.0, 2.0])
        >>> h, _ = m.predict(res.x)
        >>> bool(np.all(np.abs(h - [5.0, 2.0]) < 1e-9)), bool(res.reachable.all())
        (True, True)
        >>> res = m.invert([5.0, 2.0], eps=0.05, max_iter=64, method="bisection")
        >>> h, _ = m.predict(res.x)
        >>> bool(np.all(np.abs(h - [5.0, 2.0]) < 0.05)), bool(res.converged.all())
        (True, True)
        """
        sc = self.scaling
        target_n = sc.y_to_n(y_target)
        if method == "exact":
            res = mpi_inverse_exact(target_n, self.r, self.w, self.d, self.v, state,
                                    None if x_prev is None else float(sc.x_to_n(x_prev)),
                                    count_roots=count_roots)
        elif method == "bisection":
            if eps is None or max_iter is None:
                raise ValueError("method 'bisection': give its tolerance eps (output units) and "
                                 "max_iter")
            res = mpi_inverse(target_n, self.r, self.w, self.d, self.v, state,
                              eps=eps / sc.y_span, max_iter=max_iter)
        else:
            raise ValueError(f"method: expected 'exact' or 'bisection', got {method!r}")
        return dataclasses.replace(res, x=sc.x_from_n(res.x), y=sc.y_from_n(res.y))

    def roots(self, y_target: float, state=None, x_prev=None) -> np.ndarray:
        """Every input (physical) whose output is ``y_target`` from ``state``, ascending
        (:func:`softact.hysteresis.inverses.mpi_roots`).

        >>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], scaling=Scaling(0.0, 0.2, 0.0, 10.0))
        >>> m.roots(5.0).round(6).tolist()
        [0.1]
        """
        sc = self.scaling
        x = mpi_roots(float(sc.y_to_n(y_target)), self.r, self.w, self.d, self.v, state,
                      None if x_prev is None else float(sc.x_to_n(x_prev)))
        return sc.x_from_n(x)

    def invertibility(self, eps: float, max_iter: int, **kwargs: Any) -> InvertibilityReport:
        """:func:`softact.hysteresis.invertibility.invertibility` with the bisection's tolerance
        ``eps`` in output units; the report carries the scaling for physical values."""
        sc = self.scaling
        return invertibility(self.r, self.w, self.d, self.v, tol=eps / sc.y_span,
                             max_iter=max_iter, scaling=(sc.x_min, sc.x_max, sc.y_min, sc.y_max),
                             **kwargs)

    def __eq__(self, other: object) -> bool:
        return (type(other) is type(self) and _eq_arrays(self, other, "rwdv")
                and self.scaling == other.scaling and self.provenance == other.provenance)


@dataclass(frozen=True, eq=False)
class PIModel(MPIModel):
    """Prandtl-Ishlinskii model: an :class:`MPIModel` without dead-zone operators."""

    kind = "pi"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_d:
            raise ValueError("PIModel: a PI model has no dead-zone operators (d, v must be empty)")


@dataclass(frozen=True, eq=False)
class PCPIModel:
    """Polynomial-corrected PI model (Eq. 8-9) from valve pressure to effective pressure.

    ``pi`` holds the normalised plays and the scaling (pressure and effective pressure in bar,
    both from 0); ``q`` the polynomial weights ``omega_1 .. omega_Np`` on the normalised input.

    >>> m = PCPIModel(PIModel(r=[0.0, 0.2], w=[0.8, 0.2], scaling=Scaling(0.0, 0.4, 0.0, 0.4)),
    ...               q=[0.0, 0.1])
    >>> mu, s = m.predict([0.0, 0.4, 0.2])
    >>> mu.round(4).tolist()
    [0.0, 0.424, 0.226]
    >>> res = m.invert(mu[1:2])
    >>> bool(res.converged.all()), round(float(res.x[0]), 6)
    (True, 0.4)
    """

    pi: PIModel
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if not isinstance(self.pi, PIModel):
            raise ValueError(f"PCPIModel.pi: expected a PIModel, got {type(self.pi).__name__}")
        object.__setattr__(self, "q", _array(self.q, "PCPIModel.q"))

    @property
    def scaling(self) -> Scaling:
        return self.pi.scaling

    def initial_state(self) -> np.ndarray:
        """Demagnetised play states."""
        return self.pi.initial_state()

    def predict(self, p_bar, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Effective pressure (bar) for a pressure series; returns ``(mu, state)``."""
        sc = self.scaling
        yn, s = ops.pcpi(sc.x_to_n(p_bar), self.pi.r, self.pi.w, self.q, state)
        return sc.y_from_n(yn), s

    def step(self, p_bar: float, state) -> np.ndarray:
        """Play states after one more pressure sample."""
        xn = float(self.scaling.x_to_n(p_bar))
        return np.minimum(np.maximum(np.asarray(state, float), xn - self.pi.r), xn + self.pi.r)

    def invert(self, mu_bar, state=None, tol: float = 1e-9, max_iter: int = 100
               ) -> PCPIInverse:
        """Eq. 10 feedback inverse in physical units: the pressures (``x``, bar) that drive the
        model along ``mu_bar`` from ``state``; ``residual`` in bar of effective pressure."""
        sc = self.scaling
        res = pcpi_inverse(sc.y_to_n(mu_bar), self.pi.r, self.pi.w, self.q, state, tol=tol,
                           max_iter=max_iter)
        return PCPIInverse(sc.x_from_n(res.x), res.iterations, res.converged,
                           res.residual * sc.y_span, res.state)

    def loop_gain(self, p_bar) -> np.ndarray:
        """Small-gain ratio ``|Q'(p)| / beta_1`` of the Eq. 10 loop right after a reversal (only
        the first play moves); below 1 the feedback inverse contracts from every state."""
        xn = self.scaling.x_to_n(p_bar)
        dq = np.polynomial.polynomial.polyval(xn, np.arange(1, self.q.size + 1) * self.q) \
            if self.q.size else np.zeros_like(np.asarray(xn, float))
        return np.abs(dq) / self.pi.w[0]


@dataclass(frozen=True, eq=False)
class SBPSAModel:
    """Everything the compensator needs: workspace polynomials (Eq. 2) and hysteresis (Eq. 8)."""

    workspace: Workspace
    hysteresis: PCPIModel
    provenance: dict = field(default_factory=dict)


#: kind -> the model class it loads as
KINDS = ("poly", "pi", "mpi", "pcpi", "workspace", "sbpsa")

_FIELDS = {"poly": ["coef"], "pi": ["r", "w"], "mpi": ["r", "w", "d", "v"], "pcpi": ["r", "w", "q"],
           "workspace": ["coef_mm_per_bar_pow", "mu_min_bar", "mu_max_bar", "n_samples"],
           "sbpsa": ["workspace", "hysteresis"]}
_SCALING_KEYS = ("x_min", "x_max", "y_min", "y_max")


def _scaling_dict(sc: Scaling) -> dict:
    return {k: getattr(sc, k) for k in _SCALING_KEYS}


def model_to_dict(model) -> dict:
    """The JSON object of a model without ``schema_version`` (nested models are saved so)."""
    if isinstance(model, PolyModel):
        out = {"kind": "poly", "coef": model.coef.tolist(), "input_name": model.input_name,
               "output_name": model.output_name, "input_unit": model.input_unit,
               "output_unit": model.output_unit, "provenance": model.provenance}
    elif isinstance(model, MPIModel):
        out = {"kind": model.kind, **{k: getattr(model, k).tolist() for k in _FIELDS[model.kind]},
               "scaling": _scaling_dict(model.scaling), "provenance": model.provenance}
    elif isinstance(model, PCPIModel):
        out = {"kind": "pcpi", "r": model.pi.r.tolist(), "w": model.pi.w.tolist(),
               "q": model.q.tolist(), "scaling": _scaling_dict(model.scaling),
               "provenance": model.pi.provenance}
    elif isinstance(model, Workspace):
        out = {"kind": "workspace", "coef_mm_per_bar_pow": model.coef.tolist(),
               "mu_min_bar": model.mu_min_bar, "mu_max_bar": model.mu_max_bar,
               "n_samples": model.n_samples, "provenance": model.provenance}
    elif isinstance(model, SBPSAModel):
        out = {"kind": "sbpsa", "workspace": model_to_dict(model.workspace),
               "hysteresis": model_to_dict(model.hysteresis), "provenance": model.provenance}
    else:
        raise ValueError(f"save_model: cannot save a {type(model).__name__}")
    return out


def save_model(model, path: str | Path) -> Path:
    """Write a model of any kind as strict JSON (``schema_version``, ``kind``, parameters,
    ``provenance``), atomically (:func:`softact.files.write_json`); returns the path."""
    return write_json(path, {"schema_version": MODEL_SCHEMA_VERSION, **model_to_dict(model)})


def _need(doc: dict, key: str, where: str):
    if key not in doc:
        raise DataError(f"{where}: missing field {key!r}")
    return doc[key]


def _scaling_of(doc: dict, where: str) -> Scaling:
    sc = _need(doc, "scaling", where)
    if not isinstance(sc, dict):
        raise DataError(f"{where}: scaling: expected a JSON object")
    scaling = Scaling(**{k: _need(sc, k, f"{where}: scaling") for k in _SCALING_KEYS})
    found = unusable([getattr(scaling, k) for k in _SCALING_KEYS])  # spans and outputs finite
    if found:
        raise DataError(f"{where}: scaling: {_SCALING_KEYS[found[0]]}: {found[1]}")
    return scaling


def model_from_dict(doc: dict, where: str = "model", *, nested: bool = False):
    """Build a model of any kind from its JSON object, validating every field (``nested``: a
    model inside another, without its own ``schema_version``)."""
    if not isinstance(doc, dict):
        raise DataError(f"{where}: expected a JSON object, got {type(doc).__name__}")
    if not nested:
        version = _need(doc, "schema_version", where)
        if version != MODEL_SCHEMA_VERSION:
            raise DataError(f"{where}: unknown schema_version {version!r} (this softact reads "
                            f"{MODEL_SCHEMA_VERSION})")
    kind = _need(doc, "kind", where)
    if not isinstance(kind, str) or kind not in _FIELDS:
        raise DataError(f"{where}: unknown model kind {kind!r}; expected one of {list(_FIELDS)}")
    params = {k: _need(doc, k, where) for k in _FIELDS[kind]}
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise DataError(f"{where}: provenance: expected a JSON object")
    if kind == "sbpsa":
        return SBPSAModel(model_from_dict(params["workspace"], f"{where}: workspace", nested=True),
                          model_from_dict(params["hysteresis"], f"{where}: hysteresis",
                                          nested=True), provenance)
    names = {k: doc.get(k, "") for k in ("input_name", "output_name", "input_unit", "output_unit")}
    bad = [k for k, v in names.items() if not isinstance(v, str)]
    if bad:
        raise DataError(f"{where}: {bad[0]}: expected a string")
    try:
        arrays = [np.asarray(v, dtype=np.float64).reshape(-1) for v in params.values()]
        values = np.concatenate(arrays)
        found = unusable(values)  # too large for the model's sums (predictions would overflow)
        if found:
            i, why = found
            sizes = np.cumsum([a.size for a in arrays])
            name = list(params)[int(np.searchsorted(sizes, i, side="right"))]
            raise DataError(f"{where}: {name}: {why}")
        if kind == "poly":
            return PolyModel(**params, provenance=provenance, **names)
        if kind == "workspace":
            return Workspace(np.asarray(params["coef_mm_per_bar_pow"], dtype=float),
                             params["mu_min_bar"], params["mu_max_bar"], params["n_samples"],
                             provenance)
        scaling = _scaling_of(doc, where)
        if kind == "pcpi":
            return PCPIModel(PIModel(r=params["r"], w=params["w"], scaling=scaling,
                                     provenance=provenance), params["q"])
        cls = PIModel if kind == "pi" else MPIModel
        return cls(**params, scaling=scaling, provenance=provenance)
    except DataError:
        raise
    except (TypeError, ValueError, OverflowError) as exc:
        raise DataError(f"{where}: {exc}") from None


def load_model(path: str | Path):
    """Read a model of any kind written by :func:`save_model`; a
    :class:`~softact.errors.DataError` names file and field."""
    return model_from_dict(read_json(path, "model file"), str(path))
