"""How fast the C ECU node (tools/core/c_ecu.py) runs in lock-step against the Python ECU node
(docs/c_twin.md "The C ECU"): ``python -m tools.core.c_ecu_speed [REPEATS]``.

Two figures, each the median of REPEATS runs (default 5) of the paper scenario in memory:

- the whole lock-step run (``tools.core.nodes.run_hil``: plant, bus model and ECU), s;
- the ECU alone: the frames and cycles one run fed its ECU node, replayed into a fresh Python
  and a fresh C ECU node, us per 10 ms cycle (its frames received, latch, step, five frames out).
"""
from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable

from can_io.codec import load_codec
from can_io.nodes.ecu import EcuNode
from tools.core import nodes
from tools.core.c_ecu import CEcuNode, load_library
from tools.core.scenario import Scenario, controller_config

#: one ECU call of a run: (receive key, payload, t_us), or (None, b"", t_us) for a cycle
Call = tuple[int | None, bytes, int]


class _Recorder(EcuNode):
    """A Python ECU node that keeps every call the lock-step made."""

    calls: list[Call]

    def receive(self, key: int, data: bytes, t_us: int):  # type: ignore[no-untyped-def]
        self.calls.append((key, data, t_us))
        return super().receive(key, data, t_us)

    def run_cycle(self, t_us: int):  # type: ignore[no-untyped-def]
        self.calls.append((None, b"", t_us))
        return super().run_cycle(t_us)


def _replay(node: EcuNode | CEcuNode, calls: list[Call]) -> float:
    """Seconds ``node`` takes for ``calls``."""
    receive, run_cycle = node.receive, node.run_cycle
    start = time.perf_counter()
    for key, data, t_us in calls:
        if key is None:
            run_cycle(t_us)
        else:
            receive(key, data, t_us)
    return time.perf_counter() - start


def _whole_run(make: Callable[[Scenario], EcuNode | CEcuNode], scenario: Scenario) -> float:
    def make_ecu_node(scenario: Scenario, codec: object = None, keep_history: bool = False) -> EcuNode | CEcuNode:
        return make(scenario)

    original = nodes.make_ecu_node
    nodes.make_ecu_node = make_ecu_node  # type: ignore[assignment]
    try:
        start = time.perf_counter()
        nodes.run_hil(scenario)
        return time.perf_counter() - start
    finally:
        nodes.make_ecu_node = original


def main(repeats: int = 5) -> None:
    scenario, codec = Scenario(), load_codec()
    library = load_library()  # built before the clock runs
    recorder = _Recorder(codec, nodes.make_controller(scenario, codec))
    recorder.calls = []
    _whole_run(lambda _: recorder, scenario)
    calls, cycles = recorder.calls, recorder.cycle
    makers: dict[str, Callable[[Scenario], EcuNode | CEcuNode]] = {
        "Python ECU node": lambda s: EcuNode(codec, nodes.make_controller(s, codec)),
        "C ECU node": lambda s: CEcuNode(controller_config(s), library),
    }
    print(f"paper scenario, {cycles} cycles, {len(calls) - cycles} frames to the ECU; medians of {repeats} runs")
    for name, make in makers.items():
        whole = statistics.median(_whole_run(make, scenario) for _ in range(repeats))
        alone = statistics.median(_replay(make(scenario), calls) for _ in range(repeats))
        print(f"  {name}: whole lock-step run {whole:.3f} s, the ECU alone {alone / cycles * 1e6:.1f} us a cycle")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
