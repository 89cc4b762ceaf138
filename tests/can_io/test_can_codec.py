"""The raw codec against cantools (scaling=False), bit for bit, plus its errors."""
from __future__ import annotations

from pathlib import Path

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_io.codec import Codec, MessageCodec, load_codec
from can_io.dbc import DEFAULT_DBC
from can_io.e2e import E2EStatus
from can_io.errors import DbcError, EncodeError

CODEC = load_codec()
DATABASE = cantools.database.load_file(DEFAULT_DBC)
MESSAGES = [message.name for message in CODEC]


def raw_values(message: MessageCodec) -> st.SearchStrategy[tuple[int, ...]]:
    return st.tuples(*(st.integers(low, high) for low, high in message.raw_ranges.values()))


def cantools_signals(message: MessageCodec, values: tuple[int, ...], counter: int, crc: int) -> dict[str, int]:
    signals = message.as_dict(values)
    signals[message.counter_name] = counter
    signals[message.crc_name] = crc
    return signals


def assert_same_as_cantools(database: cantools.database.can.Database, message: MessageCodec,
                            values: tuple[int, ...], counter: int) -> None:
    data = message.encode(values, counter)
    decoded = message.decode(data)
    assert decoded == (E2EStatus.OK, counter, values)
    assert data[message.e2e.crc_byte] == message.e2e.crc(data)
    reference = database.decode_message(message.frame_id, data, decode_choices=False, scaling=False)
    assert reference == cantools_signals(message, values, counter, data[message.e2e.crc_byte])
    assert database.encode_message(message.frame_id, reference, scaling=False, strict=False) == data


@pytest.mark.parametrize("name", MESSAGES)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_round_trip_equals_cantools_bit_for_bit(name: str, data: st.DataObject) -> None:
    message = CODEC[name]
    assert_same_as_cantools(DATABASE, message, data.draw(raw_values(message)), data.draw(st.integers(0, 15)))


@pytest.mark.parametrize("name", MESSAGES)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_any_payload_decodes_like_cantools_and_the_e2e_reference(name: str, data: st.DataObject) -> None:
    message = CODEC[name]
    payload = data.draw(st.binary(min_size=message.length, max_size=message.length))
    status, counter, values = message.decode(payload)
    assert status is message.e2e.check(payload)
    reference = DATABASE.decode_message(message.frame_id, payload, decode_choices=False, scaling=False)
    assert reference == cantools_signals(message, values, counter, payload[message.e2e.crc_byte])


def test_published_vectors() -> None:
    assert CODEC["HandLever"].encode([1, 500], 3) == bytes.fromhex("c4 13 f4 01")
    assert CODEC["ValveCommand"].encode([3, -16384, 0x1234, 5, 6, 7, 8], 4) == bytes.fromhex("f4 34 00 c0 34 12 65 87")
    # law Full, state FAULT, gyro timeout, saturated, paper observer, 200 saturations, fault bits gyro_stale
    # (bit 3) and angle_jump (bit 11), cycle 0x3456 (docs/can.md; bytes worked out by hand, CRC by crccheck)
    status = dict.fromkeys(CODEC["EcuStatus"].signal_names, 0)
    status.update(Status_Mode=2, Status_State=3, Status_GyroTimeout=1, Status_Saturated=1, Status_Observer=1,
                  Status_SaturationCount=200, Status_FaultGyroStale=1, Status_FaultAngleJump=1, Status_EcuCycle=0x3456)
    assert CODEC["EcuStatus"].encode_dict(status, 6) == bytes.fromhex("5e e6 c8 c8 08 08 56 34")


def test_counter_is_taken_modulo_16() -> None:
    lever = CODEC["HandLever"]
    assert lever.encode([0, 0], 19) == lever.encode([0, 0], 3)
    assert lever.decode(lever.encode([0, 0], 19)).counter == 3


def test_corrupted_and_short_frames() -> None:
    lever = CODEC["HandLever"]
    frame = bytearray(lever.encode([1, -1000], 0))
    frame[3] ^= 0x40
    assert lever.decode(bytes(frame)).status is E2EStatus.CRC
    assert lever.decode(frame[:3]) == (E2EStatus.DLC, None, ())
    assert lever.decode(bytearray(lever.encode([1, -1000], 0))).values == (1, -1000)  # python-can gives bytearray


def test_dict_interface() -> None:
    lever = CODEC["HandLever"]
    frame = lever.encode_dict({"Lever_Position": -250, "Lever_Deadman": 1}, 9)
    assert lever.as_dict(lever.decode(frame).values) == {"Lever_Deadman": 1, "Lever_Position": -250}
    with pytest.raises(EncodeError, match=r"missing \['Lever_Deadman'\], unknown \['Lever_Pos'\]"):
        lever.encode_dict({"Lever_Position": 1, "Lever_Pos": 1}, 0)


def test_numpy_integers_are_accepted() -> None:
    lever = CODEC["HandLever"]
    assert lever.encode([np.uint8(1), np.int16(-5)], np.int64(2)) == lever.encode([1, -5], 2)


@pytest.mark.parametrize(
    ("values", "counter", "match"),
    [
        ([1, 40000], 0, r"HandLever.Lever_Position: raw value 40000 is outside -32768..32767; saturate"),
        ([2, 0], 0, r"HandLever.Lever_Deadman: raw value 2 is outside 0..1"),
        ([1, 0.5], 0, r"HandLever.Lever_Position: raw value 0.5 is not an integer"),
        ([1], 0, r"HandLever: expected a sequence of 2 raw values"),
        ([1, 0], 1.0, r"HandLever: alive counter 1.0 is not an integer"),
    ],
)
def test_encode_errors_say_what_and_where(values: list, counter: object, match: str) -> None:
    with pytest.raises(EncodeError, match=match):
        CODEC["HandLever"].encode(values, counter)


def test_unknown_message_name() -> None:
    with pytest.raises(KeyError, match="no message 'Lever'.*HandLever"):
        CODEC["Lever"]


MOTOROLA_DBC = '''VERSION ""
BS_:
BU_: A B
BO_ 291 Mixed: 8 A
 SG_ Mixed_Crc : 7|8@0+ (1,0) [0|255] "" B
 SG_ Mixed_AliveCounter : 11|4@0+ (1,0) [0|15] "" B
 SG_ Mixed_Flag : 12|1@1+ (1,0) [0|1] "" B
 SG_ Mixed_Big : 23|13@0- (1,0) [-4096|4095] "" B
 SG_ Mixed_Little : 33|7@1- (1,0) [-64|63] "" B
 SG_ Mixed_Tail : 47|17@0+ (1,0) [0|131071] "" B
 SG_ Mixed_Low : 56|3@1+ (1,0) [0|7] "" B
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_ BO_ "E2EDataID" HEX 0 65535;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_DEF_DEF_ "E2EDataID" 0;
BA_ "GenMsgCycleTime" BO_ 291 20;
BA_ "E2EDataID" BO_ 291 4660;
'''


def write_dbc(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "test.dbc"
    path.write_text(text)
    return path


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_motorola_and_mixed_byte_order_equal_cantools(tmp_path_factory: pytest.TempPathFactory,
                                                       data: st.DataObject) -> None:
    path = write_dbc(tmp_path_factory.mktemp("mixed"), MOTOROLA_DBC)
    database = cantools.database.load_file(path)
    message = Codec(database)["Mixed"]
    assert message.e2e.crc_byte == 0 and message.cycle_time_us == 20_000
    assert_same_as_cantools(database, message, data.draw(raw_values(message)), data.draw(st.integers(0, 15)))


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda text: text.replace('BA_ "E2EDataID" BO_ 291 4660;\n', ""), "no E2EDataID attribute"),
        (lambda text: text.replace('BA_ "GenMsgCycleTime" BO_ 291 20;\n', ""), "no GenMsgCycleTime attribute"),
        (lambda text: text.replace("Mixed_Crc", "Mixed_Check"), r"exactly one signal named '\*_Crc'"),
        (lambda text: text.replace("Mixed_Crc : 7|8@0+", "Mixed_Crc : 6|8@0+"), "byte-aligned 8-bit"),
        (lambda text: text.replace("Mixed_AliveCounter : 11|4@0+", "Mixed_AliveCounter : 11|3@0+"), "4-bit"),
    ],
)
def test_dbc_unfit_for_the_codec_is_a_clear_error(tmp_path: Path, edit, match: str) -> None:
    path = write_dbc(tmp_path, edit(MOTOROLA_DBC))
    with pytest.raises(DbcError, match=f"test.dbc, message Mixed \\(0x123\\): .*{match}"):
        load_codec(path)
