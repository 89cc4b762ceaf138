"""candump's screen formats (`candump -ta [-a] [-x]`, `log2long`) read as the candump -L log they show."""
from __future__ import annotations

import shutil
import subprocess
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from tools.trace.errors import TraceError, TruncatedTraceError
from tools.trace.formats import TraceReader
from tools.trace.frames import FrameBlock
from trace_helpers import joined

LOG = """(1700000000.000123) vcan0 123#DEADBEEF
(1700000000.000200) vcan0 12345678#01
(1700000000.000300) vcan0 123#R
(1700000000.000400) vcan0 123#R4
(1700000000.000500) vcan0 123##1DEADBEEF
(1700000000.000600) vcan0 20000080#0000000000000000
(1700000000.000700) vcan0 123#
(1700000000.000800) vcan0 7FF#0102030405060708
"""
#: the same frames as `candump -ta -a -x` prints them (hand-written after can-utils' lib.c)
SCREEN = """ (1700000000.000123)  vcan0  RX - -  123   [4]  DE AD BE EF               '....'
 (1700000000.000200)  vcan0  RX - -  12345678   [1]  01                        '.'
 (1700000000.000300)  vcan0  RX - -  123   [0]  remote request
 (1700000000.000400)  vcan0  RX - -  123   [4]  remote request
 (1700000000.000500)  vcan0  RX B -  123  [04]  DE AD BE EF               '....'
 (1700000000.000600)  vcan0  RX - -  20000080   [8]  00 00 00 00 00 00 00 00   ERRORFRAME
\tbus-error
 (1700000000.000700)  vcan0  RX - -  123   [0]                            ''
 (1700000000.000800)  vcan0  TX - -  7FF   [8]  01 02 03 04 05 06 07 08   '........'
"""


def frames(tmp_path: Path, name: str, text: str) -> tuple[str, FrameBlock]:
    path = tmp_path / name
    path.write_text(text)
    with TraceReader(path) as reader:
        return reader.format, joined(reader.blocks())


def assert_same_frames(block: FrameBlock, expected: FrameBlock) -> None:
    for name in FrameBlock.__dataclass_fields__:
        if name != "channel":
            np.testing.assert_array_equal(getattr(block, name), getattr(expected, name), err_msg=name)


def test_candump_ta_a_x_reads_as_the_log(tmp_path: Path) -> None:
    found, screen = frames(tmp_path, "screen.txt", SCREEN)
    assert found == "candump-screen"
    _, log = frames(tmp_path, "run.log", LOG)
    assert_same_frames(screen, log)


@pytest.mark.skipif(shutil.which("log2long") is None,
                    reason="can-utils' log2long is not installed (apt-get install can-utils, or tools/vcan/install.sh host)")
def test_log2long_output_reads_as_the_log(tmp_path: Path) -> None:
    converted = subprocess.run(["log2long"], input=LOG, capture_output=True, text=True, check=True, timeout=30)
    _, screen = frames(tmp_path, "run.long", converted.stdout)
    _, log = frames(tmp_path, "run.log", LOG)
    assert_same_frames(screen, log)


def test_dates_of_candump_tA_are_local_time(tmp_path: Path) -> None:
    _, block = frames(tmp_path, "dated.txt", " (2026-12-23 18:27:51.498314)  can0  100   [2]  01 02\n")
    assert block.timestamp[0] == datetime(2026, 12, 23, 18, 27, 51, 498314).timestamp()
    assert block.data[0, :2].tolist() == [1, 2]


@pytest.mark.parametrize(("line", "reason"), [
    ("  vcan0  110   [4]  C4 13 F4 01", "candump screen output without time stamps"),
    (" (1.0)  vcan0  110   [4]  C4 13 F4", "the line says [4] bytes but holds C4 13 F4"),
    (" (1.0)  vcan0  110   [2]  C4 13 F4", "unexpected 'F4' after the data"),
    (" (1.0)  vcan0  110   [2]  C4 1G", "the line says [2] bytes but holds C4 1G"),
    (" (yesterday)  vcan0  110   [1]  C4", "time stamp (yesterday) is neither seconds nor"),
])
def test_bad_screen_lines_are_named(tmp_path: Path, line: str, reason: str) -> None:
    good = " (0.5)  vcan0  110   [1]  C4\n"
    with pytest.raises(TraceError) as caught:
        frames(tmp_path, "bad.txt", good + line + "\n")
    assert caught.value.line == 2 and reason in caught.value.user_message


def test_a_cut_screen_capture_is_truncated(tmp_path: Path) -> None:
    with pytest.raises(TruncatedTraceError, match="line 2: the file ends in the middle of this line"):
        frames(tmp_path, "cut.txt", " (0.5)  vcan0  110   [1]  C4\n (0.6)  vcan0  110   [1]")
