"""The move line of every plant report (docs/hil.md "The move line"): the run's peak |v| and
its sway after the reference stops, each as a share of the same scenario run uncontrolled
without a bus, with the definitions of tools/core/metrics.py and the ratios of
``tools.run.experiments.MoveFigures``.

The uncontrolled run (law off, ``tools.core.loop.simulate``, as ``lever_move`` runs it)
costs about 0.1 s of a 1-1.3 s `ladder hil`, so its figures are kept: per process, and as
JSON in the user cache folder (``platformdirs.user_cache_dir("ladder-ecu")/move-figures``)
keyed by the SHA-256 of the scenario, its parameter file and the code that runs it
(:data:`CACHE_SOURCES`, numpy's and scipy's versions): a change to any of them runs it
again. A cache file that cannot be read or written is ignored (the run is then made).
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import re
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from can_io.files import OutputError, write_file
from tools.cache import cache_folder
from tools.core import metrics
from tools.core.scenario import TS_US, Scenario, end_us, with_changes
from tools.errors import UserError

#: the fields of a scenario that only a bus run uses; the uncontrolled run without a bus
#: takes their defaults, so that runs differing only in them share one uncontrolled run
BUS_FIELDS = ("controller", "timing", "jitter_us", "faults", "injected", "error_frames_per_s", "ecu_output_delay_us",
              "bit_timing")
CACHE_FOLDER = "move-figures"
#: the layout of a cache file (part of the key: another layout is a miss)
CACHE_FORMAT = 1
ROOT = Path(__file__).resolve().parents[2]
#: what an uncontrolled run depends on besides its scenario: these folders' .py and .toml files
CACHE_SOURCES = ("plant_emulator", "firmware_ref", "tools/core", "tools/tables")


@dataclass(frozen=True)
class UncontrolledMove:
    """A scenario run uncontrolled without a bus: its peak (m), the time its reference stops
    (s) and its residual after that (m); ``no_stop``: why the reference does not stop (then
    stop_s and residual_m are None)."""

    peak_m: float
    stop_s: float | None
    residual_m: float | None
    no_stop: str = ""


def uncontrolled_move(scenario: Scenario, cache_dir: Path | None = None) -> UncontrolledMove:
    """The uncontrolled run of ``scenario`` (its bus fields ignored), from the cache in
    ``cache_dir`` (default :func:`default_cache_dir`) when it was run before."""
    defaults = {field.name: getattr(Scenario(), field.name) for field in fields(Scenario) if field.name in BUS_FIELDS}
    return _uncontrolled_move(with_changes(scenario, mode="off", **defaults), cache_dir or default_cache_dir())


def default_cache_dir() -> Path:
    return cache_folder(CACHE_FOLDER)


@functools.lru_cache(maxsize=8)
def _uncontrolled_move(uncontrolled: Scenario, cache_dir: Path) -> UncontrolledMove:
    try:
        cache = cache_dir / f"{cache_key(uncontrolled)}.json"
    except OSError:  # a source or parameter file that cannot be read: no cache
        return run_uncontrolled(uncontrolled)
    with contextlib.suppress(OSError, ValueError, TypeError):
        kept = UncontrolledMove(**json.loads(cache.read_bytes()))
        if _well_formed(kept):
            return kept
    move = run_uncontrolled(uncontrolled)
    with contextlib.suppress(OSError, OutputError):
        write_file(cache, json.dumps(asdict(move)))
    return move


def _well_formed(move: UncontrolledMove) -> bool:
    """A kept :class:`UncontrolledMove` with the types it was written with (a file edited by
    hand is run again, not printed)."""
    def number(value: object) -> bool:
        return isinstance(value, float)

    return number(move.peak_m) and isinstance(move.no_stop, str) and (
        (move.stop_s is None and move.residual_m is None) or (number(move.stop_s) and number(move.residual_m)))


def run_uncontrolled(uncontrolled: Scenario) -> UncontrolledMove:
    """:class:`UncontrolledMove` of a run of ``uncontrolled`` (law off) without a bus."""
    from tools.core.loop import simulate  # the no-bus loop: only for a plant's report (`ladder ecu` prints none)

    run = simulate(uncontrolled)
    try:
        stop_s = metrics.reference_stop_time(run)
    except UserError as why:
        return UncontrolledMove(metrics.peak(run), None, None, str(why))
    return UncontrolledMove(metrics.peak(run), stop_s, metrics.residual(run))


def cache_key(uncontrolled: Scenario) -> str:
    """Hex SHA-256 of what the uncontrolled run's figures depend on: the scenario, its
    parameter file, the sources of :data:`CACHE_SOURCES`, numpy's and scipy's versions."""
    import numpy
    import scipy  # the plant's modal model and the observer's design use it

    lever = uncontrolled.lever
    if not isinstance(lever, str):  # a profile object: by its content, not its address
        lever = f"{lever.name!r} {lever.points!r} {lever.duration_us!r} {lever.start_angle_deg!r}"
    scenario = with_changes(uncontrolled, lever=lever)
    digest = hashlib.sha256(f"{CACHE_FORMAT} {scenario!r} {numpy.__version__} {scipy.__version__}".encode())
    if uncontrolled.params_path is not None:
        digest.update(Path(uncontrolled.params_path).read_bytes())
    for folder in CACHE_SOURCES:
        for source in sorted((ROOT / folder).rglob("*")):
            if source.suffix in (".py", ".toml"):
                digest.update(f"{source.relative_to(ROOT)}\n".encode())
                digest.update(source.read_bytes())
    return digest.hexdigest()


def move_line(trajectory: Any, scenario: Scenario) -> str:
    """``  plant: move: ...``: the run's peak |v| and its sway after the reference stops, each
    as a share of the same scenario's uncontrolled run without a bus (``MoveFigures.peak_ratio``
    and ``residual_ratio`` of tools/run/experiments.py on the bus run's truth, metrics of
    tools/core/metrics.py). The reference stops when it does in the uncontrolled run: the
    trajectory generator follows the lever alone, so every run of the lever profile stops
    it at the same cycle. When there is no such stop, the line says why in place of the sway
    figure (:data:`MOVE_LINE` parses the full line)."""
    uncontrolled = uncontrolled_move(over_the_span_of(trajectory, scenario))
    peak = metrics.peak_of(trajectory.v)
    line = f"  plant: move: peak |v| {_share(peak, uncontrolled.peak_m)}"
    if uncontrolled.stop_s is None or uncontrolled.residual_m is None:
        return f"{line}, no sway figure after the reference stops: {uncontrolled.no_stop}"
    residual = metrics.residual_of(trajectory.t_us * 1e-6, trajectory.v, uncontrolled.stop_s)
    return f"{line}, sway after the reference stops {_share(residual, uncontrolled.residual_m)}"


def over_the_span_of(trajectory: Any, scenario: Scenario) -> Scenario:
    """``scenario`` cut to the time ``trajectory`` covers (its records every 10 ms): a run
    stopped early (SIGINT, SIGTERM) is compared with the uncontrolled run of the same span,
    which then costs no more than the time it ran."""
    covered_us = int(trajectory.t_us[-1]) + TS_US
    return scenario if covered_us >= end_us(scenario) else with_changes(scenario, duration_s=covered_us / 1e6)


def _share(sway_m: float, uncontrolled_m: float) -> str:
    """``P % of uncontrolled (A m of B m)``; without uncontrolled sway, no percentage and why."""
    if uncontrolled_m == 0.0:
        return f"{sway_m:.3f} m, no share of uncontrolled (the uncontrolled run does not sway)"
    return f"{100.0 * sway_m / uncontrolled_m:.1f} % of uncontrolled ({sway_m:.3f} m of {uncontrolled_m:.3f} m)"


_NUMBER = r"(\d+\.\d+)"
#: the full move line of a report; groups: peak %, peak m, uncontrolled peak m, sway %, sway m, uncontrolled sway m
MOVE_LINE = re.compile(
    rf"  plant: move: peak \|v\| {_NUMBER} % of uncontrolled \({_NUMBER} m of {_NUMBER} m\), "
    rf"sway after the reference stops {_NUMBER} % of uncontrolled \({_NUMBER} m of {_NUMBER} m\)$", re.MULTILINE)


@dataclass(frozen=True)
class MoveReport:
    """The figures of a report's move line, as printed: shares in %, sway in m."""

    peak_percent: float
    peak_m: float
    uncontrolled_peak_m: float
    sway_percent: float
    sway_m: float
    uncontrolled_sway_m: float


def parse_move_line(report: str) -> MoveReport | None:
    """The move figures of a report's text (its first full move line), or None without one."""
    found = MOVE_LINE.search(report)
    return None if found is None else MoveReport(*(float(group) for group in found.groups()))
