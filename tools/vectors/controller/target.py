"""The controller's columns (``SPEC``, from the Q-format table) and the Python
fixed-point cycle as an in-process vector implementation (``ControllerCycle``)."""
from __future__ import annotations

import operator
from collections.abc import Callable, Mapping

from firmware_ref.fixed import cycle
from firmware_ref.fixed.cycle import State
from firmware_ref.fixed.qformats import COEFFICIENTS, INPUTS, OUTPUTS, STATES, QFormat
from firmware_ref.period import TS_US
from tools.vectors.spec import Column, CycleSpec

VERSION = "1"
#: the state column that stands for the trajectory ring (``history[head]``)
HISTORY_NEWEST = "history_newest"


def _column(entry: QFormat, name: str | None = None) -> Column:
    """``entry`` as a column over its whole word; its declared range goes into the text."""
    return Column(name or entry.name, entry.word_length, entry.fraction_length, entry.signed,
                  description=f"{entry.description} ({entry.group}, {entry.unit}, "
                              f"declared range {entry.minimum}..{entry.maximum})")


_OUTPUT_NAMES = {entry.name for entry in OUTPUTS}
_STATE_ENTRIES = tuple(entry for entry in STATES
                       if entry.name not in _OUTPUT_NAMES and entry.name not in ("law", "observer"))


def _state_columns(entry: QFormat) -> tuple[Column, ...]:
    """A state's columns: ``history_newest`` for the ring, ``<name>_<k>`` for word k of another array."""
    if entry.name == "history":
        return (_column(entry, HISTORY_NEWEST),)
    if entry.count > 1:
        return tuple(_column(entry, f"{entry.name}_{index}") for index in range(entry.count))
    return (_column(entry),)


_STATE_COLUMNS = tuple(column for entry in _STATE_ENTRIES for column in _state_columns(entry))

SPEC = CycleSpec(
    parameters=(
        Column("law", 2, signed=False, minimum=0, maximum=2,
               description="control law: 0 off, 1 feedforward, 2 full (cycle.LAW_*)"),
        Column("observer", 1, signed=False, description="observer variant: 0 mimo, 1 paper"),
    ),
    inputs=tuple(_column(entry) for entry in INPUTS),
    outputs=(*(_column(entry) for entry in OUTPUTS), *_STATE_COLUMNS),
    ts_us=TS_US,
    rounding=("firmware_ref/fixed/cycle.py, only the operators of firmware_ref/fixed/ops.py "
              "(C: firmware_ref/c/fxp_ops.h): right shifts floor; rounding adds half an LSB "
              "then shifts (ties toward +inf, never ties-to-even); every requantization "
              "saturates to its word and counts one saturation; divisions truncate toward "
              "zero; coefficients are the integer tables of "
              "firmware_ref/generated/fixed_schedule.py, interpolated with interp on "
              "power-of-two breakpoints"),
)


def _state_reader() -> Callable[[State], tuple[int, ...]]:
    """state -> the values of the state columns, in their order."""
    coef_index = {f"sched_{entry.name}": index for index, entry in enumerate(COEFFICIENTS)}

    def getters(entry: QFormat) -> tuple[Callable[[State], int], ...]:
        name = entry.name
        if name in coef_index:
            index = coef_index[name]
            return (lambda state: state.coef[index],)
        if name == "history":
            return (lambda state: state.history[state.head],)
        if entry.count > 1:
            return tuple(lambda state, words=operator.attrgetter(name), k=k: words(state)[k] for k in range(entry.count))
        return (operator.attrgetter(name),)

    readers = tuple(get for entry in _STATE_ENTRIES for get in getters(entry))
    return lambda state: tuple(get(state) for get in readers)


class ControllerCycle:
    """The Python fixed-point cycle as a vector implementation (``reset``, ``step``)."""

    _read_state = staticmethod(_state_reader())

    def __init__(self) -> None:
        self._state = cycle.initial_state()

    def reset(self, params: Mapping[str, int]) -> None:
        """Power-up state for the case's ``law`` and ``observer``."""
        self._state = cycle.initial_state(params["law"], params["observer"])

    def step(self, inputs: tuple[int, ...]) -> tuple[int, ...]:
        """One cycle on the raw inputs (qformats.INPUTS order): the outputs, then the
        state columns."""
        self._state, outputs = cycle.step(self._state, cycle.make_inputs(*inputs))
        return (*outputs, *self._read_state(self._state))
