"""Lock-step runs over real SocketCAN (vcan0): the same trajectory to the bit as in memory.

Part of the vcan tier (``make test-vcan``, which boots a VM with vcan when this kernel
has none); the ``vcan_channel`` fixture of tests/vcan/conftest.py fails where the tier
is required and vcan0 is missing.
"""
from __future__ import annotations

import subprocess
import sys

import pytest

from can_io.bus import open_bus
from can_io.nodes.frames import Frame
from tools.core.nodes import run_hil, run_plant_lockstep
from tools.core.scenario import Scenario

pytestmark = pytest.mark.vcan
SCENARIO = Scenario(duration_s=2.0, jitter_us=200, seed=5)


@pytest.fixture(scope="module")
def in_memory():
    delivered: list[tuple[int, Frame]] = []
    return run_hil(SCENARIO, on_delivery=lambda t, frame: delivered.append((t, frame))), delivered


def test_one_process_over_vcan_is_the_memory_run_to_the_bit(vcan_channel: str, in_memory) -> None:
    delivered: list[tuple[int, Frame]] = []
    with open_bus("socketcan", vcan_channel) as plant_side, open_bus("socketcan", vcan_channel) as ecu_side:
        result = run_hil(SCENARIO, (plant_side, ecu_side), lambda t, frame: delivered.append((t, frame)))
    assert result.trajectory.identical(in_memory[0].trajectory) and delivered == in_memory[1]


def test_ecu_process_on_vcan_is_the_memory_run_to_the_bit(vcan_channel: str, in_memory) -> None:
    ecu = subprocess.Popen([sys.executable, "-m", "tools.cli", "ecu", "-i", "socketcan", "-c", vcan_channel,
                            "--connect-timeout", "120"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        delivered: list[tuple[int, Frame]] = []
        with open_bus("socketcan", vcan_channel) as bus:
            result = run_plant_lockstep(SCENARIO, bus, 120.0, lambda t, frame: delivered.append((t, frame)))
        _, err = ecu.communicate(timeout=60)
    finally:
        if ecu.poll() is None:
            ecu.kill()
            ecu.wait()
    assert ecu.returncode == 0, err
    assert result.trajectory.identical(in_memory[0].trajectory) and delivered == in_memory[1]
