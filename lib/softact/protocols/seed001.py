"""Seed 001 (spatial bending actuator): target, cases, controllers and experiments (§3.2-3.4).

The loop of Fig. 2 runs at the motion-capture rate: the Eq. 13 errors from the
:class:`~softact.control.compensator.Compensator`, a pressure command from one of
:data:`SEED001_CONTROLLERS`, the valve's own loop; point to point to ``A_d`` (§3.2), and on one
axis the sine (§3.3) and triangle (§3.4) cases. For the reproduction rows: Eq. 12 as printed,
Eq. 7's inverse, and notebook 08's saved runs.

>>> triangle([0.0, 2.5, 5.0, 7.5, 10.0], s=55.0, a=10.0, T=10.0).tolist()   # Eq. 18
[55.0, 60.0, 65.0, 60.0, 55.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from tqdm import tqdm

from softact import metrics, paper
from softact.control.adaptive_fuzzy import AdaptiveFuzzyPID, rules_from_table
from softact.control.compensator import Compensator
from softact.control.pid import PID
from softact.control.smc import SlidingMode
from softact.hysteresis.inverses import pi_inverse_params
from softact.hysteresis.models import SBPSAModel
from softact.hysteresis.operators import pi
from softact.plants.sbpsa import SBPSATwin, TipLog, TwinPlant
from softact.protocols.trials import sampled_loop

__all__ = ["A_D_MM", "seed001_rules", "SEED001_CONTROLLERS", "ControllerSettings", "seed001_controller",
           "Run", "run_loop", "Case", "SINE_CASES", "TRIANGLE_CASES", "triangle", "point_to_point",
           "track", "PointMetrics", "point_metrics", "TrackingMetrics", "tracking_metrics",
           "eq12_printed", "eq12_jumps", "pi_inverse", "p2p", "gains", "literal_eq13", "tracking",
           "excitation"]

#: Seed 001 §3.2: the target point of the accurate control experiment (mm).
A_D_MM = np.array([35.6, 69.1, -80.5])

def seed001_rules() -> dict[str, tuple[tuple[str, ...], ...]]:
    """Seed 001 Table 1 as the adaptive fuzzy PID's rule tables.

    >>> seed001_rules()["dkp"][1]       # e = EZ: K_p is lowered whatever the error rate does
    ('N', 'N', 'N')
    """
    return rules_from_table(paper.table("seed001_table1"), "seed001_table1")


#: The controllers of seed 001 Fig. 5-8, in the paper's legend order.
SEED001_CONTROLLERS = ("proposed", "open-loop", "smc", "pid")


@dataclass(frozen=True)
class ControllerSettings:
    """Parameters of the four controllers (the compensated error in bar): basic gains ``K_0`` (bar/bar,
    1/s, s; also the fixed PID's), gain changes at full fuzzy output, error and rate normalised to 1,
    filters (s), the SMC's slope (1/s), rate and boundary layer (bar/s), the largest command (bar)."""

    k0: tuple = (0.25, 3.0, 0.02)
    dk_max: tuple = (0.15, 3.0, 0.01)
    e_scale_bar: float = 0.03
    de_scale_bar_s: float = 0.3
    de_tau_s: float = 0.03
    d_tau_s: float = 0.02
    inference: str = "mamdani"
    smc_lam: float = 12.0
    smc_eta: float = 0.3
    smc_phi: float = 1.2
    u_max_bar: float = 0.4

    def with_(self, **changes) -> "ControllerSettings":
        """A copy with some fields changed (lists become tuples)."""
        return replace(self, **{k: tuple(v) if isinstance(v, list) else v
                                for k, v in changes.items()})


def seed001_controller(name: str, settings: ControllerSettings, dt: float):
    """The controller called ``name`` (one of :data:`SEED001_CONTROLLERS`); ``None`` for open loop."""
    s = settings
    if name == "proposed":
        return AdaptiveFuzzyPID(*s.k0, rules=seed001_rules(), e_scale=s.e_scale_bar,
                                de_scale=s.de_scale_bar_s, dk_max=s.dk_max, inference=s.inference,
                                de_tau=s.de_tau_s,
                                dt=dt, u_min=0.0, u_max=s.u_max_bar, derivative_on="measurement",
                                d_tau=s.d_tau_s)
    if name == "pid":
        return PID(*s.k0, dt=dt, u_min=0.0, u_max=s.u_max_bar, derivative_on="measurement",
                   d_tau=s.d_tau_s)
    if name == "smc":
        return SlidingMode(s.smc_lam, s.smc_eta, s.smc_phi, dt=dt, u_min=0.0, u_max=s.u_max_bar,
                           de_tau=s.de_tau_s)
    if name == "open-loop":
        return None
    raise ValueError(f"unknown controller {name!r}; expected one of {SEED001_CONTROLLERS}")


@dataclass(frozen=True, eq=False)
class Run:
    """One run at the control rate: reference (zeros on the axes ``F`` ignores), measured and (twin)
    true tip positions (mm, (n, 3)), pressures, the Eq. 13 errors, the PID gains in use (NaN
    without), whether the Eq. 10 inverses converged."""

    controller: str
    t_s: np.ndarray
    target_mm: np.ndarray
    y_mm: np.ndarray
    y_true_mm: np.ndarray
    p_cmd_bar: np.ndarray
    p_meas_bar: np.ndarray
    e_p_bar: np.ndarray
    e_h_bar: np.ndarray
    gains: np.ndarray
    converged: np.ndarray
    F: np.ndarray
    meta: dict = field(default_factory=dict)

    def to_log(self) -> TipLog:
        """The run as an SBPSA log (for :func:`~softact.plants.sbpsa.write_tip_log`)."""
        return TipLog(self.t_s, self.p_cmd_bar, self.p_meas_bar, self.y_mm, self.y_true_mm,
                   {"controller": self.controller, **self.meta})


def _reference(reference, t: np.ndarray) -> np.ndarray:
    if callable(reference):
        ref = np.asarray(reference(t), dtype=float)
    else:
        ref = np.broadcast_to(np.asarray(reference, dtype=float), (t.size, 3))
    if ref.shape != (t.size, 3):
        raise ValueError(f"reference: expected shape ({t.size}, 3), got {ref.shape}")
    if not np.isfinite(ref).all():
        raise ValueError("reference: non-finite target")
    return np.ascontiguousarray(ref)


def run_loop(plant, model: SBPSAModel, controller: str, reference, *, F=None,
             duration_s: float, dt_s: float,
             settings: ControllerSettings = ControllerSettings(),
             compensation: str = "operating-point", progress: bool = False) -> Run:
    """Run seed 001's control loop (Fig. 2) for ``duration_s`` every ``dt_s``.

    ``plant`` has ``measure() -> (p_meas_bar, y_mm)`` and ``apply(p_cmd_bar)`` (a
    :class:`~softact.plants.sbpsa.TwinPlant` also gives the true position); ``reference`` is a fixed
    target (3,) or ``t_s -> (n, 3)``; ``F`` the Eq. 3 weight matrix (default identity);
    ``compensation`` the reading of Eq. 13 (``"operating-point"`` or ``"literal"``).
    """
    if not (duration_s > 0 and dt_s > 0):
        raise ValueError(f"duration_s and dt_s must be > 0, got {duration_s!r}, {dt_s!r}")
    n = int(round(duration_s / dt_s))
    t = np.arange(n) * dt_s
    ref = _reference(reference, t)
    ctrl = seed001_controller(controller, settings, dt_s)
    comp = Compensator(model, F, tol=1e-7, max_iter=100, mode=compensation)
    y, y_true = np.empty((n, 3)), np.full((n, 3), np.nan)
    u, p, e_p, e_h = np.empty(n), np.empty(n), np.zeros(n), np.zeros(n)
    gains, ok = np.full((n, 3), np.nan), np.empty(n, dtype=bool)
    # Y^{-1}(y_d) for the whole reference in one search (a fixed target: one query)
    mu_d = comp.search(ref).mu_bar if callable(reference) else np.repeat(
        comp.search(ref[0]).mu_bar, n)
    has_truth = hasattr(plant, "state")

    def decide(k: int, measured) -> float:
        p[k], y[k] = measured
        if has_truth:
            y_true[k] = plant.state.y_mm
        if ctrl is None:
            u[k], ok[k] = comp.feedforward(ref[k], p[k], mu_d[k])
            u[k] = min(max(u[k], 0.0), settings.u_max_bar)
        else:
            c = comp.update(ref[k], y[k], p[k], mu_d[k])
            e_p[k], e_h[k], ok[k] = c.e_p_bar, c.e_h_bar, c.converged
            u[k] = ctrl.command(c.p_d_bar, c.p_hat_bar, dt_s)
            if hasattr(ctrl, "gains"):
                g = ctrl.gains
                gains[k] = (g.kp, g.ki, g.kd)
        return u[k]

    sampled_loop(plant, decide, n, progress=progress, desc=controller)
    return Run(controller, t, ref, y, y_true, u, p, e_p, e_h, gains, ok, comp.F,
               {"duration_s": float(duration_s), "dt_s": float(dt_s), "compensation": compensation})


def point_to_point(twin: SBPSATwin, model: SBPSAModel, target=A_D_MM, *, duration_s: float = 8.0,
                   seed: int = 0, controllers=SEED001_CONTROLLERS,
                   settings: ControllerSettings = ControllerSettings(),
                   progress: bool = False) -> dict[str, Run]:
    """Seed 001 §3.2: every controller from rest to ``target`` with ``F = I`` (same noise seed)."""
    runs = {}
    for name in tqdm(controllers, disable=not progress, desc="point-to-point"):
        plant = TwinPlant(twin, rng=np.random.default_rng(seed))
        runs[name] = run_loop(plant, model, name, target, duration_s=duration_s,
                              dt_s=twin.dt_s, settings=settings)
        runs[name].meta.update({"experiment": "point-to-point", "seed": int(seed)})
    return runs


def triangle(t, s: float, a: float, T: float) -> np.ndarray:
    """Seed 001 Eq. 18: triangle wave from ``s`` up to ``s + 2a`` and back in each period ``T``."""
    if not (T > 0 and math.isfinite(T)):
        raise ValueError(f"T: expected a positive period, got {T!r}")
    tau = np.mod(np.asarray(t, dtype=float), T)
    return np.where(tau < T / 2, s + 2 * a / T * tau, s + 2 * a - 2 * a / T * tau)


@dataclass(frozen=True)
class Case:
    """A tracking case of §3.3-3.4: ``"sine"`` (params: amplitude, angular rate, phase, offset) or
    ``"triangle"`` (``s, a, T``) on ``axis`` (0 = x)."""

    name: str
    experiment: str
    axis: int
    params: tuple
    figure: str

    @property
    def F(self) -> np.ndarray:
        """``diag`` with 1 on the tracked axis."""
        return np.diag(np.eye(3)[self.axis])

    def reference(self, t_s) -> np.ndarray:
        """The printed ``u(t)``: shape (n, 3), zeros on the other axes."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros((t.size, 3))
        if self.experiment == "sine":
            amp, rate, phase, offset = self.params
            out[:, self.axis] = amp * np.sin(rate * t + phase) + offset
        else:
            out[:, self.axis] = triangle(t, *self.params)
        return out


#: §3.3 Cases 1-3: ``amplitude sin(rate t + phase) + offset`` on x, y and z (mm).
SINE_CASES = (Case("sine 1", "sine", 0, (8.8, np.pi / 5, 2.0, 39.0), "Fig. 9"),
              Case("sine 2", "sine", 1, (15.0, np.pi / 5, -4.0, 58.0), "Fig. 10"),
              Case("sine 3", "sine", 2, (7.1, np.pi / 5, 3.0, -66.0), "Fig. 11"))

#: §3.4 Cases 1-3: ``Lambda(t; s, a, T)`` on x, y and z (mm).
TRIANGLE_CASES = (Case("triangle 1", "triangle", 0, (55.0, 10.0, 10.0), "Fig. 12"),
                  Case("triangle 2", "triangle", 1, (122.0, 8.0, 10.0), "Fig. 13"),
                  Case("triangle 3", "triangle", 2, (-75.0, 13.0, 10.0), "Fig. 14"))


def track(twin: SBPSATwin, model: SBPSAModel, case: Case, controller: str = "proposed", *,
          duration_s: float = 20.0, seed: int = 0,
          settings: ControllerSettings = ControllerSettings(), progress: bool = False) -> Run:
    """Track one §3.3-3.4 case from rest on its axis (``F = case.F``)."""
    plant = TwinPlant(twin, rng=np.random.default_rng(seed))
    out = run_loop(plant, model, controller, case.reference, F=case.F, duration_s=duration_s,
                   dt_s=twin.dt_s, settings=settings, progress=progress)
    out.meta.update({"experiment": case.name, "seed": int(seed)})
    return out


# ----------------------------------------------------------------------------- metrics
@dataclass(frozen=True)
class PointMetrics:
    """Point-to-point metrics (measured positions): ``rise_s`` when the distance first falls below
    10 % of the initial one, ``reach_s`` when every axis is first within ``band_mm``, per axis
    settling time, overshoot and ``|mean - target|`` over the last ``window_s``; NaN for never."""

    rise_s: float
    reach_s: float
    settle_s: np.ndarray
    steady_error_mm: np.ndarray
    overshoot_pct: np.ndarray
    band_mm: float
    window_s: float

    @property
    def settle_all_s(self) -> float:
        """Time after which all three axes stay in the band (NaN if one never settles)."""
        return float(np.max(self.settle_s))


def point_metrics(run: Run, band_mm: float = 1.5, window_s: float = 2.0) -> PointMetrics:
    """Rise, reach and settling times, steady error and overshoot of a point-to-point run."""
    target = run.target_mm[-1]
    err = run.y_mm - target
    inside = (np.abs(err) <= band_mm).all(axis=1)
    reach = float(run.t_s[np.argmax(inside)]) if inside.any() else math.nan
    dist = np.linalg.norm(err, axis=1)
    close = dist <= 0.1 * dist[0]
    rise = float(run.t_s[np.argmax(close)]) if close.any() else math.nan
    settle, over = np.empty(3), np.empty(3)
    for a in range(3):
        y0 = float(run.y_mm[0, a])
        amp = abs(target[a] - y0)
        if amp <= band_mm:
            out = np.flatnonzero(np.abs(err[:, a]) > band_mm)
            settle[a] = 0.0 if out.size == 0 else (math.nan if out[-1] == err.shape[0] - 1
                                                   else float(run.t_s[out[-1] + 1]))
            over[a] = 0.0
            continue
        m = metrics.step_metrics(run.t_s, run.y_mm[:, a], float(target[a]), y0=y0,
                                 settle_band=band_mm / amp)
        settle[a], over[a] = m.settling_time_s, m.overshoot_pct
    tail = run.t_s >= run.t_s[-1] - window_s
    steady = np.abs(run.y_mm[tail].mean(axis=0) - target)
    return PointMetrics(rise, reach, settle, steady, over, float(band_mm), float(window_s))


@dataclass(frozen=True)
class TrackingMetrics:
    """Largest and RMS error on the tracked axis for ``t >= after_s``."""

    max_error_mm: float
    rms_error_mm: float
    after_s: float


def tracking_metrics(run: Run, case: Case, after_s: float = 3.0) -> TrackingMetrics:
    """Largest and RMS error on ``case.axis`` for ``t >= after_s``."""
    sel = run.t_s >= after_s
    if not sel.any():
        raise ValueError(f"after_s = {after_s} s: the run ends at {run.t_s[-1]} s")
    e = run.y_mm[sel, case.axis] - run.target_mm[sel, case.axis]
    return TrackingMetrics(float(np.abs(e).max()), float(np.sqrt(np.mean(e ** 2))),
                           float(after_s))


# ----------------------------------------------------------------------------- the paper's formulas
def eq12_printed(t_s, b_bar, T_s) -> np.ndarray:
    """Seed 001 Eq. 12 as printed: ``b_k sin(pi (t - ...) / T_k)`` with the absolute time in
    every period (the workbook's excitation uses the time within it).

    >>> eq12_printed([0.0, 4.0, 4.0001], (0.3, 0.18, 0.24), (4.0, 3.0, 5.0)).round(3).tolist()
    [0.0, 0.0, 0.0]
    """
    t = np.asarray(t_s, dtype=float)
    b, T = np.asarray(b_bar, dtype=float), np.asarray(T_s, dtype=float)
    edges = np.concatenate([[0.0], np.cumsum(T)])
    tau = np.mod(t, T.sum())
    seg = np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, 2)
    shift = np.concatenate([[0.0], np.cumsum(T)[:2]])[seg]       # T_1, T_1 + T_2 as printed
    return b[seg] * np.sin(np.pi * (t - shift) / T[seg])


def eq12_jumps(b_bar, T_s, periods: int = 3, dt_s: float = 1e-4) -> tuple[float, float]:
    """Largest jump between samples and lowest value of :func:`eq12_printed` over ``periods``.

    >>> jump, low = eq12_jumps((0.3, 0.18, 0.24), (8.0, 4.0, 4.0))   # T1:T2:T3 = 2:1:1
    >>> bool(jump < 1e-3), bool(low > -1e-9)
    (True, True)
    """
    T = np.asarray(T_s, dtype=float)
    t = np.arange(0.0, periods * T.sum(), dt_s)
    p = eq12_printed(t, b_bar, T)
    return float(np.abs(np.diff(p)).max()), float(p.min())


def pi_inverse() -> dict:
    """The twin's PI hysteresis inverted with Eq. 7's weights summed from j = 1 (Kuhnen): the
    largest error of H(H^-1(z)) = z, the number of weights and their sum.

    >>> r = pi_inverse()
    >>> r["error"] < 1e-12, r["weights"]
    (True, 8)
    """
    tw = SBPSATwin()
    r = np.asarray(tw.hyst_r_bar) / max(tw.hyst_r_bar)
    w = np.asarray(tw.hyst_w)
    r_k, w_k, _ = pi_inverse_params(r, w)
    z, _ = pi(np.linspace(0.0, 1.0, 401), r, w)
    back = pi(pi(z, r_k, w_k)[0], r, w)[0]
    return {"error": float(np.abs(back - z).max()), "weights": int(w.size),
            "cumulative": float(w.sum())}


# ----------------------------------------------------------------------------- notebook 08's runs
def _nan(v):
    """JSON's null (a saved NaN) back to NaN, in lists too."""
    if isinstance(v, list):
        return [math.nan if x is None else x for x in v]
    return math.nan if v is None else v


def _errors(v) -> str:
    return "[" + ", ".join("n/a" if not math.isfinite(x) else f"{x:.2f}" for x in v) + "]"


def _twin(results) -> dict:
    """What every twin row's text names: the twin's parameters and the controllers' settings."""
    t, settings = results.get("twin", {}), results.get("settings", {})
    return {"valve_tau_s": t.get("valve_tau_s", "n/a"), "plays": len(t.get("hyst_r_bar", [])),
            "creep_gain": t.get("creep_gain", math.nan), "f_hz": t.get("f_hz"),
            "zeta": t.get("zeta"), "mocap_hz": t.get("mocap_hz", "n/a"),
            "mocap_noise_mm": t.get("mocap_noise_mm", "n/a"), "settings": settings,
            "k0": settings.get("k0"), "window_s": results.get("window_s", 2)}


def _metrics(m: dict) -> dict:
    """One controller's point-to-point metrics, JSON nulls as NaN, with its worst steady axis."""
    m = {k: _nan(v) for k, v in m.items()}
    return m | {"worst": max(m["steady_error_mm"]), "errors": _errors(m["steady_error_mm"])}


def p2p(name: str, results=None) -> dict | None:
    """Controller ``name``'s point-to-point run in notebook 08's results, the proposed
    controller's, the best fixed PID's (basic gains or ``pid_grid``) and the fastest rise.

    >>> from softact.results import Results
    >>> one = {"rise_s": 0.5, "reach_s": 0.6, "settle_all_s": 0.9,
    ...        "steady_error_mm": [0.1, 0.2, None], "off_curve_mm": 9.0}
    >>> r = p2p("pid", Results("08", {"p2p": {"pid": one, "proposed": one}}, {}, None))
    >>> r["worst"], r["pid_settle"], r["errors"], r["grid"]
    (0.2, 0.9, '[0.10, 0.20, n/a]', '')
    """
    if results is None or name not in results.get("p2p", {}):
        return None
    runs = {k: _metrics(v) for k, v in results["p2p"].items()}
    pid, grid = runs.get("pid"), results.tables.get("pid_grid")
    out = _twin(results) | runs[name] | {"proposed": runs.get("proposed"), "pid": pid,
                                          "fastest_rise": min(v["rise_s"] for v in runs.values()),
                                          "grid": ""}
    if runs.get("proposed"):
        out |= {"proposed_worst": runs["proposed"]["worst"],
                "proposed_off": runs["proposed"]["off_curve_mm"]}
    if pid is not None:
        out |= {"pid_settle": pid["settle_all_s"], "pid_reach": pid["reach_s"]}
    if pid is not None and grid is not None and len(grid):
        best = grid.sort_values("settle_s").iloc[0]
        out |= {"pid_settle": min(pid["settle_all_s"], float(best.settle_s)),
                "pid_reach": min(pid["reach_s"], float(grid.reach_s.min())),
                "grid": f"; the best of a {len(grid)}-point fixed-PID grid (kp = {best.kp:g}, ki = "
                        f"{best.ki:g}) settles in {best.settle_s:.2f} s, the fastest grid PID "
                        f"reaches A_d in {grid.reach_s.min():.2f} s"}
    return out


def gains(results=None) -> dict | None:
    """The adapted K_p over K_p0 at the start and the end of the twin's run."""
    if results is None or results.get("gains") is None:
        return None
    return _twin(results) | results["gains"]


def literal_eq13(results=None) -> dict | None:
    """The steady error of Eq. 13 read literally (e_h = H^-1(e_p)) on the twin."""
    if results is None or results.get("literal_eq13") is None:
        return None
    err = _nan(results["literal_eq13"]["steady_error_mm"])
    return _twin(results) | {"worst": max(err), "errors": _errors(err)}


def tracking(group: str, results=None) -> dict | None:
    """The proposed controller's largest tracking error after 3 s in ``group``'s cases."""
    track = results.tables.get("tracking") if results is not None else None
    sel = None if track is None else track[(track.controller == "proposed")
                                           & track.case.str.startswith(str(group))]
    if sel is None or not len(sel):
        return None
    return _twin(results) | {
        "worst": float(sel.max_error_mm.max()), "duration": results.get("track_duration_s", "n/a"),
        "cases": ", ".join(f"{r.case}: {r.max_error_mm:.2f} mm" for r in sel.itertuples())}


def excitation(results=None) -> dict | None:
    """Eq. 12 as printed with the workbook's b and T (:func:`eq12_jumps`), and with 2:1:1."""
    exc = results.get("excitation") if results is not None else None
    if exc is None:
        return None
    T = np.asarray(exc["T_s"], dtype=float)
    jump, low = eq12_jumps(exc["b_bar"], T, exc.get("periods", 3))
    j211, l211 = eq12_jumps(exc["b_bar"], (T[0], T[0] / 2, T[0] / 2))
    return {"b_bar": exc["b_bar"], "T_s": exc["T_s"], "periods": exc.get("periods", 3),
            "jump": jump, "low": low, "jump_211": j211, "low_211": round(l211, 3) + 0.0,
            "ratio": np.round(T / T.min(), 2).tolist()}
