"""`ladder` start-up: only the verb that runs is imported, and scipy only where a verb needs it."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from can_io.codec import load_codec
from tools import cli
from tools.bench import BENCHMARKS
from tools.trace.synth import synthetic_frames, write_candump

REPO = Path(__file__).resolve().parents[2]

#: runs `ladder ARGV...` in this process, then prints the imported modules, one a line
PROBE = """
import sys
from tools import cli
try:
    cli.main(sys.argv[1:])
except SystemExit:
    pass
print("\\n".join(sorted(sys.modules)), file=sys.stderr)
"""


def imported_by(*argv: str) -> set[str]:
    """The modules a fresh interpreter has imported after running `ladder ARGV...`."""
    environment = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, cwd=REPO,
                            env=environment, timeout=120, check=True)
    return set(result.stderr.split())


def test_the_command_help_imports_no_verb_and_no_layer() -> None:
    modules = imported_by("--help")
    verb_modules = {module for module, _ in cli.VERBS.values()}
    assert not modules & verb_modules
    assert not {"numpy", "can", "can_io", "firmware_ref", "plant_emulator"} & modules


def test_a_verb_imports_its_own_module_alone() -> None:
    modules = imported_by("vectors", "--help")
    assert "tools.vectors.cli" in modules
    assert not modules & ({module for module, _ in cli.VERBS.values()} - {"tools.vectors.cli"})


def test_a_small_trace_report_does_not_import_scipy(tmp_path: Path) -> None:
    trace = write_candump(tmp_path / "small.log", list(synthetic_frames(load_codec(), 200, seed=3)))
    modules = imported_by("trace", "report", str(trace), "--quiet")
    assert "tools.trace.report" in modules  # the report ran
    assert not any(module == "scipy" or module.startswith("scipy.") for module in modules)


@pytest.mark.parametrize("argv", [["nonsense"], ["trace", "--bogus"]])
def test_usage_errors_still_exit_2(argv: list[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        cli.main(argv)
    assert stopped.value.code == 2


@pytest.mark.parametrize("name", sorted(BENCHMARKS))
def test_a_benchmark_help_imports_no_plotting_no_bus_and_no_scientific_stack(name: str) -> None:
    """`ladder bench NAME --help` loads the benchmark's options, not what it measures (numpy at most)."""
    modules = imported_by("bench", name, "--help")
    assert BENCHMARKS[name][0] in modules
    heavy = {"matplotlib", "scipy", "can", "cantools", "pyarrow", "tools.core.nodes", "tools.trace.analyse"}
    assert not modules & heavy
