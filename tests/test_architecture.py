"""The import rules of docs/ARCHITECTURE.md: every module imports only its own layer and below.

Every import is read from the source (``ast``), the ones inside functions too; a module whose
layer the table does not give fails as well, so a new package has to be placed in it.
"""

import ast
from pathlib import Path

import pytest

LIB = Path(__file__).resolve().parents[1] / "lib"

#: Layer of each package or module, lowest first (docs/ARCHITECTURE.md, "Who may import whom").
LAYERS = {
    "softact": 0, "softact.errors": 0, "softact.files": 0, "softact.paths": 0,
    "softact.notebook_params": 0, "softact.plotting": 0, "softact.results": 0,
    "softact.hysteresis": 1, "softact.metrics": 1, "softact.materials": 1,
    "softact.control": 2,
    "softact.plants": 3,
    "softact.identify": 4, "softact.vision": 4, "softact.export_c": 4,
    "softact.rig": 5,
    "softact.protocols": 6, "softact.paper": 6,
    "softact.reproduction": 7, "softact.explore": 7,
    "softact.cli": 8, "softact.__main__": 8,
}
TOP = max(LAYERS.values())


def layer(module: str) -> int | None:
    """Layer of a dotted module name: that of its longest prefix in the table."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        name = ".".join(parts[:n])
        if name in LAYERS and (n > 1 or name == module):
            return LAYERS[name]
    return None


def module_name(path: Path) -> str:
    parts = list(path.relative_to(LIB).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(source: str, module: str, is_package: bool) -> list[tuple[str, int]]:
    """``(softact module, line)`` of every import in ``source`` (function-level ones too)."""
    package = module if is_package else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            for alias in node.names:   # "from softact import paper" imports softact.paper
                sub = f"{name}.{alias.name}"
                found.append((sub if _is_module(sub) else name, node.lineno))
    return [(m, line) for m, line in found if m == "softact" or m.startswith("softact.")]


def _is_module(name: str) -> bool:
    path = LIB.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The imports of ``module`` that break the table, as readable lines."""
    own = layer(module)
    if own is None:
        return [f"{module}: no layer in the table"]
    out = []
    for target, line in imported(source, module, is_package):
        theirs = layer(target)
        if theirs is None:
            out.append(f"{module}:{line} imports {target}, which has no layer in the table")
        elif theirs > own:
            out.append(f"{module} (layer {own}):{line} imports {target} (layer {theirs})")
    return out


def modules():
    return sorted(LIB.joinpath("softact").rglob("*.py"))


def test_every_import_keeps_to_the_layers():
    bad = [v for path in modules()
           for v in violations(path.read_text(), module_name(path), path.name == "__init__.py")]
    assert not bad, "imports that break docs/ARCHITECTURE.md:\n" + "\n".join(bad)


def test_every_module_has_a_layer():
    assert all(layer(module_name(p)) is not None for p in modules())


@pytest.mark.parametrize("module, source, broken", [
    ("softact.hysteresis.models", "def f():\n    from softact import paper\n", True),
    ("softact.rig.client", "from softact.protocols.seed000 import SETUP\n", True),
    ("softact.control.pid", "import softact.plants.hbma\n", True),
    ("softact.identify.fit", "from ..protocols import trials\n", True),
    ("softact.protocols.seed000", "from softact.rig import sequence\nfrom softact import paper\n",
     False),
    ("softact.cli.identify", "from softact.rig.run_folder import find_run_csv\n", False),
    ("softact.rig.sequence", "import argparse\nfrom softact.cli import main\n", True),
])
def test_the_check_finds_a_planted_import(module, source, broken):
    """The check itself: an upward import planted in a module is reported, a downward one not."""
    assert bool(violations(source, module)) is broken


def test_the_table_matches_the_document():
    text = (LIB.parent / "docs" / "ARCHITECTURE.md").read_text()
    for name, n in LAYERS.items():
        if name != "softact":
            assert f"`{name.removeprefix('softact.')}`" in text, f"{name} not in the document"
    for n in range(TOP + 1):
        assert f"| {n} |" in text


# ----------------------------------------------------------------------------- notebooks narrate
#: a function that draws calls one of these (matplotlib's axes, figures, pyplot)
_DRAWS = ("ax.", "axes", "plt.", "fig.", "figure", ".plot(")


def long_computing_functions(source: str, limit: int = 10) -> list[str]:
    """Functions a notebook cell defines over ``limit`` lines that draw nothing: computation that
    belongs in the library (notebooks narrate, set parameters, call and plot)."""
    lines = [line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))]
    return [node.name for node in ast.walk(ast.parse("\n".join(lines)))
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno + 1 > limit
            and not any(mark in ast.unparse(node) for mark in _DRAWS)]


def test_notebooks_define_no_long_function_that_computes():
    import json

    found = {}
    for nb in sorted((LIB.parent / "notebooks").glob("[0-9][0-9]_*.ipynb")):
        for i, cell in enumerate(json.loads(nb.read_text())["cells"]):
            if cell["cell_type"] == "code":
                names = long_computing_functions("".join(cell["source"]))
                if names:
                    found[f"{nb.name} cell {i}"] = names
    assert not found, f"move into lib/ (protocols/...): {found}"


def test_the_notebook_check_finds_a_planted_function():
    body = "".join(f"    total += {i}\n" for i in range(10))
    assert long_computing_functions(f"def table(rows):\n    total = 0\n{body}    return total\n") == ["table"]
    drawn = "def draw(ax):\n" + "".join(f"    ax.plot([{i}])\n" for i in range(12))
    assert long_computing_functions(drawn) == []
