"""The ``softact`` command (also ``python -m softact``): the library's only command-line layer.

A command ``NAME`` is registered in :data:`COMMANDS` and imported lazily (``softact --help``
stays fast); its module defines ``cli_NAME(parser)`` (dashes as underscores), which adds the
arguments and sets ``parser.set_defaults(func=...)``, a function of the parsed arguments
returning the exit code.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from softact.errors import SoftactError

__all__ = ["main", "COMMANDS", "DESCRIPTION", "argument_type"]

DESCRIPTION = ("softact: hysteresis-aware control of soft pneumatic actuators (also run as "
               "python -m softact). Run 'softact COMMAND --help' for a command's options.")

COMMANDS: dict[str, tuple[str, str]] = {
    "export-c": ("softact.cli.export", "write a model as C99 (forward model, bisection and exact inverse)"),
    "calibrate": ("softact.cli.vision", "calibrate a camera from checkerboard images"),
    "track": ("softact.cli.vision", "track the membrane apex and LED in a video or frame folder"),
    "fit-yeoh": ("softact.cli.materials", "fit Yeoh coefficients to tensile/biaxial/planar test data"),
    "fit-mpi": ("softact.cli.identify", "fit an MPI hysteresis model (seed 000 Eq. 5) to a log"),
    "fit-poly": ("softact.cli.identify", "fit the single polynomial P(H) (seed 000 Eq. 1) to a log"),
    "grid-search": ("softact.cli.identify", "MPI grid search over n_p x n_d (resumable, --jobs, --scheduler)"),
    "characterise": ("softact.cli.rig", "record seed 000's characterisation loops on a rig or sim://"),
    "rig-sim": ("softact.cli.rig", "serve the virtual rig on a pseudo-terminal (--pty) at real time"),
    "run-controller": ("softact.cli.control", "run seed 000 step trajectories with feedforward controllers, N trials"),
    "sbpsa-identify": ("softact.cli.sbpsa", "identify seed 001's SBPSA workspace and hysteresis models from two logs"),
}


def argument_type(parse):
    """``parse(text)`` as an argparse ``type``: its ``ValueError`` becomes a usage error."""
    def convert(text: str):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return convert


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="softact", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of a failure (also accepted after COMMAND)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_module, summary) in COMMANDS.items():
        sub.add_parser(name, help=summary, add_help=False)
    return parser


def _one_line(exc: BaseException) -> str:
    """The message of an expected failure on one line (OS errors as ``FILE: reason``)."""
    if isinstance(exc, OSError) and not isinstance(exc, SoftactError) and exc.strerror:
        where = exc.filename if exc.filename is not None else getattr(exc, "port", None)
        text = f"{where}: {exc.strerror}" if where is not None else exc.strerror
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    """Run the ``softact`` command line; returns the process exit code.

    An expected failure (a :class:`~softact.errors.SoftactError`, a refused value, an OS or
    serial-port error) ends with one line ``softact COMMAND: error: ...`` and exit code 1; Ctrl-C
    with 130; anything else is a bug: one line saying so, 70. ``--debug`` prints the traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    if not argv or argv[0] not in COMMANDS:
        _parser().parse_args(argv or ["--help"])
        return 2
    name, rest = argv[0], argv[1:]
    module_name, summary = COMMANDS[name]
    module = importlib.import_module(module_name)
    parser = argparse.ArgumentParser(prog=f"softact {name}", description=summary,
                                     epilog="--debug: show the traceback of a failure")
    getattr(module, "cli_" + name.replace("-", "_"))(parser)
    args = parser.parse_args(rest)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print(f"softact {name}: interrupted", file=sys.stderr)
        return 130
    except (SoftactError, ValueError, OSError, RuntimeError) as exc:
        # ValueError/RuntimeError: the library's checks; OSError includes serial.SerialException
        if debug:
            traceback.print_exc()
        print(f"softact {name}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - a bug: say so on one line, traceback on --debug
        if debug:
            traceback.print_exc()
        print(f"softact {name}: internal error (a bug; rerun with --debug for the traceback): "
              f"{type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return 70
