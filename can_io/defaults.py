"""The bus layer's defaults and choices that command lines show, with no imports.

Building a parser (``ladder hil|ecu|plant --help``) reads them from here, so it loads
neither python-can nor numpy; the modules that use them import them from here too.
"""
from __future__ import annotations

from typing import Final, Literal

#: stuff bits in the lock-step bus model's frame lengths (can_io.nodes.frames.BitTiming)
Stuffing = Literal["exact", "worst", "none"]
STUFFING_CHOICES: tuple[Stuffing, ...] = ("exact", "worst", "none")
#: the ECU's latch to the hand-over of its frames to the bus, within its cycle (us; derived)
DEFAULT_ECU_OUTPUT_DELAY_US: Final = 500
#: SCHED_FIFO priority of the real-time loops (can_io.nodes.realtime; 0: the default scheduler)
DEFAULT_PRIORITY: Final = 10
#: how long a lock-step node waits for its partner process (s; can_io.nodes.sync)
DEFAULT_CONNECT_TIMEOUT_S: Final = 30.0
#: trace file suffix -> format (can_io.nodes.trace.WRITERS: python-can's writers)
TRACE_FORMATS: Final = {".log": "candump", ".asc": "Vector ASC", ".blf": "Vector BLF", ".mf4": "ASAM MDF 4"}
