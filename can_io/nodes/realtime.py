"""Real-time runs: the nodes on the wall clock (``time.monotonic_ns``) over a real bus.

Deadlines are absolute: activation k of a node is due at ``start + t_k`` (the ECU's
``t_k = k * 10 ms``), never "now + period", so lateness does not accumulate. A late
activation runs late and is counted; none is skipped. Between deadlines a node
receives frames, each stamped with the time it was read. The reports give, per node,
the start lateness of every activation (median, p99, max), the activations that
started a whole period late or more, the ECU cycles that overran (finished after
the next deadline), and the bus errors the loop met and survived
(``can_io.reception.BusErrors``: counted, the loop carries on; only an interface that
is gone ends it, with ``BusFaultError``).

Each loop asks for the real-time scheduling class SCHED_FIFO (``priority``, default
:data:`DEFAULT_PRIORITY`, as cyclictest's ``-p``; 0 leaves the scheduler alone) for its
thread, where the OS permits it (Linux, root or CAP_SYS_NICE): other processes then
cannot delay a wake-up. The loops block in ``recv`` between deadlines, so they never
hold a core. The report says which class the loop ran in.

``run_ecu_realtime`` and ``run_plant_realtime`` each drive one node on one bus; run
them in two threads of one process (``run_hil_realtime``) or in two processes.
"""
from __future__ import annotations

import contextlib
import gc
import heapq
import math
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import can

from can_io.defaults import DEFAULT_PRIORITY
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import Frame
from can_io.nodes.plant import PlantNode
from can_io.reception import BusErrors, message_key
from firmware_ref.period import TS_US

NS_PER_US = 1000
#: frames taken from the receive queue after a deadline before the activation runs
DRAIN_LIMIT = 64
#: a plant activation this late missed a whole cycle of the fastest sensors (5 ms)
PLANT_LATE_US = 5_000
#: SCHED_FIFO priority of the loops (1..99; 0: the default scheduler)


@dataclass(frozen=True)
class JitterReport:
    """Start lateness (us) of a node's activations on the wall clock.

    activations: how many ran; late: those that started ``period_us`` or more after
    their deadline; overruns: ECU cycles that ended after the next cycle's deadline
    (None for the plant, whose activations are not one periodic task); exec_median_us /
    exec_max_us: time from the start of an activation to the end of its sends; bus_errors:
    the receive and send errors and error frames of the node's bus.
    """

    node: str
    period_us: int
    activations: int
    median_us: float
    p99_us: float
    max_us: float
    late: int
    overruns: int | None
    exec_median_us: float
    exec_max_us: float
    scheduling: str = "SCHED_OTHER"
    bus_errors: BusErrors = field(default_factory=BusErrors)

    def lines(self) -> list[str]:
        overruns = "" if self.overruns is None else f", {self.overruns} overruns"
        return [
            f"{self.node}: {self.activations} activations, start lateness median {self.median_us:.0f} us, "
            f"p99 {self.p99_us:.0f} us, max {self.max_us:.0f} us; {self.late} started "
            f"{self.period_us / 1000:g} ms late or more{overruns}; execution median {self.exec_median_us:.0f} us, "
            f"max {self.exec_max_us:.0f} us; {self.scheduling}",
            f"{self.node}: {self.bus_errors.describe()}",
        ]


def percentile(values: Sequence[float], fraction: float) -> float:
    """Nearest-rank percentile (``fraction`` in (0, 1]) of ``values``; 0 when empty."""
    if not values:
        return 0.0
    ordered = sorted(values)
    return ordered[max(0, math.ceil(fraction * len(ordered)) - 1)]


def make_report(node: str, period_us: int, lateness_ns: Sequence[int], execution_ns: Sequence[int],
                overruns: int | None, scheduling: str = "SCHED_OTHER",
                bus_errors: BusErrors | None = None) -> JitterReport:
    lateness = [value / NS_PER_US for value in lateness_ns]
    execution = [value / NS_PER_US for value in execution_ns]
    return JitterReport(
        node=node, period_us=period_us, activations=len(lateness),
        median_us=percentile(lateness, 0.5), p99_us=percentile(lateness, 0.99), max_us=max(lateness, default=0.0),
        late=sum(1 for value in lateness if value >= period_us), overruns=overruns,
        exec_median_us=percentile(execution, 0.5), exec_max_us=max(execution, default=0.0), scheduling=scheduling,
        bus_errors=BusErrors() if bus_errors is None else bus_errors,
    )


@contextlib.contextmanager
def realtime_scheduling(priority: int) -> Iterator[str]:
    """The calling thread under SCHED_FIFO ``priority`` where permitted, its previous
    policy restored on exit; yields what it got, for the report."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        yield "SCHED_OTHER"
        return
    previous = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        yield f"SCHED_OTHER (SCHED_FIFO {priority} not permitted: {error.strerror})"
        return
    try:
        yield f"SCHED_FIFO {priority}"
    finally:
        os.sched_setscheduler(0, *previous)


_gc_lock = threading.Lock()
_gc_users = 0


@contextlib.contextmanager
def frozen_gc() -> Iterator[None]:
    """Collect once, then keep the objects that exist from the garbage collector's scans
    until the last real-time loop ends: a full collection of this process takes about
    25 ms, longer than a cycle (it showed as 40-60 ms stalls in a 60 s run)."""
    global _gc_users
    with _gc_lock:
        if _gc_users == 0:
            gc.collect()
            gc.freeze()
        _gc_users += 1
    try:
        yield
    finally:
        with _gc_lock:
            _gc_users -= 1
            if _gc_users == 0:
                gc.unfreeze()


class _Clock:
    """Microseconds since ``start_ns`` on the monotonic clock."""

    def __init__(self, start_ns: int | None) -> None:
        self.start_ns = time.monotonic_ns() if start_ns is None else start_ns

    def now_us(self) -> int:
        return (time.monotonic_ns() - self.start_ns) // NS_PER_US


def _receive_until(bus: can.BusABC, errors: BusErrors, clock: _Clock, deadline_us: int, own_ids: frozenset[int],
                   receive: Callable[[int, bytes, int], object], stop: threading.Event | None) -> None:
    """Receive frames until ``deadline_us``, then take at most ``DRAIN_LIMIT`` more that
    are already queued (what arrived before the latch is latched, a flood cannot hold
    the cycle back); our own frames echoed by the bus are dropped. Every frame is
    received by its receive key (``can_io.reception.message_key``); bus errors are counted
    in ``errors``."""
    drained = 0
    while drained < DRAIN_LIMIT and not (stop is not None and stop.is_set()):
        remaining_us = deadline_us - clock.now_us()
        if remaining_us <= 0:
            drained += 1
        message = errors.recv(bus, max(0.0, remaining_us / 1e6))
        if message is None:
            if remaining_us <= 0:
                return
            continue
        key = message_key(message)
        if key in own_ids:
            continue
        receive(key, bytes(message.data), max(0, clock.now_us()))


def run_ecu_realtime(ecu: EcuNode, bus: can.BusABC, duration_s: float, start_ns: int | None = None,
                     stop: threading.Event | None = None, priority: int = DEFAULT_PRIORITY,
                     errors: BusErrors | None = None) -> JitterReport:
    """Run ECU cycles at ``start + k * 10 ms`` for ``duration_s`` on ``bus``; a cycle
    latches when it starts and sends its frames as soon as they are computed. The cycles
    go on whatever the bus does; its errors are counted in ``errors`` (a new
    :class:`~can_io.reception.BusErrors` when None) and reported."""
    with frozen_gc(), realtime_scheduling(priority) as scheduling:
        return _ecu_loop(ecu, bus, duration_s, start_ns, stop, scheduling, errors or BusErrors())


def _ecu_loop(ecu: EcuNode, bus: can.BusABC, duration_s: float, start_ns: int | None,
              stop: threading.Event | None, scheduling: str, errors: BusErrors) -> JitterReport:
    clock = _Clock(start_ns)
    cycles = max(1, math.floor(duration_s * 1e6 / TS_US + 0.5))
    lateness: list[int] = []
    execution: list[int] = []
    overruns = 0
    for k in range(cycles):
        if stop is not None and stop.is_set():
            break
        deadline_us = k * TS_US
        _receive_until(bus, errors, clock, deadline_us, ecu.tx_ids, ecu.receive, stop)
        begin_ns = time.monotonic_ns()
        lateness.append(begin_ns - clock.start_ns - deadline_us * NS_PER_US)
        frames = ecu.run_cycle(max(deadline_us, (begin_ns - clock.start_ns) // NS_PER_US))
        for frame in frames:
            errors.send(bus, frame.to_message())
        end_ns = time.monotonic_ns()
        execution.append(end_ns - begin_ns)
        if end_ns - clock.start_ns > (deadline_us + TS_US) * NS_PER_US:
            overruns += 1
    return make_report("ecu", TS_US, lateness, execution, overruns, scheduling, errors)


def run_plant_realtime(plant: PlantNode, bus: can.BusABC, duration_s: float, start_ns: int | None = None,
                       stop: threading.Event | None = None, priority: int = DEFAULT_PRIORITY) -> JitterReport:
    """Run the plant node's activations at their times for ``duration_s`` on ``bus``:
    sensor frames sent at their (jittered) transmission times, valve commands applied
    when read. A late activation samples at the time it runs. Bus errors are counted as
    the ECU's are."""
    with frozen_gc(), realtime_scheduling(priority) as scheduling:
        return _plant_loop(plant, bus, duration_s, start_ns, stop, scheduling)


def _plant_loop(plant: PlantNode, bus: can.BusABC, duration_s: float, start_ns: int | None,
                stop: threading.Event | None, scheduling: str) -> JitterReport:
    clock = _Clock(start_ns)
    errors = BusErrors()
    end_us = math.floor(duration_s * 1e6 + 0.5)
    pending: list[tuple[int, int, Frame]] = []  # (t_tx, order, frame)
    order = 0
    lateness: list[int] = []
    execution: list[int] = []
    while not (stop is not None and stop.is_set()):
        due_us = plant.next_activation()
        if pending and pending[0][0] < due_us:
            due_us = pending[0][0]
        if due_us >= end_us:
            break
        _receive_until(bus, errors, clock, due_us, plant.tx_ids, plant.receive, stop)
        while pending and pending[0][0] <= due_us:
            errors.send(bus, heapq.heappop(pending)[2].to_message())
        if plant.next_activation() <= due_us:
            begin_ns = time.monotonic_ns()
            lateness.append(begin_ns - clock.start_ns - due_us * NS_PER_US)
            # a late activation samples when it runs, but never past the run's end
            now_us = min(max(due_us, plant.plant.t_us, (begin_ns - clock.start_ns) // NS_PER_US), end_us - 1)
            for t_tx, frame in plant.activate(now_us):
                heapq.heappush(pending, (t_tx, order, frame))
                order += 1
            execution.append(time.monotonic_ns() - begin_ns)
    return make_report("plant", PLANT_LATE_US, lateness, execution, None, scheduling, errors)


@dataclass(frozen=True)
class RealtimeResult:
    """Both reports of a real-time run in one process."""

    ecu: JitterReport
    plant: JitterReport


def run_hil_realtime(plant: PlantNode, ecu: EcuNode, buses: tuple[can.BusABC, can.BusABC],
                     duration_s: float, priority: int = DEFAULT_PRIORITY,
                     stop: threading.Event | None = None) -> RealtimeResult:
    """Plant (this thread) and ECU (a second thread) on the wall clock, each on its own
    bus handle of the same channel, from a common start time; setting ``stop`` ends
    both at their next activation, with the reports so far."""
    start_ns = time.monotonic_ns() + 50_000_000  # both loops are waiting when time starts
    stop = threading.Event() if stop is None else stop
    reports: dict[str, JitterReport] = {}
    failure: list[BaseException] = []

    def ecu_loop() -> None:
        try:
            reports["ecu"] = run_ecu_realtime(ecu, buses[1], duration_s, start_ns, stop, priority)
        except BaseException as error:  # noqa: BLE001 - re-raised in the calling thread
            failure.append(error)
            stop.set()

    thread = threading.Thread(target=ecu_loop, name="ecu-realtime", daemon=True)
    thread.start()
    try:
        plant_report = run_plant_realtime(plant, buses[0], duration_s, start_ns, stop, priority)
    except BaseException:
        stop.set()
        raise
    finally:
        thread.join()
    if failure:
        raise failure[0]
    return RealtimeResult(ecu=reports["ecu"], plant=plant_report)

