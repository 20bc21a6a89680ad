"""Model dataclasses (polynomial, PI, MPI) and their versioned JSON files.

Hysteresis models work in normalised units (seed 000 Eq. 2); each carries the min-max
:class:`Scaling` that maps physical input and output (bar, mm, ...) to and from [0, 1].

Examples
--------
>>> import tempfile, pathlib
>>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], d=[0.0], v=[0.1],
...              scaling=Scaling(0.0, 0.2, 3.3, 25.7))
>>> path = pathlib.Path(tempfile.mkdtemp()) / "model.json"
>>> save_model(m, path)
>>> load_model(path) == m
True
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from softact import operators as ops
from softact.errors import DataError
from softact.files import read_json, unusable, write_json

__all__ = ["Scaling", "PolyModel", "PIModel", "MPIModel", "save_model", "load_model",
           "SCHEMA_VERSION"]

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Scaling:
    """Min-max normalisation of input ``x`` and output ``y`` (seed 000 Eq. 2).

    Examples
    --------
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
    def from_data(cls, x, y) -> "Scaling":
        """The ranges of measured input and output arrays."""
        x, y = np.asarray(x, float), np.asarray(y, float)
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

    Examples
    --------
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

    With no dead-zone operators (``d`` and ``v`` empty) it is a plain PI model.

    Attributes
    ----------
    r, w : ndarray
        Play thresholds (ascending, >= 0) and weights.
    d, v : ndarray
        Dead-zone thresholds (ascending) and weights.
    scaling : Scaling
        Physical input and output ranges.
    provenance : dict
        Where the model came from (paper table, data file hash, fit configuration).

    Examples
    --------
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

    def invert(self, y_target, state=None, eps: float = 0.05, max_iter: int = 64,
               method: str = "exact", x_prev=None, count_roots: bool = False
               ) -> ops.InverseResult:
        """Stateful inverse in physical units: the input sequence that drives the model along
        ``y_target`` from ``state``.

        ``method="exact"`` (:func:`softact.operators.mpi_inverse_exact`) finds every root of each
        target exactly and keeps the commands continuous (the root nearest the previous command
        on the branch the target travels); ``x_prev`` is that previous command (physical;
        default implied by ``state``) and ``count_roots`` also counts every root.
        ``method="bisection"`` is seed 000's stateful bisection (Eq. 6-8,
        :func:`softact.operators.mpi_inverse`) with tolerance ``eps`` in output units (seed 000:
        0.05 mm, converted with the output range) and at most ``max_iter`` iterations. Both
        search the model's input range; the returned ``x`` and ``y`` are physical.

        Examples
        --------
        >>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], scaling=Scaling(0.0, 0.2, 0.0, 10.0))
        >>> res = m.invert([5.0, 2.0])
        >>> h, _ = m.predict(res.x)
        >>> bool(np.all(np.abs(h - [5.0, 2.0]) < 1e-9)), bool(res.reachable.all())
        (True, True)
        >>> res = m.invert([5.0, 2.0], method="bisection")
        >>> h, _ = m.predict(res.x)
        >>> bool(np.all(np.abs(h - [5.0, 2.0]) < 0.05)), bool(res.converged.all())
        (True, True)
        """
        sc = self.scaling
        target_n = sc.y_to_n(y_target)
        if method == "exact":
            res = ops.mpi_inverse_exact(target_n, self.r, self.w, self.d, self.v, state,
                                        None if x_prev is None else float(sc.x_to_n(x_prev)),
                                        count_roots=count_roots)
        elif method == "bisection":
            res = ops.mpi_inverse(target_n, self.r, self.w, self.d, self.v, state,
                                  eps=eps / sc.y_span, max_iter=max_iter)
        else:
            raise ValueError(f"method: expected 'exact' or 'bisection', got {method!r}")
        return dataclasses.replace(res, x=sc.x_from_n(res.x), y=sc.y_from_n(res.y))

    def roots(self, y_target: float, state=None, x_prev=None) -> np.ndarray:
        """Every input (physical) whose output is ``y_target`` from ``state``, ascending
        (:func:`softact.operators.mpi_roots`).

        >>> m = MPIModel(r=[0.0, 0.5], w=[1.0, 0.5], scaling=Scaling(0.0, 0.2, 0.0, 10.0))
        >>> m.roots(5.0).round(6).tolist()
        [0.1]
        """
        sc = self.scaling
        x = ops.mpi_roots(float(sc.y_to_n(y_target)), self.r, self.w, self.d, self.v, state,
                          None if x_prev is None else float(sc.x_to_n(x_prev)))
        return sc.x_from_n(x)

    def invertibility(self, eps: float = 0.05, **kwargs: Any) -> ops.InvertibilityReport:
        """:func:`softact.operators.invertibility` with the bisection's tolerance ``eps`` in output
        units; the report carries the scaling, so its summary can print physical values."""
        sc = self.scaling
        return ops.invertibility(self.r, self.w, self.d, self.v, tol=eps / sc.y_span,
                                 scaling=(sc.x_min, sc.x_max, sc.y_min, sc.y_max), **kwargs)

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


_FIELDS = {"poly": ["coef"], "pi": ["r", "w"], "mpi": ["r", "w", "d", "v"]}


def _to_dict(model) -> dict:
    if isinstance(model, PolyModel):
        out = {"kind": "poly", "coef": model.coef.tolist(), "input_name": model.input_name,
               "output_name": model.output_name, "input_unit": model.input_unit,
               "output_unit": model.output_unit}
    elif isinstance(model, MPIModel):
        out = {"kind": model.kind, **{k: getattr(model, k).tolist() for k in _FIELDS[model.kind]},
               "scaling": {k: getattr(model.scaling, k) for k in ("x_min", "x_max", "y_min",
                                                                 "y_max")}}
    else:
        raise ValueError(f"save_model: cannot save a {type(model).__name__}")
    return {"schema_version": SCHEMA_VERSION, **out, "provenance": model.provenance}


def save_model(model, path: str | Path) -> None:
    """Write a model as strict JSON (``schema_version``, ``kind``, parameters, ``provenance``),
    atomically (:func:`softact.files.write_json`)."""
    write_json(path, _to_dict(model))


def _need(doc: dict, key: str, where: str):
    if key not in doc:
        raise DataError(f"{where}: missing field {key!r}")
    return doc[key]


def from_dict(doc: dict, where: str = "model") -> PolyModel | PIModel | MPIModel:
    """Build a model from its JSON dictionary, validating every field."""
    if not isinstance(doc, dict):
        raise DataError(f"{where}: expected a JSON object, got {type(doc).__name__}")
    version = _need(doc, "schema_version", where)
    if version != SCHEMA_VERSION:
        raise DataError(f"{where}: unknown schema_version {version!r} (this softact reads "
                         f"{SCHEMA_VERSION})")
    kind = _need(doc, "kind", where)
    if not isinstance(kind, str) or kind not in _FIELDS:
        raise DataError(f"{where}: unknown model kind {kind!r}; expected one of {list(_FIELDS)}")
    params = {k: _need(doc, k, where) for k in _FIELDS[kind]}
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise DataError(f"{where}: provenance: expected a JSON object")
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
        sc = _need(doc, "scaling", where)
        if not isinstance(sc, dict):
            raise DataError(f"{where}: scaling: expected a JSON object")
        scaling = Scaling(**{k: _need(sc, k, f"{where}: scaling") for k in
                             ("x_min", "x_max", "y_min", "y_max")})
        keys = ("x_min", "x_max", "y_min", "y_max")
        found = unusable([getattr(scaling, k) for k in keys])  # spans and outputs stay finite
        if found:
            raise DataError(f"{where}: scaling: {keys[found[0]]}: {found[1]}")
        cls = PIModel if kind == "pi" else MPIModel
        return cls(**params, scaling=scaling, provenance=provenance)
    except DataError:
        raise
    except (TypeError, ValueError, OverflowError) as exc:
        raise DataError(f"{where}: {exc}") from None


def load_model(path: str | Path) -> PolyModel | PIModel | MPIModel:
    """Read a model written by :func:`save_model`.

    Raises :class:`~softact.errors.DataError` (a ``ValueError``) naming file and field, and
    :class:`~softact.errors.MissingFileError` for a missing file.
    """
    return from_dict(read_json(path, "model file"), str(path))
