"""The virtual rig (:class:`VirtualRig`): the firmware, the actuator twin
(:mod:`softact.plants.hbma`) and the camera on one virtual clock; its camera as a recorder's
source (:class:`VirtualCamera`); the twin alone, without the link (:func:`twin_log`).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from softact.identify.excitation import Waveform
from softact.plants.hbma import CameraSensor, CameraStream, Twin, TwinParams
from softact.rig.faults import Faults
from softact.rig.firmware_sim import Firmware

__all__ = ["VirtualRig", "VirtualCamera", "twin_log"]


class VirtualRig:
    """Firmware + actuator twin + camera on one virtual clock (integer microseconds), with the
    firmware's faults (a stall, an unplug; the link's are :mod:`softact.rig.transport`'s).

    ``seed`` seeds every random stream; ``camera`` is ``True``
    (:class:`~softact.plants.hbma.PositionCamera`), ``False`` (no frames) or a camera model.
    :attr:`truth` holds every line the firmware emitted (before link faults), :attr:`effects`
    every ``(t_us, kind, value)``: set points (``"OUT"``, 0.1 mbar) and LED changes (``"LED"``).

    Examples
    --------
    >>> from softact.rig import protocol as P
    >>> rig = VirtualRig(seed=0)
    >>> rig.take_output()[:7]
    b'$HELLO,'
    >>> rig.receive(P.format_command("STREAM", 1, 1, 7.5)); rig.take_output()[:20]
    b'$OK,1,STREAM,1,7.500'
    >>> rig.run_until(1_000_000); rig.take_output()[:4]
    True
    b'$S,1'
    """

    def __init__(self, params: TwinParams | None = None, *, seed: int = 0,
                 faults: Faults | None = None, camera: bool | CameraSensor = True):
        self.params = params if params is not None else TwinParams()
        self.seed = int(seed)
        self.faults = faults if faults is not None else Faults()
        streams = np.random.SeedSequence(self.seed).spawn(4)
        rng_twin, rng_cam, rng_faults, rng_boot = (np.random.default_rng(s) for s in streams)
        self.fault_rng = rng_faults
        self.twin = Twin(self.params, rng=rng_twin)
        model = None if camera is True else camera
        self.camera = (CameraStream(self.params, model=model, rng=rng_cam)
                       if camera is not False else None)
        self.now_us = 0
        self.led = 0
        self.stalled = False
        self.unplugged = False
        self._stall_done = self._disconnect_done = False
        self._rx_held = bytearray()
        self._camera_rows: list[np.ndarray] = []
        self.truth: list[bytes] = []
        self.effects: list[tuple[int, str, int]] = []
        self.firmware = Firmware(int(rng_boot.integers(0, 2**32)), read_adc=self._read_adc,
                                 set_output=self._on_output, set_led=self._on_led, now_us=0)

    @property
    def now_s(self) -> float:
        return self.now_us / 1e6

    def _read_adc(self) -> int:
        return self.twin.adc(self.now_s)

    def _on_output(self, p_e4: int) -> None:
        self.flush()
        self.twin.command(p_e4 / 10000.0)
        self.effects.append((self.now_us, "OUT", p_e4))

    def _on_led(self, on: int) -> None:
        self.flush()
        self.led = on
        self.effects.append((self.now_us, "LED", on))

    def flush(self) -> None:
        """Bring the membrane and the camera up to the current time (exact: the pressure is
        known in closed form between set-point changes)."""
        t_s = self.now_s
        if t_s <= self.twin.t_s:
            return
        if self.camera is None:
            self.twin.advance([t_s])
            return
        exposures = np.clip(self.camera.exposures_until(t_s), self.twin.t_s, t_s)
        h = self.twin.advance(np.append(exposures, t_s))
        if exposures.size:
            rows = self.camera.record(exposures, h[:-1], np.full(exposures.size, self.led))
            if rows.size:
                self._camera_rows.append(rows)

    def _fault_times(self) -> list[int]:
        f, times = self.faults, []
        if f.stall_at_s is not None and not self._stall_done:
            times.append(round((f.stall_at_s + (f.stall_s if self.stalled else 0.0)) * 1e6))
        if f.disconnect_at_s is not None and not self._disconnect_done:
            times.append(round(f.disconnect_at_s * 1e6))
        return times

    def next_event_us(self) -> int | None:
        """Next time something happens on the rig (firmware timer or fault), or ``None``."""
        times = self._fault_times()
        if not self.stalled:
            fw = self.firmware.next_deadline_us()
            if fw is not None:
                times.append(fw)
        return max(min(times), self.now_us) if times else None

    def _faults_at(self, t_us: int) -> None:
        f = self.faults
        if f.stall_at_s is not None and not self._stall_done:
            if not self.stalled and t_us >= round(f.stall_at_s * 1e6):
                self.stalled = True
            if self.stalled and t_us >= round((f.stall_at_s + f.stall_s) * 1e6):
                self.stalled = False
                self._stall_done = True
                held, self._rx_held = bytes(self._rx_held), bytearray()
                self.firmware.receive(held, t_us)
        if (f.disconnect_at_s is not None and not self._disconnect_done
                and t_us >= round(f.disconnect_at_s * 1e6)):
            self._disconnect_done = True
            self.unplugged = True

    def run_until(self, deadline_us: int, *, stop_on_output: bool = True) -> bool:
        """Advance to ``deadline_us``, the first output or an unplug; whether output is waiting."""
        deadline_us = int(deadline_us)
        while True:
            nxt = self.next_event_us()
            t = deadline_us if nxt is None else min(nxt, deadline_us)
            t = max(t, self.now_us)
            self.now_us = t
            self._faults_at(t)
            if not self.stalled:
                self.firmware.poll(t)
            if self.unplugged:
                return bool(self.firmware.out)
            if (stop_on_output and self.firmware.out) or t >= deadline_us:
                return bool(self.firmware.out)

    def receive(self, data: bytes) -> None:
        if self.stalled:
            self._rx_held += data
            return
        self.firmware.receive(data, self.now_us)
        self.firmware.poll(self.now_us)

    def take_output(self) -> bytes:
        """The bytes the firmware wrote since the last call (before link faults)."""
        out = bytes(self.firmware.out)
        self.firmware.out.clear()
        if out:
            self.truth.extend(out.splitlines(keepends=True))
        return out

    def poll_camera(self) -> np.ndarray:
        """Camera rows ``(t_cam_s, h_mm, led)`` recorded since the last call, shape (n, 3)."""
        self.flush()
        if not self._camera_rows:
            return np.zeros((0, 3))
        rows = np.concatenate(self._camera_rows)
        self._camera_rows.clear()
        return rows

    def replug(self) -> "VirtualRig":
        """Come back after an unplug: the device ran on alone for ``faults.unplug_s``."""
        self.unplugged = False
        self.run_until(self.now_us + round(self.faults.unplug_s * 1e6), stop_on_output=False)
        self.take_output()  # written while nobody listened: lost
        return self

    def describe(self) -> dict:
        """JSON-ready description for ``run.json``."""
        return {"seed": self.seed, "twin": self.params.to_dict(), "faults": self.faults.describe(),
                "camera": None if self.camera is None else type(self.camera.model).__name__}


class VirtualCamera:
    """The virtual rig's camera as a camera source: new frames every ``batch_s`` of rig time."""

    lags = False

    def __init__(self, rig: VirtualRig, batch_s: float = 0.5):
        if rig.camera is None:
            raise ValueError("this virtual rig has no camera (camera=False)")
        self.rig = rig
        self.batch_s = float(batch_s)
        self._last = -math.inf

    def poll(self) -> np.ndarray:
        if self.rig.now_s - self._last < self.batch_s:
            return np.zeros((0, 3))
        self._last = self.rig.now_s
        return self.rig.poll_camera()

    def close(self) -> np.ndarray:
        return self.rig.poll_camera()

    def describe(self) -> dict:
        return {"kind": "virtual", "model": type(self.rig.camera.model).__name__,
                "rate_hz": self.rig.params.camera_rate_hz}


def twin_log(wave: Waveform, *, rate_hz: float = 50.0, seed: int = 0,
             params: TwinParams | None = None) -> pd.DataFrame:
    """A log ``t_s, p_cmd_bar, p_meas_bar, h_mm, cycle`` of the actuator twin driven by
    ``wave`` at ``rate_hz``, without the link (so not limited to 50 Hz).

    Examples
    --------
    >>> from softact.identify import excitation
    >>> frame = twin_log(excitation.sine(freq_hz=0.5, cycles=2), rate_hz=20.0, seed=1)
    >>> len(frame), round(float(frame.p_meas_bar.max()), 2)
    (80, 0.2)
    """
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

