"""Notebook list parameters: what papermill's -p, -y and -f deliver."""

import ast
import json

import papermill
import pytest
import yaml

from softact import paths
from softact.notebook_params import list_parameter

NOTEBOOKS = sorted((paths.project_root() / "notebooks").glob("[0-9][0-9]_*.ipynb"))


@pytest.mark.parametrize("value", ['["half"]', "[half]", "- half", ["half"], ("half",)])
def test_lists_and_the_text_of_lists(value):
    assert list_parameter("trajectories", value) == ["half"]


def test_papermill_p_delivers_text_that_is_parsed():
    # papermill's own conversion of `-p trajectories '["half"]'`
    from papermill.cli import _resolve_type
    assert list_parameter("trajectories", _resolve_type('["half"]')) == ["half"]


@pytest.mark.parametrize("value, match", [
    ("half", r"parameter trajectories: expected a list, got the text 'half'; with papermill "
             r"pass a list as YAML: -y 'trajectories: \[a, b\]'"),
    ("[half", r"parameter trajectories: '\[half' is not a list \(ParserError\)"),
    (5, "parameter trajectories: expected a list, got int 5"),
    ("{a: 1}", "parameter trajectories: expected a list, got the text"),
    ("[]", "parameter trajectories: the list is empty"),
    ("[half, 3]", r"parameter trajectories: item 1 \(3\): expected str, got int"),
])
def test_anything_else_names_the_parameter(value, match):
    with pytest.raises(ValueError, match=match):
        list_parameter("trajectories", value)


def test_choices_kinds_and_length():
    assert list_parameter("c", "[poly]", choices=("poly", "mpi")) == ["poly"]
    with pytest.raises(ValueError, match=r"parameter c: item 0 \('pid'\) is not one of \['poly', 'mpi'\]"):
        list_parameter("c", ["pid"], choices=("poly", "mpi"))
    assert list_parameter("g", "[1, 0.5, 0]", kind=float, length=3) == [1.0, 0.5, 0.0]
    with pytest.raises(ValueError, match="parameter g: expected 3 items, got 2"):
        list_parameter("g", [1.0, 2.0], kind=float, length=3)
    with pytest.raises(ValueError, match=r"item 0 \(True\): expected float, got bool"):
        list_parameter("g", [True], kind=float)
    with pytest.raises(ValueError, match=r"item 0 \(True\): expected int, got bool"):
        list_parameter("n", [True], kind=int)
    assert list_parameter("e", [], allow_empty=True) == []


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_papermill_reads_every_parameter_of_each_notebook(notebook):
    """papermill's parameter parser skips a line with a second ``=`` (e.g. in its comment), and
    ``-p NAME`` then warns that NAME is unknown: every assignment of the cell must be read."""
    cell = next(c for c in json.loads(notebook.read_text())["cells"]
                if "parameters" in c.get("metadata", {}).get("tags", []))
    assigned = {node.targets[0].id for node in ast.parse("".join(cell["source"])).body
                if isinstance(node, ast.Assign)}
    assert assigned and assigned == set(papermill.inspect_notebook(str(notebook)))


@pytest.mark.parametrize("defaults", sorted((paths.project_root() / "params" / "default")
                                            .glob("*.yaml")), ids=lambda p: p.stem)
def test_make_runs_parameters_state_only_what_differs_from_the_notebook(defaults):
    """``params/default/NN.yaml`` (what ``make run`` passes) names parameters of its notebook and
    only values other than the notebook's own: a value stated twice would let a change of one
    be silently undone by the other."""
    notebook = paths.project_root() / "notebooks" / f"{defaults.stem}.ipynb"
    own = {name: ast.literal_eval(p["default"])
           for name, p in papermill.inspect_notebook(str(notebook)).items()}
    given = yaml.safe_load(defaults.read_text())
    assert set(given) <= set(own), f"not parameters of {notebook.name}: {set(given) - set(own)}"
    same = {name for name, value in given.items() if own[name] == value}
    assert not same, f"{defaults.name} repeats the notebook's own value of {sorted(same)}"
