"""The bus contract (can_io/contract.py): it names what the cycles, the plant and the DBC
have, and the nodes read it by signal name (not by DBC position)."""
from __future__ import annotations

from pathlib import Path

import pytest

from can_io.codec import load_codec
from can_io.contract import DIAGNOSTICS, INPUT_MESSAGES, INPUT_NAMES, INPUT_SIGNALS, OUTPUT_SIGNALS
from can_io.nodes.frames import BitTiming, Frame
from can_io.nodes.lockstep import EcuAtCycles, run_lockstep
from can_io.nodes.plant import PlantTrajectory
from firmware_ref.design.controller import ControlOutput, Measurements
from firmware_ref.fixed import cycle
from plant_emulator.lever import LeverState
from plant_emulator.sensors import CHANNELS
from tools.core.nodes import make_ecu_node, make_plant_node
from tools.core.scenario import Scenario, end_us
from tools.errors import UserError

REPO = Path(__file__).resolve().parents[2]
CODEC = load_codec()
#: a DBC layout with other signal positions (so another signal order) in HandLever and ValveCommand
MOVED = {" SG_ Lever_Deadman : 12|1@1+": " SG_ Lever_Deadman : 28|1@1+",
         " SG_ Lever_Position : 16|16@1-": " SG_ Lever_Position : 12|16@1-",
         " SG_ Valve_Command : 16|16@1-": " SG_ Valve_Command : 32|16@1-",
         " SG_ Valve_EcuCycle : 32|16@1+": " SG_ Valve_EcuCycle : 16|16@1+"}


def test_it_feeds_every_fixed_cycle_input_once_and_names_its_outputs() -> None:
    fed = [signal.cycle_input for signal in INPUT_SIGNALS] + [message.fresh for message in INPUT_MESSAGES]
    assert sorted(fed) == sorted(cycle.Inputs._fields)
    assert {diagnostic.fixed_output for diagnostic in DIAGNOSTICS} <= set(cycle.Outputs._fields)


def test_it_feeds_every_design_input_once_and_names_its_outputs() -> None:
    assert sorted(signal.design_input for signal in INPUT_SIGNALS) == sorted(Measurements._fields)
    assert {diagnostic.design_output for diagnostic in DIAGNOSTICS} <= set(ControlOutput._fields)


def test_plant_values_are_the_emulators() -> None:
    for message in INPUT_NAMES:
        values = {signal.plant_value for signal in INPUT_SIGNALS if signal.message == message}
        assert values <= set(CHANNELS) or values <= set(LeverState._fields), message


def test_it_names_exactly_the_dbc_signals_of_the_ecu() -> None:
    named = {(signal.message, signal.signal) for signal in (*INPUT_SIGNALS, *OUTPUT_SIGNALS, *DIAGNOSTICS)}
    messages = {message for message, _ in named}
    assert messages == {message.name for message in CODEC if "ECU" in message.senders or "ECU" in message.receivers}
    assert named == {(message, signal) for message in messages for signal in CODEC[message].signal_names}
    assert len(named) == len(INPUT_SIGNALS) + len(OUTPUT_SIGNALS) + len(DIAGNOSTICS)  # each signal once


def _dbc_with_moved_signals(tmp_path: Path) -> Path:
    text = (REPO / "dbc" / "ladder.dbc").read_text()
    for old, new in MOVED.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "moved.dbc"
    path.write_text(text)
    return path


def _run(codec_path: Path | None) -> tuple[PlantTrajectory, list[tuple[int, str, int | None, dict[str, int]]]]:
    """A short lock-step run on the DBC at ``codec_path``: the truth, and every frame decoded by signal name."""
    codec = load_codec(codec_path)
    scenario = Scenario(lever="raise_full", duration_s=1.5, jitter_us=300, seed=4)
    delivered: list[tuple[int, str, int | None, dict[str, int]]] = []

    def decode(t_us: int, frame: Frame) -> None:
        message = codec.by_id[frame.frame_id]
        _, counter, values = message.decode(frame.data)
        delivered.append((t_us, message.name, counter, message.as_dict(values)))

    plant = make_plant_node(scenario, codec)
    run_lockstep([plant, EcuAtCycles(make_ecu_node(scenario, codec))], end_us(scenario),
                 BitTiming(stuffing="worst"), on_delivery=decode)  # frame times independent of the bytes
    return plant.trajectory(), delivered


def test_the_nodes_read_signals_by_name_whatever_the_dbc_order(tmp_path) -> None:
    path = _dbc_with_moved_signals(tmp_path)
    moved = load_codec(path)
    for name in ("HandLever", "ValveCommand"):
        assert moved[name].signal_names != CODEC[name].signal_names
        assert sorted(moved[name].signal_names) == sorted(CODEC[name].signal_names)
    truth, frames = _run(None)
    moved_truth, moved_frames = _run(path)
    assert moved_truth.identical(truth) and moved_frames == frames  # to the bit, signal by signal
    lever = [values for _, name, _, values in frames if name == "HandLever"]
    assert {"Lever_Deadman": 1, "Lever_Position": 1000} in lever  # the full lever reached the right signals
    assert len({values["Valve_Command"] for _, name, _, values in frames if name == "ValveCommand"}) > 10


def test_a_dbc_lacking_a_contract_signal_is_refused_by_the_plant_node(tmp_path) -> None:
    text = (REPO / "dbc" / "ladder.dbc").read_text()
    changed = tmp_path / "no_deadman.dbc"
    changed.write_text("".join(line for line in text.splitlines(keepends=True) if "Lever_Deadman" not in line))
    with pytest.raises(UserError, match=r"HandLever lacks the signals \['Lever_Deadman'\] .* can_io/contract.py"):
        make_plant_node(Scenario(duration_s=0.1), load_codec(changed))


def test_the_ecu_reports_each_input_by_its_tag() -> None:
    for message in INPUT_MESSAGES:
        carried = {signal.signal for signal in OUTPUT_SIGNALS if signal.item == message.name}
        assert carried == {f"Valve_Latched{message.tag}Counter", f"Status_{message.tag}Timeout"}
