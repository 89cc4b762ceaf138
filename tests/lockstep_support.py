"""Lock-step HIL runs recorded for comparison to the bit: in this process (memory or any
pair of buses) or with the ECU as ``ladder ecu`` in a child process; used by
tests/can_io/nodes/test_lockstep.py and tests/vcan/test_hil_over_vcan.py (tests/ is on
the import path through tests/conftest.py)."""
from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager

import can

from can_io.nodes.frames import Frame
from tools.core.nodes import HilResult, run_hil, run_plant_lockstep
from tools.core.scenario import Scenario

#: (delivery time in us, frame): every frame the bus delivered, in order
Delivery = tuple[int, Frame]
RecordedRun = tuple[HilResult, list[Delivery]]


def recorded_run(scenario: Scenario, buses: tuple[can.BusABC, can.BusABC] | None = None) -> RecordedRun:
    """``scenario`` run by ``run_hil`` (in memory when ``buses`` is None) and its deliveries."""
    delivered: list[Delivery] = []
    result = run_hil(scenario, buses, on_delivery=lambda t, frame: delivered.append((t, frame)))
    return result, delivered


def run_against_ecu_process(scenario: Scenario, ecu_bus_args: Sequence[str],
                            open_plant_bus: Callable[[], AbstractContextManager[can.BusABC]],
                            connect_timeout_s: int, exit_timeout_s: float) -> tuple[RecordedRun, str]:
    """The plant in lock-step on ``open_plant_bus()`` against ``ladder ecu ECU_BUS_ARGS``
    started in a child process (which waits ``connect_timeout_s`` s for the plant);
    returns the run and the ECU's standard output once it has exited with 0 (within
    ``exit_timeout_s`` s of the plant's end; killed otherwise)."""
    ecu = subprocess.Popen([sys.executable, "-m", "tools.cli", "ecu", *ecu_bus_args,
                            "--connect-timeout", str(connect_timeout_s)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        delivered: list[Delivery] = []
        with open_plant_bus() as bus:
            result = run_plant_lockstep(scenario, bus, float(connect_timeout_s),
                                        lambda t, frame: delivered.append((t, frame)))
        out, err = ecu.communicate(timeout=exit_timeout_s)
    finally:
        if ecu.poll() is None:
            ecu.kill()
            ecu.wait()
    assert ecu.returncode == 0, err
    return (result, delivered), out


def same_run(run: RecordedRun, reference: RecordedRun) -> bool:
    """The same trajectory to the bit and the same deliveries (times, frames, order)."""
    return run[0].trajectory.identical(reference[0].trajectory) and run[1] == reference[1]
