"""``softact export-c``: a model as C99 (forward model, bisection and exact inverse)."""

from __future__ import annotations

import argparse

from softact.export_c import export_c
from softact.files import check_output_dir
from softact.hysteresis.models import MPIModel, load_model
from softact.identify.units import ColumnUnit, column_unit
from softact.protocols.seed000 import SETUP

__all__ = ["cli_export_c"]


def _units(model: MPIModel, args: argparse.Namespace) -> tuple[ColumnUnit, ColumnUnit]:
    """Input and output units: ``--input-unit``/``--output-unit``, else the ones the model
    records (``provenance.data.input_unit``), else what its data columns' names say."""
    data = model.provenance.get("data") or {}
    units = []
    for end in ("input", "output"):
        given, source = getattr(args, f"{end}_unit"), "given"
        if given is None and data.get(f"{end}_unit"):
            given, source = data[f"{end}_unit"], "model file"
        units.append(column_unit(str(data.get(f"{end}_col", end)), given, f"--{end}-unit", source))
    return units[0], units[1]


def _run(args: argparse.Namespace) -> int:
    check_output_dir(args.out, option="--out")
    model = load_model(args.model)
    if not isinstance(model, MPIModel):
        raise ValueError(f"{args.model}: expected an MPI or PI model, got {type(model).__name__}")
    xu, yu = _units(model, args)
    for path in export_c(model, args.out, units=(xu.unit, yu.unit)):
        print(path)
    print(f"{args.model}: n_p = {model.n_p}, n_d = {model.n_d}; units: input {xu.describe()}, "
          f"output {yu.describe()}; its inverse report (softact.hysteresis.invertibility, "
          f"bisection tolerance {args.eps:g}{' ' + yu.unit if yu.unit else ''}).\n"
          "Both exported inverses meet every target the model can reach from its state; where "
          "a target has several roots, the exact inverse takes the one nearest the previous "
          "command.")
    print(model.invertibility(eps=args.eps, max_iter=SETUP.max_iter).summary(xu.unit, yu.unit))
    return 0


def cli_export_c(parser: argparse.ArgumentParser) -> None:
    """``softact export-c MODEL.json --out DIR``."""
    parser.add_argument("model", help="model JSON (MPI or PI) written by softact")
    parser.add_argument("--out", required=True, help="output folder for the C files")
    parser.add_argument("--eps", type=float, default=SETUP.eps_mm,
                        help="bisection tolerance for the printed inverse report, in the "
                        "model's output units (default 0.05)")
    for end in ("input", "output"):
        parser.add_argument(f"--{end}-unit", default=None, metavar="UNIT",
                            help=f"unit of the model's {end} (e.g. kPa, deg); default: the one "
                                 f"the model file records, else from its data column's name")
    parser.set_defaults(func=_run)
