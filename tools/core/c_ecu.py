"""The whole C ECU in the loop: ``firmware_ref/c/ecu/ladder_ecu_shared.c`` (the portable C ECU
node, its cantools codec and the C cycle) built as a host shared library and called through
ctypes, so that a lock-step run's ECU node is the C ECU, frame acceptance, E2E, mailboxes,
latch and frame packing included (docs/c_twin.md "The C ECU").

:class:`CEcuNode` has the interface of ``can_io.nodes.ecu.EcuNode`` that the lock-step runs
(``can_io.nodes.lockstep.EcuAtCycles``) and the reports (``tools.hil.output.ecu_lines``) use.
The library is built once per distinct build (gcc, the strict flags, ``flags``;
``tools.vectors.targets.cached_c_harness``) into the cache folder of the C twin
(``tools.core.c_cycle.default_cache_dir``).
"""
from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path
from typing import Final

from can_io.e2e import E2EStatus
from can_io.mailbox import FD_FLAG
from can_io.nodes.controller import MODE_CODES, OBSERVER_CODES, STATE_CODES
from can_io.nodes.frames import Frame, base_frame
from firmware_ref.design.controller import ControllerConfig
from tools.core.c_cycle import BUILD_FLAGS, default_cache_dir
from tools.vectors.protocol import ImplementationError
from tools.vectors.targets import C_OPS_DIR, cached_c_harness, makefile_flags

SOURCE = C_OPS_DIR / "ecu" / "ladder_ecu_shared.c"
#: the ASan/UBSan build (``SANITIZE`` of firmware_ref/c/Makefile): load it into a Python started
#: with the sanitizer runtimes in LD_PRELOAD
SANITIZED_FLAGS = (*makefile_flags(C_OPS_DIR / "Makefile", "SANITIZE"), "-shared", "-fPIC")
MAX_DATA: Final = 64
TX_FRAMES: Final = 5
#: the 11-bit identifiers of base frames
BASE_IDS: Final = range(1 << 11)
#: ladder_ecu_receive's verdicts (LADDER_ECU_RX_*), as EcuNode.receive returns them
VERDICTS: Final = (E2EStatus.OK, E2EStatus.SKIPPED, E2EStatus.DLC, E2EStatus.CRC, E2EStatus.REPEATED, None)
#: ladder_ecu_counts_t's fields, in order: EcuNode.frame_counts()'s keys
COUNT_KINDS: Final = ("accepted", "error", "remote", "extended", "fd", "unknown_id", "ignored", "dlc", "crc",
                      "counter_repeat", "counter_skip", "frames_lost", "stale")
_STATE_NAMES: Final = {code: name for name, code in STATE_CODES.items()}


class CFrame(ctypes.Structure):
    """ladder_ecu_frame_t: can_id (id | SocketCAN flags), fd, len (bytes), data."""

    _fields_ = [("can_id", ctypes.c_uint32), ("fd", ctypes.c_uint8), ("len", ctypes.c_uint8),
                ("data", ctypes.c_uint8 * MAX_DATA)]


CCounts = type("CCounts", (ctypes.Structure,), {"_fields_": [(kind, ctypes.c_uint32) for kind in COUNT_KINDS]})


def load_library(flags: Sequence[str] = BUILD_FLAGS, cache_dir: Path | None = None) -> ctypes.CDLL:
    """The C ECU's shared library built with ``flags``, built if it is not in ``cache_dir`` yet;
    ImplementationError (exit 3) when gcc is missing or fails or the library does not load."""
    path = cached_c_harness(SOURCE, cache_dir or default_cache_dir(), tuple(flags))
    try:
        library = ctypes.CDLL(str(path))
    except OSError as error:
        raise ImplementationError(f"the C ECU library {path} does not load ({error}); delete it to rebuild") from None
    signatures = {
        "ladder_ecu_size": ((), ctypes.c_size_t),
        "ladder_ecu_init": ((ctypes.c_void_p, ctypes.c_int, ctypes.c_int), ctypes.c_int),
        "ladder_ecu_receive": ((ctypes.c_void_p, ctypes.POINTER(CFrame), ctypes.c_int64), ctypes.c_int),
        "ladder_ecu_cycle": ((ctypes.c_void_p, ctypes.c_int64, ctypes.POINTER(CFrame)), ctypes.c_uint),
        "ladder_ecu_counts": ((ctypes.c_void_p, ctypes.POINTER(CCounts)), None),
        "ladder_ecu_cycles": ((ctypes.c_void_p,), ctypes.c_uint32),
        "ladder_ecu_state": ((ctypes.c_void_p,), ctypes.c_uint8),
        "ladder_ecu_is_own": ((ctypes.c_uint32,), ctypes.c_int),
    }
    for name, (arguments, result) in signatures.items():
        function = getattr(library, name)
        function.argtypes, function.restype = arguments, result
    return library


class CEcuNode:
    """The C ECU node for the law and observer of ``config`` (see the module docstring).

    ``receive(key, data, t_us)``: a frame by its receive key (``can_io.mailbox.receive_key``:
    SocketCAN's can_id layout, bit 32 for CAN FD) at ``t_us`` (us); ``run_cycle(t_us)``: cycle k's
    frames. ``controller`` is the node itself: ``label`` and ``state`` for the reports.
    """

    label = "the C ECU, firmware_ref/c/ecu"

    def __init__(self, config: ControllerConfig = ControllerConfig(), library: ctypes.CDLL | None = None) -> None:
        if config.fixed_k3 is not None:
            raise ValueError("the C ECU runs the fixed-point cycle, which has no fixed_k3 option: its gain is "
                             "scheduled; use the design controller for gain studies")
        self.config = config
        self._library = library or load_library()
        self._ecu = ctypes.create_string_buffer(self._library.ladder_ecu_size())
        if self._library.ladder_ecu_init(self._ecu, MODE_CODES[config.mode], OBSERVER_CODES[config.observer]) != 0:
            raise ValueError(f"the C ECU refuses the law {config.mode!r} or the observer {config.observer!r}")
        self.controller = self
        #: cycles run so far (k of the next cycle), as the C ECU counts them
        self.cycle: int = self._library.ladder_ecu_cycles(self._ecu)
        self.tx_ids = frozenset(frame_id for frame_id in BASE_IDS if self._library.ladder_ecu_is_own(frame_id))
        self._frame = CFrame()
        self._frame_pointer = ctypes.pointer(self._frame)
        self._data_address = ctypes.addressof(self._frame) + CFrame.data.offset
        self._out = (CFrame * TX_FRAMES)()
        self._out_addresses = [ctypes.addressof(frame) + CFrame.data.offset for frame in self._out]

    def receive(self, key: int, data: bytes, t_us: int) -> E2EStatus | None:
        """One received frame; its E2E verdict, None when it is not an input (EcuNode.receive)."""
        if len(data) > MAX_DATA:
            raise ValueError(f"a CAN frame holds at most {MAX_DATA} bytes, not {len(data)}")
        frame = self._frame
        frame.can_id = key & 0xFFFF_FFFF
        frame.fd = 1 if key & FD_FLAG else 0
        frame.len = len(data)
        ctypes.memmove(self._data_address, data, len(data))
        return VERDICTS[self._library.ladder_ecu_receive(self._ecu, self._frame_pointer, t_us)]

    def run_cycle(self, t_us: int) -> list[Frame]:
        """Cycle k at ``t_us`` (us): latch, step, and the frames to send, in priority order."""
        sent = self._library.ladder_ecu_cycle(self._ecu, t_us, self._out)
        self.cycle = self._library.ladder_ecu_cycles(self._ecu)
        return [base_frame(frame.can_id, ctypes.string_at(address, frame.len))
                for frame, address in zip(self._out[:sent], self._out_addresses)]

    @property
    def state(self) -> str:
        """The state machine's state after the last cycle (a key of STATE_CODES)."""
        return _STATE_NAMES[self._library.ladder_ecu_state(self._ecu)]

    def frame_counts(self) -> dict[str, int]:
        """Received frames by kind, the keys and order of EcuNode.frame_counts()."""
        counts = CCounts()
        self._library.ladder_ecu_counts(self._ecu, ctypes.byref(counts))
        return {kind: getattr(counts, kind) for kind in COUNT_KINDS}
