"""The `ladder` command and its tools (docs/architecture.md).

Importing the package, before any layer, sets the BLAS thread counts
(:data:`BLAS_THREADS`) unless the environment gives them (the matrices are small
everywhere, so BLAS threads only cost time) and selects the build of each compiled group
(``tools.native``: the mypyc-compiled modules when they match their sources, else the
sources), and defers python-can's import of asammdf to the first MF4 file (``can_io.mf4``). Every entry point imports this package first (``ladder``, ``python -m
tools.X``, and tests/conftest.py for the tests); the Makefile's commands go through them.
"""
import os

#: environment variable -> value, set unless already set
BLAS_THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

for _name, _value in BLAS_THREADS.items():
    os.environ.setdefault(_name, _value)

# python-can imports asammdf (and pandas, ~1.3 s) for its MF4 classes when imported: on first use instead.
from tools.defer_asammdf import defer_asammdf  # noqa: E402

defer_asammdf()

# Then the build of each compiled group (tools/native): before any layer is imported.
from tools.native.groups import select_builds  # noqa: E402

select_builds()
