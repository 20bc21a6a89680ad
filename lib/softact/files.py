"""Reading and writing the project's files safely.

Output paths are checked before any work, files are written whole or not at all (a temporary
file moved over the target), and JSON is strict both ways: NaN and infinity are refused with
their key, every problem of a file read is a :class:`~softact.errors.SoftactError` naming it.

>>> import tempfile, pathlib
>>> p = write_json(pathlib.Path(tempfile.mkdtemp()) / "model.json", {"schema_version": 1})
>>> p.read_text(), sorted(f.name for f in p.parent.iterdir())  # no temporary file left behind
('{\\n  "schema_version": 1\\n}\\n', ['model.json'])
>>> check_kind(read_json(p), p, "softact.model", 1)
Traceback (most recent call last):
...
softact.errors.DataError: .../model.json: kind: expected 'softact.model', got None
"""

from __future__ import annotations

import json
import math
import os
import secrets
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Iterator

import numpy as np

from softact.errors import DataError, MissingFileError, UsageError, show

__all__ = ["check_output_file", "check_output_dir", "open_atomic", "write_text", "write_bytes",
           "json_text", "write_json", "read_json", "check_kind", "unusable"]


def _first_existing_parent(path: Path, option: str) -> Path:
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"{option} {path}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise UsageError(f"{option} {path}: folder {parent} is not writable")
            return parent
    raise UsageError(f"{option} {path}: no existing folder above it")  # pragma: no cover


def check_output_file(path: str | os.PathLike, *, option: str = "output",
                      overwrite: bool = True) -> Path:
    """Refuse an output file path that cannot be written; returns it as a ``Path``.

    Refused: a folder, a path under a file, an existing file unless ``overwrite``, a non-regular
    file, a path whose nearest existing folder is not writable (missing folders are created on
    writing). ``option`` names the argument in the message (``"--out"``).
    """
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{option} {p}: is a folder; give a file name")
    _first_existing_parent(p, option)
    if p.exists() or p.is_symlink():
        if not p.is_file():
            raise UsageError(f"{option} {p}: exists and is not a regular file")
        if not overwrite:
            raise UsageError(f"{option} {p}: exists; pass --overwrite to replace it")
    return p


def check_output_dir(path: str | os.PathLike, *, option: str = "output") -> Path:
    """Refuse an output folder path that cannot be used (a file, under a file, read-only)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{option} {p}: is a file, not a folder")
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            raise UsageError(f"{option} {p}: folder is not writable")
        return p
    _first_existing_parent(p, option)
    return p


@contextmanager
def open_atomic(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success it replaces ``path``, on error it goes.

    ``mode`` is ``"w"`` or ``"wb"``; missing folders are created; permissions ``0o666`` less the
    umask.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"open_atomic: mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        kw = {} if mode == "wb" else {"encoding": encoding, "newline": newline}
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with open_atomic(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (newlines as given); returns the path."""
    with open_atomic(path, "w", encoding=encoding, newline="") as fh:
        fh.write(text)
    return Path(path)


def _plain(obj):
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        return obj.tolist()  # numpy scalars and arrays
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _non_finite(node, where: str = "") -> tuple[str, float] | None:
    node = _plain(node) if hasattr(node, "tolist") else node
    if isinstance(node, float) and not math.isfinite(node):
        return where or "(top level)", node
    if isinstance(node, dict):
        items = ((f"{where}.{k}" if where else str(k), v) for k, v in node.items())
    elif isinstance(node, (list, tuple)):
        items = zip((f"{where}[{i}]" for i in range(len(node))), node)
    else:
        return None
    for key, value in items:
        found = _non_finite(value, key)
        if found:
            return found
    return None


def json_text(doc, *, indent: int | None = 2, source: str = "JSON") -> str:
    """``doc`` as strict JSON text with a final newline (numpy values and paths converted); a NaN
    or infinity is a :class:`~softact.errors.DataError` naming ``source`` and its key."""
    try:
        return json.dumps(doc, indent=indent, allow_nan=False, default=_plain) + "\n"
    except ValueError:
        found = _non_finite(doc)
        if found is None:
            raise
        where, value = found
        raise DataError(f"{source}: {where}: {show(value)} is not a finite number "
                        f"(JSON cannot hold it)") from None


def write_json(path: str | os.PathLike, doc, *, indent: int | None = 2) -> Path:
    """Write ``doc`` as strict JSON to ``path`` atomically; returns the path."""
    return write_text(path, json_text(doc, indent=indent, source=str(path)))


class _Refused(Exception):
    """A JSON token :func:`read_json` refuses."""


def _constant(name: str):
    raise _Refused(f"{name} is not a number in JSON")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"{text} is beyond the range of a float")
    return value


def _int(text: str) -> int:
    value = int(text)
    try:
        float(value)
    except OverflowError:
        raise _Refused(f"integer of {len(text)} digits is beyond the range of a float") from None
    return value


def read_json(path: str | os.PathLike, what: str = "JSON file"):
    """The parsed content of a strict JSON file; every problem is a ``SoftactError``.

    :class:`~softact.errors.MissingFileError` for a missing file, else
    :class:`~softact.errors.DataError` naming the file (and line and column): a folder, not
    UTF-8, not JSON, nested too deeply, ``NaN``, ``Infinity`` or a number beyond the float range.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise MissingFileError(f"{p}: no such {what}") from None
    except IsADirectoryError:
        raise DataError(f"{p}: is a folder, not a {what}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{p}: not UTF-8 text (byte {exc.start}); not a {what}") from None
    try:
        return json.loads(text, parse_constant=_constant, parse_float=_float, parse_int=_int)
    except json.JSONDecodeError as exc:
        raise DataError(f"{p}: line {exc.lineno}, column {exc.colno}: not valid JSON "
                        f"({exc.msg}); not a {what}") from None
    except _Refused as exc:
        raise DataError(f"{p}: {exc}") from None
    except RecursionError:
        raise DataError(f"{p}: nested too deeply; not a {what}") from None
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit
        raise DataError(f"{p}: {' '.join(str(exc).split())[:120]}") from None


def check_kind(doc, where: str | os.PathLike, kind: str, version: int, *,
               expected: str | None = None) -> dict:
    """``doc`` if it is a JSON object of ``kind`` and ``schema_version`` ``version``.

    Otherwise a :class:`~softact.errors.DataError` naming ``where`` and the key; ``expected``
    replaces the kind error's text after "expected" (e.g. to name another kind it accepts).
    """
    if not isinstance(doc, dict) or doc.get("kind") != kind:
        if expected is not None:
            raise DataError(f"{where}: kind: expected {expected}")
        if not isinstance(doc, dict):
            raise DataError(f"{where}: expected a JSON object")
        raise DataError(f"{where}: kind: expected {kind!r}, got {doc.get('kind')!r}")
    if doc.get("schema_version") != version:
        raise DataError(f"{where}: schema_version: expected {version}, "
                        f"got {doc.get('schema_version')!r}")
    return doc


def unusable(values, *, allow_nan: bool = False) -> tuple[int, str] | None:
    """Index and reason of the first value of a numeric column a loader must refuse, or ``None``.

    Refused: NaN (unless ``allow_nan``), infinity, and a magnitude above
    ``sqrt(max_float / n) / 2`` for ``n`` values, beyond which the column's sum of squares
    (variance, RMS, least squares) overflows.
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    bad = np.isinf(v) if allow_nan else ~np.isfinite(v)
    if bad.any():
        return int(np.argmax(bad)), "not a finite number"
    limit = math.sqrt(np.finfo(np.float64).max / max(v.size, 1)) / 2
    with np.errstate(invalid="ignore"):
        big = np.abs(v) > limit
    if big.any():
        return int(np.argmax(big)), "too large (the column's sum of squares would overflow)"
    return None
