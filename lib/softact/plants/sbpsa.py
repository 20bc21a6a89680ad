"""Virtual spatial bending pneumatic soft actuator (SBPSA) of seed 001, and its log files.

One pressure input moves the tip in three dimensions. The twin chains, at ``dt_sim_s`` (1 kHz):

1. the proportional valve's own PI loop (seed 001 §3.1): opening ``v = kp e + I`` in ``[0, 1]``
   with conditional integration, chamber pressure ``dp/dt = (p_supply v - p) / tau``;
2. hysteresis to the effective pressure ``mu`` (Eq. 8-9): PI with a polynomial correction, plus
   a creep ``dc/dt = (kappa mu_h - c) / tau_c`` no rate-independent model describes;
3. the workspace map ``mu -> (x, y, z)``: a PCHIP through anchors (Eq. 2's polynomial is close);
4. second-order dynamics per axis, ``y'' + 2 zeta w y' + w^2 y = w^2 map(mu)`` (seed 001 §1),
   discretised exactly (zero-order hold).

Motion capture samples the tip at ``mocap_hz`` with noise, and the controller's command is held
between samples; positions are ``y = X - O`` of Eq. 1, in mm. The defaults put seed 001's
targets in the workspace: ``A_d = [35.6, 69.1, -80.5]`` mm at ``mu = 0.12`` bar, and the sine
(§3.3) and triangle (§3.4) ranges within the sweep's pressure range (Eq. 17).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from numba import njit
from scipy.interpolate import PchipInterpolator
from scipy.linalg import expm

from softact.hysteresis.operators import pcpi

__all__ = ["SBPSATwin", "TwinState", "TwinPlant", "TipLog", "drive", "measure", "initial_state",
           "read_tip_log", "write_tip_log", "TIP_LOG_COLUMNS"]

#: Columns of an SBPSA log file (motion-capture rate, one row per control sample).
TIP_LOG_COLUMNS = ("t_s", "p_cmd_bar", "p_meas_bar", "x_mm", "y_mm", "z_mm")


@dataclass(frozen=True)
class SBPSATwin:
    """Parameters of the virtual SBPSA (physical units in the names): the pressure behind the
    open valve, the chamber's time constant at a fixed opening and the gains of the valve's PI
    loop (opening per bar, per bar-second); the true PI hysteresis (thresholds ascending from 0,
    weights, polynomial correction ``Q(p) = q_1 p + q_2 p^2 + ...``); the creep's steady-state
    fraction ``kappa`` and time constant; the workspace anchors (ascending effective pressures,
    the tip position at each, monotone, held beyond the ends); natural frequency and damping of
    x, y and z; the motion-capture (and control) rate, its noise per axis and the valve
    reading's; the integration step (``1 / mocap_hz`` a whole number of them)."""

    p_supply_bar: float = 0.6
    valve_tau_s: float = 0.03
    valve_kp: float = 2.0
    valve_ki: float = 60.0
    hyst_r_bar: tuple = (0.0, 0.01, 0.02, 0.035, 0.05, 0.07, 0.09, 0.12)
    hyst_w: tuple = (0.45, 0.10, 0.08, 0.06, 0.05, 0.04, 0.03, 0.02)
    hyst_q: tuple = (0.08, 0.45)
    creep_gain: float = 0.03
    creep_tau_s: float = 3.0
    map_mu_bar: tuple = (0.0, 0.05, 0.12, 0.20, 0.28, 0.35, 0.42)
    map_x_mm: tuple = (24.0, 28.0, 35.6, 50.0, 67.0, 84.0, 95.0)
    map_y_mm: tuple = (34.0, 38.5, 69.1, 98.0, 126.0, 148.0, 162.0)
    map_z_mm: tuple = (-38.0, -44.0, -80.5, -93.0, -100.0, -104.0, -107.0)
    f_hz: tuple = (2.4, 1.9, 3.1)
    zeta: tuple = (0.35, 0.30, 0.25)
    mocap_hz: float = 100.0
    mocap_noise_mm: float = 0.15
    p_noise_bar: float = 0.0005
    dt_sim_s: float = 0.001

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            arr = np.asarray(value, dtype=float)
            if not np.isfinite(arr).all():
                raise ValueError(f"SBPSATwin.{f.name}: non-finite value in {value!r}")
            if isinstance(value, list):
                object.__setattr__(self, f.name, tuple(float(v) for v in value))
        for name in ("p_supply_bar", "valve_tau_s", "creep_tau_s", "mocap_hz", "dt_sim_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SBPSATwin.{name}: expected > 0, got {getattr(self, name)!r}")
        r = np.asarray(self.hyst_r_bar)
        if len(self.hyst_w) != r.size or r.size == 0:
            raise ValueError(f"SBPSATwin.hyst_w: {len(self.hyst_w)} weights for {r.size} "
                             "thresholds")
        if r[0] != 0.0 or (np.diff(r) <= 0).any():
            raise ValueError("SBPSATwin.hyst_r_bar: thresholds must start at 0 and increase")
        mu = np.asarray(self.map_mu_bar)
        if mu.size < 2 or (np.diff(mu) <= 0).any():
            raise ValueError("SBPSATwin.map_mu_bar: expected at least two increasing anchors")
        for axis in "xyz":
            pos = np.asarray(getattr(self, f"map_{axis}_mm"))
            if pos.size != mu.size:
                raise ValueError(f"SBPSATwin.map_{axis}_mm: {pos.size} anchors for "
                                 f"{mu.size} pressures")
            steps = np.diff(pos)
            if not ((steps > 0).all() or (steps < 0).all()):
                raise ValueError(f"SBPSATwin.map_{axis}_mm: the anchors must be strictly "
                                 "monotone")
        if len(self.f_hz) != 3 or len(self.zeta) != 3 or min(self.f_hz) <= 0:
            raise ValueError("SBPSATwin.f_hz, zeta: three positive frequencies and three "
                             "damping ratios")
        n_sub = 1.0 / (self.mocap_hz * self.dt_sim_s)
        if abs(n_sub - round(n_sub)) > 1e-9 or round(n_sub) < 1:
            raise ValueError(f"SBPSATwin: 1 / mocap_hz = {1 / self.mocap_hz} s is not a whole "
                             f"number of dt_sim_s = {self.dt_sim_s} s steps")

    @property
    def dt_s(self) -> float:
        """Control (motion-capture) sample time."""
        return 1.0 / self.mocap_hz

    @property
    def substeps(self) -> int:
        """Integration steps per control sample."""
        return int(round(1.0 / (self.mocap_hz * self.dt_sim_s)))

    def _pchip(self) -> PchipInterpolator:
        pos = np.column_stack([self.map_x_mm, self.map_y_mm, self.map_z_mm])
        return PchipInterpolator(np.asarray(self.map_mu_bar), pos, axis=0)

    def map_mm(self, mu_bar) -> np.ndarray:
        """Steady tip position (mm) at effective pressure ``mu_bar``; shape ``(..., 3)``.

        >>> SBPSATwin().map_mm([0.0, 0.42]).tolist()
        [[24.0, 34.0, -38.0], [95.0, 162.0, -107.0]]
        """
        mu = np.clip(np.asarray(mu_bar, dtype=float), self.map_mu_bar[0], self.map_mu_bar[-1])
        return self._pchip()(mu)

    def hysteresis(self, p_bar, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Rate-independent part of the effective pressure, ``PI[p] + Q(p)`` (no creep), and the
        final play states (:func:`softact.hysteresis.operators.pcpi`)."""
        return pcpi(p_bar, self.hyst_r_bar, self.hyst_w, self.hyst_q, state)

    def _kernel_args(self):
        h = self.dt_sim_s
        phi = np.empty((3, 2, 2))
        gam = np.empty((3, 2))
        for i, (f, z) in enumerate(zip(self.f_hz, self.zeta)):
            w = 2.0 * np.pi * f
            a = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
            big = np.zeros((3, 3))
            big[:2, :2], big[1, 2] = a * h, w * w * h
            e = expm(big)
            phi[i], gam[i] = e[:2, :2], e[:2, 2]
        pp = self._pchip()
        return (self.substeps, h, self.p_supply_bar, self.valve_tau_s, self.valve_kp,
                self.valve_ki, np.asarray(self.hyst_r_bar, float), np.asarray(self.hyst_w, float),
                np.asarray(self.hyst_q, float), self.creep_gain, self.creep_tau_s,
                np.ascontiguousarray(pp.x), np.ascontiguousarray(pp.c), phi, gam)


@dataclass(frozen=True, eq=False)
class TwinState:
    """Complete state of the twin between control samples: ``valve`` (inner-loop integrator,
    chamber pressure in bar), the true PI ``plays`` (bar), ``creep_bar`` and ``axes`` (3, 2):
    position (mm) and velocity (mm/s) of x, y and z."""

    valve: np.ndarray
    plays: np.ndarray
    creep_bar: float
    axes: np.ndarray

    @property
    def p_bar(self) -> float:
        """Chamber pressure."""
        return float(self.valve[1])

    @property
    def y_mm(self) -> np.ndarray:
        """True tip position."""
        return self.axes[:, 0].copy()


def initial_state(twin: SBPSATwin) -> TwinState:
    """At rest: no pressure, demagnetised hysteresis, tip at ``map(0)``.

    >>> initial_state(SBPSATwin()).y_mm.tolist()
    [24.0, 34.0, -38.0]
    """
    mu0 = float(twin.hysteresis(np.zeros(1))[0][0])
    axes = np.zeros((3, 2))
    axes[:, 0] = twin.map_mm(mu0)
    return TwinState(np.zeros(2), np.zeros(len(twin.hyst_r_bar)), 0.0, axes)


# ----------------------------------------------------------------------------- kernel
@njit(cache=True)
def _map_eval(mu, brk, coef, out):
    m = brk.shape[0] - 1
    if mu <= brk[0]:
        mu = brk[0]
    elif mu >= brk[m]:
        mu = brk[m]
    lo, hi = 0, m - 1
    while lo < hi:                      # last interval with brk[i] <= mu
        mid = (lo + hi + 1) // 2
        if brk[mid] <= mu:
            lo = mid
        else:
            hi = mid - 1
    d = mu - brk[lo]
    for a in range(3):
        out[a] = ((coef[0, lo, a] * d + coef[1, lo, a]) * d + coef[2, lo, a]) * d + coef[3, lo, a]


@njit(cache=True)
def _run(u, n_sub, h, p_s, tau_v, kp_v, ki_v, r, w, q, kappa, tau_c, brk, coef, phi, gam,
         valve, plays, creep, axes):
    n = u.shape[0]
    p_log = np.empty(n)
    y_log = np.empty((n, 3))
    mu_log = np.empty(n)
    a_v = np.exp(-h / tau_v)
    a_c = np.exp(-h / tau_c)
    integ, p = valve[0], valve[1]
    s = plays.copy()
    ax = axes.copy()
    target = np.empty(3)
    mu = 0.0
    for k in range(n):
        p_log[k] = p
        for a in range(3):
            y_log[k, a] = ax[a, 0]
        for _ in range(n_sub):
            # valve inner loop (positional PI, clamp anti-windup, opening in [0, 1])
            e = u[k] - p
            trial = integ + ki_v * e * h
            v = kp_v * e + trial
            opening = min(max(v, 0.0), 1.0)
            if opening == v or (v > 1.0 and e * ki_v < 0.0) or (v < 0.0 and e * ki_v > 0.0):
                integ = trial
            p_inf = p_s * opening
            p = p_inf + (p - p_inf) * a_v
            # hysteresis: PI plays plus polynomial correction, then creep
            z = 0.0
            for i in range(r.shape[0]):
                si = min(max(s[i], p - r[i]), p + r[i])
                s[i] = si
                z += w[i] * si
            qp = 0.0
            for j in range(q.shape[0] - 1, -1, -1):
                qp = (qp + q[j]) * p
            mu_h = z + qp
            creep = kappa * mu_h + (creep - kappa * mu_h) * a_c
            mu = mu_h + creep
            # workspace map and second-order dynamics per axis (exact ZOH)
            _map_eval(mu, brk, coef, target)
            for a in range(3):
                x0, x1 = ax[a, 0], ax[a, 1]
                ax[a, 0] = phi[a, 0, 0] * x0 + phi[a, 0, 1] * x1 + gam[a, 0] * target[a]
                ax[a, 1] = phi[a, 1, 0] * x0 + phi[a, 1, 1] * x1 + gam[a, 1] * target[a]
        mu_log[k] = mu
    out_valve = np.empty(2)
    out_valve[0], out_valve[1] = integ, p
    return p_log, y_log, mu_log, out_valve, s, creep, ax


# ----------------------------------------------------------------------------- simulation
@dataclass(frozen=True, eq=False)
class TipLog:
    """An SBPSA run at the control rate: row ``k`` is sampled at ``t_s[k]``, when the command
    ``p_cmd_bar[k]`` starts to be applied; ``p_meas_bar`` is the valve's reading, ``y_mm``
    (n, 3) the measured tip, ``y_true_mm`` the noise-free one (twin only), ``meta`` the
    provenance."""

    t_s: np.ndarray
    p_cmd_bar: np.ndarray
    p_meas_bar: np.ndarray
    y_mm: np.ndarray
    y_true_mm: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = np.asarray(self.t_s).shape[0]
        for name in ("p_cmd_bar", "p_meas_bar"):
            if np.asarray(getattr(self, name)).shape != (n,):
                raise ValueError(f"TipLog.{name}: expected shape ({n},), got "
                                 f"{np.asarray(getattr(self, name)).shape}")
        if np.asarray(self.y_mm).shape != (n, 3):
            raise ValueError(f"TipLog.y_mm: expected shape ({n}, 3), got "
                             f"{np.asarray(self.y_mm).shape}")

    def __len__(self) -> int:
        return int(np.asarray(self.t_s).shape[0])


def _rng(rng) -> np.random.Generator | None:
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


def measure(twin: SBPSATwin, state: TwinState, rng=None) -> tuple[float, np.ndarray]:
    """What the valve and the motion capture report in ``state``: ``(p_meas_bar, y_mm)``, with
    noise from ``rng`` (a Generator or a seed; ``None``: true values).

    >>> twin = SBPSATwin()
    >>> p, y = measure(twin, initial_state(twin))
    >>> p, y.tolist()
    (0.0, [24.0, 34.0, -38.0])
    """
    rng = _rng(rng)
    p, y = state.p_bar, state.y_mm
    if rng is not None:
        p = p + twin.p_noise_bar * float(rng.standard_normal())
        y = y + twin.mocap_noise_mm * rng.standard_normal(3)
    return float(p), y


def drive(twin: SBPSATwin, p_cmd_bar, state: TwinState | None = None, rng=None,
             t0: float = 0.0) -> tuple[TipLog, TwinState]:
    """Drive the twin with pressure commands, each held for one control sample.

    Starts from ``state`` (default :func:`initial_state`), noise from ``rng`` as in
    :func:`measure`. Returns the :class:`TipLog` (row ``k``: the state at ``t0 + k dt`` and the
    command applied from then on) and the state after the last command.

    >>> twin = SBPSATwin()
    >>> log, state = drive(twin, np.full(200, 0.12), rng=3)
    >>> log.t_s[-1], round(state.p_bar, 4), bool(np.all(np.abs(log.y_mm - log.y_true_mm) < 1))
    (np.float64(1.99), 0.12, True)
    """
    u = np.ascontiguousarray(np.asarray(p_cmd_bar, dtype=np.float64).reshape(-1))
    bad = np.flatnonzero(~np.isfinite(u))
    if bad.size:
        raise ValueError(f"p_cmd_bar: non-finite command {float(u[bad[0]])!r} at index {bad[0]}")
    state = initial_state(twin) if state is None else state
    p_log, y_log, mu_log, valve, plays, creep, axes = _run(
        u, *twin._kernel_args(), state.valve, state.plays, float(state.creep_bar), state.axes)
    rng = _rng(rng)
    p_meas, y_meas = p_log.copy(), y_log.copy()
    if rng is not None:
        noise = rng.standard_normal((u.size, 4))
        p_meas += twin.p_noise_bar * noise[:, 0]
        y_meas += twin.mocap_noise_mm * noise[:, 1:]
    t = t0 + np.arange(u.size) * twin.dt_s
    log = TipLog(t, u, p_meas, y_meas, y_log, {"source": "SBPSATwin"})
    return log, TwinState(valve, plays, float(creep), axes)


class TwinPlant:
    """The twin as a plant in a control loop: :meth:`measure` reads the sensors (noise from
    ``rng`` as in :func:`measure`), :meth:`apply` holds a command for one control sample; all a
    loop needs from a real rig.

    >>> plant = TwinPlant(SBPSATwin(), rng=0)
    >>> for _ in range(200):
    ...     p, y = plant.measure()
    ...     plant.apply(0.12)
    >>> round(plant.state.p_bar, 3), round(plant.t_s, 2)
    (0.12, 2.0)
    """

    def __init__(self, twin: SBPSATwin, state: TwinState | None = None, rng=None) -> None:
        self.twin = twin
        self.state = initial_state(twin) if state is None else state
        self.rng = _rng(rng)
        self.t_s = 0.0
        self._args = twin._kernel_args()
        self._u = np.zeros(1)

    def measure(self) -> tuple[float, np.ndarray]:
        """``(p_meas_bar, y_mm)`` at the current time."""
        return measure(self.twin, self.state, self.rng)

    def apply(self, p_cmd_bar: float) -> None:
        """Hold the command for one control sample (``twin.dt_s``)."""
        if not np.isfinite(p_cmd_bar):
            raise ValueError(f"p_cmd_bar: non-finite command {p_cmd_bar!r} at t = {self.t_s} s")
        self._u[0] = p_cmd_bar
        st = self.state
        _, _, _, valve, plays, creep, axes = _run(self._u, *self._args, st.valve, st.plays,
                                                  float(st.creep_bar), st.axes)
        self.state = TwinState(valve, plays, float(creep), axes)
        self.t_s += self.twin.dt_s


# ----------------------------------------------------------------------------- log files
def write_tip_log(log: TipLog, path: str | Path) -> Path:
    """Write ``log`` as CSV with the columns :data:`TIP_LOG_COLUMNS` (true positions are dropped).

    >>> import tempfile
    >>> log, _ = drive(SBPSATwin(), np.linspace(0.0, 0.2, 5))
    >>> back = read_tip_log(write_tip_log(log, Path(tempfile.mkdtemp()) / "run.csv"))
    >>> back.p_cmd_bar.tolist(), back.y_mm.shape
    ([0.0, 0.05, 0.1, 0.15, 0.2], (5, 3))
    """
    path = Path(path)
    data = np.column_stack([log.t_s, log.p_cmd_bar, log.p_meas_bar, log.y_mm])
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(TIP_LOG_COLUMNS)
        for row in data:
            writer.writerow([f"{v:.6g}" if i else f"{v:.4f}" for i, v in enumerate(row)])
    return path


def read_tip_log(path: str | Path) -> TipLog:
    """Read an SBPSA log (CSV with :data:`TIP_LOG_COLUMNS`, any column order, extra columns ignored).

    Raises
    ------
    ValueError
        Naming the file, the row (1-based, header = row 1) and the column of a missing column,
        a value that is not a finite number, or a time stamp that does not increase.
    """
    path = Path(path)
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty file, expected a header {','.join(TIP_LOG_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in TIP_LOG_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: row 1: missing column(s) {missing}; found {header}")
    idx = [header.index(c) for c in TIP_LOG_COLUMNS]
    data = np.empty((len(rows) - 1, len(TIP_LOG_COLUMNS)))
    for k, row in enumerate(rows[1:], start=2):
        for j, (col, i) in enumerate(zip(TIP_LOG_COLUMNS, idx)):
            try:
                value = float(row[i])
            except (IndexError, ValueError):
                raise ValueError(f"{path}: row {k}, column {col!r}: not a number "
                                 f"({row[i] if i < len(row) else 'missing'!r})") from None
            if not np.isfinite(value):
                raise ValueError(f"{path}: row {k}, column {col!r}: non-finite value {value!r}")
            data[k - 2, j] = value
    if data.shape[0] == 0:
        raise ValueError(f"{path}: no data rows")
    back = np.flatnonzero(np.diff(data[:, 0]) <= 0)
    if back.size:
        raise ValueError(f"{path}: row {back[0] + 3}, column 't_s': time does not increase "
                         f"({data[back[0], 0]} then {data[back[0] + 1, 0]})")
    return TipLog(data[:, 0], data[:, 1], data[:, 2], data[:, 3:6], None, {"source": str(path)})
