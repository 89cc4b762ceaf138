"""The control cycle period, defined once for every layer: the ECU runs its cycle every
:data:`TS_US` microseconds (docs/architecture.md); :data:`TS_S` is the same in seconds.

Import-light on purpose (no numpy): the CAN nodes, the vector tools and the design
model all read it from here.
"""
from typing import Final

#: control cycle, us
TS_US: Final = 10_000
#: control cycle, s (exactly the float 0.01)
TS_S: Final = TS_US / 1_000_000
