"""What the HIL-with-can-utils tests share (issue 4, section 5; docs/vcan.md): the live
run (its scenario, its recording; the ``live_run`` fixture of tests/vcan/conftest.py
records it once a session), the ECU's frame ids, the frames of a candump log as
python-can reads them, and the large receive queue of a socket whose reader may lag.
"""
from __future__ import annotations

import socket
from dataclasses import dataclass
from pathlib import Path

from typing import Protocol

import can

from can_io.bus import open_bus
from can_io.codec import load_codec
from can_io.nodes.ecu import NODE as ECU_NODE
from can_io.nodes.frames import Frame
from can_io.nodes.trace import TraceWriter
from firmware_ref.period import TS_US
from tools.core.nodes import HilResult, run_hil
from tools.core.scenario import Scenario, end_us

#: the live run: the paper's move (lever full from 1.0 s), 200 us sensor jitter
SCENARIO = Scenario(duration_s=2.5, jitter_us=200, seed=5)
CYCLES = end_us(SCENARIO) // TS_US
ECU_MESSAGES = tuple(message.name for message in load_codec() if ECU_NODE in message.senders)
ECU_IDS = frozenset(load_codec()[name].frame_id for name in ECU_MESSAGES)
PROCESS_TIMEOUT_S = 300.0
#: the ECU socket's receive queue: holds seconds of traffic while the ECU's Python lags
ECU_RECEIVE_BUFFER_BYTES = 8 << 20
SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)  # Linux; Python's socket module lacks it
RecordedFrame = tuple[int, bool, bytes]


@dataclass(frozen=True)
class LiveRun:
    """The live HIL run over vcan0: its own trace, candump's log of it (probes removed),
    the frames it delivered and the run (its ECU's latches of every cycle)."""

    trace: Path
    candump: Path
    delivered: list[Frame]
    result: HilResult


class CandumpRecording(Protocol):
    """What the live run needs of a running ``candump -L`` (tests/vcan/conftest.py's CandumpLog)."""

    def wait_for(self, count: int, timeout_s: float = 30.0) -> list[str]: ...

    def save(self, path: Path) -> Path: ...


def record_live_run(vcan_channel: str, candump: CandumpRecording, folder: Path) -> LiveRun:
    """``SCENARIO`` in lock-step, plant and ECU in this process on two vcan0 sockets, its
    trace written by a TraceWriter into ``folder``, while ``candump`` records vcan0."""
    delivered: list[Frame] = []
    with open_bus("socketcan", vcan_channel) as plant_side, open_bus("socketcan", vcan_channel) as ecu_side, \
            TraceWriter(folder / "hil_trace.log") as trace:
        def record(t_us: int, frame: Frame) -> None:
            delivered.append(frame)
            trace.record(t_us * 1e-6, frame)

        result = run_hil(SCENARIO, (plant_side, ecu_side), record, keep_history=True)
    candump.wait_for(len(delivered))
    recorded = candump.save(folder / "candump.log")
    return LiveRun(trace.path, recorded, delivered, result)


def python_can_frames(path: Path) -> list[RecordedFrame]:
    return [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in can.CanutilsLogReader(path)]



def enlarge_receive_buffer(bus: can.BusABC) -> int:
    """Give ``bus``'s socket a receive queue of ``ECU_RECEIVE_BUFFER_BYTES`` (beyond the
    system's limit where permitted), so no frame is dropped while Python lags; the size
    the kernel granted (bytes)."""
    raw = bus.socket
    try:
        raw.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, ECU_RECEIVE_BUFFER_BYTES)
    except PermissionError:
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, ECU_RECEIVE_BUFFER_BYTES)
    return raw.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

