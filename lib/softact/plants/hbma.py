"""The actuator twin behind the virtual rig: regulator, membrane, pressure sensor and camera.

The membrane's rate-independent core is an MPI model, by default seed 000's published one
(:data:`DEFAULT_MEMBRANE`, saved from :func:`softact.paper.hbma_mpi`). Around it the twin adds
what a real rig shows: a regulator (SMC ITV0010) lagging, exhausting below 0.01 bar; a deadband
at the membrane's permanent set (seed 000 III-A: about 3.3 mm); creep (why seed 000 holds each
step 5 s); a noisy 0-10 V pressure sensor on a 16-bit input; a 30 Hz camera on its own clock
that sees the sync LED (:class:`PositionCamera`, :class:`FrameCamera`). The lag is integrated
exactly and the pressure is monotone between evaluation times, where the MPI core is exact.

>>> twin = Twin(TwinParams(sensor_noise_bar=0.0), rng=np.random.default_rng(0))
>>> twin.command(0.1)
>>> h = twin.advance(np.array([5.0, 10.0]))
>>> round(twin.p_bar, 4), bool(h[1] > twin.params.h_residual_mm)
(0.1, True)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Callable, Protocol

import numpy as np

from softact import paths
from softact.hysteresis import operators as ops
from softact.hysteresis.models import MPIModel, load_model

__all__ = ["DEFAULT_MEMBRANE", "TwinParams", "Twin", "CameraSensor", "PositionCamera", "FrameCamera", "CameraStream",
           "adc_counts"]

#: The membrane model file (in :func:`softact.paths.package_data_dir`) of a twin given no model.
DEFAULT_MEMBRANE = "hbma_published_mpi.json"

#: Full-scale count of the Machine Control's 16-bit analog input.
ADC_MAX = 65535


@dataclass(frozen=True)
class TwinParams:
    """Every parameter of the virtual HBMA (units in the names), with defaults that behave like
    seed 000's rig. Pressures beyond the model's range are clipped to it."""

    model: MPIModel | None = None       # pressure -> position core (None: DEFAULT_MEMBRANE)
    reg_tau_s: float = 0.3              # regulator + tubing time constant
    reg_min_bar: float = 0.01           # regulated range of the ITV0010; commands below the
    reg_max_bar: float = 1.0            # minimum exhaust to 0 bar
    p_deadband_bar: float = 0.01        # at rest below half of it, the MPI output from it on
    h_residual_mm: float = 3.3          # rest position of the run-in membrane
    creep_fraction: float = 0.15        # share of the position that creeps
    creep_tau_s: float = 1.5
    sensor_noise_bar: float = 4e-4      # standard deviation
    sensor_offset_bar: float = 0.0
    sensor_span_bar: float = 1.0        # pressure at the sensor's 10 V
    adc_counts_per_volt: float = 6129.0  # 3.0 V reference behind a 0.28057 divider, 16 bits
    camera_rate_hz: float = 30.0        # in the camera's own clock,
    camera_offset_s: float = 12.5       # t_cam = offset + (1 + drift) t_rig
    camera_drift: float = 2e-4
    camera_jitter_s: float = 1e-3       # of the frame stamps
    camera_noise_mm: float = 0.08       # of PositionCamera
    camera_drop: float = 0.0            # probability that a frame is missing from the log

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "model":
                continue
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"TwinParams.{f.name}: expected a finite number, got {value!r}")
        for want, ok, names in (
                ("> 0", lambda v: v > 0, ("reg_tau_s", "creep_tau_s", "sensor_span_bar",
                                          "adc_counts_per_volt", "camera_rate_hz")),
                ("in [0, 1]", lambda v: 0 <= v <= 1, ("creep_fraction", "camera_drop")),
                (">= 0", lambda v: v >= 0, ("sensor_noise_bar", "camera_jitter_s",
                                            "camera_noise_mm", "reg_min_bar", "p_deadband_bar"))):
            for name in names:
                if not ok(getattr(self, name)):
                    raise ValueError(f"TwinParams.{name}: expected {want}, got {getattr(self, name)}")
        if not abs(self.camera_drift) < 0.01:
            raise ValueError(f"TwinParams.camera_drift: expected |drift| < 0.01, got {self.camera_drift}")

    def resolved_model(self) -> MPIModel:
        """The MPI core: ``model``, or the package's :data:`DEFAULT_MEMBRANE`."""
        if self.model is not None:
            return self.model
        return load_model(paths.package_data_dir() / DEFAULT_MEMBRANE)

    def to_dict(self) -> dict:
        """JSON-ready parameters (the model by its provenance)."""
        out = {k: v for k, v in asdict(self).items() if k != "model"}
        out["model"] = dict(self.resolved_model().provenance) or "custom"
        return out


def adc_counts(p_bar, params: TwinParams) -> np.ndarray:
    """Sensor output in input counts for pressures ``p_bar`` (rounded, clipped to 16 bits).

    >>> adc_counts([0.0, 0.1, 1.0, 2.0], TwinParams()).tolist()
    [0, 6129, 61290, 65535]
    """
    volts = 10.0 * (np.asarray(p_bar, dtype=float) + params.sensor_offset_bar) / params.sensor_span_bar
    return np.clip(np.rint(volts * params.adc_counts_per_volt), 0, ADC_MAX).astype(np.int64)


class Twin:
    """Regulator, membrane and pressure sensor of one virtual HBMA, advanced in time; ``rng``
    draws the sensor noise. ``t_s``, ``p_bar``, ``h_mm``: current time (s), true pressure (bar)
    and apex position (mm)."""

    def __init__(self, params: TwinParams | None = None, *, rng: np.random.Generator):
        self.params = params if params is not None else TwinParams()
        self.model = self.params.resolved_model()
        self.rng = rng
        self.t_s = 0.0
        self.p_bar = 0.0
        self.target_bar = 0.0
        self._state = self.model.initial_state()
        h0, self._state = self._static(np.zeros(1))
        self._u = float(h0[0])
        self._creep = self._u
        self.h_mm = self._u

    def _static(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sc = self.model.scaling
        xn = sc.x_to_n(np.clip(p, sc.x_min, sc.x_max))
        yn, state = ops.mpi(xn, self.model.r, self.model.w, self.model.d, self.model.v, self._state)
        h = sc.y_from_n(yn)
        db = self.params.p_deadband_bar
        if db <= 0:
            return h, state
        blend = np.clip((p - 0.5 * db) / (0.5 * db), 0.0, 1.0)  # continuous through the deadband
        return self.params.h_residual_mm + blend * (h - self.params.h_residual_mm), state

    def command(self, p_bar: float) -> None:
        """New regulator set point (bar), effective from the current time ``t_s``."""
        prm = self.params
        self.target_bar = 0.0 if p_bar < prm.reg_min_bar - 1e-12 else min(float(p_bar), prm.reg_max_bar)

    def advance(self, times) -> np.ndarray:
        """Advance to each of the ascending ``times`` (s, not before ``t_s``); positions there."""
        t = np.asarray(times, dtype=float).reshape(-1)
        if t.size == 0:
            return np.zeros(0)
        if t[0] < self.t_s - 1e-9 or np.any(np.diff(t) < 0):
            raise ValueError(f"Twin.advance: times must ascend from t_s = {self.t_s}, got "
                             f"{t[0]} first")
        t = np.maximum(t, self.t_s)
        prm = self.params
        p = self.target_bar + (self.p_bar - self.target_bar) * np.exp(-(t - self.t_s) / prm.reg_tau_s)
        u, self._state = self._static(p)
        beta, tau = prm.creep_fraction, prm.creep_tau_s
        h = np.empty(t.size)
        t_prev, u_prev, c = self.t_s, self._u, self._creep
        for k in range(t.size):
            dt = t[k] - t_prev
            if dt > 0:
                slope = (u[k] - u_prev) / dt
                decay = math.exp(-dt / tau)
                c = u[k] - slope * tau + (c - u_prev + slope * tau) * decay
            h[k] = (1.0 - beta) * u[k] + beta * c
            t_prev, u_prev = t[k], u[k]
        self.t_s, self.p_bar, self._u, self._creep = float(t[-1]), float(p[-1]), float(u[-1]), c
        self.h_mm = float(h[-1])
        return h

    def pressure_at(self, t_s: float) -> float:
        """True pressure at ``t_s`` (not before ``t_s`` of the twin), without advancing."""
        dt = max(float(t_s) - self.t_s, 0.0)
        return self.target_bar + (self.p_bar - self.target_bar) * math.exp(-dt / self.params.reg_tau_s)

    def adc(self, t_s: float | None = None) -> int:
        """One pressure-sensor reading at ``t_s`` (default: the current time), in input counts."""
        prm = self.params
        p = self.p_bar if t_s is None else self.pressure_at(t_s)
        noisy = p + self.rng.normal(0.0, prm.sensor_noise_bar) + prm.sensor_offset_bar
        counts = round(10.0 * noisy / prm.sensor_span_bar * prm.adc_counts_per_volt)
        return min(max(counts, 0), ADC_MAX)  # scalar twin of adc_counts(), ~10x faster


# ----------------------------------------------------------------------------- camera
class CameraSensor(Protocol):
    """What the camera reports for frames exposed at true times ``t_s``."""

    def observe(self, t_s: np.ndarray, h_mm: np.ndarray, led: np.ndarray,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Measured positions (mm) and LED states (0/1), one per frame."""


class PositionCamera:
    """Fast camera model: the true apex position plus Gaussian noise; the LED as it is.

    >>> cam = PositionCamera(noise_mm=0.0)
    >>> h, led = cam.observe(np.zeros(2), np.array([3.3, 4.0]), np.array([0, 1]),
    ...                      np.random.default_rng(0))
    >>> h.tolist(), led.tolist()
    ([3.3, 4.0], [0, 1])
    """

    def __init__(self, noise_mm: float = 0.08):
        if not noise_mm >= 0:
            raise ValueError(f"noise_mm: expected >= 0, got {noise_mm}")
        self.noise_mm = float(noise_mm)

    def observe(self, t_s, h_mm, led, rng):
        h = np.asarray(h_mm, dtype=float)
        return h + rng.normal(0.0, self.noise_mm, h.shape), np.asarray(led, dtype=np.int64)


class FrameCamera:
    """Rendered-frame camera: ``render`` a frame per exposure, then ``measure`` it.

    ``render(h_mm, led_on, scene, camera, rng) -> uint8 image`` has the vision package's
    ``render_frame`` signature; ``measure(image) -> (h_mm, led_on)`` is the tracker under test.

    >>> cam = FrameCamera(lambda h, on, s, c, rng: np.full((2, 2), 10 * h + on, np.uint8),
    ...                   lambda img: (img[0, 0] // 10, img[0, 0] % 10))
    >>> cam.observe(np.zeros(2), np.array([3.0, 4.0]), np.array([0, 1]),
    ...             np.random.default_rng(0))[0].tolist()
    [3.0, 4.0]
    """

    def __init__(self, render: Callable, measure: Callable, scene=None, camera=None):
        self.render, self.measure, self.scene, self.camera = render, measure, scene, camera

    def observe(self, t_s, h_mm, led, rng):
        h_out = np.empty(len(h_mm))
        led_out = np.empty(len(h_mm), dtype=np.int64)
        for k, (h, on) in enumerate(zip(h_mm, led)):
            image = self.render(float(h), bool(on), self.scene, self.camera, rng)
            h_out[k], led_out[k] = self.measure(image)
        return h_out, led_out


class CameraStream:
    """Frame clock of the virtual camera: which frames fall in a time span and their stamps.

    Frame ``k`` is exposed at rig time ``((k + phase) / rate) / (1 + drift)`` and stamped
    ``offset + (k + phase) / rate`` by the camera's clock (plus jitter); the phase is random
    unless given.

    >>> cs = CameraStream(TwinParams(camera_rate_hz=10.0, camera_drift=0.0, camera_jitter_s=0.0),
    ...                   rng=np.random.default_rng(0), phase=0.0)
    >>> cs.exposures_until(0.35).round(2).tolist()
    [0.0, 0.1, 0.2, 0.3]
    """

    def __init__(self, params: TwinParams, *, model: CameraSensor | None = None,
                 rng: np.random.Generator, phase: float | None = None):
        self.params = params
        self.model = model if model is not None else PositionCamera(params.camera_noise_mm)
        self.rng = rng
        #: Frame phase (in frames) against the rig clock: a camera is not locked to the rig.
        self.phase = float(rng.uniform(0.0, 1.0)) if phase is None else float(phase)
        self._next = 0

    def exposures_until(self, t_s: float) -> np.ndarray:
        """Rig times of the frames not yet taken that are exposed at or before ``t_s``."""
        prm = self.params
        last = int(math.floor(t_s * (1.0 + prm.camera_drift) * prm.camera_rate_hz - self.phase + 1e-9))
        k = np.arange(self._next, last + 1)
        self._next = max(self._next, last + 1)
        return (k + self.phase) / prm.camera_rate_hz / (1.0 + prm.camera_drift)

    def record(self, t_s: np.ndarray, h_mm: np.ndarray, led: np.ndarray) -> np.ndarray:
        """Camera log rows ``(t_cam_s, h_mm, led)`` for frames exposed at ``t_s``."""
        prm = self.params
        h, seen = self.model.observe(t_s, h_mm, led, self.rng)
        t_cam = (prm.camera_offset_s + (1.0 + prm.camera_drift) * t_s
                 + self.rng.normal(0.0, prm.camera_jitter_s, t_s.shape))
        rows = np.column_stack([t_cam, h, seen])
        if prm.camera_drop > 0:
            rows = rows[self.rng.random(t_s.size) >= prm.camera_drop]
        return rows
