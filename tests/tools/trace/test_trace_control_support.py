"""Traces of lock-step HIL runs for the control, compare and replay tests (helpers, no tests).

Each distinct run is made once per test session (``hil_trace``) into a private folder
removed at exit; the runs are bit-reproducible, so the files are the same every time.
"""
from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from can_io.codec import Codec
from can_io.nodes.trace import TraceWriter
from tools.core.nodes import HilResult, run_hil
from tools.core.scenario import Scenario
from tools.trace.synth import candump_line

#: the paper's move (53.2 m, full cage, 65 -> 71 deg), its profile's 20 s: the reference stops at 5.56 s
PAPER_MOVE_S = 20.0


@functools.cache
def _folder() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="ladder-trace-tests-"))
    atexit.register(shutil.rmtree, folder, True)
    return folder


@functools.cache
def hil_run(name: str, suffix: str = ".log", **scenario: object) -> tuple[Path, HilResult]:
    """The trace (``name + suffix``) and result of ``Scenario(**scenario)`` run in lock-step in memory."""
    path = _folder() / f"{name}{suffix}"
    with TraceWriter(path) as writer:
        result = run_hil(Scenario(**scenario), on_delivery=lambda t_us, frame: writer.record(t_us * 1e-6, frame))
    return path, result


def hil_trace(name: str, suffix: str = ".log", **scenario: object) -> Path:
    """The trace of :func:`hil_run`."""
    return hil_run(name, suffix, **scenario)[0]


def read_candump(path: Path) -> list[tuple[int, int, bytes]]:
    """(time us, id, payload) of every frame of a candump log written by python-can."""
    frames = []
    for line in path.read_text().splitlines():
        stamp, _, frame = line.split()[:3]
        seconds, micros = stamp.strip("()").split(".")
        identifier, data = frame.split("#")
        frames.append((int(seconds) * 1_000_000 + int(micros.ljust(6, "0")[:6]), int(identifier, 16),
                       bytes.fromhex(data)))
    return frames


def write_frames(path: Path, frames: list[tuple[int, int, bytes]]) -> Path:
    path.write_text("".join(candump_line(t_us, frame_id, data, "can0") for t_us, frame_id, data in frames))
    return path


def reencoded(codec: Codec, frame_id: int, data: bytes, **changes: int) -> bytes:
    """``data`` with signals changed and its CRC recomputed (what a different firmware would send)."""
    message = codec.by_id[frame_id]
    _, counter, values = message.decode(data)
    fields = {**message.as_dict(values), **changes}
    return message.encode_dict(fields, counter)
