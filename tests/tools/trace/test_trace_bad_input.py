"""Bad input is refused with a message naming the file, the line and what to do."""
from __future__ import annotations

from pathlib import Path

import can
import pytest

from can_io.errors import DbcError
from tools.trace.analyse import analyse_trace, decode_trace
from tools.trace.errors import TraceError
from trace_helpers import write_with_python_can

GOOD = "(1.000000) vcan0 110#C413F401\n(1.010000) vcan0 110#C413F401\n"


def refused(tmp_path: Path, name: str, content: str | bytes) -> TraceError:
    path = tmp_path / name
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    with pytest.raises(TraceError) as caught:
        analyse_trace(path)
    assert caught.value.user_message.startswith(str(path))
    return caught.value


@pytest.mark.parametrize(("line", "reason"), [
    ("(1.020000) vcan0 1G0#C413F401", "ID '1G0' is not 1 to 8 hex digits"),
    ("(1.020000) vcan0 110#C413F40", "data 'C413F40' has an odd number of hex digits"),
    ("(1.020000) vcan0 110#C413XX01", "data 'C413XX01' holds a character that is not a hex digit"),
    ("(1.020000) vcan0 110C413F401", "frame '110C413F401' has no '#' between ID and data"),
    ("(1.02.0) vcan0 110#C413F401", "timestamp '(1.02.0)' is not `(seconds.fraction)`"),
    ("1.020000 vcan0 110#C413F401", "timestamp '1.020000' is not `(seconds.fraction)`"),
    ("(1.020000) vcan0 110#C413F401 X", "the 4th field 'X' is not a direction R or T"),
    ("(1.020000) vcan0 110#C413F401C413F401C4", "data has 9 bytes, more than 8"),
    ("(1.020000) vcan0", "expected 3 fields"),
])
def test_garbled_candump_line(tmp_path: Path, line: str, reason: str) -> None:
    error = refused(tmp_path, "garbled.log", GOOD + line + "\n" + GOOD)
    assert error.line == 3
    assert reason in error.user_message
    assert "fix or remove the line" in error.user_message


def test_truncated_last_line(tmp_path: Path) -> None:
    error = refused(tmp_path, "cut.log", GOOD + "(1.020000) vcan0 110#C41")
    assert error.line == 3
    assert "the file ends in the middle of this line: truncated?" in error.user_message


def test_whole_last_line_without_newline(tmp_path: Path) -> None:
    error = refused(tmp_path, "cut.log", GOOD + "(1.020000) vcan0 110#C4")
    assert error.line == 3
    assert "the file ends in the middle of this line: truncated? '(1.020000) vcan0 110#C4' has no newline" in (
        error.user_message)


def python_can_text(tmp_path: Path, suffix: str) -> list[str]:
    """The lines of a python-can trace of 20 frames in ``suffix``'s format."""
    messages = [can.Message(timestamp=1.0 + k / 100, arbitration_id=0x110, is_extended_id=False,
                            data=b"\xc4\x13\xf4\x01") for k in range(20)]
    return write_with_python_can(tmp_path / f"whole{suffix}", messages).read_text().splitlines(keepends=True)


@pytest.mark.parametrize("suffix", [".asc", ".trc", ".csv"])
def test_python_can_text_cut_in_a_line(tmp_path: Path, suffix: str) -> None:
    lines = python_can_text(tmp_path, suffix)
    last = len(lines) - (2 if suffix == ".asc" else 1)  # the last frame line (ASC: before End TriggerBlock)
    error = refused(tmp_path, f"cut{suffix}", "".join(lines[:last]) + lines[last][:20])
    assert error.line == last + 1 and "the file ends in the middle of this line: truncated?" in error.user_message


def test_asc_without_end_of_its_trigger_block(tmp_path: Path) -> None:
    lines = python_can_text(tmp_path, ".asc")
    assert lines[-1] == "End TriggerBlock\n"
    error = refused(tmp_path, "cut.asc", "".join(lines[:-1]))
    assert "the file ends without the `End TriggerBlock` of the trigger block begun on line 4" in error.user_message
    (tmp_path / "whole.asc").write_text("".join(lines).rstrip("\n"))  # a closing line without newline is whole
    assert analyse_trace(tmp_path / "whole.asc").bus.frames == 20


def test_binary_garbage(tmp_path: Path) -> None:
    error = refused(tmp_path, "noise.log", GOOD.encode() + b"(1.03) vcan0 110#\x00\xff\x13\n")
    assert error.line == 3 and "binary or non-text bytes" in error.user_message


def test_mixed_format_candump_log(tmp_path: Path) -> None:
    asc_line = "   1.030000 1  110             Rx   d 4 C4 13 F4 01"
    error = refused(tmp_path, "mixed.log", GOOD + asc_line + "\n")
    assert error.line == 3
    assert "this line is in asc format, not candump -L" in error.user_message
    assert "the file mixes formats" in error.user_message


def test_mixed_format_asc(tmp_path: Path) -> None:
    asc = write_with_python_can(tmp_path / "a.asc", [can.Message(timestamp=1.0, arbitration_id=0x110,
                                                                 is_extended_id=False, data=b"\xc4\x13\xf4\x01")])
    lines = asc.read_text().splitlines(keepends=True)
    lines.insert(5, "(1.5) vcan0 110#C413F401\n")
    error = refused(tmp_path, "mixed.asc", "".join(lines))
    assert error.line == 6 and "this line is in candump format but the file is ASC" in error.user_message


def test_damaged_asc_frame_line(tmp_path: Path) -> None:
    text = ("date Mon Dec 14 03:07:14.690 2026\nbase hex  timestamps absolute\ninternal events logged\n"
            "Begin Triggerblock Mon Dec 14 03:07:14.690 2026\n 0.000000 1  110             Rx   d 4 C4 13 F4 01\n"
            " 0.010000 1  110             Rx   d 4 C4 ZZ F4 01\nEnd TriggerBlock\n")
    error = refused(tmp_path, "bad.asc", text)
    assert error.line == 6 and "python-can's ASC reader cannot read this line" in error.user_message


def test_trc_line_python_can_skips(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    header = ";$FILEVERSION=2.1\n;$STARTTIME=25569.0\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n"
    good = "      1         0.000 DT  1     0110 Rx -  4    C4 13 F4 01\n"
    error = refused(tmp_path, "bad.trc", header + good + "      2        10.000 DT\n" + good)
    assert error.line == 5 and "python-can's TRC reader cannot read this line (TRCReader: Failed to parse" in error.user_message
    assert not caplog.records  # python-can's warning is the error, not also a log line on stderr


def test_damaged_csv_line(tmp_path: Path) -> None:
    text = "timestamp,arbitration_id,extended,remote,error,dlc,data\n1.0,0x110,0,0,0,4,xBP0AQ==\n1.01,0x110,0\n"
    error = refused(tmp_path, "bad.csv", text)
    assert error.line == 3 and "python-can's CSV reader cannot read this line" in error.user_message


def test_truncated_blf(tmp_path: Path) -> None:
    blf = write_with_python_can(tmp_path / "whole.blf", [
        can.Message(timestamp=1.0 + k / 100, arbitration_id=0x110, is_extended_id=False, data=b"\xc4\x13\xf4\x01")
        for k in range(50)])
    error = refused(tmp_path, "cut.blf", blf.read_bytes()[:150])
    assert "BLF file is damaged or truncated" in error.user_message


def test_blf_cut_between_objects(tmp_path: Path) -> None:
    path = tmp_path / "whole.blf"
    with can.BLFWriter(str(path), max_container_size=512) as writer:
        for k in range(400):
            writer.on_message_received(can.Message(timestamp=1.0 + k / 100, arbitration_id=0x110,
                                                   is_extended_id=False, data=b"\xc4\x13\xf4\x01"))
    whole = path.read_bytes()
    assert analyse_trace(path).bus.frames == 400
    error = refused(tmp_path, "cut.blf", whole[: len(whole) * 2 // 3])
    assert f"BLF file is truncated: its header says {len(whole):,} bytes, it holds {len(whole) * 2 // 3:,}" in (
        error.user_message)


@pytest.mark.parametrize(("content", "reason"), [
    (b"", "the file is empty; record a trace first"),
    (b"\n  \n\n", "the file holds no CAN frames"),
    (b"  vcan0  110   [4]  C4 13 F4 01\n", "candump screen output without time stamps"),
])
def test_files_without_frames(tmp_path: Path, content: bytes, reason: str) -> None:
    assert reason in refused(tmp_path, "nothing.log", content).user_message


def test_missing_file_and_folder(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match=r"absent.log: no such file; check the path"):
        analyse_trace(tmp_path / "absent.log")
    with pytest.raises(TraceError, match=r"is a directory, not a trace file"):
        analyse_trace(tmp_path)


def test_dbc_that_fits_no_frame(tmp_path: Path) -> None:
    error = refused(tmp_path, "other_bus.log", "(1.0) vcan0 7E0#0102\n(1.1) vcan0 7E8#0304\n(1.2) vcan0 7E8#05\n")
    assert "none of the 3 frames has an ID of the DBC (trace IDs: 0x7E8, 0x7E0;" in error.user_message
    assert "give the DBC of this bus with --dbc" in error.user_message
    with pytest.raises(TraceError, match="none of the 3 frames"):
        decode_trace(tmp_path / "other_bus.log")


def test_dbc_whose_lengths_fit_no_frame(tmp_path: Path) -> None:
    error = refused(tmp_path, "lengths.log", "(1.0) vcan0 110#01\n(1.1) vcan0 100#0304\n")
    assert "every frame with a DBC ID has another length than the DBC says" in error.user_message


def test_missing_dbc(tmp_path: Path) -> None:
    path = tmp_path / "ok.log"
    path.write_text(GOOD)
    with pytest.raises(DbcError, match="not found"):
        analyse_trace(path, tmp_path / "none.dbc")


def test_channels(tmp_path: Path) -> None:
    path = tmp_path / "two.log"
    path.write_text(GOOD + GOOD.replace("vcan0", "vcan1"))
    with pytest.raises(TraceError, match=r"frames of several channels \('vcan0', 'vcan1'\); .* --channel NAME"):
        analyse_trace(path)
    assert analyse_trace(path, channel="vcan1").bus.frames == 2
    with pytest.raises(TraceError, match=r"no frames on channel 'can9'; the trace has 'vcan0', 'vcan1'"):
        analyse_trace(path, channel="can9")
