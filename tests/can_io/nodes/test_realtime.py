"""Real-time runs: absolute deadlines, every cycle run, lateness and overruns reported."""
from __future__ import annotations

import gc
import os
import time

import pytest

from can_io.codec import load_codec
from can_io.mailbox import Snapshot
from can_io.nodes.controller import CycleOutputs, FixedCycle
from can_io.nodes.ecu import EcuNode
from can_io.nodes.realtime import percentile, realtime_scheduling, run_ecu_realtime, run_hil_realtime
from tools.core.nodes import make_ecu_node, make_plant_node
from tools.core.scenario import Scenario

CODEC = load_codec()


class SlowOnce:
    """The firmware cycle, but cycle ``slow_cycle`` takes ``delay_s`` longer."""

    def __init__(self, slow_cycle: int, delay_s: float) -> None:
        self.inner = FixedCycle(CODEC)
        self.slow_cycle, self.delay_s, self.calls = slow_cycle, delay_s, 0

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        if self.calls == self.slow_cycle:
            time.sleep(self.delay_s)
        self.calls += 1
        return self.inner.step(snapshot)


def test_percentile_is_nearest_rank() -> None:
    values = list(range(1, 101))
    assert (percentile(values, 0.5), percentile(values, 0.99), percentile(values, 1.0)) == (50, 99, 100)
    assert percentile([], 0.5) == 0.0


def test_a_late_cycle_runs_late_is_counted_and_the_grid_does_not_drift(bus_pair) -> None:
    bus, _ = bus_pair("virtual")
    ecu = EcuNode(CODEC, SlowOnce(slow_cycle=20, delay_s=0.035))
    start_ns = time.monotonic_ns() + 200_000_000  # after the loop's set-up
    report = run_ecu_realtime(ecu, bus, duration_s=1.0, start_ns=start_ns)
    elapsed = (time.monotonic_ns() - start_ns) * 1e-9
    assert report.activations == ecu.cycle == 100  # no cycle dropped
    assert report.overruns >= 1 and report.late >= 2  # cycle 20 overran; 21.. started a period late or more
    assert report.max_us >= 20_000
    assert elapsed < 1.0 + 0.05  # absolute deadlines: the 35 ms were caught up, not appended
    assert report.median_us < 5_000


def test_both_nodes_on_the_wall_clock_run_every_cycle(bus_pair) -> None:
    scenario = Scenario(duration_s=2.0)
    plant, ecu = make_plant_node(scenario), make_ecu_node(scenario)
    result = run_hil_realtime(plant, ecu, bus_pair("virtual"), 2.0)
    assert result.ecu.activations == ecu.cycle == 200
    assert result.plant.activations >= 200  # up to 3 a cycle; a late one does what is due at once
    # every frame is sent (410 a second, 100 valve commands); the last ones may come after the end
    assert ecu.frame_counts()["accepted"] >= 800 and plant.valve.boxes["ValveCommand"].accepted >= 195
    assert len(plant.trajectory()) == 200
    assert all(line.startswith(("ecu:", "plant:")) for report in (result.ecu, result.plant) for line in report.lines())
    assert result.ecu.bus_errors.counts == result.plant.bus_errors.counts == {}  # a good bus: no errors


def test_a_failing_node_stops_the_other(bus_pair) -> None:
    class Broken:
        def step(self, snapshot: Snapshot) -> CycleOutputs:
            raise RuntimeError("controller bug")

    scenario = Scenario(duration_s=5.0)
    start = time.monotonic()
    with pytest.raises(RuntimeError, match="controller bug"):
        run_hil_realtime(make_plant_node(scenario), EcuNode(CODEC, Broken()), bus_pair("virtual"), 5.0)
    assert time.monotonic() - start < 1.0


def test_the_garbage_collector_leaves_the_loop_alone(bus_pair) -> None:
    seen: list[int] = []

    class Watch:
        def step(self, snapshot: Snapshot) -> CycleOutputs:
            seen.append(gc.get_freeze_count())
            return CycleOutputs(0, 2)

    run_ecu_realtime(EcuNode(CODEC, Watch()), bus_pair("virtual")[0], duration_s=0.05)
    assert min(seen) > 1000 and gc.get_freeze_count() == 0  # frozen during the run only


def test_the_loop_asks_for_sched_fifo_reports_what_it_got_and_restores_the_policy(bus_pair) -> None:
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    with realtime_scheduling(7) as scheduling:
        inside = os.sched_getscheduler(0)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    if scheduling == "SCHED_FIFO 7":
        assert inside == os.SCHED_FIFO
    else:  # an unprivileged run: refused, said so, left alone
        assert "not permitted" in scheduling and inside == before[0]
    with realtime_scheduling(0) as scheduling:
        assert scheduling == "SCHED_OTHER" and os.sched_getscheduler(0) == before[0]
    report = run_ecu_realtime(EcuNode(CODEC, FixedCycle(CODEC)), bus_pair("virtual")[0], duration_s=0.05,
                              priority=0)
    assert report.scheduling == "SCHED_OTHER" and report.lines()[0].endswith("; SCHED_OTHER")
