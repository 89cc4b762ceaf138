"""Truncated traces: refused naming --partial, or read up to their last whole frame with a warning."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import can
import pytest

from tools.trace.analyse import analyse_trace
from tools.trace.errors import TruncatedTraceError, TruncatedTraceWarning
from trace_helpers import write_with_python_can

REPO = Path(__file__).resolve().parents[3]
FRAMES = 400


def messages() -> list[can.Message]:
    return [can.Message(timestamp=1.0 + k / 100, arbitration_id=0x110, is_extended_id=False,
                        data=bytes([0xC4, k % 256, 0xF4, 0x01]), channel="vcan0") for k in range(FRAMES)]


def whole_frames_before(path: Path, cut: int) -> int:
    """How many frames python-can's reader gets from the file cut to ``cut`` bytes, reading until it fails."""
    trimmed = path.with_name("python-can-" + path.name)
    trimmed.write_bytes(path.read_bytes()[:cut])
    count = 0
    try:
        for _ in can.LogReader(trimmed):
            count += 1
    except Exception:  # noqa: BLE001 - python-can stops where the file breaks, in its own ways
        pass
    return count


def cut_file(tmp_path: Path, suffix: str) -> tuple[Path, int]:
    """A python-can trace of FRAMES frames cut in the middle of a frame; the whole frames before the cut."""
    if suffix == ".blf":
        whole = tmp_path / "whole.blf"
        with can.BLFWriter(str(whole), max_container_size=512) as writer:
            for message in messages():
                writer.on_message_received(message)
        cut = len(whole.read_bytes()) * 2 // 3
        expected = whole_frames_before(whole, cut)
    else:
        whole = write_with_python_can(tmp_path / f"whole{suffix}", messages())
        text = whole.read_bytes()
        frame_lines = [n for n, line in enumerate(text.splitlines(keepends=True)) if b"C4 " in line.upper()
                       or b"#C4" in line or b",0x110," in line]
        # cut line number 300 of the frame lines in its middle: 299 whole frames before it
        line_start = sum(len(line) for line in text.splitlines(keepends=True)[:frame_lines[299]])
        cut, expected = line_start + 12, 299
    path = tmp_path / f"cut{suffix}"
    path.write_bytes(whole.read_bytes()[:cut])
    return path, expected


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc", ".csv"])
def test_a_truncated_trace_is_refused_naming_partial(tmp_path: Path, suffix: str) -> None:
    path, _ = cut_file(tmp_path, suffix)
    with pytest.raises(TruncatedTraceError) as caught:
        analyse_trace(path)
    assert caught.value.user_message.startswith(str(path))
    assert caught.value.user_message.endswith("or read the frames before the cut with --partial")


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc", ".csv"])
def test_partial_reads_up_to_the_last_whole_frame(tmp_path: Path, suffix: str) -> None:
    path, expected = cut_file(tmp_path, suffix)
    assert 0 < expected < FRAMES
    with pytest.warns(TruncatedTraceWarning, match="truncated .*read up to the last whole frame before the cut"):
        report = analyse_trace(path, partial=True)
    assert report.bus.frames == expected


def test_the_cli_warns_in_one_line_and_reports(tmp_path: Path) -> None:
    path, expected = cut_file(tmp_path, ".log")
    command = [sys.executable, "-m", "tools.cli", "trace", "report", str(path), "--json", "-", "--quiet"]
    environment = {**os.environ, "PYTHONPATH": str(REPO)}
    refused = subprocess.run(command, capture_output=True, text=True, cwd=REPO, env=environment, timeout=60)
    assert refused.returncode == 2 and refused.stdout == ""
    assert len(refused.stderr.splitlines()) == 1 and "--partial" in refused.stderr
    done = subprocess.run([*command, "--partial"], capture_output=True, text=True, cwd=REPO, env=environment,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    (warning,) = done.stderr.splitlines()
    assert warning.startswith(f"ladder trace: warning: {path}, line ") and "truncated" in warning
    assert f'"frames": {expected},' in done.stdout
