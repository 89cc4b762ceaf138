"""`ladder trace report --dbc OTHER.dbc`: bus statistics with any DBC, E2E and control only where they apply."""
from __future__ import annotations

from pathlib import Path

import can
import pandas as pd
import pytest

from tools.trace.analyse import analyse_trace
from tools.trace.dbc import load_trace_codec
from tools.trace.export import export_trace
from tools.trace.monitor import BusMonitor
from tools.trace.outputs import trace_report

OTHER_DBC = """VERSION ""

NS_ :

BS_:

BU_: ENGINE DASH

BO_ 256 EngineData: 8 ENGINE
 SG_ EngineSpeed : 0|16@1+ (0.25,0) [0|16383.75] "rpm" DASH
 SG_ CoolantTemp : 16|8@1+ (1,-40) [-40|215] "degC" DASH

BO_ 2566844926 WheelSpeeds: 4 DASH
 SG_ FrontLeft : 0|16@1+ (0.01,0) [0|655.35] "km/h" ENGINE

BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_ "Baudrate" INT 1000 1000000;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_DEF_DEF_ "Baudrate" 250000;
BA_ "Baudrate" 250000;
BA_ "GenMsgCycleTime" BO_ 256 20;
"""
ENGINE_FRAMES, WHEEL_FRAMES, UNKNOWN_FRAMES = 200, 100, 4


@pytest.fixture
def other(tmp_path: Path) -> tuple[Path, Path]:
    """(trace, DBC): EngineData every 20 ms with one frame missing, WheelSpeeds every 40 ms, 0x7E8 unknown."""
    lines = []
    for k in range(ENGINE_FRAMES + 1):
        t = 1_700_000_000 + k * 0.02
        if k != 100:  # one lost frame: a gap
            lines.append(f"({t:.6f}) can0 100#{k * 40 & 0xFFFF:04X}5A0000000000")
        if k % 2 == 0 and len([line for line in lines if "18FEF1FE" in line]) < WHEEL_FRAMES:
            lines.append(f"({t + 0.001:.6f}) can0 18FEF1FE#E8030000")
        if k % 50 == 0 and k < 50 * UNKNOWN_FRAMES:
            lines.append(f"({t + 0.002:.6f}) can0 7E8#0102")
    trace = tmp_path / "other.log"
    trace.write_text("\n".join(lines) + "\n")
    dbc = tmp_path / "other.dbc"
    dbc.write_text(OTHER_DBC)
    return trace, dbc


def test_bus_statistics_work_with_any_dbc(other: tuple[Path, Path]) -> None:
    trace, dbc = other
    bus = analyse_trace(trace, dbc).bus
    engine, wheels = bus.messages
    assert (engine.name, engine.count, engine.cycle_time_ms, engine.gaps, engine.frames_lost_in_gaps) == (
        "EngineData", ENGINE_FRAMES, 20.0, 1, 1)
    assert engine.cycle_min_ms == pytest.approx(20.0) and engine.cycle_max_ms == pytest.approx(40.0)
    assert (wheels.count, wheels.cycle_time_ms, wheels.gaps, wheels.jitter_p99_ms) == (WHEEL_FRAMES, None, None, None)
    assert wheels.cycle_mean_ms == pytest.approx(40.0)
    for message in (engine, wheels):  # no E2E signals: nothing to count
        assert (message.crc_errors, message.counter_repeats, message.counter_skips) == (None, None, None)
    assert [(u.frame_id, u.count) for u in bus.unknown_ids] == [(0x7E8, UNKNOWN_FRAMES)]
    # unstuffed bits: 47 + 8 n per standard frame, 67 + 8 n per extended one, at the DBC's 250 kbit/s
    bits = ENGINE_FRAMES * (47 + 64) + WHEEL_FRAMES * (67 + 32) + UNKNOWN_FRAMES * (47 + 16)
    assert bus.bus_load.bits_unstuffed == bits and bus.bus_load.bitrate == 250_000
    assert bus.bus_load.load_unstuffed == pytest.approx(bits / (250_000 * bus.bus_load.duration_s))


def test_the_report_says_in_one_line_what_does_not_apply(other: tuple[Path, Path]) -> None:
    trace, dbc = other
    output = trace_report(trace, dbc=dbc, control=None)
    lines = output.text.splitlines()
    assert sum(line.startswith("E2E checks (alive counter, CRC-8): left out") for line in lines) == 1
    assert sum(line.startswith("control metrics: left out") for line in lines) == 1
    assert "control" not in output.document
    assert [row["crc_errors"] for row in output.document["messages"]] == [None, None]


def test_the_ladder_dbc_keeps_its_e2e_section(tmp_path: Path) -> None:
    trace = tmp_path / "lever.log"
    trace.write_text("(1.000000) vcan0 110#C413F401\n(1.010000) vcan0 110#C413F401\n")
    text = trace_report(trace).text
    assert "E2E checks" not in text and "jitter and gaps: left out" not in text


def test_decode_to_a_table_with_any_dbc(tmp_path: Path, other: tuple[Path, Path]) -> None:
    trace, dbc = other
    table = pd.read_csv(export_trace(trace, tmp_path / "other.csv", dbc=dbc).path)
    engine = table[table["message"] == "EngineData"]
    assert len(engine) == ENGINE_FRAMES and engine["crc_ok"].all()
    assert engine["EngineData.CoolantTemp [degC]"].eq(90 - 40).all()
    sent = [k for k in range(ENGINE_FRAMES + 1) if k != 100]  # bytes 0-1 hold k * 40 big-endian; the DBC reads Intel
    assert engine["EngineData.EngineSpeed [rpm]"].tolist() == [
        int.from_bytes((k * 40 & 0xFFFF).to_bytes(2, "big"), "little") * 0.25 for k in sent]
    assert table.loc[table["message"] == "WheelSpeeds", "WheelSpeeds.FrontLeft [km/h]"].eq(10.0).all()


def test_the_monitor_shows_any_dbc(other: tuple[Path, Path]) -> None:
    trace, dbc = other
    monitor = BusMonitor(load_trace_codec(dbc), 250_000)
    monitor.add(list(can.LogReader(trace)))
    engine_line = next(line for line in monitor.lines(4.0) if "EngineData" in line)
    assert "CoolantTemp 50 degC" in engine_line and f"{ENGINE_FRAMES:>8,}" in engine_line
    assert "CRC errors 0" in monitor.status_line(4.0) and "gaps 1" in monitor.status_line(4.0)
