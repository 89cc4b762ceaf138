"""The controller's vector target: the fixed-point cycle (firmware_ref.fixed.cycle).

Columns come from the Q-format table (firmware_ref/fixed/qformats.py):

- parameters (given at RESET): ``law`` (0 off, 1 feedforward, 2 full) and ``observer``
  (0 mimo, 1 paper);
- inputs: the raw bus integers and freshness flags of ``qformats.INPUTS``, declared
  over their whole word (values beyond the plausible range are fault test cases);
- outputs: ``qformats.OUTPUTS`` (valve, status, fault bits, saturation counts,
  reference, estimates), then the internal state after the cycle in ``qformats.STATES``
  order. Left out: ``law`` and ``observer`` (the parameters) and the states that equal
  an output of the same name. The 512-entry trajectory ring (RING_SIZE) is checked through
  ``history_newest`` (the entry written this cycle): every entry is compared the cycle
  it is written.

The package, one module a job:

- ``target``: the columns (``SPEC``) and the in-process implementation (``ControllerCycle``);
- ``script``: scripted input changes and fault episodes laid over a recording;
- ``cases``: the case list (docs/c_twin.md), recorded from closed-loop runs of the
  plant emulator; ``cases(seed)``: same seed, same bytes.
"""
from tools.vectors.controller.cases import cases
from tools.vectors.controller.script import BLOCK_CYCLES, LEAD_CYCLES
from tools.vectors.controller.target import HISTORY_NEWEST, SPEC, VERSION, ControllerCycle

__all__ = ["BLOCK_CYCLES", "HISTORY_NEWEST", "LEAD_CYCLES", "SPEC", "VERSION", "ControllerCycle", "cases"]
