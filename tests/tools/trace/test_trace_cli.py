"""`ladder trace report`: table, JSON with stable keys, atomic outputs, progress, one-line errors."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from progress_support import Terminal

from can_io.codec import Codec
from tools import cli
from tools.trace import cli as trace_cli
from tools.trace.report import SCHEMA
from tools.trace.synth import synthetic_frames, write_candump

TRACE_KEYS = {"path", "format", "detected_by", "extension_format", "size_bytes", "channel", "channels", "frames",
              "error_frames", "remote_frames", "fd_frames", "timestamps_backwards", "first_timestamp_s",
              "last_timestamp_s", "duration_s"}
MESSAGE_KEYS = {"name", "frame_id", "id_hex", "extended", "length", "cycle_time_ms", "count", "remote_frames",
                "cycle_mean_ms", "cycle_min_ms", "cycle_max_ms", "jitter_p99_ms", "gaps", "frames_lost_in_gaps",
                "counter_repeats", "counter_skips", "frames_lost_by_counter", "crc_errors", "dlc_errors"}
KIND_KEYS = ("error", "remote", "extended", "fd", "unknown_id", "dlc", "crc", "counter_repeat", "counter_skip",
             "simulation")
LOAD_KEYS = {"bitrate", "bits_unstuffed", "bits_worst_case", "bits_exact", "load_unstuffed", "load_worst_case",
             "load_exact", "dbc_unstuffed", "dbc_worst_case"}


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory, codec: Codec) -> Path:
    path = tmp_path_factory.mktemp("cli") / "run.log"
    frames = list(synthetic_frames(codec, 2000, seed=5))
    frames.insert(100, (frames[100][0], 0x7E0, b"\x01\x02"))
    return write_candump(path, frames)


def test_report_table_json_and_out_folder(tmp_path: Path, trace: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, json_path = tmp_path / "reports", tmp_path / "r.json"
    assert cli.main(["trace", "report", str(trace), "--no-control", "--json", str(json_path), "--out", str(out),
                     "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    table = captured.out
    assert "ID           message" in table and "0x110        HandLever" in table
    assert "not in the DBC (1 frames): 0x7E0: 1" in table
    assert "bus load at 500 kbit/s:" in table
    assert sorted(p.name for p in out.iterdir()) == ["run.log.report.json", "run.log.report.txt"]
    assert (out / "run.log.report.txt").read_text() == table
    document = json.loads(json_path.read_text())
    assert json.loads((out / "run.log.report.json").read_text()) == document
    assert set(document) == {"schema", "trace", "dbc", "messages", "unknown_ids", "frame_kinds", "bus_load"}
    assert document["schema"] == SCHEMA
    assert set(document["trace"]) == TRACE_KEYS and set(document["dbc"]) == {"path", "bitrate_bit_s"}
    assert all(set(message) == MESSAGE_KEYS for message in document["messages"])
    assert [m["name"] for m in document["messages"]][:2] == ["ValveCommand", "TipGyro"]
    assert document["unknown_ids"] == [{"frame_id": 0x7E0, "extended": False, "id_hex": "0x7E0", "count": 1}]
    assert set(document["bus_load"]) == LOAD_KEYS
    assert document["frame_kinds"] == {**dict.fromkeys(KIND_KEYS, 0), "unknown_id": 1}
    assert "frame acceptance (as the ECU counts, docs/can.md): error 0, remote 0, extended 0, fd 0, unknown_id 1," in table
    assert document["trace"]["frames"] == 2001 and document["dbc"]["bitrate_bit_s"] == 500_000


def test_json_to_stdout(trace: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["trace", "report", str(trace), "--json", "-", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["trace"]["format"] == "candump"


def test_progress_on_a_terminal_and_none_with_quiet(trace: Path, capsys: pytest.CaptureFixture[str],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert cli.main(["trace", "report", str(trace)]) == 0
    assert "trace run.log" in terminal.getvalue()  # tools.progress's bar, erased at the end
    quiet = Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert cli.main(["trace", "report", str(trace), "--quiet"]) == 0
    assert quiet.getvalue() == ""
    assert capsys.readouterr().err == ""  # nothing when stderr is not a terminal either


def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path: Path, trace: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    lines = trace.read_text().splitlines(keepends=True)
    broken = tmp_path / "broken.log"
    broken.write_text("".join(lines[:500]) + "(1.5) vcan0 110#ZZ\n" + "".join(lines[500:]))
    out, json_path = tmp_path / "reports", tmp_path / "r.json"
    assert cli.main(["trace", "report", str(broken), "--json", str(json_path), "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith(f"ladder trace: error: {broken}, line 501: data 'ZZ' holds a character")
    assert "\n" not in error and "Traceback" not in error
    assert not json_path.exists() and not out.exists()


def test_unwritable_out_folder(tmp_path: Path, trace: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["trace", "report", str(trace), "--out", str(blocker), "--quiet"]) == 2
    assert f"--out {blocker}: is a file" in capsys.readouterr().err
    assert cli.main(["trace", "report", str(trace), "--json", str(blocker / "x.json"), "--quiet"]) == 2
    assert "cannot write" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["a_file"]


def test_bad_options_are_usage_errors(trace: Path) -> None:
    with pytest.raises(SystemExit) as no_command:
        cli.main(["trace"])
    with pytest.raises(SystemExit) as bad_rate:
        cli.main(["trace", "report", str(trace), "--bitrate", "fast"])
    assert no_command.value.code == bad_rate.value.code == 2


def test_frames_that_are_not_data_are_counted_by_kind_and_left_out_of_their_message(
        tmp_path: Path, trace: Path, codec: Codec, capsys: pytest.CaptureFixture[str]) -> None:
    """A 29-bit 0x00000110, an FD frame on 0x110, a remote and an error frame, each with a valid
    HandLever payload where it has one: counted by kind (docs/can.md), none counted as HandLever;
    the lock-step protocol's frames are known (simulation only), never unknown."""
    lever = codec["HandLever"].encode([1, 500], 3).hex().upper()
    bad_crc = f"{int(lever[:2], 16) ^ 0xFF:02X}{lever[2:]}"
    extra = [f"00000110#{lever}", f"110##0{lever}", "110#R4", "20000080#0000000000000000", f"110#{lever[:6]}",
             f"110#{bad_crc}", f"7E1#{lever}", "6C0#0200102700000000", "6C1#0105010100000000"]
    text = trace.read_text()
    last = float(text.strip().splitlines()[-1].split(")")[0][1:])
    edge = tmp_path / "edge.log"
    edge.write_text(text + "".join(f"({last + 0.001 * (i + 1):.6f}) vcan0 {line}\n" for i, line in enumerate(extra)))

    def report(path: Path) -> dict:
        assert cli.main(["trace", "report", str(path), "--no-control", "--json", "-", "--quiet"]) == 0
        return json.loads(capsys.readouterr().out)

    before, after = report(trace), report(edge)
    assert after["frame_kinds"] == {**dict.fromkeys(KIND_KEYS, 0), "error": 1, "remote": 1, "extended": 1, "fd": 1,
                                    "unknown_id": 2, "dlc": 1, "crc": 1, "simulation": 2}
    lever_before, lever_after = (next(m for m in document["messages"] if m["name"] == "HandLever")
                                 for document in (before, after))
    assert lever_after["count"] == lever_before["count"] + 2  # the short and the bad-CRC frame are HandLever's
    assert lever_after["remote_frames"] == 1 and lever_after["dlc_errors"] == 1 and lever_after["crc_errors"] == 1
    assert {u["id_hex"] for u in after["unknown_ids"]} == {"0x7E0", "0x7E1", "0x00000110x"}  # FD 0x110 is not listed
