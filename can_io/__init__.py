"""CAN integration: DBC, raw codec, E2E, mailboxes, buses and the HIL nodes (docs/can.md).

The modules of ``native.GROUP`` (the lock-step hot path) also exist compiled by mypyc
from the same sources (``python -m tools.build_native``, run by ``make``); on import
the package picks the compiled build when it matches the sources, else the sources
(``LADDER_INTERPRETED=1`` forces them). Same values, either way.
"""
from can_io import native as _native

_native.GROUP.select()
