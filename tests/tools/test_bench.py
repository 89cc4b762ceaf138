"""`ladder bench`: one registry of benchmark modules, each reachable by name, one timing helper."""
from __future__ import annotations

import argparse
import importlib
import itertools
import sys

import pytest
from progress_support import Terminal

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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """This module as a benchmark of its own (for `ladder bench` over every benchmark): no options."""


def run(args: argparse.Namespace) -> int:
    print(f"figures, quiet {args.quiet}")
    return 0


def test_every_benchmark_under_a_bar_of_benchmarks(monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(tools.bench, "BENCHMARKS", {"first": (__name__, "one"), "second": (__name__, "two")})
    monkeypatch.setattr(sys, "stderr", terminal := Terminal())
    assert cli.main(["bench"]) == 0
    assert capsys.readouterr().out == "== ladder bench first\nfigures, quiet False\n\n" \
                                      "== ladder bench second\nfigures, quiet False\n\n"
    assert "ladder bench:   0%|" in terminal.getvalue() and "0/2 [" in terminal.getvalue()
    monkeypatch.setattr(sys, "stderr", quiet_terminal := Terminal())
    assert cli.main(["bench", "--quiet"]) == 0
    assert "figures, quiet True" in capsys.readouterr().out and quiet_terminal.getvalue() == ""
    assert cli.main(["bench", "first", "--quiet"]) == 0  # after the benchmark's name as well
    assert capsys.readouterr().out == "figures, quiet True\n"


def test_the_cycle_bench_judges_each_c_build_on_its_target() -> None:
    from tools.bench import cycle as cycle_bench
    row = {"-O2": 1.2e7, "-O3": 0.9e7}
    assert cycle_bench._c_verdicts(row, cycle_bench.C_TARGET) == "-O2 met, -O3 NOT met"
    assert cycle_bench._c_verdicts(row, 1.3e7) == "-O2 NOT met, -O3 NOT met"
