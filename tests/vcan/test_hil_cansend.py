"""cansend and cangen as peers: bad frames into a running ECU (issue 4, section 5; docs/vcan.md).

``cansend`` injects single bad frames (wrong CRC, repeated and skipped alive
counter, short DLC, unknown id) and ``cangen`` bounded bursts into an ECU running
``run_ecu_realtime`` (the loop of ``ladder ecu --realtime``) on vcan0: its report
(the lines ``ladder ecu`` prints) counts each kind, equal to what an ECU node fed
candump's recording counts, and it keeps cycling.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path

import can
import pytest
from hil_support import (
    ECU_IDS, PROCESS_TIMEOUT_S, SCENARIO, RecordedFrame, enlarge_receive_buffer, python_can_frames,
)

from can_io.bus import open_bus
from can_io.codec import load_codec
from can_io.nodes.realtime import JitterReport, run_ecu_realtime
from tools.core.nodes import make_ecu_node
from tools.hil.output import ecu_lines

pytestmark = pytest.mark.vcan

#: the ECU's run is stopped once it has cycled past the injection; this bounds it
ECU_RUN_S = 120.0
CYCLES_AFTER_INJECTION = 3
BURST_FRAMES = 200


def cansend_argument(frame_id: int, data: bytes) -> str:
    return f"{frame_id:03X}#{data.hex().upper()}"


def reported_counts(lines: Sequence[str]) -> dict[str, int]:
    """The frame counts of the ECU report line ``ECU received: accepted N, dlc N, ...``."""
    found = [line for line in lines if "ECU received:" in line]
    assert len(found) == 1, f"no single 'ECU received' line in the report: {lines}"
    pairs = (item.rsplit(" ", 1) for item in found[0].split("ECU received:")[1].split(","))
    return {kind.strip(): int(count) for kind, count in pairs}


def counted_offline(recorded: Sequence[RecordedFrame]) -> dict[str, int]:
    """What an ECU node fed the recorded frames (its own left out) counts."""
    ecu = make_ecu_node(SCENARIO)
    for t_us, (frame_id, _, data) in enumerate(recorded):
        if frame_id not in ECU_IDS:
            ecu.receive(frame_id, data, t_us)
    return ecu.frame_counts()


def test_a_running_ecu_counts_every_bad_frame_from_cansend_and_cangen(
        vcan_channel: str, can_utils, candump_log, tmp_path: Path) -> None:
    codec = load_codec()
    gyro, strain, lever, valve = codec["TipGyro"], codec["StrainGauge"], codec["HandLever"], codec["ValveCommand"]
    good = [gyro.encode([1234], counter) for counter in range(4)]
    crc_byte = gyro.e2e.crc_byte
    wrong_crc = good[3][:crc_byte] + bytes([good[3][crc_byte] ^ 0x5A]) + good[3][crc_byte + 1:]
    singles = [
        (gyro.frame_id, good[0]),        # accepted
        (gyro.frame_id, good[0]),        # the same alive counter again: counter_repeat
        (gyro.frame_id, good[2]),        # one counter skipped: accepted, counter_skip, frames_lost 1
        (gyro.frame_id, wrong_crc),      # crc
        (gyro.frame_id, good[1][:-1]),   # one byte short: dlc
        (0x123, bytes.fromhex("DEADBEEF")),  # unknown_id
    ]
    bursts = [  # cangen, BURST_FRAMES random payloads each, 1 ms apart
        ("-I", "7FF", "-L", "8"),                                # unknown id
        ("-I", f"{strain.frame_id:X}", "-L", "8"),               # 8 bytes for 5: dlc
        ("-I", f"{lever.frame_id:X}", "-L", str(lever.length)),  # right length: the CRC decides
    ]
    recording = candump_log(tmp_path / "injection_raw.log")
    ecu = make_ecu_node(SCENARIO)
    stop = threading.Event()
    outcome: list[JitterReport | BaseException] = []
    status_filter = [{"can_id": codec["EcuStatus"].frame_id, "can_mask": 0x7FF, "extended": False}]
    with open_bus("socketcan", vcan_channel) as ecu_bus, \
            can.Bus(interface="socketcan", channel=vcan_channel, can_filters=status_filter) as watch:
        enlarge_receive_buffer(ecu_bus)

        def run_ecu() -> None:
            try:
                outcome.append(run_ecu_realtime(ecu, ecu_bus, ECU_RUN_S, stop=stop))
            except BaseException as error:  # noqa: BLE001 - the test reports it
                outcome.append(error)

        runner = threading.Thread(target=run_ecu, name="ecu-realtime", daemon=True)
        runner.start()
        assert watch.recv(timeout=60.0) is not None, "the ECU sent no EcuStatus within 60 s"
        injection_start = time.monotonic()
        for frame_id, data in singles:
            can_utils.run("cansend", vcan_channel, cansend_argument(frame_id, data))
        for burst in bursts:
            can_utils.run("cangen", vcan_channel, *burst, "-D", "r", "-g", "1", "-n", str(BURST_FRAMES))
        injection_s, injected_until = time.monotonic() - injection_start, time.time()
        statuses_after = 0
        while statuses_after < CYCLES_AFTER_INJECTION and runner.is_alive():
            status = watch.recv(timeout=10.0)
            assert status is not None, "the ECU stopped sending EcuStatus during the injection"
            statuses_after += status.timestamp > injected_until
        stop.set()
        runner.join(timeout=PROCESS_TIMEOUT_S)
    assert not runner.is_alive() and isinstance(outcome[0], JitterReport), f"the ECU did not end its run: {outcome}"
    recorded = python_can_frames(recording.save(tmp_path / "injection.log"))
    report = ecu_lines(ecu)  # what `ladder ecu` prints at its end

    counts = reported_counts(report)
    # stale counts the running ECU's latches; the node fed the log offline runs no cycle
    live, offline = ({kind: count for kind, count in found.items() if kind != "stale"}
                     for found in (counts, counted_offline(recorded)))
    assert live == offline, "the running ECU counted otherwise than its node fed candump's log"
    assert counts["dlc"] == 1 + BURST_FRAMES and counts["unknown_id"] == 1 + BURST_FRAMES and counts["ignored"] == 0
    assert counts["accepted"] + counts["crc"] + counts["counter_repeat"] == 4 + BURST_FRAMES, counts
    assert min(counts[kind] for kind in ("crc", "counter_repeat", "counter_skip", "frames_lost")) >= 1, counts
    # it kept cycling after the last injected frame, and latched the last good gyro frame
    last_injected = max(index for index, (frame_id, _, _) in enumerate(recorded) if frame_id not in ECU_IDS)
    after = [data for frame_id, _, data in recorded[last_injected:] if frame_id == valve.frame_id]
    assert len(after) >= CYCLES_AFTER_INJECTION, f"{len(after)} ECU cycles after the injection"
    assert valve.decode(after[-1]).values[valve.signal_names.index("Valve_LatchedGyroCounter")] == 2
    print(f"\ninjection: {len(singles)} cansend frames and {len(bursts)} cangen bursts of {BURST_FRAMES} in "
          f"{injection_s:.2f} s; the ECU counted {counts}; {outcome[0].lines()[0]}")
