"""README's examples run as written on a fresh checkout.

Every command of README's ``bash`` blocks is either run here, in a fresh project folder
(``$SOFTACT_ROOT``: links to the checkout's notebooks, parameters, data and environment, no
``build/``, no ``figures/``), or named below with the reason it is not (hardware, the suite itself,
long). A command added to README that this file does not know fails the test, and so does a
command that fails. Commands run with small parameters: the overrides below are appended, so the
README's own arguments are used as written.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
from pathlib import Path

import pytest

from softact import paths

ROOT = paths.project_root()
README = ROOT / "README.md"

#: commands not run here, by their first words
NOT_RUN = {
    "make run": "executes every notebook with the default parameters (minutes)",
    "make test": "the unit tests and nbval: the suite this test is part of",
    "make firmware-check": "cross-compiles and runs QEMU; CI runs it after make test",
    "make lab": "starts an interactive JupyterLab server",
    "make env": "creates .venv, which this test runs in",
    "make bench": "the benchmarks (minutes)",
    "make ui-check": "installs Chromium and drives JupyterLab in it; CI runs it after make test",
    "make book": "needs make run's executed notebooks (minutes); make book-check builds one in CI",
    "make book-check": "runs every notebook, installs Chromium and opens the book in it; CI runs it",
    "make package-check": "builds the wheel and installs the locked environment afresh (minutes); CI runs it",
    "make binder-check": "installs the locked environment afresh and runs notebook 00 (minutes)",
}
#: a serial port of real hardware: commands naming one are not run
HARDWARE = re.compile(r"/dev/tty(ACM|USB)\d+")
#: small parameters appended to a papermill run, by notebook
SMALL = {
    "03_controller_runs.ipynb": ["-p", "trials", "1", "-p", "published_model", "False",
                                 "-y", "inverses: [exact]", "-y", "controllers: [poly, mpi]"],
    "02_mpi_grid_search.ipynb": [],      # README uses the CI parameter file already
}


def bash_blocks(text: str) -> list[list[list[str]]]:
    """The commands of every ```bash block as word lists: backslash continuations joined,
    comments dropped, ``a && b`` split in two."""
    blocks, current, lang = [], None, None
    for line in text.splitlines():
        if line.startswith("```"):
            if current is None:
                lang, current = line[3:].strip(), []
            else:
                if lang == "bash":
                    blocks.append(current)
                elif any(c.lstrip().startswith((".venv/", "softact ", "make ")) for c in current):
                    raise AssertionError(f"README: a code block with commands is not labelled "
                                         f"bash: {current[:2]}")
                current = None
            continue
        if current is not None:
            current.append(line)
    commands = []
    for block in blocks:
        cmds = []
        for line in "\n".join(block).replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            while "&&" in words:
                i = words.index("&&")
                cmds.append(words[:i])
                words = words[i + 1:]
            if words:
                cmds.append(words)
        commands.append(cmds)
    return commands


def test_readme_blocks_parse():
    blocks = bash_blocks(README.read_text())
    assert len(blocks) >= 4
    flat = [shlex.join(c) for b in blocks for c in b]
    assert any(["make", "env"] in b and ["mkdir", "-p", "build"] in b for b in blocks)
    assert any("papermill" in c for c in flat) and any("rig-sim" in c for c in flat)
    assert all("\\" not in c and "#" not in c for c in flat)


@pytest.fixture
def fresh_root(tmp_path):
    root = tmp_path / "checkout"
    root.mkdir()
    for name in ("notebooks", "params", "data", "lib", "pyproject.toml", ".venv"):
        (root / name).symlink_to(ROOT / name)
    env = {k: v for k, v in os.environ.items() if k not in ("SOFTACT_OUTPUT", "SOFTACT_FIGURES")}
    env["SOFTACT_ROOT"] = str(root)
    return root, env


def _run(cmd: list[str], root: Path, env: dict, timeout: float = 600) -> str:
    res = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, (f"README command failed ({res.returncode}): {shlex.join(cmd)}\n"
                                 f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return res.stdout


def _executed_text(notebook: Path) -> str:
    nb = json.loads(notebook.read_text())
    return "".join("".join(o.get("text", "")) for c in nb["cells"] if c["cell_type"] == "code"
                   for o in c.get("outputs", []))


def _check_papermill(args: list[str], root: Path, env: dict) -> None:
    notebooks = [a for a in args if a.endswith(".ipynb")]
    source, output = notebooks[0], notebooks[1]
    name = Path(source).name
    assert name in SMALL, f"README runs {name}: add its small parameters to SMALL"
    _run(args + SMALL[name], root, env)
    text = _executed_text(root / output)
    figures = root / "build" / "figures"
    assert not (root / "figures").exists(), "an ad-hoc run wrote into figures/"
    if name == "03_controller_runs.ipynb":
        # README's -p trials is overridden; its trajectories list is used as written
        assert "trajectory half:" in text and "trajectory full:" not in text
        assert (figures / "seed000_fig8_half_inflation.png").is_file()
    if name == "02_mpi_grid_search.ipynb":
        assert (figures / "identify_grid_rmse.png").is_file()
        assert (root / "build" / "results" / "02_mpi_grid_search").is_dir()


BLOCKS = bash_blocks(README.read_text())


def test_every_example_kind_is_run():
    """What the blocks below run between them: both papermill examples and a pty run."""
    runnable = [shlex.join(c) for b in BLOCKS for c in b
                if " ".join(c[:2]) not in NOT_RUN and not HARDWARE.search(shlex.join(c))]
    assert sum(c.startswith(".venv/bin/papermill") for c in runnable) == 2
    assert any(c.startswith(".venv/bin/softact characterise") for c in runnable)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_examples_run_as_written(fresh_root, index):
    """README's ``bash`` block ``index``, run as written (a block per test, so that they run
    side by side)."""
    root, env = fresh_root
    if index:  # the folder an earlier block makes (mkdir -p build, see test_readme_blocks_parse)
        (root / "build").mkdir()
    for block in BLOCKS[index:index + 1]:
        server, port = None, None
        try:
            for words in block:
                command = shlex.join(words)
                head = " ".join(words[:2])
                if head in NOT_RUN or HARDWARE.search(command):
                    continue
                if words[0] == "mkdir":
                    _run(words, root, env)
                elif words[0] == ".venv/bin/papermill":
                    _check_papermill(words, root, env)
                elif words[:2] == [".venv/bin/softact", "rig-sim"]:
                    # serves until stopped: started, its port checked, left running in the
                    # background (`&`) for the commands after it, else stopped
                    background = words[-1] == "&"
                    server = subprocess.Popen(words[:-1] if background else words, cwd=root,
                                              env=env, text=True, stdout=subprocess.PIPE,
                                              stderr=subprocess.PIPE)
                    port = server.stdout.readline().strip()
                    assert port.startswith("/dev/pts/"), server.stderr.read()
                    if not background:
                        server.terminate()
                        assert server.wait(60) == 0
                        server = None
                elif words[:2] == [".venv/bin/softact", "characterise"]:
                    assert server is not None, "characterise on a pty needs rig-sim first"
                    i = words.index("--port")
                    assert re.fullmatch(r"/dev/pts/\d+", words[i + 1])   # README's placeholder
                    words[i + 1] = port
                    out = _run(words, root, env, timeout=120)
                    frames = int(re.search(r"(\d+) camera frames", out).group(1))
                    assert frames > 100 and "sync:" not in out, out
                    run = json.loads((root / words[words.index("--out") + 1] / "run.json")
                                     .read_text())
                    assert run["sync"]["n_blinks"] == 6 and run["camera"]["kind"] == "file"
                elif words == ["kill", "%1"]:
                    assert server is not None
                    server.terminate()
                    assert server.wait(60) == 0
                    server = None
                elif words[:2] == [".venv/bin/softact", "sbpsa-identify"]:
                    out = _run(words, root, env)
                    assert "wrote " in out
                    model = json.loads((root / words[words.index("-o") + 1]).read_text())
                    assert model["schema_version"] >= 1
                else:
                    raise AssertionError(f"README command unknown to this test: {command!r}: "
                                         "run it here or name it in NOT_RUN")
        finally:
            if server is not None:
                server.kill()
                server.wait(60)
