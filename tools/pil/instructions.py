"""Instructions per control cycle of the Cortex-M4 build, counted under QEMU (docs/pil.md).

The counting build (``m4/cycle_counter.c``, ``--wrap=ladder_step``) runs a vector case's
inputs under ``qemu-system-arm -icount shift=N``: each guest instruction advances the
virtual clock by exactly 2^N ns, SysTick counts that clock, so ticks are proportional to
instructions. The guest's report line (``# m4_ticks ...``) gives, besides each cycle's
ticks, the ticks of a calibration loop of known instruction count and of an empty
measured region; this module turns them into instructions.
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, fields
from pathlib import Path

from tools.pil.build import ToolchainError, qemu_command
from tools.vectors.spec import Case, CycleSpec, format_row

#: 2^10 ns per instruction: SysTick at the board's 25 MHz ticks 25.6 times per instruction
ICOUNT_SHIFT = 10
REPORT_MARK = "# m4_ticks "
_FIELD = re.compile(r"(\w+)=(\d+)")


@dataclass(frozen=True)
class TickReport:
    """The counting build's report: SysTick ticks of the calibration loop (of
    ``calibration_instructions``), of the empty region, and of the ``cycles`` calls of
    ladder_step (total, min, max; ``max_cycle``: the index of the first longest call)."""

    calibration_instructions: int
    calibration_ticks: int
    overhead_ticks: int
    cycles: int
    total_ticks: int
    min_ticks: int
    max_ticks: int
    max_cycle: int

    @classmethod
    def parse(cls, output: str) -> TickReport:
        """The report in a run's stdout; ValueError when it is missing or incomplete."""
        line = next((line for line in output.splitlines() if line.startswith(REPORT_MARK)), None)
        if line is None:
            raise ValueError(f"no '{REPORT_MARK.strip()}' line in the counting build's output")
        values = {name: int(value) for name, value in _FIELD.findall(line)}
        missing = [field.name for field in fields(cls) if field.name not in values]
        if missing:
            raise ValueError(f"the '{REPORT_MARK.strip()}' line lacks {', '.join(missing)}: {line!r}")
        if values["calibration_ticks"] <= values["calibration_instructions"]:
            raise ValueError(f"SysTick ticked {values['calibration_ticks']} times in "
                             f"{values['calibration_instructions']} instructions: under one tick per "
                             "instruction the count is not exact (raise -icount shift)")  # fmt: skip
        return cls(**{field.name: values[field.name] for field in fields(cls)})

    @property
    def ticks_per_instruction(self) -> float:
        return self.calibration_ticks / self.calibration_instructions

    def instructions(self, ticks: float) -> float:
        """Instructions of a measured region of ``ticks`` (the two SysTick reads excluded)."""
        return (ticks - self.overhead_ticks) / self.ticks_per_instruction

    @property
    def mean_instructions(self) -> float:
        return self.instructions(self.total_ticks / self.cycles)

    @property
    def max_instructions(self) -> float:
        return self.instructions(self.max_ticks)

    @property
    def min_instructions(self) -> float:
        return self.instructions(self.min_ticks)


def protocol_input(spec: CycleSpec, case: Case) -> str:
    """The harness protocol's lines for one case: RESET, its input rows, END."""
    params = "".join(f" {column.name}={case.params[column.name]}" for column in spec.parameters)
    rows = "".join(format_row(spec.inputs, row) + "\n" for row in case.inputs)
    return f"RESET {case.name}{params}\n{rows}END\n"


def count_instructions(counting_elf: Path, spec: CycleSpec, case: Case, icount_shift: int = ICOUNT_SHIFT,
                       timeout_s: float = 300.0) -> TickReport:
    """Run ``case``'s inputs through the counting build under QEMU; its report.
    :class:`ToolchainError` when QEMU or the harness fails."""
    command = qemu_command(counting_elf, icount_shift=icount_shift)
    try:
        done = subprocess.run(command, input=protocol_input(spec, case), capture_output=True, text=True,
                              timeout=timeout_s, check=False)  # fmt: skip
    except subprocess.TimeoutExpired:
        raise ToolchainError(f"QEMU did not finish case '{case.name}' within {timeout_s:g} s") from None
    if done.returncode != 0:
        raise ToolchainError(f"the counting build failed on case '{case.name}' (exit status "
                             f"{done.returncode}): {(done.stderr or done.stdout).strip()[-500:]}")  # fmt: skip
    try:
        report = TickReport.parse(done.stdout)
    except ValueError as error:
        raise ToolchainError(f"case '{case.name}': {error}") from None
    if report.cycles != len(case.inputs):
        raise ToolchainError(f"case '{case.name}': {report.cycles} calls of ladder_step counted, "
                             f"{len(case.inputs)} cycles sent")  # fmt: skip
    return report
