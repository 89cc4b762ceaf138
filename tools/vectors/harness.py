"""The Python reference harness: serves an in-process implementation over the harness
line protocol (docs/vectors.md), answering exactly as a firmware harness must.

    python -m tools.vectors.harness iir_lowpass

It tests the protocol itself (``verify --implementation "python -m tools.vectors.harness
iir_lowpass"`` must agree with ``--implementation python``) and is the model for a
harness in another language.
"""
from __future__ import annotations

import re
import sys
from collections.abc import Iterable
from typing import TextIO

from tools.vectors.protocol import (
    DONE, END, ERROR, READY, RESET, Implementation, checked_outputs,
)
from tools.vectors.spec import CycleSpec, RowError, format_row, parse_row, range_error
from tools.vectors.targets import TARGETS

_PARAMETER = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)=(-?[0-9]+)")


class _ProtocolError(ValueError):
    """A request line the harness cannot answer."""


def serve(implementation: Implementation, spec: CycleSpec, requests: Iterable[str],
          answers: TextIO) -> int:
    """Answers every request line (flushing each answer) until the input ends; returns
    the exit status: 0, or 2 after an ERROR answer (the harness then stops)."""
    active = False  # between READY and DONE
    for line_no, raw in enumerate(requests, start=1):
        try:
            answer = _answer(implementation, spec, raw.rstrip("\n").rstrip("\r"), active)
        except Exception as error:  # a bad request, or the implementation's own failure
            kind = "" if isinstance(error, (_ProtocolError, RowError)) else (
                f"{type(error).__name__}: ")
            answers.write(f"{ERROR} line {line_no}: {kind}{error}\n")
            answers.flush()
            return 2
        active = answer == READY or (active and answer != DONE)
        answers.write(answer + "\n")
        answers.flush()
    return 0


def _answer(implementation: Implementation, spec: CycleSpec, line: str, active: bool) -> str:
    if line == RESET or line.startswith(RESET + " "):
        implementation.reset(_parameters(spec, line))
        return READY
    if not active:
        raise _ProtocolError(f"{line!r} before {RESET}")
    if line == END:
        return DONE
    outputs = implementation.step(_inputs(spec, line))
    try:
        return format_row(spec.outputs, checked_outputs(spec, outputs))
    except ValueError as error:
        raise _ProtocolError(f"the implementation answered {error}") from None


def _parameters(spec: CycleSpec, line: str) -> dict[str, int]:
    """The parameters of ``RESET <case> name=value ...``, every declared one once."""
    words = line.split()
    if len(words) < 2:
        raise _ProtocolError(f"{RESET} without a case name")
    params: dict[str, int] = {}
    for word in words[2:]:
        match = _PARAMETER.fullmatch(word)
        if match is None or match[1] in params:
            raise _ProtocolError(f"parameter {word!r} is not name=decimal or is repeated")
        params[match[1]] = int(match[2])
    declared = [column.name for column in spec.parameters]
    if sorted(params) != sorted(declared):
        raise _ProtocolError(f"parameters {sorted(params)}, expected {sorted(declared)}")
    problem = range_error(spec.parameters, [params[name] for name in declared])
    if problem:
        raise _ProtocolError(f"parameter {problem}")
    return params


def _inputs(spec: CycleSpec, line: str) -> tuple[int, ...]:
    values = parse_row(spec.inputs, line)
    problem = range_error(spec.inputs, values)
    if problem:
        raise problem
    return values


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.vectors.harness TARGET``: serve TARGET's Python reference."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0] not in TARGETS:
        print(f"usage: python -m tools.vectors.harness {{{','.join(TARGETS)}}}",
              file=sys.stderr)
        return 2
    target = TARGETS[args[0]]
    return serve(target.python(), target.spec, sys.stdin, sys.stdout)


if __name__ == "__main__":
    sys.exit(main())
