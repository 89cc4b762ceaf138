"""The whole C ECU in the loop (firmware_ref/c/ecu, tools/core/c_ecu.py): its ctypes structs
mirror ladder_ecu.h; in lock-step it gives the Python fixed-point ECU's trace byte for byte (the
paper scenario, bus faults and a fault episode); the bus-edge generator's frames of every
rejected kind give the same counters, sent frames and states as in the Python ECU, and so do
random frames of any kind; the E2E vectors of docs/can.md pass through the C packers and
receiver; garbage frames run clean under ASan/UBSan."""
from __future__ import annotations

import ctypes
import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from can_io.e2e import E2EStatus
from can_io.mailbox import receive_key
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import Frame
from can_io.nodes.trace import TraceWriter
from firmware_ref.design.controller import ControllerConfig
from firmware_ref.fixed import state_machine
from tools.core import nodes
from tools.core.c_cycle import default_cache_dir
from tools.core.c_ecu import COUNT_KINDS, MAX_DATA, CEcuNode, CFrame, load_library
from tools.core.scenario import Scenario, controller_config
from tools.errors import UserError
from tools.hil.output import ecu_lines
from tools.vectors.targets import C_OPS_DIR, cached_c_harness, makefile_flags
from bus_edge_support import CODEC, INJECT_FROM_US, INPUTS, REJECTED, SCENARIO, frames_of_every_kind, run_against
from test_c_cycle_in_the_loop import FAULTS, trace
from toolchain_support import require_toolchain

ECU_DIR = C_OPS_DIR / "ecu"
DRIVER = Path(__file__).with_name("c_ecu_driver.c")
SANITIZE = makefile_flags(C_OPS_DIR / "Makefile", "SANITIZE")
ROOT = Path(__file__).resolve().parents[3]
DOCS_CAN = ROOT / "docs" / "can.md"
SANITIZED_RUN = Path(__file__).with_name("c_ecu_sanitized_run.py")


class RecordingCEcu(CEcuNode):
    """A C ECU node that keeps its state after every cycle (the Python node's history)."""

    def __init__(self, config: ControllerConfig = ControllerConfig()) -> None:
        super().__init__(config)
        self.states: list[str] = []

    def run_cycle(self, t_us: int) -> list[Frame]:
        frames = super().run_cycle(t_us)
        self.states.append(self.state)
        return frames


@pytest.fixture(scope="module", autouse=True)
def gcc() -> None:
    require_toolchain("gcc", ("-O2",))


def test_the_ctypes_structs_mirror_the_header() -> None:
    header = (ECU_DIR / "ladder_ecu.h").read_text()
    frame = re.search(r"typedef struct \{([^{}]*)\} ladder_ecu_frame_t;", header).group(1)
    assert re.findall(r"^\s*\w+\s+(\w+)", frame, re.M) == [name for name, _ in CFrame._fields_]
    counts = re.search(r"typedef struct \{([^{}]*)\} ladder_ecu_counts_t;", header).group(1)
    assert re.findall(r"\b(?!uint32_t)(\w+)\b", counts) == list(COUNT_KINDS)
    python = EcuNode(CODEC, nodes.make_controller(Scenario(), CODEC))
    assert list(python.frame_counts()) == list(COUNT_KINDS) == list(CEcuNode().frame_counts())


def c_trace(path: Path, monkeypatch: pytest.MonkeyPatch, **scenario: object) -> tuple[bytes, list[int], CEcuNode]:
    """The candump trace of a lock-step run in memory with the C ECU node, its state per cycle, the node."""
    made: list[RecordingCEcu] = []

    def make_c_ecu(scenario: Scenario, codec: object = None, keep_history: bool = False) -> RecordingCEcu:
        made.append(RecordingCEcu(controller_config(scenario)))
        return made[-1]

    monkeypatch.setattr(nodes, "make_ecu_node", make_c_ecu)
    with TraceWriter(path) as writer:
        nodes.run_hil(Scenario(**scenario), on_delivery=lambda t_us, frame: writer.record(t_us * 1e-6, frame))
    monkeypatch.undo()
    return path.read_bytes(), [state_machine.MODE_NAMES.index(state) for state in made[0].states], made[0]


BUS_FAULTS = dict(duration_s=4.0, jitter_us=700, faults=FAULTS, seed=3)


@pytest.mark.parametrize("scenario", [dict(), BUS_FAULTS], ids=["paper", "bus_faults"])
def test_the_c_ecu_gives_the_python_ecu_s_trace_byte_for_byte(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                              scenario: dict) -> None:
    python_trace, python_states = trace(tmp_path / "fixed.log", controller="fixed", **scenario)
    c_log, c_states, c_ecu = c_trace(tmp_path / "c.log", monkeypatch, **scenario)
    assert c_log == python_trace and c_states == python_states
    assert state_machine.ACTIVE in c_states
    if "faults" in scenario:
        assert state_machine.FAULT in c_states  # the silent gyro: fault and recovery in the C ECU
        assert c_ecu.frame_counts()["crc"] > 0 and c_ecu.frame_counts()["counter_repeat"] > 0


def test_the_report_names_the_c_ecu(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    *_, c_ecu = c_trace(tmp_path / "c.log", monkeypatch, duration_s=2.0)
    lines = ecu_lines(c_ecu)  # type: ignore[arg-type]
    assert lines[0] == "  ECU (the C ECU, firmware_ref/c/ecu): 200 cycles, final state ACTIVE"
    assert lines[1].startswith("  ECU received: accepted ")


def both_against(script: list[tuple[int, str, str, bool]]) -> tuple[tuple[object, ...], tuple[object, ...]]:
    """SCENARIO with ``script`` at the ECU's controller, Python ECU and C ECU: per run the
    delivered frames, the frame counts and the states per cycle."""
    python_frames: list[tuple[int, Frame]] = []
    python = nodes.make_ecu_node(SCENARIO, CODEC, keep_history=True)
    run_against(python, script, on_delivery=lambda t_us, frame: python_frames.append((t_us, frame)))
    c_frames: list[tuple[int, Frame]] = []
    c_ecu = RecordingCEcu(controller_config(SCENARIO))
    run_against(c_ecu, script, on_delivery=lambda t_us, frame: c_frames.append((t_us, frame)))
    return ((python_frames, python.frame_counts(), [record.outputs.state for record in python.history]),
            (c_frames, c_ecu.frame_counts(), c_ecu.states))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames_of_every_kind)
def test_random_frames_of_every_rejected_kind_give_the_python_ecu_s_counts_frames_and_states(script) -> None:
    python, c = both_against(script)
    assert c == python
    assert sum(python[1][kind] for kind in REJECTED) >= len(script)


def test_bursts_of_every_kind_give_the_python_ecu_s_counts_frames_and_states() -> None:
    burst = [(INJECT_FROM_US + 300_000, kind, name, also) for kind in REJECTED for name in INPUTS
             for also in (False, True) for _ in range(40)]
    python, c = both_against(burst)
    assert c == python and all(c[1][kind] >= 400 for kind in REJECTED)


def key_and_payload() -> st.SearchStrategy[tuple[int, bytes]]:
    """Any frame: an input's id, another DBC id or any id, any flags, FD or not, 0..64 bytes; or an
    input's frame with a valid CRC and a random alive counter (so some are accepted)."""
    ids = st.one_of(st.sampled_from(sorted(CODEC.known_ids)), st.integers(0, 0x1FFF_FFFF))
    anything = st.tuples(st.builds(receive_key, ids, st.booleans(), st.booleans(), st.booleans(), st.booleans()),
                         st.binary(max_size=MAX_DATA))
    valid = st.builds(lambda name, values, counter: (CODEC[name].frame_id, CODEC[name].encode(
        [min(high, max(low, value)) for value, (low, high) in zip(values, CODEC[name].raw_ranges.values())], counter)),
        st.sampled_from(INPUTS), st.lists(st.integers(-(1 << 23), 1 << 23), min_size=2, max_size=2),
        st.integers(0, 15))
    return st.one_of(anything, valid)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(key_and_payload(), st.integers(0, 40_000)), max_size=80))
def test_any_frames_give_the_python_ecu_s_verdicts_counts_and_frames(frames: list[tuple[tuple[int, bytes], int]]) \
        -> None:
    python = nodes.make_ecu_node(SCENARIO, CODEC)
    c_ecu = CEcuNode(controller_config(SCENARIO))
    t_us = 0
    for index, ((key, data), step_us) in enumerate(frames):
        t_us += step_us
        assert c_ecu.receive(key, data, t_us) == python.receive(key, data, t_us)
        if index % 4 == 3:
            assert c_ecu.run_cycle(t_us) == python.run_cycle(t_us)
    assert c_ecu.frame_counts() == python.frame_counts() and c_ecu.cycle == python.cycle


def test_a_frame_older_than_the_last_one_is_taken_at_the_last_one_s_time() -> None:
    """The Python mailbox refuses frames out of time order; the C ECU never crashes: it takes
    such a frame at the time of the last one, so freshness never runs backwards."""
    lever = CODEC["HandLever"]
    c_ecu = CEcuNode()
    assert c_ecu.receive(lever.frame_id, lever.encode([1, 500], 3), 50_000) is E2EStatus.OK
    assert c_ecu.receive(lever.frame_id, lever.encode([1, 400], 4), 10_000) is E2EStatus.OK
    status = CODEC["EcuStatus"]
    _, _, fresh_values = status.decode(c_ecu.run_cycle(50_000 + 30_000)[1].data)
    _, _, stale_values = status.decode(c_ecu.run_cycle(50_000 + 30_001)[1].data)
    timeout = status.signal_names.index("Status_LeverTimeout")
    assert (fresh_values[timeout], stale_values[timeout]) == (0, 1)


def test_an_unknown_law_or_observer_is_refused() -> None:
    library = load_library()
    ecu = ctypes.create_string_buffer(library.ladder_ecu_size())
    assert library.ladder_ecu_init(ecu, 3, 0) == -1 and library.ladder_ecu_init(ecu, 0, 2) == -1
    assert ecu.raw == bytes(len(ecu))  # untouched
    assert library.ladder_ecu_init(ecu, 2, 1) == 0


def driver(*arguments: str) -> subprocess.CompletedProcess[str]:
    """The test driver (c_ecu_driver.c, built under ASan/UBSan) run with ``arguments``."""
    executable = cached_c_harness(DRIVER, default_cache_dir(), (*SANITIZE, f"-I{ECU_DIR}"))
    return subprocess.run([str(executable), *arguments], capture_output=True, text=True, timeout=120, check=False)


def test_the_e2e_vectors_of_docs_can_md_pass_through_the_c_packers_and_receiver() -> None:
    rows = re.findall(r"^\| (\w+) \| [^|]+ \| (\d+) \| `([0-9a-f ]+)` \|$", DOCS_CAN.read_text(), re.M)
    documented = {name: bytes.fromhex(payload) for name, _, payload in rows}
    assert set(documented) == {"HandLever", "ValveCommand", "EcuStatus"}
    result = driver("vectors")
    assert result.returncode == 0 and result.stderr == ""
    printed = dict(line.split(" ", 1) for line in result.stdout.splitlines())
    assert bytes.fromhex(printed["ValveCommand"]) == documented["ValveCommand"]
    assert bytes.fromhex(printed["EcuStatus"]) == documented["EcuStatus"]
    _, counter, (deadman, position) = CODEC["HandLever"].decode(documented["HandLever"])
    assert printed["HandLever"] == f"verdict 0 deadman {deadman} position {position} counter {counter}"


def test_garbage_frames_run_clean_under_the_sanitizers_and_each_is_counted_once() -> None:
    count = 200_000
    result = driver("garbage", "7", str(count))
    assert result.returncode == 0 and result.stderr == "", result.stderr[-2000:]
    counts = {kind: int(value) for kind, value in (line.split() for line in result.stdout.splitlines())}
    assert sum(counts[kind] for kind in ("accepted", *REJECTED)) == count
    assert all(counts[kind] > 0 for kind in COUNT_KINDS) and counts["cycles"] == count // 8


def test_the_c_ecu_runs_clean_under_the_sanitizers_in_lock_step(tmp_path: Path) -> None:
    """The bus-fault run with the C ECU built under ASan/UBSan (a Python of its own, the runtimes
    preloaded): no finding, and still the Python ECU's trace byte for byte."""
    python_trace, _ = trace(tmp_path / "fixed.log", controller="fixed", **BUS_FAULTS)
    runtimes = [subprocess.run(["gcc", f"-print-file-name={name}"], capture_output=True, text=True,
                               check=True).stdout.strip() for name in ("libasan.so", "libubsan.so")]
    assert all(Path(runtime).is_absolute() for runtime in runtimes), \
        f"gcc has no sanitizer runtimes ({runtimes}): install gcc's libasan and libubsan (tools/toolchains/install.sh)"
    environment = {**os.environ, "LD_PRELOAD": ":".join(runtimes), "ASAN_OPTIONS": "detect_leaks=0",
                   "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    scenario = json.dumps(BUS_FAULTS, default=dataclasses.astuple)
    result = subprocess.run([sys.executable, str(SANITIZED_RUN), str(tmp_path / "c.log"), scenario],
                            capture_output=True, text=True, env=environment, timeout=600, check=False)
    assert result.returncode == 0 and "Sanitizer" not in result.stderr and "runtime error" not in result.stderr, \
        result.stderr[-3000:]
    assert (tmp_path / "c.log").read_bytes() == python_trace
    assert result.stdout.startswith("  ECU (the C ECU, firmware_ref/c/ecu): 400 cycles, final state ")


def test_the_c_ecu_node_refuses_what_it_cannot_give() -> None:
    with pytest.raises(UserError, match="keeps no per-cycle history"):
        nodes.make_ecu_node(Scenario(controller="c-ecu"), CODEC, keep_history=True)
    with pytest.raises(UserError, match="fixed_k3"):
        nodes.make_ecu_node(Scenario(controller="c-ecu", fixed_k3=1.0), CODEC)
