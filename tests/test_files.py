"""softact.files: output paths checked, files replaced whole, strict JSON both ways."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from softact.errors import DataError, MissingFileError, SoftactError, UsageError
from softact.files import (check_kind, check_output_dir, check_output_file, json_text,
                           open_atomic, read_json, unusable, write_json, write_text)


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old\n")
    with pytest.raises(RuntimeError, match="disk on fire"):
        with open_atomic(path) as fh:
            fh.write("half of the new ")
            raise RuntimeError("disk on fire")
    assert path.read_text() == "old\n" and sorted(os.listdir(tmp_path)) == ["out.csv"]
    write_text(path, "new\n")
    assert path.read_text() == "new\n" and sorted(os.listdir(tmp_path)) == ["out.csv"]


def test_new_files_get_the_usual_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        write_text(tmp_path / "a" / "b.txt", "x")  # missing folders are created
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a" / "b.txt").stat().st_mode) == 0o644


def test_output_paths_that_cannot_be_written_are_refused(tmp_path):
    a_file = tmp_path / "f.json"
    a_file.write_text("{}")
    cases = [(lambda: check_output_file(tmp_path, option="--out"), "is a folder"),
             (lambda: check_output_file(a_file / "x.json", option="--out"), "is a file, not a folder"),
             (lambda: check_output_file(a_file, option="--out", overwrite=False), "pass --overwrite"),
             (lambda: check_output_dir(a_file, option="--out"), "is a file, not a folder"),
             (lambda: check_output_dir(a_file / "sub" / "dir", option="--out"), "is a file")]
    for call, why in cases:
        with pytest.raises(UsageError, match=why) as info:
            call()
        assert str(info.value).startswith("--out ")
    assert check_output_file(a_file) == a_file and check_output_file(tmp_path / "new" / "m.json")
    assert check_output_dir(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(UsageError, match="not writable"):
            check_output_file(ro / "x.json")


def test_json_is_strict_on_the_way_out(tmp_path):
    doc = {"fit": {"rmse": np.float64(0.5), "w": np.array([1.0, 2.0])}, "path": tmp_path}
    assert json.loads(json_text(doc))["fit"] == {"rmse": 0.5, "w": [1.0, 2.0]}
    for bad, where in (({"a": [1.0, float("nan")]}, "a[1]: nan"),
                       ({"a": {"b": np.float64("-inf")}}, "a.b: -inf"),
                       (float("inf"), "(top level): inf")):
        with pytest.raises(DataError) as info:
            write_json(tmp_path / "x.json", bad)
        assert f"x.json: {where} is not a finite number" in str(info.value)
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("text, why", [
    ('{"a": NaN}', "NaN is not a number in JSON"),
    ('{"a": -Infinity}', "-Infinity is not a number in JSON"),
    ('{"a": 1e999}', "beyond the range of a float"),
    ('{"a": ' + "9" * 400 + "}", "integer of 400 digits is beyond the range of a float"),
    ('{"a": ' + "9" * 5000 + "}", "digits"),
    ("[" * 100000 + "]" * 100000, "nested too deeply"),
    ('{"a": 1,}', "line 1, column 9: not valid JSON"),
    ("", "not valid JSON"),
])
def test_json_is_strict_on_the_way_in(tmp_path, text, why):
    path = tmp_path / "doc.json"
    path.write_text(text)
    with pytest.raises(DataError, match=why) as info:
        read_json(path, "model file")
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_json_reader_names_missing_folders_and_binary_files(tmp_path):
    with pytest.raises(MissingFileError, match="nosuch.json: no such model file"):
        read_json(tmp_path / "nosuch.json", "model file")
    with pytest.raises(DataError, match="is a folder"):
        read_json(tmp_path)
    (tmp_path / "b.json").write_bytes(b"\xff\xfe{}")
    with pytest.raises(SoftactError, match="not UTF-8 text"):
        read_json(tmp_path / "b.json")
    assert read_json(_write(tmp_path / "ok.json", '{"a": [1, 2.5, "x", null]}')) == {"a": [1, 2.5, "x", None]}


def test_documents_of_another_kind_or_version_are_refused_naming_the_key():
    doc = {"kind": "softact.camera", "schema_version": 1}
    assert check_kind(doc, "c.json", "softact.camera", 1) is doc
    cases = [([], "softact.camera", None, "c.json: expected a JSON object"),
             ({"kind": "x"}, "softact.camera", None, "c.json: kind: expected 'softact.camera', got 'x'"),
             ({**doc, "schema_version": 7}, "softact.camera", None,
              "c.json: schema_version: expected 1, got 7"),
             ([], "softact.camera", "a camera file", "c.json: kind: expected a camera file")]
    for bad, kind, expected, message in cases:
        with pytest.raises(DataError) as info:
            check_kind(bad, "c.json", kind, 1, expected=expected)
        assert str(info.value) == message


def _write(path, text):
    path.write_text(text)
    return path


def test_unusable_values_are_found_with_their_index():
    n = 10_000
    limit = np.sqrt(np.finfo(float).max / n) / 2
    ok = np.full(n, limit * 0.99)
    assert unusable(ok) is None and np.isfinite(np.sum((ok - (-ok)) ** 2))  # spread of 2 limits
    bad = ok.copy()
    bad[1234] = limit * 1.01
    assert unusable(bad) == (1234, "too large (the column's sum of squares would overflow)")
    assert unusable([0.0, np.inf]) == (1, "not a finite number")
    assert unusable([np.nan, 1.0]) == (0, "not a finite number")
    assert unusable([np.nan, 1.0], allow_nan=True) is None
    assert unusable([]) is None
