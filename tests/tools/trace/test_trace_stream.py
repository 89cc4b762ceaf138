"""The trace report in one pass: the file is read once, the control section keeps only the signals
it reads and measures what it measured from every decoded column; `ladder bench trace`'s pieces."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pytest
from test_trace_control_support import hil_run

from tools.bench.trace import frame_count, log_source, run_measured, size_list, write_sized
from tools.trace import formats
from tools.trace.analyse import analyse_trace, control_columns, decode_trace
from tools.trace.control import control_report
from tools.trace.outputs import trace_report
from tools.trace.report import control_json
from tools.trace.signals import CONTROL_SIGNALS
from tools.trace.synth import synthetic_frames, write_candump


@pytest.fixture(scope="module")
def paper_off() -> Path:
    return hil_run("paper_off", mode="off", duration_s=12.0)[0]


def test_the_report_reads_the_trace_once(paper_off: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    reads = []
    blocks = formats.TraceReader.blocks

    def counted(reader: formats.TraceReader):  # type: ignore[no-untyped-def]
        reads.append(reader.path)
        return blocks(reader)

    monkeypatch.setattr(formats.TraceReader, "blocks", counted)
    output = trace_report(paper_off, control=True)
    assert len(reads) == 1 and output.document["control"]["moves"]


def _damaged(source: Path, target: Path) -> Path:
    """``source`` with the payload of its first frame (ValveCommand, before every control message) and of
    its 100th StrainGauge frame changed: both fail their CRC."""
    lines = source.read_text().splitlines(keepends=True)
    strain = [index for index, line in enumerate(lines) if " 101#" in line][99]
    for index in (0, strain):
        head, data = lines[index].split("#")
        lines[index] = f"{head}#{'F' if data[0] != 'F' else '0'}{data[1:]}"
    target.write_text("".join(lines))
    return target


@pytest.mark.parametrize("source", ["v0_hat", "strain"])
@pytest.mark.parametrize("damage", [False, True])
def test_the_streamed_report_measures_what_every_column_measures(paper_off: Path, tmp_path: Path, source: str,
                                                                 damage: bool) -> None:
    path = _damaged(paper_off, tmp_path / "damaged.log") if damage else paper_off
    streamed = trace_report(path, control=True, sway_source=source).document["control"]
    assert streamed == control_json(control_report(decode_trace(path), source))
    assert streamed == control_json(control_report(control_columns(path), source))
    if damage:  # the damaged first frame moves the time origin to the second one
        assert streamed != control_json(control_report(control_columns(paper_off), source))


def test_the_collector_keeps_the_control_signals_and_the_ends_of_the_others(paper_off: Path) -> None:
    columns = control_columns(paper_off)
    everything = decode_trace(paper_off)
    assert set(columns) == set(everything)
    for name, kept in columns.items():
        physical, raw = CONTROL_SIGNALS.get(name, ((), ()))
        assert set(kept.physical) == set(physical) and set(kept.raw) == set(raw)
        full = everything[name]
        if name in CONTROL_SIGNALS:
            assert list(kept.timestamp) == list(full.timestamp[full.crc_ok])
        else:
            assert list(kept.timestamp) == [full.timestamp[0], full.timestamp[-1]]


@pytest.mark.parametrize(("text", "frames"), [("100k", 100_000), ("1M", 1_000_000), ("2.5k", 2_500), ("42", 42)])
def test_bench_frame_counts(text: str, frames: int) -> None:
    assert frame_count(text) == frames


@pytest.mark.parametrize("text", ["", "k", "1x", "-5", "0"])
def test_bench_refuses_a_bad_frame_count(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        frame_count(text)


def test_bench_sizes_are_sorted_without_repeats() -> None:
    assert size_list("1M, 100k,100000") == [100_000, 1_000_000]
    with pytest.raises(argparse.ArgumentTypeError):
        size_list(" , ")


def test_bench_log_is_generated_or_a_candump_log(tmp_path: Path) -> None:
    assert log_source("hil") == "hil" and log_source("synthetic") == "synthetic"
    (tmp_path / "run.log").write_text("(0.000100) can0 0A0#00\n")
    (tmp_path / "run.asc").write_text("date Thu Jan 01 00:00:00.000 1970\n")
    assert log_source(str(tmp_path / "run.log")) == tmp_path / "run.log"
    for bad in (tmp_path / "run.asc", tmp_path / "missing.log"):
        with pytest.raises(argparse.ArgumentTypeError):
            log_source(str(bad))


def test_a_larger_bench_log_repeats_the_base_with_shifted_times(codec, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    base = write_candump(tmp_path / "base.log", synthetic_frames(codec, 50, 3))
    write_sized(base, 120, tmp_path / "sized.log")
    write_sized(base, 20, tmp_path / "cut.log")
    lines, original = (tmp_path / "sized.log").read_text().splitlines(), base.read_text().splitlines()
    assert len(lines) == 120 and (tmp_path / "cut.log").read_text().splitlines() == original[:20]
    assert lines[:50] == original and [line.split(")")[1] for line in lines[50:100]] == \
        [line.split(")")[1] for line in original]
    report = analyse_trace(tmp_path / "sized.log")
    assert report.bus.frames == 120 and report.bus.timestamps_backwards == 0


def test_bench_measures_the_command_s_own_peak_memory() -> None:
    wall, rss = run_measured([sys.executable, "-c", "block = b'1' * (120 * 2**20)"])
    small_wall, small_rss = run_measured([sys.executable, "-c", "pass"])
    assert rss >= 120 > small_rss and wall > 0 and small_wall > 0
    with pytest.raises(RuntimeError, match="exited with 3"):
        run_measured([sys.executable, "-c", "raise SystemExit(3)"])
