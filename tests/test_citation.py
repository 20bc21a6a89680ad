"""CITATION.cff is valid Citation File Format 1.2.0 and cites the three source papers; LICENSE is
the licence pyproject.toml states.

Validated as ``cffconvert --validate`` does it (tests/cff/SOURCE.md says why with a copy of its
schema): the YAML loaded with timestamps kept as text, then ``jsonschema.validate`` with a format
checker.
"""

import json
import tomllib

import jsonschema
import pytest
import yaml

from softact import paths

ROOT = paths.project_root()
SCHEMA = json.loads((ROOT / "tests" / "cff" / "schema-1.2.0.json").read_text())


class _TextTimestamps(yaml.SafeLoader):
    """YAML with dates read as text, as cffconvert reads CITATION.cff."""


_TextTimestamps.add_constructor("tag:yaml.org,2002:timestamp",
                                yaml.SafeLoader.yaml_constructors["tag:yaml.org,2002:str"])


def load_cff(text: str) -> dict:
    return yaml.load(text, Loader=_TextTimestamps)


def validate(cff: dict) -> None:
    jsonschema.validate(instance=cff, schema=SCHEMA, format_checker=jsonschema.FormatChecker())


@pytest.fixture(scope="module")
def cff() -> dict:
    return load_cff((ROOT / "CITATION.cff").read_text())


def test_citation_cff_is_valid(cff):
    validate(cff)


def test_the_validation_rejects_a_broken_file(cff):
    broken = {k: v for k, v in cff.items() if k != "authors"}
    with pytest.raises(jsonschema.ValidationError, match="authors"):
        validate(broken)
    with pytest.raises(jsonschema.ValidationError):
        validate(dict(cff, references=[{"type": "article", "title": "no authors"}]))


def test_dates_stay_text():
    assert load_cff("date-released: 2026-12-23")["date-released"] == "2026-12-23"


def test_it_cites_the_three_seeds_as_their_texts_name_them(cff):
    seeds = paths.paper_dir() / "seeds"
    heads = {n: " ".join((seeds / f"seed00{n}.txt").read_text().split()) for n in range(3)}
    refs = cff["references"]
    assert len(refs) == 3
    for n, ref in enumerate(refs):
        title = " ".join(ref["title"].split())
        assert title in heads[n], f"reference {n}: title not in seed00{n}.txt"
        for author in ref["authors"]:
            assert author["family-names"] in heads[n], f"reference {n}: {author}"


def test_licence_matches_pyproject(cff):
    license_ = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"]
    assert cff["license"] == license_ == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "Copyright (c) 2026 the softact authors" in text
    assert cff["version"] == tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
