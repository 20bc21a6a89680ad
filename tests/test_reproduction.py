"""Reproduction findings: recomputed numbers, file round trip, report."""

import pytest

from softact import reproduction as rp


def test_seed000_recomputed_numbers():
    by_item = {f.item: f for f in rp.seed000_findings()}
    assert by_item["improvement, full inflation, deflation phase"].workbook_value == "70.7 %"
    assert by_item["Table I polynomial RMSE"].verdict == rp.INCONSISTENT
    assert by_item["overall steady-state standard deviation, full inflation"].workbook_value \
        == "0.138 mm"


def test_round_trip_and_markdown(tmp_path, monkeypatch):
    monkeypatch.setenv("SOFTACT_OUTPUT", str(tmp_path))
    rows = [rp.Finding("seed 002", "Table 8 row 1 E", "1.0 mm", "1.2 mm", rp.RECOMPUTED,
                       rp.INCONSISTENT, "E recomputed from its coordinates")]
    rp.save_findings(rows, "demo")
    assert rp.load_findings() == rows
    text = rp.write_markdown(rows, tmp_path / "R.md").read_text()
    assert "| Table 8 row 1 E | 1.0 mm | 1.2 mm |" in text and "E recomputed" in text


def test_unknown_verdict_rejected():
    with pytest.raises(ValueError, match="verdict"):
        rp.Finding("seed 000", "x", "1", "2", rp.RECOMPUTED, "close enough")
