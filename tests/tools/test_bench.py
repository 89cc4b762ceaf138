"""`ladder bench`: one registry of benchmark modules, each reachable by name, one timing helper."""
from __future__ import annotations

import argparse
import importlib
import itertools

import pytest

import tools.bench
from tools import cli
from tools.bench import BENCHMARKS, median_of, timings


@pytest.mark.parametrize("name", BENCHMARKS)
def test_every_benchmark_has_options_with_defaults_and_a_run(name: str) -> None:
    module = importlib.import_module(BENCHMARKS[name][0])
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    defaults = parser.parse_args([])  # `ladder bench` alone runs each with these
    assert callable(module.run)
    assert all(value is not None for value in vars(defaults).values())


def test_timings_and_their_median(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = iter([0.0, 1.0, 10.0, 13.0, 20.0, 22.0])
    monkeypatch.setattr(tools.bench.time, "perf_counter", lambda: next(clock))
    calls = itertools.count()
    assert timings(3, lambda: next(calls)) == [1.0, 3.0, 2.0]
    assert next(calls) == 3
    clock = iter([0.0, 5.0, 10.0, 11.0, 20.0, 27.0])
    assert median_of(3, lambda: None) == 5.0


def test_a_benchmark_runs_by_name_with_its_options(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "ops", "--repeats", "1", "--calls", "10"]) == 0
    out = capsys.readouterr().out
    assert "median of 1 x 10 calls" in out
    assert "fused operators" in out


@pytest.mark.parametrize("argv", [["bench", "ops", "--repeats", "0"], ["bench", "nonsense"],
                                  ["bench", "codec", "--frames", "x"]])
def test_bad_benchmark_options_are_usage_errors(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        cli.main(argv)
    assert stopped.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
