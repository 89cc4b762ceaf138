"""The ladder DBC: loads cleanly, has the E2E layout, matches the raw signal table."""
from __future__ import annotations

import logging
import subprocess
import sys
import warnings
from pathlib import Path

import cantools
import pytest

from can_io.codec import SIMULATION_NODE
from can_io.contract import FAULT_SIGNALS
from can_io.dbc import DBC_DIR, DEFAULT_DBC, load_database, resolve_dbc_path
from can_io.errors import DbcError
from firmware_ref.fixed import state_machine as sm

#: docs/architecture.md "Raw bus signals": signal -> (factor, signed, bits, physical min, max)
RAW_TABLE = {
    "Lever_Position": (0.001, True, 16, -1, 1),
    "Lever_Deadman": (1, False, 1, 0, 1),
    "Encoder_RaiseAngle": (0.001, True, 20, -20, 90),
    "Strain_BaseStrain": (0.01, True, 24, -80000, 80000),
    "Gyro_PitchRate": (0.001, True, 16, -32.768, 32.767),
    "LengthLoad_LadderLength": (0.001, False, 16, 0, 65.535),
    "LengthLoad_CageLoad": (0.1, False, 16, 0, 6553.5),
    "Valve_Command": (2**-15, True, 16, -1, 1 - 2**-15),
}


@pytest.fixture(scope="module")
def database() -> cantools.database.can.Database:
    return cantools.database.load_file(DEFAULT_DBC)


def test_cantools_loads_it_without_warnings(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cantools.database.load_file(DEFAULT_DBC, strict=True)
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []


def test_cantools_dump_shows_every_message(database: cantools.database.can.Database) -> None:
    dump = subprocess.run(
        [sys.executable, "-m", "cantools", "dump", str(DEFAULT_DBC)], capture_output=True, text=True, check=True
    )
    for message in database.messages:
        assert f"Name:           {message.name}" in dump.stdout
        cycle = "-" if message.cycle_time is None else message.cycle_time
        assert f"Cycle time:     {cycle} ms" in dump.stdout


def test_bus_is_can_at_500_kbit(database: cantools.database.can.Database) -> None:
    assert database.dbc.attributes["BusType"].value == "CAN"
    assert [bus.baudrate for bus in database.buses] == [500_000]


def application_messages(database: cantools.database.can.Database) -> list[cantools.database.can.Message]:
    """Every message but the simulation-only ones (node HILSIM, tests/can_io/nodes/test_sync_protocol.py)."""
    return [message for message in database.messages if message.senders != [SIMULATION_NODE]]


def test_every_message_has_cycle_time_counter_crc_and_its_own_data_id(
    database: cantools.database.can.Database,
) -> None:
    data_ids = set()
    messages = application_messages(database)
    assert len(messages) == len(database.messages) - 2
    for message in messages:
        assert not message.is_extended_frame and message.frame_id < 0x800
        assert message.cycle_time and message.cycle_time > 0, message.name
        assert message.senders and message.receivers, message.name
        names = [signal.name for signal in message.signals]
        crc = [s for s in message.signals if s.name.endswith("_Crc")]
        counter = [s for s in message.signals if s.name.endswith("_AliveCounter")]
        assert len(crc) == 1 and (crc[0].start, crc[0].length) == (0, 8), names
        assert len(counter) == 1 and (counter[0].start, counter[0].length) == (8, 4), names
        data_ids.add(message.dbc.attributes["E2EDataID"].value)
    assert len(data_ids) == len(messages)


def test_valve_command_has_the_highest_priority(database: cantools.database.can.Database) -> None:
    lowest = min(database.messages, key=lambda message: message.frame_id)
    assert lowest.name == "ValveCommand" and lowest.senders == ["ECU"]


def test_input_cycle_times(database: cantools.database.can.Database) -> None:
    cycle = {message.name: message.cycle_time for message in database.messages}
    # every input the ECU latches each 10 ms cycle comes every 10 ms (docs/can.md); length and load change slowly
    assert cycle["HandLever"] == cycle["AngleEncoder"] == cycle["ValveCommand"] == cycle["EcuStatus"] == 10
    assert cycle["StrainGauge"] == cycle["TipGyro"] == 10
    assert cycle["LengthLoad"] == 100


@pytest.mark.parametrize("name", sorted(RAW_TABLE))
def test_scaling_matches_the_raw_signal_table(database: cantools.database.can.Database, name: str) -> None:
    factor, signed, bits, minimum, maximum = RAW_TABLE[name]
    signal = next(s for m in database.messages for s in m.signals if s.name == name)
    assert (signal.scale, signal.offset, signal.is_signed, signal.length) == (factor, 0, signed, bits)
    assert signal.byte_order == "little_endian"
    assert (signal.minimum, signal.maximum) == pytest.approx((minimum, maximum))


def choices(message: cantools.database.can.Message, signal: str) -> dict[int, str]:
    return {int(k): str(v) for k, v in message.get_signal_by_name(signal).choices.items()}


def test_value_tables_for_law_state_observer_deadman_and_faults(database: cantools.database.can.Database) -> None:
    status = database.get_message_by_name("EcuStatus")
    assert choices(status, "Status_Mode") == {0: "Off", 1: "Feedforward", 2: "Full", 3: "Identify"}
    assert choices(status, "Status_State") == {0: "Init", 1: "Standby", 2: "Active", 3: "Fault"}
    assert [name.title() for name in sm.MODE_NAMES] == [choices(status, "Status_State")[code] for code in range(4)]
    assert choices(status, "Status_Observer") == {0: "Mimo", 1: "Paper"}
    assert str(status.get_signal_by_name("Status_GyroTimeout").choices[1]) == "Timeout"
    for name in FAULT_SIGNALS:
        assert choices(status, name) == {0: "Ok", 1: "Fault"}
    lever = database.get_message_by_name("HandLever")
    assert str(lever.get_signal_by_name("Lever_Deadman").choices[1]) == "Pressed"


def test_ecu_frames_carry_what_a_replay_needs(database: cantools.database.can.Database) -> None:
    valve = {s.name for s in database.get_message_by_name("ValveCommand").signals}
    assert "Valve_EcuCycle" in valve
    inputs = [m.name for m in database.messages if "ECU" in m.receivers]
    for name in inputs:
        prefix = database.get_message_by_name(name).signals[0].name.split("_")[0]
        assert f"Valve_Latched{prefix}Counter" in valve
    assert "Status_EcuCycle" in {s.name for s in database.get_message_by_name("EcuStatus").signals}


def test_each_fault_code_bit_has_its_status_signal_at_its_bit(database: cantools.database.can.Database) -> None:
    """Status_Fault* in FAULT_BITS order from bit 32: the fault code is bytes 4-5 of EcuStatus, low 14 bits."""
    status = database.get_message_by_name("EcuStatus")
    assert set(FAULT_SIGNALS.values()) == set(sm.FAULT_BITS.values())
    for name, bit in FAULT_SIGNALS.items():
        signal = status.get_signal_by_name(name)
        assert (signal.start, signal.length, signal.is_signed) == (32 + bit.bit_length() - 1, 1, False), name
    layout = {s.name: (s.start, s.length) for s in status.signals}
    assert layout["Status_Mode"] == (12, 2) and layout["Status_State"] == (14, 2)
    assert layout["Status_SaturationCount"] == (24, 8) and layout["Status_EcuCycle"] == (48, 16)


def test_relative_names_resolve_in_the_dbc_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_dbc_path("ladder.dbc") == DBC_DIR / "ladder.dbc"
    (tmp_path / "ladder.dbc").write_text("VERSION \"\"\n")
    assert resolve_dbc_path("ladder.dbc") == tmp_path / "ladder.dbc"


def test_load_database_parses_once() -> None:
    assert load_database() is load_database("ladder.dbc")


def test_missing_dbc_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DbcError, match="not found.*restore dbc/ladder.dbc") as caught:
        load_database(tmp_path / "nope.dbc")
    assert str(tmp_path / "nope.dbc") in caught.value.user_message


def test_broken_dbc_is_a_clear_error(tmp_path: Path) -> None:
    broken = tmp_path / "broken.dbc"
    broken.write_text('VERSION ""\nBO_ 1 X: 8 Y\n SG_ a : 0|8@1+ (1,0 [0|1] "" Z\n')
    with pytest.raises(DbcError, match=r"cannot load DBC file .*broken\.dbc.*line 3"):
        load_database(broken)
