"""The C twin's cycle in the loop: ``ladder_shared.c`` built as a host shared library and
called through ctypes, so that a lock-step run's ECU node runs the C cycle instead of the
Python one (``ladder hil --controller c``; docs/c_twin.md "The C cycle in the loop").

The library is built once per distinct build (gcc, the strict flags, -O2 -shared -fPIC;
``tools.vectors.targets.cached_c_harness``) into the user cache folder
(``platformdirs.user_cache_dir("ladder-ecu")/c-cycle``). The C structs ``ladder_inputs_t``
and ``ladder_outputs_t`` are mirrored from the Q-format table (``qformats.INPUTS`` and
``OUTPUTS``: each word in the smallest C integer type that holds it, in table order, as
ladder_cycle.h declares them); the state stays opaque, allocated at the size the library
reports. A cycle moves its inputs and outputs with one ``struct`` pack and unpack each
(:func:`packing`: the layout from the ctypes field offsets) and calls ``ladder_step`` with the
buffers' addresses. The C twin runs the committed tables (firmware_ref/generated/ladder_tables.h).
"""
from __future__ import annotations

import ctypes
import functools
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import cast

from firmware_ref.fixed import qformats
from firmware_ref.fixed.state import Inputs, Outputs
from tools.cache import cache_folder
from tools.vectors.protocol import ImplementationError
from tools.vectors.targets import C_OPS_DIR, cached_c_harness

SOURCE = C_OPS_DIR / "ladder_shared.c"
BUILD_FLAGS = ("-O2", "-shared", "-fPIC")
CACHE_FOLDER = "c-cycle"


def c_type(entry: qformats.QFormat) -> type[ctypes._SimpleCData]:
    """The C integer type of a Q-format word: the smallest of 8, 16, 32, 64 bits that holds
    it, signed as the word."""
    bits = next(size for size in (8, 16, 32, 64) if entry.word_length <= size)
    return getattr(ctypes, f"c_{'' if entry.signed else 'u'}int{bits}")


def _struct(name: str, entries: Sequence[qformats.QFormat]) -> type[ctypes.Structure]:
    return type(name, (ctypes.Structure,), {"_fields_": [(entry.name, c_type(entry)) for entry in entries]})


#: ladder_inputs_t and ladder_outputs_t (ladder_cycle.h), field for field
CInputs = _struct("CInputs", qformats.INPUTS)
COutputs = _struct("COutputs", qformats.OUTPUTS)

#: struct codes (standard sizes) of the C integer types by (bytes, signed)
_CODES = {(1, True): "b", (1, False): "B", (2, True): "h", (2, False): "H", (4, True): "i", (4, False): "I",
          (8, True): "q", (8, False): "Q"}


def packing(structure: type[ctypes.Structure]) -> struct.Struct:
    """The ``struct`` layout of ``structure``'s bytes (the ctypes field offsets, pad bytes
    between and after them), so that one ``pack_into`` / ``unpack_from`` moves every field;
    RuntimeError if the two layouts disagree."""
    layout, end = "=", 0
    for field in structure._fields_:  # (name, integer type): the structs of _struct
        name, field_type = field[0], cast("type[ctypes._SimpleCData[int]]", field[1])
        offset, size = getattr(structure, name).offset, ctypes.sizeof(field_type)
        layout += "x" * (offset - end) + _CODES[size, field_type(-1).value < 0]
        end = offset + size
    packed = struct.Struct(layout + "x" * (ctypes.sizeof(structure) - end))
    if packed.size != ctypes.sizeof(structure):
        raise RuntimeError(f"{structure.__name__}: struct layout {packed.format!r} is {packed.size} bytes, "
                           f"the ctypes structure {ctypes.sizeof(structure)}")
    return packed


_PACK_INPUTS, _UNPACK_OUTPUTS = packing(CInputs).pack_into, packing(COutputs).unpack_from
#: Outputs from a tuple in field order, without the NamedTuple's Python __new__
_new_tuple = tuple.__new__


def default_cache_dir() -> Path:
    return cache_folder(CACHE_FOLDER)


def load_library(cache_dir: Path | None = None) -> ctypes.CDLL:
    """The C twin's shared library, built if this build is not in ``cache_dir`` yet, loaded once
    per process and cache folder (finding the build preprocesses the sources with gcc, which costs
    more than a run); ImplementationError (exit 3) when gcc is missing or fails."""
    return _load_library(Path(cache_dir or default_cache_dir()))


@functools.cache
def _load_library(cache_dir: Path) -> ctypes.CDLL:
    path = cached_c_harness(SOURCE, cache_dir, BUILD_FLAGS)
    try:
        library = ctypes.CDLL(str(path))
    except OSError as error:
        raise ImplementationError(f"{path}: cannot be loaded ({error}); remove it to build it again") from None
    library.ladder_state_size.restype = ctypes.c_size_t
    library.ladder_initial_state.argtypes = (ctypes.c_void_p, ctypes.c_int, ctypes.c_int)
    library.ladder_initial_state.restype = ctypes.c_int
    # state, ladder_inputs_t *, ladder_outputs_t *: passed as addresses (CTwinCycle keeps the buffers)
    library.ladder_step.argtypes = (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
    library.ladder_step.restype = None
    return library


class CTwinCycle:
    """One C twin state and its cycle: ``cycle(inputs) -> outputs``, the contract of
    ``firmware_ref.fixed.cycle.step`` with the state kept in C."""

    label = "the C twin, firmware_ref/c/ladder_shared.c"

    def __init__(self, law: int, observer: int, library: ctypes.CDLL | None = None) -> None:
        if Inputs._fields != tuple(name for name, _ in CInputs._fields_) or \
                Outputs._fields != tuple(name for name, _ in COutputs._fields_):
            raise RuntimeError("firmware_ref.fixed.state's Inputs/Outputs and qformats.INPUTS/OUTPUTS differ: "
                               "update them together")
        self._library = library or load_library()
        self._state = ctypes.create_string_buffer(self._library.ladder_state_size())
        if self._library.ladder_initial_state(self._state, law, observer) != 0:
            raise ValueError(f"the C twin refuses law {law} or observer {observer}")
        self._inputs, self._outputs = CInputs(), COutputs()
        # the buffers live as long as self: their addresses, prebound, save ctypes' argument conversion
        self._step = self._library.ladder_step
        self._addresses = (ctypes.addressof(self._state), ctypes.addressof(self._inputs),
                           ctypes.addressof(self._outputs))

    def __call__(self, inputs: Inputs) -> Outputs:
        try:
            _PACK_INPUTS(self._inputs, 0, *inputs)
        except struct.error:  # a word outside its C type (a tampered input): ctypes truncates it, as C converts
            for name, value in zip(Inputs._fields, inputs):
                setattr(self._inputs, name, value)
        self._step(*self._addresses)
        return _new_tuple(Outputs, _UNPACK_OUTPUTS(self._outputs))  # the fields checked in __init__
