"""End-to-end protection in the AUTOSAR E2E Profile 1 style: CRC-8, alive counter, DLC.

Every frame of ``dbc/ladder.dbc`` carries

- a CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, no reflection, final
  XOR 0xFF; check value 0x4B for ``b"123456789"``) in one byte, computed over the
  message's 16-bit Data ID (low byte, then high byte) followed by all other payload
  bytes in order;
- a 4-bit alive counter, +1 modulo 16 per transmission (AUTOSAR P01 skips 0xF; we
  do not).

cantools ships only Profile 2 and 5 helpers (``cantools.autosar``: CRC-8H2F with an
8-bit Data ID list, CRC-16), so the Profile 1 CRC is written here, once. This module
is the reference; :mod:`can_io.codec` compiles the same computation per message.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Final

CRC8_POLYNOMIAL: Final = 0x1D
CRC8_INITIAL: Final = 0xFF
CRC8_FINAL_XOR: Final = 0xFF
COUNTER_MODULUS: Final = 16


def _crc8_table(polynomial: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        register = byte
        for _ in range(8):
            register = (register << 1) ^ (polynomial if register & 0x80 else 0)
            register &= 0xFF
        table.append(register)
    return tuple(table)


CRC8_TABLE: Final = _crc8_table(CRC8_POLYNOMIAL)


def crc8_update(register: int, data: bytes) -> int:
    """Feed ``data`` into a CRC-8 SAE J1850 register (no initial value, no final XOR)."""
    for byte in data:
        register = CRC8_TABLE[register ^ byte]
    return register


def crc8_sae_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850 of ``data`` (init 0xFF, final XOR 0xFF)."""
    return crc8_update(CRC8_INITIAL, data) ^ CRC8_FINAL_XOR


class E2EStatus(enum.Flag):
    """Outcome of the checks on one received frame; ``OK`` (no flag) means in order.

    ``SKIPPED`` frames are accepted (their data is valid and newer; frames were lost);
    ``DLC``, ``CRC`` and ``REPEATED`` frames are rejected.
    """

    OK = 0
    DLC = enum.auto()
    CRC = enum.auto()
    REPEATED = enum.auto()
    SKIPPED = enum.auto()

    @property
    def accepted(self) -> bool:
        """True when the frame's values may be used."""
        return not self & (E2EStatus.DLC | E2EStatus.CRC | E2EStatus.REPEATED)


_IN_SEQUENCE: Final = (E2EStatus.OK, 1)  # module constants: an Enum member look-up costs ~0.1 us a frame
_REPEATED: Final = E2EStatus.REPEATED
_SKIPPED: Final = E2EStatus.SKIPPED


@dataclass(frozen=True)
class E2EConfig:
    """E2E layout of one message: 16-bit Data ID, frame length (DLC, bytes), CRC byte index."""

    data_id: int
    length: int
    crc_byte: int

    def __post_init__(self) -> None:
        if not 0 <= self.data_id <= 0xFFFF:
            raise ValueError(f"E2E Data ID {self.data_id} is outside 0..65535")
        if not 0 <= self.crc_byte < self.length:
            raise ValueError(f"CRC byte {self.crc_byte} is outside a {self.length}-byte frame")

    @property
    def start_register(self) -> int:
        """CRC register after the Data ID (low byte, high byte), before the payload."""
        return crc8_update(CRC8_INITIAL, self.data_id.to_bytes(2, "little"))

    @property
    def protected_bytes(self) -> tuple[int, ...]:
        """Indices of the payload bytes the CRC covers, in order (all but the CRC byte)."""
        return tuple(index for index in range(self.length) if index != self.crc_byte)

    def crc(self, data: bytes) -> int:
        """CRC of a ``length``-byte payload (the CRC byte's own content is ignored)."""
        return crc8_update(self.start_register, bytes([data[i] for i in self.protected_bytes])) ^ CRC8_FINAL_XOR

    def check(self, data: bytes) -> E2EStatus:
        """Stateless checks of a received payload: ``DLC`` (wrong length), ``CRC`` or ``OK``."""
        if len(data) != self.length:
            return E2EStatus.DLC
        return E2EStatus.OK if self.crc(data) == data[self.crc_byte] else E2EStatus.CRC


def check_counter(previous: int | None, received: int) -> tuple[E2EStatus, int]:
    """Sequence check of an alive counter against the last accepted one.

    Returns the status (``OK``, ``REPEATED`` or ``SKIPPED``) and the jump modulo 16
    (0 for a repeat, 1 in sequence, n > 1 when n - 1 frames were lost). The first
    frame (``previous`` None) is accepted with jump 1.
    """
    if previous is None:
        return _IN_SEQUENCE
    jump = (received - previous) % COUNTER_MODULUS
    if jump == 1:
        return _IN_SEQUENCE
    return (_REPEATED if jump == 0 else _SKIPPED), jump
