"""`ladder trace compare A B`: every metric with A, B and B/A, overlaid figures, like-for-like sway."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from plant_emulator.lever import LeverPoint, LeverProfile
from test_trace_control_support import PAPER_MOVE_S, hil_trace, read_candump, write_frames
from tools import cli
from tools.trace.analyse import decode_trace
from tools.trace.compare import COMPARE_SCHEMA, compare_traces
from tools.trace.control import control_report

ROW_KEYS = {"metric", "unit", "a", "b", "ratio"}


def paper(mode: str) -> Path:
    return hil_trace(f"paper_{mode}", mode=mode, duration_s=PAPER_MOVE_S)


def test_uncontrolled_against_controlled(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, page, json_path = tmp_path / "cmp", tmp_path / "cmp.html", tmp_path / "c.json"
    assert cli.main(["trace", "compare", str(paper("off")), str(paper("full")), "--labels", "uncontrolled",
                     "controlled", "--out", str(out), "--html", str(page), "--json", str(json_path), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("compare  A: uncontrolled = ") and "B/A" in text
    assert sorted(p.name for p in out.iterdir()) == ["compare.fig7_cage_angle.png", "compare.fig8_sway.png",
                                                     "compare.json", "compare.spectrum.png", "compare.txt"]
    document = json.loads(json_path.read_text())
    assert document == json.loads((out / "compare.json").read_text()) and document["schema"] == COMPARE_SCHEMA
    assert [t["label"] for t in document["traces"]] == ["uncontrolled", "controlled"]
    assert all(set(row) == ROW_KEYS for row in document["rows"])
    rows = {row["metric"]: row for row in document["rows"]}
    peak = rows["move 1: peak |v| during the move"]
    single = [control_report(decode_trace(paper(mode))).moves[0].peak_during_m for mode in ("off", "full")]
    assert (peak["a"], peak["b"]) == (single[0], single[1]) and peak["ratio"] == pytest.approx(single[1] / single[0])
    assert 0.11 <= peak["ratio"] <= 0.18 and rows["move 1: peak |v| after the reference stops"]["ratio"] < 0.03
    assert rows["spectrum gyro f0 amplitude"]["b"] is None and rows["spectrum gyro f0 amplitude"]["ratio"] is None
    assert "move 1: peak |v| during the move (m)" in text and f"{peak['ratio']:.3f}" in text
    html = page.read_text()
    assert html.count("data:image/png;base64,") == 3 and "uncontrolled vs controlled" in html


def test_both_traces_get_the_same_sway_source(tmp_path: Path) -> None:
    without_observer = write_frames(tmp_path / "no_diag.log",
                                    [f for f in read_candump(paper("full")) if f[1] != 0x400])
    comparison = compare_traces((paper("off"), without_observer), ("A", "B"))
    assert [report.sway_source for report in comparison.reports] == ["strain", "strain"]
    assert compare_traces((paper("off"), paper("full")), ("A", "B")).reports[0].sway_source == "v0_hat"


def test_different_move_counts_are_paired_in_order(tmp_path: Path) -> None:
    points = [LeverPoint(0, 0.0, False), LeverPoint(500_000, 0.0, True), LeverPoint(1_000_000, 0.0, True),
              LeverPoint(1_000_000, 1.0, True), LeverPoint(2_000_000, 1.0, True), LeverPoint(2_000_000, 0.0, True),
              LeverPoint(6_000_000, 0.0, True), LeverPoint(6_000_000, -1.0, True), LeverPoint(7_000_000, -1.0, True),
              LeverPoint(7_000_000, 0.0, True)]
    twice = hil_trace("two_moves", lever=LeverProfile("two_moves", points, 11_000_000, 65.0), duration_s=11.0)
    comparison = compare_traces((paper("full"), twice), ("one", "two"))
    assert [len(report.moves) for report in comparison.reports] == [1, 2]
    assert comparison.notes[0] == "one has 1 moves, two 2: the first 1 are compared"
    assert not any(row.metric.startswith("move 2") for row in comparison.rows)
    assert comparison.reports[1].moves[1].move_deg == pytest.approx(-comparison.reports[1].moves[0].move_deg, rel=0.05)


def test_bad_input_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "missing.log"
    assert cli.main(["trace", "compare", str(paper("off")), str(missing), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    error = capsys.readouterr().err
    assert str(missing) in error and "Traceback" not in error and not (tmp_path / "o").exists()
