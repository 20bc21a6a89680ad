"""Run folders: what a recorded run leaves on disk, its synced table, and loading it back.

A run folder holds ``pressure.csv`` (every sample), ``camera.csv`` (every frame, camera clock),
``events.csv`` (LED edges, watchdog vents, host actions), all written as data arrives
(:mod:`softact.rig.record`); ``merged.csv``, the synced table :func:`write_merged` writes at the
end (each sample of the schedule with the camera position at its time); and ``run.json``
(settings, firmware, link counts, clock fit, warnings, status), rewritten at least once a second.
After a crash ``run.json`` still says ``"running"`` and :func:`load_run` recounts the rows.

Examples
--------
>>> from softact import paths
>>> run = load_run(paths.runs_dir() / "virtual_characterisation_seed7")
>>> run.status, list(run.merged.columns[:4])
('complete', ['t_s', 'p_cmd_bar', 'p_meas_bar', 'h_mm'])
"""

from __future__ import annotations

import io
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from softact.errors import DataError, MissingFileError, show
from softact.files import open_atomic, read_json, unusable
from softact.rig import protocol as P
from softact.rig import sync

__all__ = ["RecordedRun", "load_run", "find_run_csv", "write_merged", "format_cell", "COLUMNS",
           "PRESSURE_BASE", "MERGED_BASE", "RUN_FILES", "RUN_SCHEMA_VERSION"]

RUN_SCHEMA_VERSION = 1
#: The files a run writes into its folder (``run.json`` first: it is removed first).
RUN_FILES = ("run.json", "pressure.csv", "camera.csv", "events.csv", "merged.csv")

#: Column descriptions (with units) of the files in a run folder.
COLUMNS = {
    "pressure.csv": {
        "t_s": "rig time since the first recorded sample (device clock), s",
        "seq": "sample sequence number (gaps = lost samples)",
        "t_dev_ms": "device clock, ms since boot",
        "p_cmd_bar": "set point the firmware was applying, bar",
        "p_meas_bar": "measured pressure, bar",
        "adc_counts": "raw pressure-sensor reading, counts (16 bit)",
        "led": "sync LED, 0/1",
        "state": "I idle, A active, V vented by command, W vented by watchdog",
        "step": "schedule step (0-based); -1 outside the schedule",
    },
    "camera.csv": {
        "t_cam_s": "camera clock, s",
        "h_mm": "apex position, mm",
        "led": "LED seen by the camera, 0/1",
    },
    "events.csv": {
        "t_s": "rig time, s (host events: host clock aligned at the first sample)",
        "source": "rig (reported by the firmware) or host",
        "kind": "LED, WDT, HELLO (rig); SET, VENT, BLINK, PHASE, LINK, ERROR (host)",
        "value": "LED state, set point (bar), phase name or message",
    },
    "merged.csv": {
        "t_s": "rig time since the first recorded sample, s",
        "p_cmd_bar": "set point the firmware was applying, bar",
        "p_meas_bar": "measured pressure, bar",
        "h_mm": "camera apex position interpolated at t_s (camera clock mapped to rig time), mm",
        "led": "sync LED, 0/1",
        "step": "schedule step (0-based)",
    },
}
#: The columns of ``pressure.csv`` and ``merged.csv`` before the schedule's labels.
PRESSURE_BASE = list(COLUMNS["pressure.csv"])
MERGED_BASE = list(COLUMNS["merged.csv"])


@dataclass
class RecordedRun:
    """A run folder, loaded or as :func:`~softact.rig.sequence.run_sequence` wrote it."""

    path: Path
    meta: dict
    pressure: pd.DataFrame
    camera: pd.DataFrame
    events: pd.DataFrame
    merged: pd.DataFrame | None
    clock: sync.ClockMap | None = None

    @property
    def status(self) -> str:
        return self.meta["status"]


def format_cell(value) -> str:
    """A value as a run folder's CSV cell: integers as such, floats to 6 digits (NaN empty),
    text without commas or newlines.

    Examples
    --------
    >>> format_cell(True), format_cell(0.1 + 0.2), format_cell(float("nan")), format_cell("a,b")
    ('1', '0.3', '', 'a;b')
    """
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else f"{float(value):.6g}"
    return str(value).replace(",", ";").replace("\n", " ")


def write_merged(out_dir: Path, meta: dict, labels: list[str]) -> sync.ClockMap | None:
    """Sync the camera to the rig and write ``merged.csv`` of the run folder ``out_dir``.

    Sets ``files``, ``sync`` and ``table`` of ``meta`` (``run.json``); returns the clock fit, or
    ``None`` when the run could not be synced (the reason in ``meta["sync"]["error"]``).
    """
    pressure = _read_csv(out_dir / "pressure.csv", PRESSURE_BASE + labels)
    camera = _read_csv(out_dir / "camera.csv", list(COLUMNS["camera.csv"]))
    events = _read_csv(out_dir / "events.csv", list(COLUMNS["events.csv"]))
    files = {"pressure.csv": {"rows": len(pressure), "columns": _columns("pressure.csv", labels)},
             "camera.csv": {"rows": len(camera), "columns": COLUMNS["camera.csv"]},
             "events.csv": {"rows": len(events), "columns": COLUMNS["events.csv"]}}
    meta["files"] = files
    if camera.empty:
        meta["sync"] = {"error": "no camera frames"}
        return None
    led_ev = events[(events["source"] == "rig") & (events["kind"] == "LED")]
    rig_blinks = sync.event_blink_times(led_ev["t_s"].to_numpy(float),
                                        led_ev["value"].to_numpy(float))
    blink_cmds = events[(events["source"] == "host") & (events["kind"] == "BLINK")]
    expected = int(pd.to_numeric(blink_cmds["value"]).sum())
    source = "firmware LED events"
    if rig_blinks.size != expected:  # an event line was lost: try the samples' LED column
        sampled = sync.sampled_blink_times(pressure["t_s"].to_numpy(float),
                                           pressure["led"].to_numpy())
        if sampled.size == expected:
            rig_blinks, source = sampled, "samples (an LED event line was lost)"
    cam_blinks = sync.sampled_blink_times(camera["t_cam_s"].to_numpy(float),
                                          camera["led"].to_numpy())
    try:
        clock = sync.fit_clock(rig_blinks, cam_blinks)
    except ValueError as exc:
        meta["sync"] = {"error": str(exc)}
        return None
    meta["sync"] = {**clock.as_dict(), "rig_blinks_from": source}
    in_run = pressure[pressure["step"] >= 0]
    t_cam_rig = clock.to_rig(camera["t_cam_s"].to_numpy(float))
    order = np.argsort(t_cam_rig)
    t_cam_rig, h_cam = t_cam_rig[order], camera["h_mm"].to_numpy(float)[order]
    t = in_run["t_s"].to_numpy(float)
    h = np.interp(t, t_cam_rig, h_cam)
    idx = np.clip(np.searchsorted(t_cam_rig, t), 1, t_cam_rig.size - 1)
    nearest = np.minimum(np.abs(t - t_cam_rig[idx - 1]), np.abs(t_cam_rig[idx] - t))
    h[(nearest > 0.2) | (t < t_cam_rig[0]) | (t > t_cam_rig[-1])] = np.nan
    merged = pd.DataFrame({"t_s": t, "p_cmd_bar": in_run["p_cmd_bar"].to_numpy(float),
                           "p_meas_bar": in_run["p_meas_bar"].to_numpy(float), "h_mm": h,
                           "led": in_run["led"].to_numpy(int),
                           "step": in_run["step"].to_numpy(int)})
    for name in labels:
        merged[name] = in_run[name].to_numpy()
    with open_atomic(out_dir / "merged.csv", "w", encoding="ascii", newline="") as fh:
        fh.write(",".join(merged.columns) + "\n")
        for row in merged.itertuples(index=False):
            t_s, p_cmd, p_meas, h_mm, led, step, *values = row
            h_text = "" if math.isnan(h_mm) else f"{h_mm:.3f}"
            fh.write(f"{t_s:.3f},{p_cmd:.4f},{p_meas:.4f},{h_text},{led},{step}"
                     + "".join("," + format_cell(v) for v in values) + "\n")
    files["merged.csv"] = {"rows": len(merged), "columns": _columns("merged.csv", labels),
                           "h_mm_missing": int(np.isnan(h).sum())}
    meta["table"] = "merged.csv"
    return clock


def _columns(name: str, labels: list[str]) -> dict:
    return {**COLUMNS[name], **{label: "schedule label of the step" for label in labels}}


_INT_COLS = {"seq", "t_dev_ms", "adc_counts", "led", "step"}
_TEXT_COLS = {"state", "source", "kind", "value"}
_FLOAT_COLS = {"t_s", "p_cmd_bar", "p_meas_bar", "h_mm", "t_cam_s"}
#: Allowed ranges of the integer columns, and allowed values of the coded text columns.
_INT_RANGE = {"seq": (0, 2**32 - 1), "t_dev_ms": (0, 2**32 - 1), "adc_counts": (0, 65535),
              "led": (0, 1), "step": (-1, 2**31 - 1)}
_CODES = {"state": set(P.STATES), "source": {"rig", "host"}}
_STATUSES = ("running", "complete", "error", "interrupted")


def _read_csv(path: Path, required: list[str]) -> pd.DataFrame:
    """Read a run CSV with typed and checked columns; errors name the file, row and column."""
    if not path.is_file():
        raise DataError(f"{path}: file missing (the run folder is incomplete)")
    with open(path, encoding="ascii", errors="replace") as fh:
        header = fh.readline().rstrip("\r\n").split(",")
    missing = [c for c in required if c not in header]
    if missing:
        raise DataError(f"{path}: row 1 (header): missing column(s) {missing}")
    doubled = sorted({c for c in header if header.count(c) > 1})
    if doubled:
        raise DataError(f"{path}: row 1 (header): column(s) {doubled} more than once")
    dtypes = {c: "int64" if c in _INT_COLS else str if c in _TEXT_COLS else "float64"
              for c in header if c in _INT_COLS | _TEXT_COLS | _FLOAT_COLS}
    nullable = [c for c in header if c not in _INT_COLS | _TEXT_COLS | _FLOAT_COLS] + ["h_mm"]
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):  # cut off by a crash mid-line: drop the fragment
        raw = raw[:raw.rfind(b"\n") + 1]
    try:  # fast path: the C parser with the expected types (the checks report what it warns of)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            frame = pd.read_csv(io.BytesIO(raw), dtype=dtypes, keep_default_na=False,
                                na_values={c: [""] for c in nullable})
        floats = [c for c in frame.columns if c in _FLOAT_COLS and c not in nullable]
        if list(frame.columns) != header or not frame[floats].notna().all().all():
            raise ValueError("empty number")
        for col in frame.columns:  # integer-valued labels (e.g. `loop`) as integers
            if (col not in dtypes and frame[col].notna().all()
                    and np.isfinite(frame[col]).all() and (frame[col] == frame[col].round()).all()
                    and (frame[col].abs() < 2**53).all()):
                frame[col] = frame[col].astype(np.int64)
    except (ValueError, TypeError, OverflowError, pd.errors.ParserError, UnicodeDecodeError):
        try:
            frame = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False)
        except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise DataError(f"{path}: not a readable CSV: {' '.join(str(exc).split())}") from None
        frame = _typed(frame, path)
    _check_values(frame, path, nullable)
    return frame


def _row_of(mask) -> int:
    return int(np.argmax(np.asarray(mask))) + 2


def _typed(frame: pd.DataFrame, path: Path) -> pd.DataFrame:
    out = {}
    for col in frame.columns:
        values = frame[col]
        if col in _TEXT_COLS:
            out[col] = values
            continue
        empty = (values.str.strip() == "").to_numpy()
        num = pd.to_numeric(values.where(~empty, "nan"), errors="coerce").astype(float)
        bad = num.isna().to_numpy() & ~empty
        if bad.any():
            raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: not a number: "
                            f"{values.iloc[_row_of(bad) - 2]!r}")
        if (col in _FLOAT_COLS and col != "h_mm" or col in _INT_COLS) and empty.any():
            raise DataError(f"{path}: row {_row_of(empty)}, column {col!r}: empty")
        whole = np.isfinite(num) & (num == np.round(num)) & (np.abs(num) < 2**53)
        integral = bool(np.all(whole))
        if col in _INT_COLS:
            if not integral:
                bad = ~whole
                raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: not an integer: "
                                f"{values.iloc[_row_of(bad) - 2]!r}")
            out[col] = num.astype(np.int64)
        elif col not in _FLOAT_COLS and integral:
            out[col] = num.astype(np.int64)  # an integer schedule label such as `loop`
        else:
            out[col] = num
    return pd.DataFrame(out, index=frame.index)


def _check_values(frame: pd.DataFrame, path: Path, nullable: list[str]) -> None:
    for col in frame.columns:
        values = frame[col]
        if col in _CODES:
            bad = ~values.isin(_CODES[col]).to_numpy()
            if bad.any():
                raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: expected one of "
                                f"{sorted(_CODES[col])}, got {values.iloc[_row_of(bad) - 2]!r}")
        elif col in _INT_RANGE:
            lo, hi = _INT_RANGE[col]
            bad = ((values < lo) | (values > hi)).to_numpy()
            if bad.any():
                raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: "
                                f"{show(values.iloc[_row_of(bad) - 2])} outside {lo}..{hi}")
        elif col not in _TEXT_COLS:
            found = unusable(values.to_numpy(float), allow_nan=col in nullable)
            if found:
                i, why = found
                raise DataError(f"{path}: row {i + 2}, column {col!r}: {why} "
                                f"({show(values.iloc[i])})")


def _read_meta(meta_path: Path) -> dict:
    """``run.json``, checked for the keys and types :func:`load_run` relies on."""
    if not meta_path.is_file():
        raise DataError(f"{meta_path}: file missing (not a run folder)")
    meta = read_json(meta_path, "run.json")
    if not isinstance(meta, dict):
        raise DataError(f"{meta_path}: expected a JSON object, got {type(meta).__name__}")
    for key in ("schema_version", "status", "schedule"):
        if key not in meta:
            raise DataError(f"{meta_path}: missing key {key!r}")
    if meta["schema_version"] != RUN_SCHEMA_VERSION:
        raise DataError(f"{meta_path}: schema_version {show(meta['schema_version'])} not "
                        f"supported (expected {RUN_SCHEMA_VERSION})")
    if meta["status"] not in _STATUSES:
        raise DataError(f"{meta_path}: status: expected one of {list(_STATUSES)}, got "
                        f"{show(meta['status'])}")
    sched = meta["schedule"]
    labels = sched.get("labels", []) if isinstance(sched, dict) else None
    if (not isinstance(labels, list)
            or not all(isinstance(n, str) and n.replace("_", "").isalnum() and n not in
                       PRESSURE_BASE for n in labels) or len(set(labels)) != len(labels)):
        raise DataError(f"{meta_path}: schedule.labels: expected a list of distinct column "
                        f"names, got {show(labels if labels is not None else sched)}")
    for key in ("counts", "message", "table"):
        want = {"counts": dict, "message": str, "table": str}[key]
        if key in meta and not isinstance(meta[key], want):
            raise DataError(f"{meta_path}: {key}: expected a JSON "
                            f"{'object' if want is dict else 'string'}")
    if meta.get("table") not in (None, "merged.csv"):
        raise DataError(f"{meta_path}: table: expected 'merged.csv', got {show(meta['table'])}")
    return meta


def load_run(path: str | Path) -> RecordedRun:
    """Load and validate a run folder; :class:`~softact.errors.DataError` names the file, row,
    column and reason for anything malformed (also a ``merged.csv`` ``run.json`` does not name)."""
    path = Path(path)
    meta_path = path / "run.json"
    if not path.is_dir():
        raise MissingFileError(f"{path}: no such run folder")
    meta = _read_meta(meta_path)
    labels = list(meta["schedule"].get("labels", []))
    pressure = _read_csv(path / "pressure.csv", PRESSURE_BASE + labels)
    camera = _read_csv(path / "camera.csv", list(COLUMNS["camera.csv"]))
    events = _read_csv(path / "events.csv", list(COLUMNS["events.csv"]))
    merged = None
    if meta.get("table") == "merged.csv":
        merged = _read_csv(path / "merged.csv", MERGED_BASE + labels)
    elif (path / "merged.csv").exists():
        raise DataError(f"{path / 'merged.csv'}: not part of this run (run.json names no table): "
                        f"left from an earlier run? remove it, or record the run again")
    if meta["status"] == "running":
        meta["counts"] = {**meta.get("counts", {}), "samples_recorded": len(pressure),
                          "camera_frames": len(camera)}
        meta["counts_from_files"] = True
    return RecordedRun(path, meta, pressure, camera, events, merged)


def find_run_csv(path: str | Path, columns: tuple[str, ...] = ("t_s", "p_meas_bar", "h_mm")
                 ) -> Path:
    """The CSV to identify from: ``path`` itself, or the file in a run folder with ``columns``.

    In a run folder, the CSV files named in ``run.json`` come first, then the others; the first
    whose header has all ``columns`` wins.
    """
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise MissingFileError(f"{path}: no such file or run folder")
    named: list[Path] = []
    meta = path / "run.json"
    if meta.is_file():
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
