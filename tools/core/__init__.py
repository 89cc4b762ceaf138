"""The one closed-loop core under the verbs (docs/architecture.md, "Closed loop without a bus").

- :mod:`tools.core.scenario`: the one ``Scenario`` (plant, lever, disturbances, controller
  choice and its tables), its checks, and the plant and tables it stands for;
- :mod:`tools.core.scenario_file`: the scenario file (TOML) that gives a ``Scenario``;
- :mod:`tools.core.loop`: the closed loop without a bus over a controller adapter, with
  the design controller (``simulate``, gated by the firmware's mode logic with
  ``state_machine=True``) and the fixed-point cycle (``simulate_fixed``);
- :mod:`tools.core.fixed_vs_float`: the gap between the two and its bound, over seeds
  and the workspace grid (``python -m tools.core.fixed_vs_float``);
- :mod:`tools.core.metrics`: every acceptance figure, once (``ladder run``, the trace
  report and the tests use the same functions).

The names the command line needs before any run (option choices) are here, so that
building the parser does not import the controller and the plant.
"""
from typing import Literal

#: the controller's tables by name: generated from the scenario's parameter file, or the committed
#: ones (a Scenario's ``tables`` may also be a parameter file's Path: generated from that file)
Tables = Literal["params", "committed"]
TABLES: tuple[Tables, ...] = ("params", "committed")
#: the controller of a run: the fixed-point firmware cycle (in Python, or its C twin built as a
#: shared library: tools/core/c_cycle.py), the whole C ECU node (firmware_ref/c/ecu: frame
#: acceptance, E2E, mailboxes, codec and cycle in C; tools/core/c_ecu.py) or the floating-point
#: design controller
ControllerKind = Literal["fixed", "c", "c-ecu", "design"]
CONTROLLER_KINDS: tuple[ControllerKind, ...] = ("fixed", "c", "c-ecu", "design")
#: the controllers of the loop without a bus (tools.core.loop.SIMULATORS): the C ECU node needs a bus
LOOP_CONTROLLERS: tuple[ControllerKind, ...] = ("design", "fixed", "c")
#: the longest run a scenario or a command line may ask for (s): a day of soak test
MAX_DURATION_S = 24 * 3600.0
