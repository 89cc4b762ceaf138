"""The mypyc builds of can_io and plant_emulator (tools/native/groups.py; the mechanism:
tests/tools/native/test_native_build.py).

LADDER_INTERPRETED=1 imports every group from its sources, and a lock-step HIL run
with the fixed-point controller, in memory and over a python-can virtual bus, and the
closed loop without a bus (tools.core.loop.simulate_fixed) give the same trajectory
and bus figures to the bit in the imported build (compiled after `make`) and in an
interpreted subprocess.

Run as a script, this file prints the builds and the run's digests as JSON.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import tools.native.select as generic
from can_io.bus import open_bus
from tools.core.loop import simulate_fixed
from tools.core.nodes import HilResult, run_hil
from tools.core.scenario import Scenario
from tools.native.groups import GROUPS as DECLARED

REPO = Path(__file__).resolve().parents[3]
SCENARIO = Scenario(controller="fixed", duration_s=2.0)
GROUPS = tuple(DECLARED.values())


def run_python(arguments: list[str], interpreted: bool) -> subprocess.CompletedProcess:
    environment = {**os.environ, generic.ENVIRONMENT_SWITCH: "1" if interpreted else "0"}
    return subprocess.run([sys.executable, *arguments], cwd=REPO, env=environment, capture_output=True, text=True,
                          timeout=600)


def test_the_switch_imports_every_group_from_its_sources() -> None:
    modules = [f"{group.package}.{module}" for group in GROUPS for module in group.modules]
    result = run_python(["-c", "import importlib, json, tools\n"
                               "from tools.native.select import describe_builds\n"
                               f"files = [importlib.import_module(name).__file__ for name in {modules!r}]\n"
                               "print(json.dumps([describe_builds(), files]))"],
                        interpreted=True)
    assert result.returncode == 0, result.stderr
    description, files = json.loads(result.stdout)
    assert description == "firmware_ref.fixed interpreted (LADDER_INTERPRETED is set), " \
                          "plant_emulator interpreted (LADDER_INTERPRETED is set), " \
                          "can_io interpreted (LADDER_INTERPRETED is set)"
    assert files == [str(group.source_path(module)) for group in GROUPS for module in group.modules]


def hash_arrays(hasher: hashlib._Hash, record: object, names: tuple[str, ...]) -> None:
    """Feed ``hasher`` each named array of ``record``: name, dtype, shape and bytes."""
    for name in names:
        array = getattr(record, name)
        hasher.update(f"{name} {array.dtype.str} {array.shape}".encode())
        hasher.update(array.tobytes())


def digest(result: HilResult) -> str:
    """SHA-256 of the trajectory's arrays (dtype and bytes) and the bus figures."""
    hasher = hashlib.sha256()
    hash_arrays(hasher, result.trajectory, ("t_us", "phi", "dphi", "v", "command", "lever", "deadman"))
    stats = result.bus
    hasher.update(repr((stats.frames, stats.busy_us, stats.end_us, sorted(stats.count_by_id.items()),
                        sorted(stats.max_latency_us.items()))).encode())
    return hasher.hexdigest()


def loop_digest() -> str:
    """SHA-256 of the in-memory closed loop's arrays (plant + fixed-point cycle, no bus)."""
    hasher = hashlib.sha256()
    hash_arrays(hasher, simulate_fixed(SCENARIO), ("phi", "dphi", "v_modes", "angle", "gyro", "strain_deflection",
                                                   "v0_hat", "u", "valve"))
    return hasher.hexdigest()


def run_digests() -> dict[str, object]:
    """Which builds ran, the run's length, its digest in memory and over a virtual bus pair,
    and the digest of the closed loop without a bus."""
    figures: dict[str, object] = {"builds": generic.describe_builds(), "loop": loop_digest()}
    in_memory = run_hil(SCENARIO)
    figures["cycles"] = len(in_memory.trajectory)
    figures["memory"] = digest(in_memory)
    channel = f"native-build-{os.getpid()}"
    buses = open_bus("virtual", channel), open_bus("virtual", channel)
    try:
        figures["virtual"] = digest(run_hil(SCENARIO, buses))
    finally:
        for bus in buses:
            bus.shutdown()
    return figures


def test_compiled_and_interpreted_builds_run_the_same_hil_trajectory_to_the_bit() -> None:
    if all(group.implementation == "interpreted" for group in GROUPS):
        pytest.skip("nothing compiled here to compare: run `make` or `python -m tools.native.build`")
    imported = run_digests()
    result = run_python([__file__], interpreted=True)
    assert result.returncode == 0, result.stderr
    interpreted = json.loads(result.stdout)
    assert "compiled" in imported.pop("builds") and "compiled" not in interpreted.pop("builds")
    assert imported["cycles"] == 200 and imported["memory"] == imported["virtual"]
    assert interpreted == imported


if __name__ == "__main__":  # tools.native.select imported first: the builds are selected (tools/__init__.py)
    print(json.dumps(run_digests()))
