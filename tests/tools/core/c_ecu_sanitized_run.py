"""A lock-step run whose ECU node is the C ECU built under ASan/UBSan, in a process of its own
(the sanitizer runtimes must be preloaded into Python: test_c_ecu_in_the_loop.py starts it).

  python c_ecu_sanitized_run.py TRACE.log SCENARIO_JSON

writes the run's candump trace and prints the ECU's report lines."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from can_io.nodes.plant import FrameFault
from can_io.nodes.trace import TraceWriter
from tools.core import nodes
from tools.core.c_ecu import SANITIZED_FLAGS, CEcuNode, load_library
from tools.core.scenario import Scenario, controller_config
from tools.hil.output import ecu_lines


def main(trace_path: Path, scenario_json: str) -> None:
    fields = json.loads(scenario_json)
    fields["faults"] = tuple(FrameFault(*fault) for fault in fields.get("faults", ()))
    library = load_library(SANITIZED_FLAGS)
    made: list[CEcuNode] = []

    def make_c_ecu(scenario: Scenario, codec: object = None, keep_history: bool = False) -> CEcuNode:
        made.append(CEcuNode(controller_config(scenario), library))
        return made[-1]

    nodes.make_ecu_node = make_c_ecu  # type: ignore[assignment]
    with TraceWriter(trace_path) as writer:
        nodes.run_hil(Scenario(**fields), on_delivery=lambda t_us, frame: writer.record(t_us * 1e-6, frame))
    print("\n".join(ecu_lines(made[0])))  # type: ignore[arg-type]


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2])
