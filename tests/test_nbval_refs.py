"""The notebooks' regression contract: a changed key number must make nbval fail."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

HERE = Path(__file__).resolve().parent
spec = importlib.util.spec_from_file_location("nbval_refs", HERE / "nbval" / "refs.py")
refs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(refs)


def _notebook(path: Path, value: str) -> None:
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("x = 2"),
                nbformat.v4.new_code_cell(f"# NBVAL_CHECK_OUTPUT\nprint(f'rmse {{{value}:.3f}} mm')")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


def _nbval(folder: Path) -> int:
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "--nbval-lax", "--nbval-current-env", "-o", "addopts=", str(folder)],
                          capture_output=True, text=True, timeout=120).returncode


@pytest.mark.parametrize("reference, expect_rc", [("0.478", 0), ("0.479", 1)])
def test_changed_key_number_fails_nbval(tmp_path, reference, expect_rc):
    run_dir, ref_dir, test_dir = (tmp_path / n for n in ("run", "refs", "ci"))
    for d in (run_dir, ref_dir, test_dir):
        d.mkdir()
    _notebook(run_dir / "nb.ipynb", reference)      # what the reference run printed (executed)
    executed = nbformat.read(run_dir / "nb.ipynb", as_version=4)
    for n, cell in enumerate(executed.cells, 1):
        cell.execution_count = n
    executed.cells[1].outputs = [nbformat.v4.new_output("stream", name="stdout",
                                                        text=f"rmse {reference} mm\n")]
    nbformat.write(executed, run_dir / "nb.ipynb")
    refs.update(run_dir, ref_dir)
    _notebook(test_dir / "nb.ipynb", "0.478")                        # what the code computes now
    refs.inject(test_dir, ref_dir)
    stored = json.loads((test_dir / "nb.ipynb").read_text())
    assert stored["cells"][1]["outputs"][0]["text"] == f"rmse {reference} mm\n"
    assert _nbval(test_dir) == expect_rc


def test_missing_reference_is_an_error(tmp_path):
    _notebook(tmp_path / "nb.ipynb", "1.0")
    with pytest.raises(SystemExit, match="make nbval-refs"):
        refs.inject(tmp_path, tmp_path / "no-refs")
