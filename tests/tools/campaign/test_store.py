"""The campaign's results store: durable rows, a refused foreign store, reproducible Parquet bytes."""
from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from support import quick_evaluate, small_campaign

from tools.campaign.runs import Campaign, Run
from tools.campaign.store import JOURNAL_NAME, RUNS_NAME, Store
from tools.errors import UserError


def _plain(value: object) -> object:
    """A numpy scalar as its Python value (the store keeps Python scalars)."""
    return value.item() if hasattr(value, "item") else value


def _fill(out: Path, campaign: Campaign, order: list[int]) -> bytes:
    with Store(out, campaign) as store:
        for index in order:
            store.add(campaign.runs[index], quick_evaluate(campaign.runs[index]))
        store.write_parquet()
    return (out / RUNS_NAME).read_bytes()


def test_the_parquet_bytes_depend_on_the_rows_not_on_the_order_they_finished(tmp_path: Path) -> None:
    campaign = small_campaign(12)
    forward = _fill(tmp_path / "forward", campaign, list(range(12)))
    backward = _fill(tmp_path / "backward", campaign, list(range(11, -1, -1)))
    assert forward == backward
    table = pq.read_table(tmp_path / "forward" / RUNS_NAME)
    assert table.column("index").to_pylist() == list(range(12))
    assert table.column("key").to_pylist() == [run.key for run in campaign.runs]
    assert table.schema.field("move.peak_ratio.full").type == "double"
    assert table.schema.field("pass.observer.improvement.mimo").type == "bool"  # None and bools
    assert not table.schema.metadata  # no pandas metadata, no time stamps
    expected = [quick_evaluate(run) for run in campaign.runs]
    for column in ("move.peak_ratio.full", "observer.improvement.mimo", "push.settle_periods", "pass"):
        values = table.column(column).to_pylist()
        assert [repr(value) for value in values] == [repr(_plain(row[column])) for row in expected]  # exact, NaN too


def test_a_row_cut_short_by_a_kill_is_dropped_and_the_finished_ones_count(tmp_path: Path) -> None:
    campaign = small_campaign(6)
    with Store(tmp_path, campaign) as store:
        for run in campaign.runs[:3]:
            store.add(run, quick_evaluate(run))
    journal = tmp_path / JOURNAL_NAME
    line = json.dumps(quick_evaluate(campaign.runs[3]))
    journal.write_text(journal.read_text() + line[: len(line) // 2])  # SIGKILL in the middle of a write
    with Store(tmp_path, campaign) as store:
        assert store.done_keys() == {run.key for run in campaign.runs[:3]}
        store.add(campaign.runs[3], quick_evaluate(campaign.runs[3]))
        assert len(store.done_keys()) == 4
        assert store.write_parquet().rows == 4


def test_a_store_of_another_spec_is_refused_unless_fresh(tmp_path: Path) -> None:
    campaign = small_campaign(4)
    _fill(tmp_path, campaign, [0, 1])
    edited = Campaign(campaign.name, "b" * 64, campaign.runs)
    with pytest.raises(UserError, match="another campaign spec.*--fresh"):
        Store(tmp_path, edited)
    (tmp_path / "report.html").write_text("the earlier campaign's report")
    with Store(tmp_path, edited, fresh=True) as store:
        assert store.done_keys() == set()
    with Store(tmp_path, edited) as store:  # the folder is the edited campaign's now
        assert store.done_keys() == set()


def test_a_folder_of_other_files_is_refused(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(UserError, match="holds no campaign"):
        Store(tmp_path, small_campaign(2))


def test_one_process_writes_a_store_at_a_time(tmp_path: Path) -> None:
    campaign = small_campaign(2)
    with Store(tmp_path, campaign):
        with pytest.raises(UserError, match="another `ladder campaign` process"):
            Store(tmp_path, campaign)


def test_rows_of_runs_that_are_not_the_campaigns_are_ignored_with_a_count(tmp_path: Path) -> None:
    campaign = small_campaign(6)
    _fill(tmp_path, campaign, list(range(6)))
    fewer = Campaign(campaign.name, campaign.source_sha256, campaign.runs[:4])
    with Store(tmp_path, fewer) as store:
        assert len(store.done_keys()) == 4
        written = store.write_parquet()
    assert (written.rows, written.ignored) == (4, 2)
    assert written.passed == sum(quick_evaluate(run)["pass"] is True for run in fewer.runs)
    assert pq.read_table(tmp_path / RUNS_NAME).num_rows == 4


def test_a_row_must_be_its_runs(tmp_path: Path) -> None:
    campaign = small_campaign(2)
    with Store(tmp_path, campaign) as store:
        with pytest.raises(ValueError, match="its row has the key"):
            store.add(campaign.runs[0], quick_evaluate(campaign.runs[1]))
        with pytest.raises(ValueError, match="is not a str, int, float, bool or None"):
            store.add(campaign.runs[0], {**quick_evaluate(campaign.runs[0]), "trace": [1, 2]})


def test_a_campaign_of_two_runs_with_the_same_inputs_is_refused(tmp_path: Path) -> None:
    run = small_campaign(1).runs[0]
    twice = Campaign("twice", "c" * 64, (run, Run.of(1, run.inputs)))
    with pytest.raises(UserError, match="runs 0 and 1 have the same inputs"):
        Store(tmp_path, twice)
