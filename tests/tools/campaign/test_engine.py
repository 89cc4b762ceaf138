"""The campaign engine: the same Parquet bytes serially, on a local cluster of 1 or 2 workers and on a
dask cluster that loses a worker in the middle; a resumed campaign computes only what did not finish."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import support
from support import quick_evaluate, slow_evaluate, small_campaign

from tools import cli, interrupt
from tools.campaign import engine
from tools.campaign.engine import run_campaign
from tools.campaign.runs import Run
from tools.campaign.store import JOURNAL_NAME, RUNS_NAME, Store
from tools.errors import UserError

ROOT = Path(__file__).resolve().parents[3]
#: seconds to wait for a scheduler or worker process to come up
START_TIMEOUT_S = 60


def _environment(**variables: str) -> dict[str, str]:
    """The environment of a process that imports the project and this folder (the fake evaluations),
    with ``variables``."""
    paths = [str(ROOT), str(support.HERE), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths), **variables}


def _serial_bytes(out: Path, count: int) -> bytes:
    summary = run_campaign(small_campaign(count), out, serial=True, evaluate=quick_evaluate)
    assert (summary.computed, summary.failed) == (count, 0)
    return summary.runs_path.read_bytes()


def _rows(path: Path) -> tuple[object, list[str]]:
    """A Parquet file's schema and its rows, each as the repr of its values (NaN equals NaN so)."""
    table = pq.read_table(path)
    return table.schema, [repr(row) for row in table.to_pylist()]


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """A dask scheduler and two workers (one thread each, no nanny: a kill is the worker's death) on
    127.0.0.1, as processes of their own: (the scheduler's address, the worker processes)."""
    from distributed import Client

    processes: list[subprocess.Popen[bytes]] = []
    scheduler_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    try:
        processes.append(subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                           "--scheduler-file", str(scheduler_file)], env=_environment(),
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + START_TIMEOUT_S
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        workers = [subprocess.Popen([*dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                     "--name", f"w{number}", "--local-directory", str(tmp_path / f"w{number}")],
                                    env=_environment(**{support.STARTS_VARIABLE: str(tmp_path / "starts.log")}),
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                   for number in range(2)]
        processes += workers
        with Client(address, timeout=START_TIMEOUT_S) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield address, workers
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
            process.wait()


def test_a_campaign_that_loses_a_worker_equals_the_serial_run_bit_for_bit(
        tmp_path: Path, dask_cluster: tuple[str, list[subprocess.Popen[bytes]]]) -> None:
    address, workers = dask_cluster
    count = 24
    finished: list[int] = []

    def kill_one_worker_in_the_middle(runs: int) -> None:
        finished.append(runs)
        if sum(finished) >= 4 and workers[0].poll() is None:
            workers[0].send_signal(signal.SIGKILL)
            workers[0].wait()
            finished.append(-count)  # marks the kill: the runs finished by then are the sum before it

    summary = run_campaign(small_campaign(count), tmp_path / "cluster", scheduler=address, evaluate=slow_evaluate,
                           progress=kill_one_worker_in_the_middle)
    assert workers[0].returncode == -signal.SIGKILL
    killed_after = sum(finished[:finished.index(-count)])
    assert 4 <= killed_after < count - 4  # in the middle: runs were still to do on both workers
    assert (summary.total, summary.skipped, summary.computed, summary.failed) == (count, 0, count, 0)
    starts = [line.split() for line in (tmp_path / "starts.log").read_text().splitlines()]
    started_by = {pid: {key for other, key in starts if other == pid} for pid, _ in starts}
    assert started_by.keys() == {str(worker.pid) for worker in workers}  # both worked
    killed, survivor = started_by[str(workers[0].pid)], started_by[str(workers[1].pid)]
    assert killed & survivor  # the runs the killed worker had started ran again on the other
    serial = _serial_bytes(tmp_path / "serial", count)
    assert summary.runs_path.read_bytes() == serial
    assert _rows(summary.runs_path) == _rows(tmp_path / "serial" / RUNS_NAME)


def test_a_cluster_whose_workers_cannot_import_the_evaluation_fails_its_runs_with_a_hint(
        tmp_path: Path, dask_cluster: tuple[str, list[subprocess.Popen[bytes]]],
        monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "only_here.py").write_text("from support import quick_evaluate\n\n\n"
                                           "def evaluate(run):\n    return quick_evaluate(run)\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # this process imports it, the workers do not
    from only_here import evaluate  # type: ignore[import-not-found]

    summary = run_campaign(small_campaign(2), tmp_path / "out", scheduler=dask_cluster[0], evaluate=evaluate)
    assert (summary.computed, summary.failed, summary.rows) == (0, 2, 0)
    assert all(failure.message.endswith("(the scheduler and the workers must import this checkout: PYTHONPATH or "
                                        "the installed package)") for failure in summary.failures)


def test_a_local_cluster_of_one_or_two_workers_gives_the_serial_bytes(tmp_path: Path) -> None:
    count = 12
    serial = _serial_bytes(tmp_path / "serial", count)
    for workers in (1, 2):
        summary = run_campaign(small_campaign(count), tmp_path / f"local-{workers}", workers=workers,
                               evaluate=quick_evaluate)
        assert (summary.computed, summary.failed, summary.rows) == (count, 0, count)
        assert summary.runs_path.read_bytes() == serial


class _Recording:
    """An evaluation that records the keys it evaluates and raises SIGINT's Interrupted after ``stop_after``."""

    def __init__(self, stop_after: int | None = None) -> None:
        self.keys: list[str] = []
        self.stop_after = stop_after

    def __call__(self, run: Run) -> dict[str, object]:
        if len(self.keys) == self.stop_after:
            raise interrupt.Interrupted(signal.SIGINT)
        self.keys.append(run.key)
        return quick_evaluate(run)


def test_a_stopped_campaign_resumes_without_recomputing_what_finished(tmp_path: Path) -> None:
    campaign, count, out = small_campaign(12), 12, tmp_path / "resumed"
    stopped = _Recording(stop_after=5)
    with pytest.raises(interrupt.Interrupted):
        run_campaign(campaign, out, serial=True, evaluate=stopped)
    assert pq.read_table(out / RUNS_NAME).num_rows == 5  # written on the way out
    resumed = _Recording()
    summary = run_campaign(campaign, out, serial=True, evaluate=resumed)
    assert (summary.skipped, summary.computed) == (5, count - 5)
    assert set(resumed.keys).isdisjoint(stopped.keys) and len(resumed.keys) == count - 5
    again = _Recording()
    summary = run_campaign(campaign, out, serial=True, evaluate=again)
    assert (summary.skipped, summary.computed, again.keys) == (count, 0, [])
    assert summary.runs_path.read_bytes() == _serial_bytes(tmp_path / "serial", count)


def test_a_campaign_killed_by_sigkill_loses_no_finished_run(tmp_path: Path) -> None:
    count, out = 16, tmp_path / "killed"
    script = ("import sys; from pathlib import Path; import support; from tools.campaign.engine import run_campaign; "
              f"run_campaign(support.small_campaign({count}), Path(sys.argv[1]), serial=True, "
              "evaluate=support.slow_evaluate)")
    process = subprocess.Popen([sys.executable, "-c", script, str(out)], env=_environment())
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline and process.poll() is None:
            journal = out / JOURNAL_NAME
            if journal.is_file() and journal.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.05)
        process.send_signal(signal.SIGKILL)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == -signal.SIGKILL
    finished = (out / JOURNAL_NAME).read_bytes().count(b"\n")
    assert 3 <= finished < count
    resumed = _Recording()
    summary = run_campaign(small_campaign(count), out, serial=True, evaluate=resumed)
    assert (summary.skipped, summary.computed, len(resumed.keys)) == (finished, count - finished, count - finished)
    assert summary.runs_path.read_bytes() == _serial_bytes(tmp_path / "serial", count)


def test_a_run_that_raises_is_a_failure_and_the_campaign_goes_on(tmp_path: Path) -> None:
    campaign, count = small_campaign(6), 6
    progress: list[int] = []
    summary = run_campaign(campaign, tmp_path, serial=True, evaluate=support.failing_evaluate, progress=progress.append)
    assert progress == [1] * count
    assert (summary.computed, summary.failed, summary.rows) == (count - 1, 1, count - 1)
    (failure,) = summary.failures
    assert (failure.index, failure.key) == (support.FAILING_INDEX, campaign.runs[support.FAILING_INDEX].key)
    assert failure.message == "RuntimeError: the plant diverged"
    with Store(tmp_path, campaign) as store:
        assert campaign.runs[support.FAILING_INDEX].key not in store.done_keys()  # a rerun retries it
    summary = run_campaign(campaign, tmp_path, serial=True, evaluate=quick_evaluate)
    assert (summary.skipped, summary.computed, summary.failed) == (count - 1, 1, 0)


def test_batches_keep_the_order_and_give_every_worker_several(tmp_path: Path) -> None:
    runs = small_campaign(1000).runs
    cut = engine.batches(runs, 2)
    assert [run for batch in cut for run in batch] == list(runs)
    assert max(len(batch) for batch in cut) == engine.MAX_BATCH
    assert [len(batch) for batch in engine.batches(runs[:24], 2)] == [1] * 24


def test_a_scheduler_that_cannot_be_reached_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 0.5)
    with pytest.raises(UserError, match=r"--scheduler tcp://127.0.0.1:9: cannot connect") as raised:
        run_campaign(small_campaign(2), tmp_path, scheduler="tcp://127.0.0.1:9", evaluate=quick_evaluate)
    assert raised.value.exit_code == 3


@pytest.fixture
def fake_parts(monkeypatch: pytest.MonkeyPatch) -> list[tuple[Path, Path]]:
    """The verb's other parts replaced: the spec loads small_campaign(6) whatever the file, the runs
    are evaluated by quick_evaluate, the report records its calls (returned)."""
    reports: list[tuple[Path, Path]] = []
    for name, module in support.fake_parts(6, quick_evaluate, reports).items():
        monkeypatch.setitem(sys.modules, name, module)
    return reports


def test_the_verb_runs_resumes_reports_and_exits_1_when_a_run_misses_a_bound(
        tmp_path: Path, fake_parts: list[tuple[Path, Path]], capsys: pytest.CaptureFixture[str]) -> None:
    spec, out = tmp_path / "small.toml", tmp_path / "out"
    spec.write_text("# read by the fake load_spec\n")
    failing = sum(quick_evaluate(run)["pass"] is False for run in small_campaign(6).runs)
    assert failing > 0  # so the exit code is 1
    assert cli.main(["campaign", str(spec), "--out", str(out), "--serial", "--quiet"]) == 1
    text = capsys.readouterr().out
    assert "campaign small: 6 runs, 0 skipped (done before), 6 computed, 0 failed, serially in this process" in text
    assert f"{6 - failing} of 6 runs pass every bound" in text
    assert fake_parts == [(out / RUNS_NAME, out)]
    assert f"results: {out / RUNS_NAME}\nreport: {out / 'report.html'} and 1 more files in {out}/" in text
    assert cli.main(["campaign", str(spec), "--out", str(out), "--serial", "--no-report"]) == 1
    assert "6 skipped (done before), 0 computed" in capsys.readouterr().out
    assert len(fake_parts) == 1


def test_the_verb_writes_no_report_when_no_run_finished(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    reports: list[tuple[Path, Path]] = []
    for name, module in support.fake_parts(1, support.failing_evaluate, reports).items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setattr(support, "FAILING_INDEX", 0)
    spec = tmp_path / "small.toml"
    spec.write_text("")
    assert cli.main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--serial"]) == 1
    text = capsys.readouterr().out
    assert "0 computed, 1 failed" in text and "raised RuntimeError: the plant diverged" in text
    assert "no run finished: no report" in text and reports == []


@pytest.mark.parametrize("options, message", [
    (["--scheduler", "127.0.0.1:8786"], "is not a scheduler address: give tcp://HOST:PORT"),
    (["--serial", "--workers", "2"], "not allowed with argument"),
    (["--workers", "0"], "out of range"),
    (["--out", "{spec}", "--serial"], "small.toml: is a file; give a folder"),
])
def test_bad_engine_options_are_one_line_usage_errors(tmp_path: Path, fake_parts: list[tuple[Path, Path]],
                                                      capsys: pytest.CaptureFixture[str], options: list[str],
                                                      message: str) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text("")
    try:
        code = cli.main(["campaign", str(spec), *[option.format(spec=spec) for option in options]])
    except SystemExit as stopped:  # refused by argparse (the others by the verb)
        code = stopped.code
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and message in error


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_verb_with_its_exit_code_and_keeps_the_finished_runs(tmp_path: Path, signum: int) -> None:
    count, out = 16, tmp_path / "out"
    script = ("import sys; import support; sys.modules.update(support.fake_parts(16, support.slow_evaluate, [])); "
              "from tools import cli; sys.exit(cli.main(['campaign', sys.argv[1], '--out', sys.argv[2], '--serial']))")
    spec = tmp_path / "small.toml"
    spec.write_text("")
    process = subprocess.Popen([sys.executable, "-c", script, str(spec), str(out)], env=_environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        journal = out / JOURNAL_NAME
        while time.monotonic() < deadline and not (journal.is_file() and journal.read_bytes().count(b"\n") >= 3):
            time.sleep(0.05)
        process.send_signal(signum)
        _, error = process.communicate(timeout=START_TIMEOUT_S)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == interrupt.exit_code(signum)
    assert f"the finished runs are kept in {out}/" in error
    assert f"interrupted by {signal.Signals(signum).name}" in error
    finished = journal.read_bytes().count(b"\n")
    assert 3 <= finished < count
    assert pq.read_table(out / RUNS_NAME).num_rows == finished
