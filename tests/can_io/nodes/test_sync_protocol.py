"""The two-process lock-step protocol as the DBC declares it: simulation-only messages
(node HILSIM) at ids no diagnostic protocol reserves, laid out in the DBC exactly as
can_io.nodes.sync packs them, known to every tool and never ECU data."""
from __future__ import annotations

from pathlib import Path

import cantools
import pytest

from can_io.codec import SIMULATION_NODE, load_codec
from can_io.dbc import resolve_dbc_path
from can_io.mailbox import Mailboxes
from can_io.nodes.sync import PROTOCOL_MESSAGES, REPLY_ID, SYNC_ID, Reply, Sync, check_protocol_ids, reply_frame, sync_frame
from can_io.errors import LockstepError

DATABASE = cantools.database.load_file(resolve_dbc_path())
#: identifiers reserved by OBD-II / ISO 15765-4 (functional 0x7DF, physical 0x7E0-0x7EF) and
#: restricted by CANopen CiA 301 (NMT, SYNC/EMCY, TIME, SDO, LSS, heartbeat ...)
RESERVED = {0x7DF, *range(0x7E0, 0x7F0), 0x000, *range(0x001, 0x080), *range(0x101, 0x181),
            *range(0x581, 0x600), *range(0x601, 0x680), *range(0x6E0, 0x700), *range(0x701, 0x800)}


def test_protocol_ids_are_declared_for_the_simulation_node_and_reserved_by_nobody() -> None:
    for name, frame_id in PROTOCOL_MESSAGES.items():
        message = DATABASE.get_message_by_name(name)
        assert message.frame_id == frame_id and not message.is_extended_frame
        assert message.senders == [SIMULATION_NODE] and message.receivers == {SIMULATION_NODE}
        assert frame_id not in RESERVED
        assert frame_id > max(m.frame_id for m in DATABASE.messages if m.senders != [SIMULATION_NODE])


@pytest.mark.parametrize("kind, t_us, count", [(Sync.START, 0, 0), (Sync.TIME, 123_456_789, 0),
                                               (Sync.CYCLE, 2**48 - 1, 255), (Sync.END, 10_000, 7)])
def test_sync_frames_follow_the_dbc_layout(kind: Sync, t_us: int, count: int) -> None:
    frame = sync_frame(kind, t_us, count)
    message = DATABASE.get_message_by_frame_id(frame.frame_id)
    assert message.name == "HilSync"
    assert message.decode(frame.data, decode_choices=False) == {
        "HilSync_Kind": int(kind), "HilSync_Count": count, "HilSync_TimeUs": t_us}
    assert message.encode({"HilSync_Kind": int(kind), "HilSync_Count": count, "HilSync_TimeUs": t_us}) == frame.data


@pytest.mark.parametrize("kind, k, sent, complete", [(Reply.HELLO, 0, 0, True), (Reply.DONE, 2**32 + 5, 5, False),
                                                     (Reply.DONE, 123_456, 255, True)])
def test_reply_frames_follow_the_dbc_layout(kind: Reply, k: int, sent: int, complete: bool) -> None:
    frame = reply_frame(kind, k, sent, complete)
    message = DATABASE.get_message_by_frame_id(frame.frame_id)
    assert message.name == "HilReply" and len(frame.data) == message.length
    assert message.decode(frame.data, decode_choices=False) == {
        "HilReply_Kind": int(kind), "HilReply_Sent": sent, "HilReply_Complete": int(complete),
        "HilReply_Cycle": k & 0xFFFFFFFF}


def test_protocol_frames_are_known_but_never_data() -> None:
    codec = load_codec()
    assert codec.simulation == PROTOCOL_MESSAGES and SYNC_ID not in codec.by_id and REPLY_ID not in codec.by_id
    assert {SYNC_ID, REPLY_ID} <= codec.known_ids
    inputs = Mailboxes.for_node(codec, "ECU")
    for frame in (sync_frame(Sync.TIME, 5), reply_frame(Reply.DONE, 3, 2)):
        assert inputs.receive(frame.frame_id, frame.data, 0) is None
    assert (inputs.ignored, inputs.unknown_id) == (2, 0)


def test_a_dbc_without_the_protocol_is_refused_with_a_clear_error(tmp_path: Path) -> None:
    text = resolve_dbc_path().read_text()
    moved = tmp_path / "moved.dbc"
    moved.write_text(text.replace("BO_ 1729 HilReply", "BO_ 1730 HilReply").replace(" 1729 ", " 1730 "))
    with pytest.raises(LockstepError, match=r"HilReply as 0x6C1; the DBC declares it at 0x6C2"):
        check_protocol_ids(load_codec(moved))
    check_protocol_ids(load_codec())
