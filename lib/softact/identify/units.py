"""The unit of a log's column: given (``--input-unit``, ``--output-unit``) or read from its name.

A name says its unit only in brackets or parentheses at its end (``P1 [kPa]``, ``Angle (deg)``)
or after its last underscore when that is one of :data:`KNOWN_UNITS` (``p_meas_bar``; case
matters). Otherwise it has none (``meas_pres_DF`` is not in "DF"), and reports name the option.

Examples
--------
>>> column_unit("p_meas_bar").unit, column_unit("P1 [kPa]").unit, column_unit("Angle (deg)").name
('bar', 'kPa', 'Angle')
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["KNOWN_UNITS", "ColumnUnit", "column_unit", "check_unit"]

#: units a column-name suffix (``name_UNIT``) is read as; short words that are often not units
#: (``in``, ``min``, ``h``, ``l``, ``A``) are left out
KNOWN_UNITS = frozenset({
    "bar", "mbar", "Pa", "hPa", "kPa", "MPa", "psi",        # pressure
    "m", "cm", "mm", "um", "µm", "nm",                      # length
    "deg", "rad", "mrad",                                   # angle
    "V", "mV", "mA",                                        # electrical
    "N", "mN", "kN", "Nm", "Nmm",                           # force, torque
    "s", "ms", "Hz",                                        # time, frequency
    "degC",                                                 # temperature
})

_BRACKETED = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<sq>[^\[\]]*)\]|\((?P<par>[^()]*)\))\s*$")


def check_unit(text: str, option: str) -> str:
    """A unit given on the command line, stripped; ValueError naming ``option`` if it is blank."""
    unit = text.strip()
    if not unit:
        raise ValueError(f"{option}: expected a unit (e.g. kPa, deg), got {text!r}")
    return unit


@dataclass(frozen=True)
class ColumnUnit:
    """A column's quantity name and unit, and where the unit came from.

    ``name`` is the column name without its unit; ``unit`` is ``""`` when not known;
    ``source`` is ``"given"``, ``"column name"``, another origin (``"model file"``) or ``""``.
    """

    column: str
    name: str
    unit: str
    source: str
    option: str = ""

    def label(self) -> str:
        """The unit, or ``(unit not given: OPTION)``."""
        return self.unit or f"(unit not given: {self.option or 'no unit'})"

    def describe(self) -> str:
        """One phrase for a report: ``'h_mm' in mm (column name)``."""
        if not self.unit:
            return f"{self.column!r} {self.label()}"
        return f"{self.column!r} in {self.unit} ({self.source})"


def column_unit(column: str, given: str | None = None, option: str = "",
                source: str = "given") -> ColumnUnit:
    """The unit of ``column``: ``given`` (from ``source``), else what its name says."""
    match = _BRACKETED.match(column)
    if match and (match["sq"] or match["par"] or "").strip():
        name, unit = match["name"].strip() or column, (match["sq"] or match["par"]).strip()
    else:
        stem, sep, suffix = column.rpartition("_")
        name, unit = (stem, suffix) if sep and stem and suffix in KNOWN_UNITS else (column, "")
    if given is not None:
        return ColumnUnit(column, name, check_unit(given, option or "unit"), source, option)
    return ColumnUnit(column, name, unit, "column name" if unit else "", option)
