"""Speed of the C ECU node (tools/core/c_ecu.py, firmware_ref/c/ecu) against the Python ECU node
in lock-step, in one run (docs/c_twin.md "The C ECU"): ``ladder bench ecu [--repeats N]``.

Two figures per node, each the median of N runs of the paper scenario in memory:

- the whole lock-step run (``tools.core.nodes.run_hil`` with ``--controller fixed`` and
  ``c-ecu``: plant, bus model and ECU), s;
- the ECU alone: the frames and cycles one run fed its ECU node, replayed into a fresh Python
  and a fresh C ECU node, us per 10 ms cycle (its frames received, latch, step, five frames out).
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from tools.bench import add_repeats, median_of

#: one ECU call of a run: (receive key, payload, t_us), or (None, b"", t_us) for a cycle
Call = tuple[int | None, bytes, int]


class _Recorded:
    """An ECU node on the scheduler (``can_io.nodes.lockstep.CycledEcu``) that keeps every call
    the lock-step makes of it in ``calls``, as it passes them on."""

    def __init__(self, ecu: Any) -> None:
        self.ecu = ecu
        self.calls: list[Call] = []

    @property
    def cycle(self) -> int:
        return int(self.ecu.cycle)

    def receive(self, key: int, data: bytes, t_us: int) -> object:
        self.calls.append((key, data, t_us))
        return self.ecu.receive(key, data, t_us)

    def run_cycle(self, t_us: int) -> Any:
        self.calls.append((None, b"", t_us))
        return self.ecu.run_cycle(t_us)


def _replay(node: Any, calls: list[Call]) -> None:
    receive, run_cycle = node.receive, node.run_cycle
    for key, data, t_us in calls:
        if key is None:
            run_cycle(t_us)
        else:
            receive(key, data, t_us)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 5)


def run(args: argparse.Namespace) -> int:
    from can_io.codec import load_codec  # the nodes and the C build load when the benchmark runs
    from can_io.nodes.ecu import EcuNode
    from can_io.nodes.lockstep import EcuAtCycles, run_lockstep
    from tools.core.c_ecu import CEcuNode, load_library
    from tools.core.nodes import make_controller, make_plant_node, run_hil
    from tools.core.scenario import Scenario, controller_config, end_us, with_changes

    scenario, codec = Scenario(), load_codec()
    library = load_library()  # built before the clock runs
    recorder = _Recorded(EcuNode(codec, make_controller(scenario, codec)))
    run_lockstep([make_plant_node(scenario, codec), EcuAtCycles(recorder)], end_us(scenario))
    calls, cycles = recorder.calls, recorder.cycle
    makers: dict[str, tuple[str, Callable[[], Any]]] = {
        "Python ECU node": ("fixed", lambda: EcuNode(codec, make_controller(scenario, codec))),
        "C ECU node": ("c-ecu", lambda: CEcuNode(controller_config(scenario), library, codec)),
    }
    print(f"paper scenario, {cycles} cycles, {len(calls) - cycles} frames to the ECU; medians of {args.repeats} runs")
    for name, (controller, make) in makers.items():
        whole = median_of(args.repeats, lambda: run_hil(with_changes(scenario, controller=controller)))
        alone = median_of(args.repeats, lambda: _replay(make(), calls))
        print(f"  {name}: whole lock-step run {whole:.3f} s, the ECU alone {alone / cycles * 1e6:.1f} us a cycle")
    return 0
