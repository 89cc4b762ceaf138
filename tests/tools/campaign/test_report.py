"""The campaign report, from a synthetic runs.parquet of the row layout of tools.campaign.evaluate."""
from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from can_io.files import PARTIAL_SUFFIX
from tools.campaign import report
from tools.campaign.runs import Run
from tools.core.scenario import Scenario
from tools.core.scenario_file import load_scenario
from tools.errors import UserError

LENGTHS = (20.0, 40.0, 53.2)
PAYLOADS = (0.0, 300.0)
STIFFNESS = (0.9, 1.0, 1.1)
LEVERS = ("paper_raise_65_71", "paper_raise_65_71_again")
BOUNDED = ("move.peak_ratio.full", "move.residual_ratio.full", "push.settle_periods", "observer.improvement.mimo")


def _label(stiffness: float) -> str:
    return "nominal" if stiffness == 1.0 else f"stiffness x{stiffness:.2f}"


def _row(index: int, length: float, payload: float, stiffness: float, lever: str) -> dict:
    """A fake row: figures that depend on the inputs, some outside their bounds."""
    run = Run.of(index, {"length_m": length, "payload_kg": payload, "stiffness_factor": stiffness, "lever": lever,
                         "uncertainty": _label(stiffness)})
    off = abs(stiffness - 1.0) * 10.0  # 0 nominal, 1 at +-10 %
    lowering = lever.endswith("again")
    figures = {
        "move.peak_ratio.full": 0.2 + 0.001 * (index % 7),
        "move.residual_ratio.full": 0.01 + 0.03 * off * length / 53.2 * payload / 300.0 + 0.001 * lowering,
        "move.residual_m.full": 0.001 * (1 + off),
        "push.settle_periods": 0.5 + 0.1 * off,
        "observer.improvement.mimo": (20.0 - 16.0 * off * 53.2 / length) if length >= 40.0 else math.nan,
        "observer.improvement.paper": 3.0,
    }
    limits = {"move.peak_ratio.full": ("<=", 0.35), "move.residual_ratio.full": ("<=", 0.03),
              "push.settle_periods": ("<=", 1.0), "observer.improvement.mimo": (">=", 5.0)}
    verdicts = {}
    for name, (operator, limit) in limits.items():
        value = figures[name]
        defined = not (name == "observer.improvement.mimo" and length < 40.0) and not (
            name == "push.settle_periods" and length < 40.0)
        verdicts[f"pass.{name}"] = (value <= limit if operator == "<=" else value >= limit) if defined else None
    return {"index": run.index, "key": run.key, "seed": run.seed, **run.inputs, **figures, **verdicts,
            "pass": all(verdict is not False for verdict in verdicts.values()),
            "provenance.tables_sha256": "ab" * 32}


def _rows() -> list[dict]:
    grid = itertools.product(STIFFNESS, LENGTHS, PAYLOADS, LEVERS)
    return [_row(index, length, payload, stiffness, lever)
            for index, (stiffness, length, payload, lever) in enumerate(grid)]


def _write(path: Path, rows: list[dict]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), path)
    return path


def _scenario_of(run: Run) -> Scenario:
    """A stand-in of tools.campaign.evaluate.scenario_of: the run's plant and seed."""
    return Scenario(length_m=float(run.inputs["length_m"]), payload_kg=float(run.inputs["payload_kg"]),
                    stiffness_factor=float(run.inputs["stiffness_factor"]), seed=run.seed)


@pytest.fixture
def campaign(tmp_path):
    rows = _rows()
    results = _write(tmp_path / "out" / "campaign-acceptance" / "runs.parquet", list(reversed(rows)))
    return rows, results, results.parent


def test_the_report_writes_its_files_and_the_page_is_self_contained(campaign):
    rows, results, out = campaign
    written = report.write_report(results, out, scenario_of=_scenario_of)
    assert all(path.is_file() for path in written)
    for name in (report.PAGE_NAME, report.MAPS_NAME, report.HISTOGRAMS_NAME, report.SUMMARY_NAME, report.MARKDOWN_NAME):
        assert out / name in written
    assert (out / report.MAPS_NAME).read_bytes().startswith(b"\x89PNG")
    assert (out / report.HISTOGRAMS_NAME).read_bytes().startswith(b"\x89PNG")
    page = (out / report.PAGE_NAME).read_text(encoding="utf-8")
    assert "Campaign acceptance" in page
    references = re.findall(r'(?:src|href)="([^"]*)"', page)
    assert references and all(reference.startswith("data:image/png;base64,") for reference in references)
    assert "http" not in page.replace("http-equiv", "")
    assert not list(out.rglob(f"*{PARTIAL_SUFFIX}"))


def test_the_counts_are_those_of_the_rows(campaign):
    rows, results, out = campaign
    loaded = report.load_results(results)
    failed = sum(1 for row in rows if row["pass"] is False)
    assert 0 < failed < len(rows)
    assert report.counts(loaded) == report.Counts(len(rows), len(rows) - failed, failed, 0)
    assert [row["index"] for row in loaded.rows] == sorted(row["index"] for row in rows)
    assert set(loaded.bounded) == set(BOUNDED)
    assert loaded.inputs == ("length_m", "payload_kg", "stiffness_factor", "lever", "uncertainty")
    summary = report.summary_text("acceptance", loaded, report.figure_catalogue(), [])
    assert summary.startswith(f"campaign acceptance: {len(rows)} runs, {len(rows) - failed} passed, {failed} failed")


def test_a_run_without_any_defined_bound_counts_as_n_a(tmp_path):
    rows = _rows()
    for name in BOUNDED:
        rows[0][f"pass.{name}"] = None
    loaded = report.load_results(_write(tmp_path / "runs.parquet", rows))
    total = report.counts(loaded)
    assert total.undefined == 1 and total.passed + total.failed + total.undefined == len(rows)


def test_each_bounded_figure_has_its_worst_run_and_its_command_reproduces_it(campaign):
    rows, results, out = campaign
    report.write_report(results, out, scenario_of=_scenario_of)
    summary = (out / report.SUMMARY_NAME).read_text(encoding="utf-8")
    limits = {"move.peak_ratio.full": 0.35, "move.residual_ratio.full": 0.03, "push.settle_periods": 1.0,
              "observer.improvement.mimo": -5.0}  # negative: a lower bound
    for name, limit in limits.items():
        judged = [row for row in rows if row[f"pass.{name}"] is not None]
        worst = min(judged, key=lambda row: ((limit - row[name]) if limit > 0 else (row[name] + limit), row["index"]))
        path = out / report.WORST_FOLDER / f"{name}-{worst['key'][:report.KEY_DIGITS]}.toml"
        assert f"ladder run --scenario {path}" in summary
        _, scenario = load_scenario(path)
        assert (scenario.length_m, scenario.payload_kg, scenario.stiffness_factor, scenario.seed) == (
            worst["length_m"], worst["payload_kg"], worst["stiffness_factor"], worst["seed"])


def test_the_failing_runs_are_listed_by_margin_after_the_worst(campaign):
    rows, results, out = campaign
    loaded = report.load_results(results)
    cases = [case for case in report.worst_cases(loaded, report.figure_catalogue(), out)
             if case.figure_id == "move.residual_ratio.full"]
    failing = [row for row in rows if row["pass.move.residual_ratio.full"] is False]
    assert len(failing) > report.FAILING_LISTED
    assert len(cases) == 1 + report.FAILING_LISTED
    assert cases[0].worst and not any(case.worst for case in cases[1:])
    margins = [case.margin for case in cases]
    assert margins == sorted(margins) and margins[0] < 0
    assert math.isclose(margins[0], (0.03 - max(row["move.residual_ratio.full"] for row in rows)) / 0.03)


def test_the_pass_maps_aggregate_the_other_axes_into_their_cell(campaign):
    rows, results, _ = campaign
    maps = report.pass_maps(report.load_results(results))
    assert [item.label for item in maps] == ["stiffness x0.90", "nominal", "stiffness x1.10"]
    nominal = maps[1]
    assert nominal.length_cells == ["20", "40", "53.2"] and nominal.payload_cells == ["0", "300"]
    assert np.all(nominal.share == 1.0) and not nominal.failing.any()
    for item, stiffness in zip(maps, STIFFNESS):
        for (row, column), failing in np.ndenumerate(item.failing):
            cell = [r for r in rows if r["stiffness_factor"] == stiffness and r["length_m"] == LENGTHS[column]
                    and r["payload_kg"] == PAYLOADS[row]]
            assert failing == sum(1 for r in cell if not r["pass"])
            assert item.share[row, column] == sum(1 for r in cell if r["pass"]) / len(cell)


def test_monte_carlo_lengths_are_binned(tmp_path):
    rows = _rows()
    for position, row in enumerate(rows):
        row["length_m"] = 12.0 + position * 41.2 / (len(rows) - 1)
    maps = report.pass_maps(report.load_results(_write(tmp_path / "runs.parquet", rows)))
    assert len(maps[0].length_cells) == report.MAX_MAP_CELLS
    assert maps[0].length_cells[0].startswith("12-") and maps[0].length_cells[-1].endswith("-53.2")
    assert sum(int(item.failing.sum()) for item in maps) == sum(1 for row in rows if not row["pass"])


def test_the_markdown_has_a_row_per_bounded_figure_and_uncertainty(campaign):
    rows, results, out = campaign
    report.write_report(results, out, scenario_of=_scenario_of)
    markdown = (out / report.MARKDOWN_NAME).read_text(encoding="utf-8")
    for name in BOUNDED:
        assert f"| `{name}` |" in markdown
    for label in ("nominal", "stiffness x0.90", "stiffness x1.10"):
        mine = [row for row in rows if row["uncertainty"] == label]
        passed = sum(1 for row in mine if row["pass"])
        assert f"| {label} | {len(mine)} | {passed} | {len(mine) - passed} |" in markdown
    worst_residual = max(row["move.residual_ratio.full"] for row in rows)
    assert f"{worst_residual:.1%}" in markdown


def test_a_new_report_replaces_the_worst_cases_of_the_last(campaign):
    rows, results, out = campaign
    stale = out / report.WORST_FOLDER / "stale.toml"
    stale.parent.mkdir(parents=True)
    stale.write_text("name = 'old'\n")
    report.write_report(results, out, scenario_of=_scenario_of)
    assert not stale.exists() and list((out / report.WORST_FOLDER).glob("*.toml"))


@pytest.mark.parametrize("make, message", [
    (lambda path: None, "no such file"),
    (lambda path: path.write_text("not parquet"), "not a Parquet file"),
    (lambda path: pq.write_table(pa.table({"a": [1, 2]}), path), "not a campaign's results (no column index"),
    (lambda path: pq.write_table(pa.Table.from_pylist(_rows()).slice(0, 0), path), "no runs in it"),
])
def test_results_that_are_not_a_campaigns_are_a_clear_error(tmp_path, make, message):
    path = tmp_path / "runs.parquet"
    make(path)
    with pytest.raises(UserError, match=re.escape(message)) as error:
        report.write_report(path, tmp_path / "out", scenario_of=_scenario_of)
    assert "ladder campaign" in str(error.value)
    assert not (tmp_path / "out").exists()


def test_beyond_the_panel_limit_the_other_uncertainties_share_the_last_map(tmp_path):
    rows = _rows()
    for row in rows:
        row["uncertainty"] = f"draw {row['index']}"
    maps = report.pass_maps(report.load_results(_write(tmp_path / "runs.parquet", rows)))
    assert len(maps) == report.MAX_MAP_PANELS
    assert maps[-1].label == f"{len(rows) - report.MAX_MAP_PANELS + 1} other uncertainties"
    judged = sum(int(item.failing.sum()) + int(np.nansum(item.share > 0)) for item in maps[:-1])
    assert judged == report.MAX_MAP_PANELS - 1  # one run each
    assert int(maps[-1].failing.sum()) == sum(1 for row in rows[report.MAX_MAP_PANELS - 1:] if not row["pass"])


def test_the_catalogue_has_the_labels_units_and_bounds_of_ladder_run():
    from tools.run.table import Bound

    catalogue = report.figure_catalogue()
    for name in BOUNDED:
        figure = catalogue[name]
        assert figure.bound is not None and figure.label and figure.label != name
    assert catalogue["observer.improvement.paper"].bound is None
    assert report.margin(0.041, catalogue["move.residual_ratio.full"].bound) < 0 < report.margin(
        0.02, catalogue["move.residual_ratio.full"].bound)
    assert math.isclose(report.margin(6.0, Bound(">=", 5.0)), 0.2)
    assert math.isclose(report.margin(0.041, Bound("<=", 0.03)), -0.011 / 0.03)
    assert math.isnan(report.margin(0.5, catalogue["spectrum.strain_ratio"].bound))  # relative to another figure
    assert math.isnan(report.margin(math.nan, Bound("<=", 1.0)))
