"""Lock-step runs over real SocketCAN (vcan0): the same trajectory to the bit as in memory.

Part of the vcan tier (``make test-vcan``, which boots a VM with vcan when this kernel
has none); the ``vcan_channel`` fixture of tests/vcan/conftest.py fails where the tier
is required and vcan0 is missing.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from lockstep_support import recorded_run, run_against_ecu_process, same_run

from can_io.bus import open_bus
from tools.core.scenario import Scenario

pytestmark = pytest.mark.vcan
SCENARIO = Scenario(duration_s=2.0, jitter_us=200, seed=5)


@pytest.fixture(scope="module")
def in_memory():
    return recorded_run(SCENARIO)


def test_one_process_over_vcan_is_the_memory_run_to_the_bit(vcan_channel: str, in_memory) -> None:
    with open_bus("socketcan", vcan_channel) as plant_side, open_bus("socketcan", vcan_channel) as ecu_side:
        over_vcan = recorded_run(SCENARIO, (plant_side, ecu_side))
    assert same_run(over_vcan, in_memory)


def test_ecu_process_on_vcan_is_the_memory_run_to_the_bit(vcan_channel: str, in_memory) -> None:
    run, _ = run_against_ecu_process(SCENARIO, ["-i", "socketcan", "-c", vcan_channel],
                                     lambda: open_bus("socketcan", vcan_channel), 120, 60)
    assert same_run(run, in_memory)


def test_the_c_twin_ecu_process_on_vcan_is_the_memory_run_to_the_bit(vcan_channel: str, in_memory, tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """`ladder ecu --controller c`: the C cycle (tools/core/c_cycle.py) behind the ECU node's
    mailboxes, on the kernel's CAN stack, gives the Python ECU's run in memory to the bit."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # the C build's cache: this test's own
    run, out = run_against_ecu_process(SCENARIO, ["-i", "socketcan", "-c", vcan_channel, "--controller", "c"],
                                       lambda: open_bus("socketcan", vcan_channel), 120, 60)
    assert same_run(run, in_memory)
    assert list((tmp_path / "ladder-ecu" / "c-cycle").iterdir())  # the C twin was built and run
