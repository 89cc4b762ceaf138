"""Length on the wire of classic CAN frames for the trace statistics: CRC-15, bit
stuffing, frame lengths.

The computation lives once, in :mod:`can_io.nodes.frames` (the lock-step bus model
uses it too); this module gives it the names and numpy forms the trace code uses. That
module imports python-can (its bus boundary, 0.1-0.2 s): it is imported on the first call
here, so that a trace tool that counts no bits (``ladder trace decode``) never imports it.
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = ["crc15", "exact_bits", "frame_bits", "unstuffed_bits", "worst_case_bits"]


def crc15(bits: Iterable[int], register: int = 0) -> int:
    """CAN CRC-15 of a sequence of bits (:func:`can_io.nodes.frames.crc15_bits`)."""
    from can_io.nodes import frames

    return frames.crc15_bits(bits, register)


def exact_bits(frame_id: np.ndarray, extended: np.ndarray, remote: np.ndarray, dlc: np.ndarray,
               data: np.ndarray) -> np.ndarray:
    """Exact length on the wire of classic frames, int64 bits (:func:`can_io.nodes.frames.exact_frame_bits`)."""
    from can_io.nodes import frames

    return frames.exact_frame_bits(frame_id, extended, remote, dlc, data)


def unstuffed_bits(extended: np.ndarray | bool, data_bytes: np.ndarray | int) -> np.ndarray | int:
    """Frame length in bits without stuff bits (:func:`can_io.nodes.frames.unstuffed_bits`)."""
    from can_io.nodes import frames

    return frames.unstuffed_bits(extended, data_bytes)


def worst_case_bits(extended: np.ndarray | bool, data_bytes: np.ndarray | int) -> np.ndarray | int:
    """Frame length in bits with the most stuff bits (:func:`can_io.nodes.frames.worst_case_bits`)."""
    from can_io.nodes import frames

    return frames.worst_case_bits(extended, data_bytes)


def frame_bits(frame_id: int, extended: bool, remote: bool, dlc: int, data: bytes) -> np.ndarray:
    """The unstuffed bits SOF .. end of CRC of one frame (uint8 0/1), for checks and examples."""
    from can_io.nodes import frames

    return np.array(frames.frame_bits(frame_id, extended, remote, dlc, bytes(data)), np.uint8)
