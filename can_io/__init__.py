"""CAN integration: DBC, raw codec, E2E, mailboxes, buses and the HIL nodes (docs/can.md).

The lock-step hot path (``tools.native.groups.CAN_IO``) may also run compiled by mypyc
from the same sources: the ``tools`` layer builds and selects that (``tools/native``);
this package knows nothing of it. Same values, either way.
"""
