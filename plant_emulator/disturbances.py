"""The disturbances a plant can be given (``Plant.apply_disturbance``): a tip force, a
load step, a telescoping move. Times in microseconds of plant time, forces in N,
lengths in m, payloads in kg."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class TipForce:
    """A force at the tip (N, positive towards increasing phi_A) from ``start_us`` on.

    ``shape`` "rectangle" holds ``peak_n`` for ``duration_us``; "one_minus_cosine" is a
    gust 0.5 peak (1 - cos(2 pi (t - start)/duration)).
    """

    start_us: int
    duration_us: int
    peak_n: float
    shape: Literal["rectangle", "one_minus_cosine"] = "rectangle"

    def force_n(self, t_us: float) -> float:
        """The force (N) at plant time ``t_us`` (us); 0 outside [start, start + duration)."""
        elapsed = t_us - self.start_us
        if not 0 <= elapsed < self.duration_us:
            return 0.0
        if self.shape == "rectangle":
            return self.peak_n
        return 0.5 * self.peak_n * (1.0 - math.cos(2.0 * math.pi * elapsed / self.duration_us))


@dataclass(frozen=True)
class LoadStep:
    """The payload in the cage becomes ``payload_kg`` at ``at_us`` (people stepping in/out)."""

    at_us: int
    payload_kg: float


@dataclass(frozen=True)
class Telescope:
    """From ``start_us`` the ladder extends or retracts to ``target_length_m`` at ``rate_m_s``."""

    start_us: int
    target_length_m: float
    rate_m_s: float = 0.5


Disturbance = TipForce | LoadStep | Telescope
