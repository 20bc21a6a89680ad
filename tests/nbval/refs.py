"""Reference outputs for the notebooks' ``# NBVAL_CHECK_OUTPUT`` cells.

Notebooks are committed without outputs, and nbval skips the comparison for a cell that has never
run (``execution_count`` null). So the outputs that form the regression contract live here, one
JSON file per notebook (``tests/nbval/<stem>.json``, produced with ``params/ci/<stem>.yaml``), and
are written into the prepared notebooks just before nbval runs them:

    python tests/nbval/refs.py update build/ci-refs   # after executing the notebooks: record
    python tests/nbval/refs.py prepare build/ci notebooks/*.ipynb   # before nbval: parameters
                                                      # (params/ci/) in, references in place

``make nbval-refs`` records, ``make nbval`` prepares and checks.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

MARK = "# NBVAL_CHECK_OUTPUT"
HERE = Path(__file__).resolve().parent


def _check_cells(nb: dict) -> list[dict]:
    return [c for c in nb["cells"] if c["cell_type"] == "code"
            and "".join(c["source"]).lstrip().startswith(MARK)]


def _text_outputs(cell: dict) -> list[dict]:
    keep = []
    for out in cell.get("outputs", []):
        if out.get("output_type") == "stream" and out.get("name") == "stdout":
            text = "".join(out["text"])
            if keep and keep[-1].get("name") == "stdout":   # nbval compares coalesced streams
                keep[-1]["text"] += text
            else:
                keep.append({"output_type": "stream", "name": "stdout", "text": text})
        elif out.get("output_type") == "execute_result":
            keep.append({"output_type": "execute_result", "execution_count": 1, "metadata": {},
                         "data": {"text/plain": "".join(out["data"].get("text/plain", ""))}})
    return keep


def update(executed_dir: Path, ref_dir: Path = HERE) -> None:
    for path in sorted(Path(executed_dir).glob("*.ipynb")):
        nb = json.loads(path.read_text())
        cells = _check_cells(nb)
        refs = [{"first_line": "".join(c["source"]).splitlines()[1:2], "outputs": _text_outputs(c)}
                for c in cells]
        (ref_dir / f"{path.stem}.json").write_text(json.dumps(refs, indent=1) + "\n")
        print(f"{path.stem}: {len(refs)} checked cell(s) recorded")


def inject(prepared_dir: Path, ref_dir: Path = HERE) -> None:
    for path in sorted(Path(prepared_dir).glob("*.ipynb")):
        nb = json.loads(path.read_text())
        cells = _check_cells(nb)
        ref_path = ref_dir / f"{path.stem}.json"
        if not cells:
            continue
        if not ref_path.is_file():
            raise SystemExit(f"{path.name}: {len(cells)} checked cell(s) but no {ref_path}; "
                             "run `make nbval-refs`")
        refs = json.loads(ref_path.read_text())
        if len(refs) != len(cells):
            raise SystemExit(f"{path.name}: {len(cells)} checked cells, {ref_path} has {len(refs)};"
                             " run `make nbval-refs`")
        for n, (cell, ref) in enumerate(zip(cells, refs), start=1):
            cell["execution_count"] = n
            cell["outputs"] = ref["outputs"]
        path.write_text(json.dumps(nb, indent=1))


def prepare(out_dir: Path, notebooks: list[Path], params_dir: Path = HERE.parent.parent / "params"
            / "ci") -> None:
    """The notebooks with their CI parameters injected (``papermill --prepare-only``, in one
    process rather than one per notebook) and the references in place."""
    import warnings

    import papermill
    import yaml

    warnings.filterwarnings("ignore", message="Cell is missing an id field")
    for nb in notebooks:
        params = params_dir / f"{nb.stem}.yaml"
        values = yaml.safe_load(params.read_text()) if params.is_file() else {}
        papermill.execute_notebook(str(nb), str(out_dir / nb.name), parameters=values,
                                   prepare_only=True, kernel_name="python3", progress_bar=False,
                                   log_output=False)
    inject(out_dir)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] not in ("update", "prepare") or (
            sys.argv[1] == "update" and len(sys.argv) != 3):
        raise SystemExit(__doc__)
    if sys.argv[1] == "prepare":
        prepare(Path(sys.argv[2]), [Path(a) for a in sys.argv[3:]])
    else:
        update(Path(sys.argv[2]))
