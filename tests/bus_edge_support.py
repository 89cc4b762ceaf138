"""The bus-edge frame generator (docs/can.md, "Frame acceptance"), shared by the bus-edge tests of
the Python ECU node (tests/can_io/nodes/test_bus_edge.py) and of the C ECU node
(tests/tools/core/test_c_ecu_in_the_loop.py): frames of every kind that is not data, handed to
an ECU node's CAN controller at given times, at random (hypothesis) and in bursts."""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from typing import Protocol

from hypothesis import strategies as st

from can_io.codec import load_codec
from can_io.contract import INPUT_NAMES
from can_io.e2e import E2EStatus
from can_io.mailbox import REJECTED_KINDS, receive_key
from can_io.nodes.frames import Frame
from can_io.nodes.lockstep import EcuAtCycles, ScriptedFrames, run_lockstep
from tools.core.nodes import make_plant_node
from tools.core.scenario import Scenario, end_us


class ReceivingNode(Protocol):
    """What the injector needs of an ECU node (EcuNode, tools.core.c_ecu.CEcuNode)."""

    cycle: int

    def receive(self, key: int, data: bytes, t_us: int) -> E2EStatus | None: ...

    def run_cycle(self, t_us: int) -> list[Frame]: ...


CODEC = load_codec()
SCENARIO = Scenario(lever="raise_full", duration_s=1.5)
INJECT_FROM_US, INJECT_TO_US = 400_000, 1_400_000
#: kinds a frame that is not data is counted as (ECU frame_counts keys), and the E2E rejections
REJECTED = (*REJECTED_KINDS, "dlc", "crc", "counter_repeat")
#: 11-bit ids the DBC does not declare (neither a message nor the lock-step protocol's HILSIM frames)
UNKNOWN_IDS = tuple(sorted(set(range(0x500, 0x700)) - CODEC.known_ids))
INPUTS = INPUT_NAMES


class ControllerInjector:
    """A node that hands frames to the ECU's CAN controller at given times, by receive key.

    ``script``: (t_us, kind, input message, also) with ``also`` an extra lower-ranked flag
    (error frames may also be 29-bit, remote ones FD, ...), which must not change the kind.
    Each frame is built from the last frame of the message seen on the bus: the next alive
    counter and a valid CRC, so a frame taken as data would change the latch."""

    def __init__(self, ecu: ReceivingNode, script: Sequence[tuple[int, str, str, bool]]) -> None:
        self.ecu = ecu
        self.script = sorted(script)
        self.position = 0
        self.last: dict[int, bytes] = {}
        self.injected: Counter[str] = Counter()

    def next_activation(self) -> int:
        return self.script[self.position][0] if self.position < len(self.script) else 1 << 62

    def activate(self, t_us: int) -> list[tuple[int, Frame]]:
        while self.position < len(self.script) and self.script[self.position][0] <= t_us:
            _, kind, name, also = self.script[self.position]
            self.ecu.receive(*self.frame(kind, name, also, t_us), t_us)
            self.injected[kind] += 1
            self.position += 1
        return []

    def receive(self, key: int, data: bytes, t_us: int) -> None:
        self.last[key] = data

    def frame(self, kind: str, name: str, also: bool, t_us: int) -> tuple[int, bytes]:
        message = CODEC[name]
        last = self.last[message.frame_id]
        _, counter, values = message.decode(last)
        assert counter is not None
        fresh = message.encode(values, (counter + 1) % 16)
        frame_id = message.frame_id
        if kind == "error":
            return receive_key(frame_id, error=True, extended=also, remote=also, fd=also), fresh
        if kind == "remote":
            return receive_key(frame_id, remote=True, extended=also, fd=also), b""
        if kind == "extended":
            return receive_key(frame_id, extended=True, fd=also), fresh
        if kind == "fd":
            return receive_key(frame_id, fd=True), fresh
        if kind == "unknown_id":
            return UNKNOWN_IDS[t_us % len(UNKNOWN_IDS)], fresh
        if kind == "ignored":
            return CODEC["ValveCommand"].frame_id, bytes(8)
        if kind == "dlc":
            return frame_id, fresh + b"\0" if also else fresh[:-1]
        if kind == "crc":
            return frame_id, bytes((fresh[0] ^ 0xA5,)) + fresh[1:]
        assert kind == "counter_repeat"
        return frame_id, last


def run_against(ecu: ReceivingNode, script: Sequence[tuple[int, str, str, bool]] = (),
                bus_frames: Sequence[tuple[int, Frame]] = (),
                on_delivery: Callable[[int, Frame], None] | None = None) -> tuple[object, ControllerInjector]:
    """SCENARIO in lock-step with ``ecu``, ``script`` handed to its CAN controller and ``bus_frames``
    on the modelled bus; the plant node and the injector."""
    plant = make_plant_node(SCENARIO, CODEC)
    injector = ControllerInjector(ecu, script)
    nodes = [plant, EcuAtCycles(ecu), injector]  # type: ignore[arg-type]
    if bus_frames:
        nodes.append(ScriptedFrames(bus_frames))
    run_lockstep(nodes, end_us(SCENARIO), on_delivery=on_delivery)
    return plant, injector


frames_of_every_kind = st.lists(
    st.tuples(st.integers(INJECT_FROM_US, INJECT_TO_US), st.sampled_from(REJECTED), st.sampled_from(INPUTS),
              st.booleans()), min_size=1, max_size=60)
