"""Bit-exact test vectors for the fixed-point cycle (docs/vectors.md).

Generic over the implementation: a :class:`CycleSpec` (columns with word length,
fraction length and range) plus an in-process object (``reset(params)``,
``step(inputs) -> outputs``) or an executable harness speaking the line protocol.

- ``spec``: columns, the cycle spec, a case, provenance, the hex rows, the format's errors;
- ``manifest``: a case's ``manifest.json``, written and read back with typed access;
- ``format``: case folders (manifest, hex data files), atomic write, validated read;
- ``protocol``: running an implementation, in process or as an :class:`Executable`;
- ``engine``: :func:`generate` and :func:`verify` (first divergence per case);
- ``controller``: the controller's target (columns, implementation, cases);
- ``targets``: the registry of cycles (``TARGETS``) and the ``--implementation`` choices;
- ``harness``: the Python reference harness; ``harness_example.c``: the C one;
- ``iir``: a small example cycle (a fixed-point low-pass) the generic tests run on;
- ``cli``: ``ladder vectors generate|verify``.
"""
from tools.vectors.engine import CaseResult, Divergence, Report, generate, verify
from tools.vectors.format import VectorCase, read_case, write_case
from tools.vectors.protocol import Executable, Implementation, ImplementationError
from tools.vectors.spec import Case, Column, CycleSpec, Provenance, VectorFormatError

__all__ = [
    "Case", "CaseResult", "Column", "CycleSpec", "Divergence", "Executable", "Implementation",
    "ImplementationError", "Provenance", "Report", "VectorCase", "VectorFormatError",
    "generate", "read_case", "verify", "write_case",
]
