"""The C twin in the loop (tools/core/c_cycle.py, ``ladder hil --controller c``): its
structs mirror ladder_cycle.h; a lock-step run with the C cycle gives the Python fixed-point
ECU's trace byte for byte, on the paper scenario and through bus faults and a fault
episode; tables other than the committed ones are refused."""
from __future__ import annotations

import ctypes
import re
from pathlib import Path

import numpy as np
import pytest

from can_io.codec import load_codec
from can_io.nodes.plant import FrameFault
from can_io.nodes.trace import TraceWriter
from firmware_ref.fixed import state_machine
from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools import cli
from firmware_ref.fixed.cycle import LAW_FULL, OBSERVER_MIMO, Inputs
from plant_emulator.sensor_faults import SensorFault
from tools.core.c_cycle import CInputs, COutputs, CTwinCycle, packing
from tools.core.loop import simulate_c, simulate_fixed
from tools.core.nodes import make_controller, run_hil
from tools.core.scenario import Scenario
from tools.errors import UserError
from tools.vectors.targets import C_OPS_DIR
from toolchain_support import require_toolchain

#: repeats, a bad CRC, a skipped counter, a bad DLC, and a TipGyro silent long enough for a fault
FAULTS = (FrameFault("TipGyro", "repeat", 1_000_000, 1_200_000), FrameFault("StrainGauge", "crc", 1_500_000, 1_600_000),
          FrameFault("AngleEncoder", "skip", 2_000_000, 2_100_000), FrameFault("HandLever", "dlc", 2_500_000, 2_560_000),
          FrameFault("TipGyro", "silent", 3_000_000, 3_300_000), FrameFault("LengthLoad", "silent", 0, 450_000))


def declared_fields(struct: str) -> list[tuple[str, int, bool]]:
    """(name, bits, signed) of the fields of ``typedef struct {...} struct;`` in ladder_cycle.h."""
    header = (C_OPS_DIR / "ladder_cycle.h").read_text()
    body = re.search(r"typedef struct \{([^{}]*)\} " + struct + ";", header).group(1)
    return [(name, int(bits), not unsigned) for unsigned, bits, name in re.findall(r"^\s*(u?)int(\d+)_t\s+(\w+);", body, re.M)]


def mirrored_fields(structure: type[ctypes.Structure]) -> list[tuple[str, int, bool]]:
    return [(name, 8 * ctypes.sizeof(kind), kind(-1).value < 0) for name, kind in structure._fields_]


@pytest.mark.parametrize("structure, struct", [(CInputs, "ladder_inputs_t"), (COutputs, "ladder_outputs_t")])
def test_the_ctypes_structs_mirror_the_header(structure: type[ctypes.Structure], struct: str) -> None:
    assert mirrored_fields(structure) == declared_fields(struct) != []


@pytest.mark.parametrize("structure", [CInputs, COutputs])
def test_one_pack_moves_every_field_at_its_ctypes_offset(structure: type[ctypes.Structure]) -> None:
    """packing(): distinct values packed into the ctypes structure's bytes read back field by field,
    and the fields set one by one unpack to the same values (the C twin's per-cycle marshalling)."""
    values = [(-1 if kind(-1).value < 0 else 1) * (index + 3) for index, (_, kind) in enumerate(structure._fields_)]
    packed, filled = structure(), structure()
    packing(structure).pack_into(packed, 0, *values)
    for (name, _), value in zip(structure._fields_, values):
        setattr(filled, name, value)
    assert [getattr(packed, name) for name, _ in structure._fields_] == values
    assert list(packing(structure).unpack_from(filled)) == values


def test_a_word_outside_its_c_type_is_truncated_as_c_converts_it() -> None:
    """A tampered input beyond its C type (int16 lever + 2**16) gives the outputs of the truncated word."""
    require_toolchain("gcc", ("-O2",))
    words = dict(lever=500, deadman=1, angle=65_000, strain=0, gyro=0, length=53_200, load=3_000, lever_fresh=1,
                 angle_fresh=1, strain_fresh=1, gyro_fresh=1, length_load_fresh=1)
    wide, exact = CTwinCycle(LAW_FULL, OBSERVER_MIMO), CTwinCycle(LAW_FULL, OBSERVER_MIMO)
    for _ in range(3):
        assert wide(Inputs(**{**words, "lever": words["lever"] + 2**16})) == exact(Inputs(**words))


def test_the_c_twin_loop_equals_the_python_cycle_s_loop_bit_for_bit() -> None:
    """simulate_c and simulate_fixed: every per-cycle array equal to the bit, through sensor faults."""
    require_toolchain("gcc", ("-O2",))
    scenario = Scenario(duration_s=4.0, seed=7, sensor_faults=(SensorFault("strain", "stuck", 1.5, 2.5),
                                                               SensorFault("gyro", "noise_burst", 2.0, 3.0, 0.5)))
    python, c = simulate_fixed(scenario), simulate_c(scenario)
    for name, value in vars(python).items():
        if isinstance(value, np.ndarray):
            assert value.dtype == getattr(c, name).dtype and value.tobytes() == getattr(c, name).tobytes(), name
    assert np.any(python.u != 0)


def trace(path: Path, **scenario: object) -> tuple[bytes, list[int]]:
    """The candump trace of a lock-step run in memory, and the ECU's state per cycle."""
    with TraceWriter(path) as writer:
        result = run_hil(Scenario(**scenario), keep_history=True,
                         on_delivery=lambda t_us, frame: writer.record(t_us * 1e-6, frame))
    return path.read_bytes(), [state_machine.MODE_NAMES.index(row.outputs.state) for row in result.ecu.history]


@pytest.mark.parametrize("scenario", [
    dict(),
    dict(duration_s=4.0, jitter_us=700, faults=FAULTS, seed=3),
], ids=["paper", "bus_faults"])
def test_the_c_cycle_gives_the_python_ecu_s_trace_byte_for_byte(tmp_path: Path, scenario: dict) -> None:
    require_toolchain("gcc", ("-O2",))
    python_trace, python_states = trace(tmp_path / "fixed.log", controller="fixed", **scenario)
    c_trace, c_states = trace(tmp_path / "c.log", controller="c", **scenario)
    assert c_trace == python_trace and c_states == python_states
    assert state_machine.ACTIVE in c_states
    if "faults" in scenario:
        assert state_machine.FAULT in c_states  # the silent gyro: the fault and its recovery ran in C


@pytest.mark.parametrize(("controller", "label"), [
    ("c", "FixedCycle: the C twin, firmware_ref/c/ladder_shared.c"),
    ("c-ecu", "the C ECU, firmware_ref/c/ecu"),  # the whole C ECU node (tools/core/c_ecu.py)
])
def test_ladder_hil_runs_the_c_cycle(tmp_path: Path, capsys: pytest.CaptureFixture[str], controller: str,
                                     label: str) -> None:
    """`ladder hil --controller c|c-ecu`: the C cycle (or the whole C ECU node) in the verb's
    lock-step run, the Python fixed-point ECU's trace to the byte, the report naming it."""
    require_toolchain("gcc", ("-O2",))
    printed = {}
    for kind in ("fixed", controller):
        assert cli.main(["hil", "--controller", kind, "--duration", "6", "--trace",
                         str(tmp_path / f"{kind}.log"), "--quiet"]) == 0
        printed[kind] = capsys.readouterr().out
    assert (tmp_path / f"{controller}.log").read_bytes() == (tmp_path / "fixed.log").read_bytes()
    assert f"ECU ({label}): 600 cycles, final state ACTIVE" in printed[controller]
    assert "ECU (FixedCycle): 600 cycles" in printed["fixed"]


def test_the_c_cycle_refuses_tables_it_was_not_compiled_with(tmp_path: Path) -> None:
    """A parameter file with another stiffness gives other tables than ladder_tables.h holds."""
    stiffer = tmp_path / "stiffer.toml"
    stiffer.write_text(DEFAULT_PARAMS_PATH.read_text().replace("stiffness_scale = 1.0", "stiffness_scale = 1.2", 1))
    assert stiffer.read_text() != DEFAULT_PARAMS_PATH.read_text()
    with pytest.raises(UserError, match=r"the C twin runs the committed tables .* use --tables committed"):
        make_controller(Scenario(controller="c", params_path=stiffer), load_codec())
    committed = make_controller(Scenario(controller="c", params_path=stiffer, tables="committed"), load_codec())
    assert committed.config.mode == "full"
