"""Faults the virtual rig injects (:class:`Faults`, as ``sim://`` query parameters and
``softact rig-sim --faults`` name them) and their application to one link's bytes
(:class:`LinkFaults`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Faults", "LinkFaults", "HOLD_NOTICE"]

_PROBABILITIES = ("drop", "badsum", "garbage", "txdrop", "flip", "junk")


@dataclass(frozen=True)
class Faults:
    """Faults the virtual rig injects (all off by default; times are rig times, s).

    ``drop``, ``badsum``, ``garbage``, ``flip`` and ``junk`` are the probabilities that a device
    line is lost, gets a wrong checksum, gets 1-8 random bytes inserted, has one bit flipped (never
    into a newline), or is preceded by 1-8 random bytes other than ``$`` and newline (noise the
    host skips); ``txdrop`` that a host line is lost. ``split`` delivers bytes in random small
    chunks. The firmware freezes for ``stall_s`` at ``stall_at_s``; the USB link drops at
    ``disconnect_at_s`` and can be reopened ``unplug_s`` later; from ``cut_at_s`` on no byte
    passes (the watchdog vents the rig). ``hold_at_s`` (``sim://`` only) stops the virtual clock
    and blocks the host's next read until a signal, after :data:`HOLD_NOTICE` on stderr.
    """

    drop: float = 0.0
    badsum: float = 0.0
    garbage: float = 0.0
    split: bool = False
    txdrop: float = 0.0
    stall_at_s: float | None = None
    stall_s: float = 0.0
    disconnect_at_s: float | None = None
    unplug_s: float = 2.0
    flip: float = 0.0
    junk: float = 0.0
    cut_at_s: float | None = None
    hold_at_s: float | None = None

    QUERY_NAMES = ("drop", "badsum", "garbage", "flip", "junk", "split", "txdrop", "stall",
                   "disconnect", "cut", "hold")

    def __post_init__(self) -> None:
        for name in _PROBABILITIES:
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise ValueError(f"Faults.{name}: expected a probability in [0, 1], got {value}")
        for name in ("stall_s", "unplug_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"Faults.{name}: expected >= 0, got {getattr(self, name)}")

    @classmethod
    def from_query(cls, query: dict[str, str]) -> "Faults":
        """From URL query values, e.g. ``{"drop": "0.01", "stall": "60:3", "cut": "90"}``."""
        unknown = sorted(set(query) - set(cls.QUERY_NAMES) - {"seed"})
        if unknown:
            raise ValueError(f"unknown fault(s) {unknown}; known: {list(cls.QUERY_NAMES)}")
        kw: dict = {}
        for name in _PROBABILITIES:
            if name in query:
                kw[name] = float(query[name])
        for name in ("cut", "hold"):
            if name in query:
                kw[f"{name}_at_s"] = float(query[name])
        if "split" in query:
            kw["split"] = query["split"] not in ("0", "", "false", "no")
        for name, (at, dur) in (("stall", ("stall_at_s", "stall_s")),
                                ("disconnect", ("disconnect_at_s", "unplug_s"))):
            if name in query:
                first, _, second = query[name].partition(":")
                kw[at] = float(first)
                if second:
                    kw[dur] = float(second)
        return cls(**kw)

    def describe(self) -> dict:
        """JSON-ready description for ``run.json`` (``_LATER_FAULTS`` only when used).

        Examples
        --------
        >>> Faults(drop=0.1).describe()["drop"], "flip" in Faults().describe()
        (0.1, False)
        """
        return {k: v for k, v in asdict(self).items()
                if k not in _LATER_FAULTS or v != _FAULT_DEFAULTS[k]}


#: Faults added after run.json first described them: listed only when used, so the record of a
#: fault-free run keeps its bytes.
_LATER_FAULTS = ("flip", "junk", "cut_at_s", "hold_at_s")
#: What a ``sim://`` rig held by ``hold=AT`` writes to stderr (formatted with the rig time, s).
HOLD_NOTICE = "sim://: held at rig time {:.3f} s until a signal\n"
_FAULT_DEFAULTS = asdict(Faults())


class LinkFaults:
    """Applies :class:`Faults` to the byte stream of one link; :attr:`log` holds every fault
    applied ``(kind, line as sent, junk bytes inserted)``, :attr:`counts` their numbers by kind.

    Each kind of fault draws from its own stream spawned from ``rng``, so that how the host
    chunks its reads cannot change which lines are corrupted.
    """

    def __init__(self, faults: Faults, rng: np.random.Generator):
        self.faults = faults
        seq = rng.bit_generator.seed_seq
        self.rng, self._rng_split, self._rng_tx = (np.random.default_rng(s) for s in seq.spawn(3))
        self._rng_flip = self._rng_junk = None
        if faults.flip or faults.junk:
            self._rng_flip, self._rng_junk = (np.random.default_rng(s) for s in seq.spawn(2))
        self.log: list[tuple[str, bytes, int]] = []
        self.counts: dict[str, int] = {}

    def _note(self, kind: str, line: bytes, detail: int = 0) -> None:
        self.log.append((kind, bytes(line), detail))
        self.counts[kind] = self.counts.get(kind, 0) + 1

    def is_cut(self, now_us: int | None) -> bool:
        at = self.faults.cut_at_s
        return at is not None and now_us is not None and now_us >= round(at * 1e6)

    def device_to_host(self, data: bytes, now_us: int | None = None) -> bytes:
        """The device's bytes as the host receives them at ``now_us`` (line by line)."""
        f = self.faults
        if self.is_cut(now_us):
            return b""
        if not (f.drop or f.badsum or f.garbage or f.flip or f.junk) or not data:
            return data
        out = bytearray()
        for line in data.splitlines(keepends=True):
            original = line
            if f.drop and self.rng.random() < f.drop:
                self._note("drop", original)
                continue
            if f.badsum and self.rng.random() < f.badsum and len(line) > 4:
                good = line[-3:-1]
                bad = good
                while bad == good:
                    bad = b"%02X" % int(self.rng.integers(0, 256))
                line = line[:-3] + bad + b"\n"
                self._note("badsum", original)
            if f.flip and self._rng_flip.random() < f.flip and len(line) > 1:
                rng = self._rng_flip
                while True:  # one bit of one byte before the newline, never into a newline
                    at, bit = int(rng.integers(0, len(line) - 1)), int(rng.integers(0, 7))
                    if line[at] ^ (1 << bit) != 0x0A:
                        break
                line = line[:at] + bytes([line[at] ^ (1 << bit)]) + line[at + 1:]
                self._note("flip", original)
            if f.garbage and self.rng.random() < f.garbage:
                junk = self.rng.integers(0, 256, int(self.rng.integers(1, 9))).astype(np.uint8)
                at = int(self.rng.integers(0, len(line)))
                line = line[:at] + junk.tobytes() + line[at:]
                self._note("garbage", original)
            if f.junk and self._rng_junk.random() < f.junk:
                n = int(self._rng_junk.integers(1, 9))
                draw = self._rng_junk.integers(0, 256, 3 * n).astype(np.uint8).tobytes()
                junk = bytes(b for b in draw if b not in (0x24, 0x0A))[:n]  # no '$', no newline
                line = junk + line
                self._note("junk", original, len(junk))
            out += line
        return bytes(out)

    def chunk(self, available: int, size: int) -> int:
        """How many of ``available`` bytes a read of ``size`` delivers (random with ``split``)."""
        n = min(size, available)
        if self.faults.split and n > 1:
            return int(self._rng_split.integers(1, n + 1))
        return n

    def host_to_device(self, data: bytes, now_us: int | None = None) -> bytes:
        """A host line as the device receives it at ``now_us`` (``b""``: lost)."""
        if self.is_cut(now_us):
            return b""
        if self.faults.txdrop and self._rng_tx.random() < self.faults.txdrop:
            self._note("txdrop", data)
            return b""
        return data

