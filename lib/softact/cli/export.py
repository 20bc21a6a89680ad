"""``softact export-c``: a model as C99 (forward model, bisection and exact inverse)."""

from __future__ import annotations

from softact.embedded import export_c
from softact.files import check_output_dir
from softact.hysteresis.models import MPIModel, load_model
from softact.protocols.seed000 import SETUP

__all__ = ["cli_export_c"]


def _units(model: MPIModel) -> tuple[str, str]:
    """Input and output units from a fitted model's data columns (``p_meas_bar`` -> ``bar``)."""
    data = model.provenance.get("data") or {}
    cols = [str(data.get(key, "")) for key in ("input_col", "output_col")]
    return tuple(c.rpartition("_")[2] if "_" in c else "" for c in cols)


def _run(args) -> int:
    check_output_dir(args.out, option="--out")
    model = load_model(args.model)
    if not isinstance(model, MPIModel):
        raise ValueError(f"{args.model}: expected an MPI or PI model, got {type(model).__name__}")
    for path in export_c(model, args.out):
        print(path)
    print(f"{args.model}: n_p = {model.n_p}, n_d = {model.n_d}; its inverse report "
          f"(softact.hysteresis.invertibility, bisection tolerance {args.eps:g}).\n"
          "Both exported inverses meet every target the model can reach from its state; where "
          "a target has several roots, the exact inverse takes the one nearest the previous "
          "command.")
    print(model.invertibility(eps=args.eps, max_iter=SETUP.max_iter).summary(*_units(model)))
    return 0


def cli_export_c(parser) -> None:
    """``softact export-c MODEL.json --out DIR``."""
    parser.add_argument("model", help="model JSON (MPI or PI) written by softact")
    parser.add_argument("--out", required=True, help="output folder for the C files")
    parser.add_argument("--eps", type=float, default=SETUP.eps_mm,
                        help="bisection tolerance for the printed inverse report, in the "
                        "model's output units (default 0.05)")
    parser.set_defaults(func=_run)
