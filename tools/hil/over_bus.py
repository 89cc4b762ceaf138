"""The closed loop of ``ladder run`` over the CAN bus: plant node and fixed-point ECU node
in lock-step on python-can's virtual bus, traced, and checked against the direct run.

:func:`run_over_bus` runs a ``ladder run`` scenario twice through ``tools.core.nodes.
run_hil``: over the virtual bus with the trace written to ``trace.log`` (candump) and
in memory (the direct, no-bus lock-step run), and compares the two trajectories to the
bit. :func:`bus_line` is the line ``ladder run`` prints.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from can_io.bus import open_bus
from tools.core.nodes import run_hil
from tools.core.scenario import Scenario, with_changes
from tools.hil.output import lockstep_trace

TRACE_NAME = "trace.log"


@dataclass(frozen=True)
class BusRun:
    """Figures of the run over the bus: its trace, the parameter file its tables are generated
    from (None: the committed ones), frames, peak |v| (m), whether its trajectory equals the
    direct run's to the bit, and the wall time of both runs (s)."""

    trace: Path
    tables_path: Path | None
    frames: int
    peak_m: float
    identical: bool
    wall_s: float
    simulated_s: float


def run_over_bus(scenario: Scenario, out: Path) -> BusRun:
    """Run ``scenario`` (mode full) with the fixed-point ECU, on the scenario's tables, over
    the virtual bus, writing ``out/trace.log``, and in memory; compare the trajectories."""
    hil = with_changes(scenario, controller="fixed", mode="full")
    out.mkdir(parents=True, exist_ok=True)
    trace = out / TRACE_NAME
    channel = f"ladder-run-{os.getpid()}"
    start = time.perf_counter()
    with open_bus("virtual", channel) as plant_side, open_bus("virtual", channel) as ecu_side, \
            lockstep_trace(trace) as (writer, on_delivery):
        over_bus = run_hil(hil, (plant_side, ecu_side), on_delivery)
    direct = run_hil(hil)
    return BusRun(trace=trace, tables_path=scenario.tables_path, frames=writer.frames,
                  peak_m=float(np.max(np.abs(over_bus.trajectory.v))),
                  identical=over_bus.trajectory.identical(direct.trajectory), wall_s=time.perf_counter() - start,
                  simulated_s=over_bus.bus.end_us * 1e-6)


def bus_line(run: BusRun, uncontrolled_peak_m: float) -> str:
    """One line: peak sway against the no-bus uncontrolled run, frames traced, the bit check."""
    verdict = "identical to the direct lock-step run, bit for bit" if run.identical else \
        "DIFFERS from the direct lock-step run"
    ecu = "fixed-point ECU" + (f" on the tables of {run.tables_path.name}" if run.tables_path is not None else "")
    return (f"over the CAN bus (lock-step, python-can virtual, {ecu}): peak |v| "
            f"{run.peak_m / uncontrolled_peak_m:.1%} of uncontrolled, {run.frames:,} frames in {run.trace.name}, "
            f"trajectory {verdict} ({run.simulated_s:g} s simulated twice in {run.wall_s:.1f} s)")
