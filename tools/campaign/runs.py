"""A campaign and its runs: what identifies a run, its key and its seed.

A run is a flat mapping of named scalar inputs (the same names for every run of a campaign).
Its key is the sha256 of their canonical JSON (keys sorted, floats by ``repr``), so the key, and
the seed derived from it, depend only on what the run is: not on its place in the campaign, the
engine, the worker count or the order in which runs finish. Results are stored by key, so a
resumed campaign recognises every run that finished.
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass

#: an input value of a run
Scalar = str | int | float | bool
#: seeds are taken from the key's first 15 hex digits (60 bits: within the seed range of numpy and the CLI)
SEED_HEX_DIGITS = 15


def canonical_json(inputs: Mapping[str, Scalar]) -> str:
    """The inputs as canonical JSON: keys sorted, no spaces, floats by ``repr`` (round-trip
    exact); ValueError for a value that is not a finite scalar."""
    for name, value in inputs.items():
        if not isinstance(value, (str, int, float, bool)):
            raise ValueError(f"run input {name!r} = {value!r} is not a str, int, float or bool")
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"run input {name!r} = {value!r} is not finite")
    return json.dumps(dict(inputs), sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_key(inputs: Mapping[str, Scalar]) -> str:
    """The run's key: hex sha256 of :func:`canonical_json` of its inputs."""
    return hashlib.sha256(canonical_json(inputs).encode()).hexdigest()


def seed_of(key: str) -> int:
    """The run's seed (sensor noise, frame jitter, random faults), derived from its key."""
    return int(key[:SEED_HEX_DIGITS], 16)


@dataclass(frozen=True)
class Run:
    """One run of a campaign: ``index`` (its place in the expansion, for sorting the results
    only), ``inputs`` (name -> scalar), ``key`` (:func:`run_key` of the inputs) and ``seed``
    (:func:`seed_of` the key)."""

    index: int
    inputs: Mapping[str, Scalar]
    key: str
    seed: int

    @classmethod
    def of(cls, index: int, inputs: Mapping[str, Scalar]) -> Run:
        """The run at ``index`` with ``inputs``, its key and seed derived."""
        key = run_key(inputs)
        return cls(index, dict(inputs), key, seed_of(key))


@dataclass(frozen=True)
class Campaign:
    """A campaign: its ``name`` (the spec's), ``source_sha256`` (of the spec file's bytes) and its
    ``runs`` in the expansion's order (every run with the same input names)."""

    name: str
    source_sha256: str
    runs: tuple[Run, ...]
