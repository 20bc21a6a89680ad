"""``make book``: the workbook as a static HTML book, from the notebooks as ``make run`` executed them.

The pages: ``README.md`` as the landing page, one page per notebook (the executed copy in the run
folder, outputs as they are: myst-nb executes nothing), the reproduction report, ``docs/*.md`` and
an API reference of ``lib/softact`` from its docstrings (autosummary + numpydoc). The sources are
assembled in ``WORK/src`` (a file is rewritten only when its content changed, so that Sphinx
rebuilds only the pages that did), then Sphinx (configuration ``book/conf.py``) writes ``OUT``.

Usage: ``python book/build.py [--run build/run] [--report REPRODUCTION.md] [--out build/book]``
(``make book-check`` builds from the CI run it makes).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

API_PAGE = """API reference
=============

The library ``softact`` (``lib/softact/``), a page per module, from its docstrings.

.. autosummary::
   :toctree: api
   :recursive:

   softact
"""


def toctree(caption: str, entries: list[str]) -> str:
    """A hidden MyST toctree (the sidebar shows it) with ``caption`` over ``entries``."""
    lines = "\n".join(entries)
    return f"\n```{{toctree}}\n:caption: {caption}\n:hidden:\n\n{lines}\n```\n"


def sources(run_dir: Path, report: Path, root: Path = ROOT) -> dict[str, bytes]:
    """The book's source files, by path relative to the source folder.

    Every notebook ``root/notebooks/NN_*.ipynb`` must have its executed copy in ``run_dir`` and
    ``report`` must exist: a missing one raises :class:`FileNotFoundError` naming it.
    """
    stems = sorted(p.stem for p in (root / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    missing = [str(run_dir / f"{s}.ipynb") for s in stems if not (run_dir / f"{s}.ipynb").is_file()]
    if not report.is_file():
        missing.append(str(report))
    if missing:
        raise FileNotFoundError("not executed yet (make run writes them): " + ", ".join(missing))
    docs = sorted((root / "docs").glob("*.md"))
    files = {f"notebooks/{s}.ipynb": (run_dir / f"{s}.ipynb").read_bytes() for s in stems}
    files["REPRODUCTION.md"] = report.read_bytes()
    files.update({f"docs/{d.name}": d.read_bytes() for d in docs})
    files["api.rst"] = API_PAGE.encode()
    index = (root / "README.md").read_text()
    index += toctree("Notebooks", [f"notebooks/{s}" for s in stems])
    index += toctree("Report and documentation", ["REPRODUCTION"] + [f"docs/{d.stem}" for d in docs])
    index += toctree("Library", ["api"])
    files["index.md"] = index.encode()
    return files


def sync(files: dict[str, bytes], src: Path) -> None:
    """Make ``src`` hold exactly ``files`` (and autosummary's generated ``api/``), rewriting only
    the files whose content changed."""
    for rel, data in files.items():
        path = src / rel
        if not path.is_file() or path.read_bytes() != data:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    if src.is_dir():
        for path in src.rglob("*"):
            rel = path.relative_to(src).as_posix()
            if path.is_file() and rel not in files and not rel.startswith("api/"):
                path.unlink()


def build(run_dir: Path, report: Path, out: Path, work: Path) -> None:
    """Assemble the sources in ``work/src`` and run Sphinx into ``out`` (warnings fail it)."""
    src = work / "src"
    sync(sources(run_dir, report), src)
    cmd = [sys.executable, "-m", "sphinx", "-b", "html", "-q", "-W", "--keep-going",
           "-c", str(ROOT / "book"), "-d", str(work / "doctrees"), str(src), str(out)]
    subprocess.run(cmd, check=True, cwd=ROOT)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=ROOT / "build" / "run",
                        help="folder of the executed notebooks (default build/run)")
    parser.add_argument("--report", type=Path, default=ROOT / "REPRODUCTION.md",
                        help="the reproduction report (default REPRODUCTION.md)")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "book",
                        help="the book's HTML folder (default build/book)")
    parser.add_argument("--work", type=Path, default=None,
                        help="sources and Sphinx cache (default OUT-work)")
    args = parser.parse_args(argv)
    start = time.monotonic()
    out = args.out.resolve()
    try:
        build(args.run.resolve(), args.report.resolve(), out,
              (args.work or out.with_name(out.name + "-work")).resolve())
    except FileNotFoundError as exc:
        print(f"make book: {exc}", file=sys.stderr)
        return 1
    except subprocess.CalledProcessError as exc:
        print(f"make book: Sphinx failed (exit {exc.returncode})", file=sys.stderr)
        return 1
    print(f"make book: {out / 'index.html'} in {time.monotonic() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
