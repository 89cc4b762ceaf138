"""canplayer as a peer: the ECU reacts to a replayed plant side as it did live (issue 4,
section 5; docs/vcan.md).

``canplayer -I log vcan0=can0`` replays the plant-side frames of the live run's trace
(the ``live_run`` fixture) while an ECU node runs its cycles on vcan0; it must react as
it did live. Why and how:

* *Bus time, not Python time.* Under the VM's software emulation the ECU's Python
  needs more CPU than one emulated core has (measured: its sends fell 0.9-8.8 s behind),
  so a cycle that latched whatever Python had read by then would latch by scheduling
  luck. The ECU here latches by the kernel's receive time stamps instead (an MCU whose
  CAN controller stamps reception): cycle k takes the frames stamped before
  origin + k * 10 ms, whenever Python gets to it. Only canplayer's timing on vcan0 is
  left; it runs under SCHED_FIFO where permitted.
* *Aligned grid.* The log holds a start frame (canplayer's time base, which it may
  send late), 20 markers 10 ms apart from ``MARKER_S``, then the plant frames at their
  live times + ``LEAD_S``. The median of the markers' kernel stamp minus log time is
  the log's origin; the latches sit ``latch_window_us`` after live's, mid-way in the
  quietest stretch between plant frames around any live latch, so a frame may come
  that margin early or late (about 4 ms with 10 ms sensor cycles) before a cycle
  latches another frame than live did.
* *Exact, every cycle:* the ECU received the trace's plant frames, intact and in
  order, at the stamps candump recorded (to the microsecond), counted nothing bad,
  and its frames on vcan0 are, cycle for cycle, those of a lock-step ECU node fed the
  same receptions: the wall clock changed when it sent, not what.
* *Exact where comparable:* every cycle before the first frame that reached vcan0 on
  the other side of a latch than in the live run latched live's snapshot (values,
  fresh flags, alive counters), and until the first cycle that latched otherwise its
  five frames are live's byte for byte, valve commands included (the controller is
  deterministic in its latched inputs). Measured in the VM: the whole run, or up to a
  stall of the emulator (a frame 4.5-33 ms late) in a loaded one.
* *With an allowance, after that:* while the ECU's state machine is in live's state,
  its valve commands stay within ``VALVE_ALLOWANCE`` of live's; a stall past an
  input's timeout may fault it, and the comparison ends there.
``ladder trace replay`` is not used on this recording: it pairs each ValveCommand with
the frames before it on the bus, which a lagging ECU's late sends break.
"""
from __future__ import annotations

import bisect
import os
import statistics
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import can
import pytest
from hil_support import (
    CYCLES, ECU_IDS, SCENARIO, LiveRun, enlarge_receive_buffer, python_can_frames,
)

from can_io.bus import open_bus
from can_io.mailbox import Snapshot
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import Frame
from can_io.nodes.realtime import frozen_gc
from can_io.nodes.trace import LOCKSTEP_EPOCH_S, TraceWriter
from firmware_ref.period import TS_US
from tools.core.nodes import make_ecu_node

pytestmark = pytest.mark.vcan

#: the replayed log: a start frame at 0 s (canplayer takes its time base there and may
#: send it late), markers every 10 ms from MARKER_S (sent on canplayer's schedule, like
#: every later frame), the plant frames from LEAD_S on; the id is neither a DBC one nor the
#: lock-step protocol's 0x6C0/0x6C1
MARKER_ID = 0x7FE
START = Frame(MARKER_ID, b"start")
MARKERS = tuple(Frame(MARKER_ID, b"mark" + bytes([index])) for index in range(20))
MARKER_S, MARKER_STEP_S, LEAD_S = 0.5, 0.01, 1.0
MARKER_LOG_TIMES = {marker.data: MARKER_S + index * MARKER_STEP_S for index, marker in enumerate(MARKERS)}
#: a latch with no newer frame yet waits this long past its time for frames stamped before it
LATCH_GUARD_S = 0.002
#: candump's time stamps (whole us, cut off) and the ECU's (rounded from ns) differ by less
STAMP_TOLERANCE_US = 2
#: how far (Q15) a valve command may be off live's once a cycle latched another frame:
#: 1/32 of full valve; one 6-33 ms stall of the replay at cycles 25-200 moved it at most
#: 27 (offline); a stall that faults the ECU (state other than live's) ends the comparison
VALVE_ALLOWANCE = 1024
#: SCHED_FIFO priority given to canplayer where permitted (root, as in the VM)
CANPLAYER_PRIORITY = 10
Reception = tuple[int, int, bytes, int]  # (cycle that latched it first, frame id, data, t_us)


def live_plant_frames(trace: Path) -> list[can.Message]:
    """The plant-side frames of the live run's ``trace`` at their live times: the simulated
    time (s), the trace's stamps minus the lock-step epoch."""
    plant = [message for message in can.CanutilsLogReader(trace) if message.arbitration_id not in ECU_IDS]
    for message in plant:
        message.timestamp -= LOCKSTEP_EPOCH_S
    return plant


def write_plant_side(trace: Path, path: Path) -> list[can.Message]:
    """The plant-side frames of ``trace`` as a log taken on can0: start frame and markers,
    then each frame at its live time + ``LEAD_S``. Returns the plant frames (live times)."""
    plant = live_plant_frames(trace)
    with TraceWriter(path, channel="can0") as writer:
        writer.record(0.0, START)
        for index, marker in enumerate(MARKERS):
            writer.record(MARKER_S + index * MARKER_STEP_S, marker)
        for message in plant:
            writer.record(LEAD_S + message.timestamp, Frame.from_message(message))
    return plant


def latch_window_us(plant_frames: Sequence[can.Message]) -> tuple[int, int]:
    """(offset, margin) in us: live's latch times moved by ``offset`` lie mid-way in the
    quietest stretch between plant frames around any latch, so a replayed frame may come
    up to ``margin`` earlier or later than its log time before a cycle latches another
    frame than live did."""
    times = [round(message.timestamp * 1e6) for message in plant_frames]
    latches = [k * TS_US for k in range(1, CYCLES - 1) if k * TS_US >= times[0]]
    before = min(latch - times[bisect.bisect_right(times, latch) - 1] for latch in latches)
    after = min(times[bisect.bisect_right(times, latch)] - latch for latch in latches)
    return (after - before) // 2, (after + before) // 2


def run_ecu_on_bus_time(ecu: EcuNode, bus: can.BusABC, origin_s: float, cycles: int) -> tuple[list[Reception], float]:
    """ECU cycles on vcan0 by the kernel's receive time stamps (wall clock, s).

    Cycle k latches at ``origin_s + k * 10 ms`` the frames stamped before then (each
    received at its stamp, in us from ``origin_s``) and sends its frames as soon as they
    are computed, like an MCU whose CAN controller time-stamps reception. Python's
    scheduling delays the sends but never changes what a cycle latched. Returns the
    receptions and the largest lag (s) of a cycle's sends behind its latch time.
    """
    received: list[Reception] = []
    held: can.Message | None = None
    worst_lag_s = 0.0
    for k in range(cycles):
        latch_s = origin_s + k * TS_US / 1e6
        while True:
            message = held if held is not None else bus.recv(max(0.0, latch_s + LATCH_GUARD_S - time.time()))
            held = None
            if message is None:
                break
            if message.timestamp >= latch_s:
                held = message
                break
            t_us = round((message.timestamp - origin_s) * 1e6)
            ecu.receive(message.arbitration_id, bytes(message.data), t_us)
            received.append((k, message.arbitration_id, bytes(message.data), t_us))
        for frame in ecu.run_cycle(k * TS_US):
            bus.send(frame.to_message())
        worst_lag_s = max(worst_lag_s, time.time() - latch_s)
    return received, worst_lag_s


def lockstep_payloads(received: Sequence[Reception], cycles: int) -> dict[int, list[bytes]]:
    """Per ECU message id, the payloads a fresh ECU node sends when fed ``received`` in
    lock-step (same reception times, same latches)."""
    ecu = make_ecu_node(SCENARIO)
    payloads: dict[int, list[bytes]] = {frame_id: [] for frame_id in ECU_IDS}
    pending = iter(received)
    reception = next(pending, None)
    for k in range(cycles):
        while reception is not None and reception[0] == k:
            ecu.receive(*reception[1:])
            reception = next(pending, None)
        for frame in ecu.run_cycle(k * TS_US):
            payloads[frame.frame_id].append(frame.data)
    return payloads


def ecu_payloads(path: Path) -> dict[int, list[bytes]]:
    """Per ECU message id, the payloads of a candump log in bus order (one per cycle)."""
    payloads: dict[int, list[bytes]] = {frame_id: [] for frame_id in ECU_IDS}
    for frame_id, _, data in python_can_frames(path):
        if frame_id in payloads:
            payloads[frame_id].append(data)
    return payloads


def log_origin_s(watch: can.BusABC, timeout_s: float = 30.0) -> float:
    """Wall-clock time (s) of the replayed log's time 0: the median over the markers of
    kernel stamp minus log time (canplayer sends each on its polling grid, some late).

    Polls without sleeping: under emulation an idle CPU wakes canplayer a few ms late,
    and during the replay the ECU keeps the CPU busy, so the markers must see it busy too.
    """
    offsets: dict[bytes, float] = {}
    deadline = time.monotonic() + timeout_s
    while len(offsets) < len(MARKERS):
        assert time.monotonic() < deadline, f"canplayer sent {len(offsets)} of {len(MARKERS)} markers in {timeout_s} s"
        message = watch.recv(timeout=0.0)
        if message is not None and bytes(message.data) in MARKER_LOG_TIMES:
            offsets[bytes(message.data)] = message.timestamp - MARKER_LOG_TIMES[bytes(message.data)]
    return statistics.median(offsets.values())


def first_cycle_off_side(live_times_us: Sequence[int], bus_times_us: Sequence[float]) -> int:
    """The first cycle with a frame that reached vcan0 on the other side of a latch than in
    the live run (CYCLES if none). Live cycle k took the frames at or before k * 10 ms;
    replay cycle k takes those stamped before k * 10 ms after the origin (``bus_times_us``
    count from there). A frame within ``STAMP_TOLERANCE_US`` of a latch counts as off."""
    first = CYCLES
    for live_us, bus_us in zip(live_times_us, bus_times_us):
        cycle = -(-live_us // TS_US)  # the first live latch at or after the frame
        if not (cycle - 1) * TS_US + STAMP_TOLERANCE_US <= bus_us < cycle * TS_US - STAMP_TOLERANCE_US:
            first = min(first, cycle)
    return first


def same_latch(replayed: Snapshot, live: Snapshot) -> bool:
    """Same latched values, fresh flags and alive counters (the cycle uses nothing else)."""
    return (replayed.values, replayed.fresh, replayed.counters) == (live.values, live.fresh, live.counters)


def give_priority(process: subprocess.Popen) -> bool:
    """Run ``process`` under SCHED_FIFO (its sends on time although the ECU loads the CPU);
    False where this user may not."""
    try:
        os.sched_setscheduler(process.pid, os.SCHED_FIFO, os.sched_param(CANPLAYER_PRIORITY))
    except PermissionError:
        return False
    return True


@dataclass(frozen=True, eq=False)
class Replay:
    """A canplayer replay of the live run's plant side with an ECU on bus time: candump's
    recording, the ECU node and its receptions, the latch origin (s, wall clock) and the
    timing figures."""

    recording: Path
    ecu: EcuNode
    received: list[Reception]
    origin_s: float
    timing: str


def replay_plant_side(live_run: LiveRun, vcan_channel: str, can_utils, candump_log, folder: Path) -> Replay:
    """canplayer replays the live run's plant side on vcan0 (logged as can0) while candump
    records and an ECU node runs ``CYCLES`` cycles on bus time from the log's origin."""
    plant_log = folder / "plant_side_on_can0.log"
    plant_frames = write_plant_side(live_run.trace, plant_log)
    offset_us, margin_us = latch_window_us(plant_frames)
    session = candump_log(folder / "replay_session_raw.log")
    ecu = make_ecu_node(SCENARIO, keep_history=True)
    marker_filter = [{"can_id": MARKER_ID, "can_mask": 0x7FF, "extended": False}]
    with frozen_gc(), open_bus("socketcan", vcan_channel) as ecu_bus, \
            can.Bus(interface="socketcan", channel=vcan_channel, can_filters=marker_filter) as watch:
        buffer_bytes = enlarge_receive_buffer(ecu_bus)
        player = can_utils.start("canplayer", "-I", str(plant_log), f"{vcan_channel}=can0")
        prioritised = give_priority(player.process)
        log_zero_s = log_origin_s(watch)
        origin_s = log_zero_s + LEAD_S + offset_us * 1e-6
        received, worst_lag_s = run_ecu_on_bus_time(ecu, ecu_bus, origin_s, CYCLES)
    assert player.process.wait(timeout=60) == 0, f"canplayer failed: {player.process.stderr.read()}"
    session.wait_for(1 + len(MARKERS) + len(plant_frames) + len(ECU_IDS) * CYCLES)
    session.stop()
    recording = session.save(folder / "replay_session.log")
    replayed = [m for m in can.CanutilsLogReader(recording) if m.arbitration_id not in ECU_IDS][1 + len(MARKERS):]
    delays_ms = sorted(1e3 * (got.timestamp - log_zero_s - LEAD_S - sent.timestamp)
                       for got, sent in zip(replayed, plant_frames))
    timing = (f"latches {offset_us} us after live's (margin {margin_us} us); "
              f"canplayer {'SCHED_FIFO' if prioritised else 'at normal priority'}, its frames late median "
              f"{delays_ms[len(delays_ms) // 2]:.2f} ms, min {delays_ms[0]:.2f}, max {delays_ms[-1]:.2f} ms against "
              f"the markers; ECU sends up to {1e3 * worst_lag_s:.0f} ms behind their latch; receive queue "
              f"{buffer_bytes >> 10} KiB; ECU counted {ecu.frame_counts()}")
    return Replay(recording, ecu, received, origin_s, timing)


def test_canplayer_replay_makes_the_ecu_react_as_it_did_live(
        live_run: LiveRun, vcan_channel: str, can_utils, candump_log, tmp_path: Path) -> None:
    replay = replay_plant_side(live_run, vcan_channel, can_utils, candump_log, tmp_path)
    ecu, received, timing = replay.ecu, replay.received, replay.timing

    # the ECU received the live run's plant frames as canplayer put them on vcan0 (start and
    # markers first): intact, in order, at the time stamps candump recorded
    on_bus = [m for m in can.CanutilsLogReader(replay.recording) if m.arbitration_id not in ECU_IDS]
    live_plant = live_plant_frames(live_run.trace)
    plant_on_bus = on_bus[1 + len(MARKERS):]
    assert [(m.arbitration_id, bytes(m.data)) for m in plant_on_bus] == \
        [(m.arbitration_id, bytes(m.data)) for m in live_plant], f"canplayer did not replay the trace; {timing}"
    heard = [(frame_id, data) for _, frame_id, data, _ in received]
    sent = [(m.arbitration_id, bytes(m.data)) for m in on_bus[:len(received)]]
    first = next((index for index, pair in enumerate(zip(heard, sent)) if pair[0] != pair[1]), None)
    assert first is None, f"frame {first} the ECU received is {heard[first]}, candump recorded {sent[first]}; {timing}"
    bus_us = [(m.timestamp - replay.origin_s) * 1e6 for m in on_bus]
    assert all(abs(t_us - stamp) < STAMP_TOLERANCE_US for (*_, t_us), stamp in zip(received, bus_us)), timing
    counts = ecu.frame_counts()
    assert counts["unknown_id"] == 1 + len(MARKERS) and counts["accepted"] == len(received) - 1 - len(MARKERS), timing
    assert all(counts[kind] == 0 for kind in ("dlc", "crc", "counter_repeat", "counter_skip", "frames_lost")), timing

    # exact, every cycle: its frames on vcan0 are a lock-step node's on the same receptions
    replay_out = ecu_payloads(replay.recording)
    assert replay_out == lockstep_payloads(received, CYCLES), timing

    # exact where comparable: every cycle before a frame came to the other side of a latch
    # latched live's snapshot, and until the first cycle that latched otherwise its frames
    # are live's byte for byte
    off_side = first_cycle_off_side([round(m.timestamp * 1e6) for m in live_plant], bus_us[1 + len(MARKERS):])
    live_latches = [record.snapshot for record in live_run.result.ecu.history]
    same = [same_latch(r.snapshot, l) for r, l in zip(ecu.history, live_latches)]
    comparable = same.index(False) if False in same else CYCLES
    assert comparable >= off_side, (f"cycle {comparable} latched otherwise than live although no frame before cycle "
                                    f"{off_side} came to the other side of a latch; {timing}")
    live_out = ecu_payloads(live_run.trace)
    for frame_id in ECU_IDS:
        assert replay_out[frame_id][:comparable] == live_out[frame_id][:comparable], f"0x{frame_id:X}; {timing}"

    # with an allowance, later: while the state machine is in live's state, the valve
    # commands stay within VALVE_ALLOWANCE of live's (an input late past its timeout may
    # rightly fault the ECU)
    live_outputs = [record.outputs for record in live_run.result.ecu.history]
    replay_outputs = [record.outputs for record in ecu.history]
    alike = next((k for k, (r, l) in enumerate(zip(replay_outputs, live_outputs)) if r.state != l.state), CYCLES)
    worst = max(abs(r.valve_command - l.valve_command) for r, l in zip(replay_outputs[:alike], live_outputs[:alike]))
    assert worst <= VALVE_ALLOWANCE, f"valve commands {worst} (Q15) off live's before cycle {alike}; {timing}"
    moving = sum(1 for outputs in live_outputs[:comparable] if outputs.valve_command)
    print(f"\ncanplayer replay: {comparable} of {CYCLES} cycles latched what live latched and sent live's frames "
          f"({moving} nonzero valve commands; first frame off its side in cycle {off_side}); {sum(same)} cycles "
          f"latched the same in all; valve commands at most {worst} (Q15) off live's in the {alike} cycles "
          f"in live's state; {timing}")
