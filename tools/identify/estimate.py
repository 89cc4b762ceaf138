"""An estimate with its standard error."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Estimate:
    """A value, its standard error (same unit) and the 95 % confidence half-width (1.96 sigma)."""

    value: float
    std: float

    @property
    def ci95(self) -> float:
        return 1.96 * self.std

    def determined(self, relative: float = 0.1) -> bool:
        """Whether the 95 % half-width is within ``relative`` of the value (a parameter file keeps
        the prior's value for one that is not)."""
        return self.ci95 <= relative * abs(self.value)
