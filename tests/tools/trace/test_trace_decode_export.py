"""`ladder trace decode --to OUT.parquet|OUT.csv`: read back with pandas and pyarrow, compared with cantools."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet
import pytest

from test_trace_control_support import hil_trace
from tools.trace import export
from tools.trace.candump import CHUNK_BYTES
from tools.trace.dbc import load_trace_codec
from tools.trace.errors import TraceError
from tools.trace.export import arrow_array, export_trace, open_table_writer, signal_column
from tools.trace.synth import synthetic_frames, write_candump

REPO = Path(__file__).resolve().parents[3]
DBC = cantools.database.load_file(REPO / "dbc" / "ladder.dbc")


def cantools_rows(trace: Path, scaling: bool) -> list[tuple[float, str, dict[str, float]]]:
    """(time, message, signals) of every frame, decoded by cantools from python-can's reader."""
    rows = []
    for message in can.LogReader(trace):
        decoded = DBC.get_message_by_frame_id(message.arbitration_id)
        rows.append((message.timestamp, decoded.name,
                     decoded.decode(bytes(message.data), decode_choices=False, scaling=scaling)))
    return rows


def assert_table_matches(table: pd.DataFrame, expected: list[tuple[float, str, dict[str, float]]],
                         raw: bool) -> None:
    assert len(table) == len(expected)
    np.testing.assert_array_equal(table["timestamp [s]"].to_numpy(), [t for t, _, _ in expected])
    assert table["message"].tolist() == [name for _, name, _ in expected]
    for name in sorted({name for _, name, _ in expected}):
        rows = table["message"].to_numpy() == name
        message = DBC.get_message_by_name(name)
        for signal in message.signals:
            if signal.name.endswith("_Crc"):
                continue
            column = (f"{name}.{signal.name}" if signal.name.endswith("AliveCounter")
                      else signal_column(name, signal.name, signal.unit or "", raw))
            wanted = [values[signal.name] for _, found, values in expected if found == name]
            np.testing.assert_allclose(table.loc[rows, column].to_numpy(float), wanted, rtol=0, atol=1e-9,
                                       err_msg=column)
            assert table.loc[~rows, column].isna().all(), column


@pytest.fixture(scope="module")
def trace() -> Path:
    return hil_trace("export", duration_s=1.0, jitter_us=100)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
@pytest.mark.parametrize("raw", [False, True])
def test_the_table_holds_what_cantools_decodes(tmp_path: Path, trace: Path, suffix: str, raw: bool) -> None:
    target = tmp_path / f"signals{suffix}"
    summary = export_trace(trace, target, raw=raw)
    table = pd.read_parquet(target) if suffix == ".parquet" else pd.read_csv(target)
    assert summary.rows == len(table) and list(table.columns) == list(summary.columns)
    assert table["crc_ok"].all()
    assert_table_matches(table, cantools_rows(trace, scaling=not raw), raw)


def test_parquet_columns_carry_their_units(tmp_path: Path, trace: Path, codec) -> None:
    target = export_trace(trace, tmp_path / "signals.parquet").path
    schema = pyarrow.parquet.read_schema(target)
    for message in (found.message for found in codec):  # the ECU's messages, not the simulation's
        for signal in message.signals:
            if signal.unit and not signal.name.endswith(("_Crc", "AliveCounter")):
                field = schema.field(f"{message.name}.{signal.name} [{signal.unit}]")
                assert field.metadata[b"unit"].decode() == signal.unit
                assert field.metadata[b"message"].decode() == message.name


def test_a_bad_target_or_trace_leaves_no_file(tmp_path: Path, trace: Path) -> None:
    with pytest.raises(TraceError, match="unknown table format '.xlsx'"):
        export_trace(trace, tmp_path / "signals.xlsx")
    bad = tmp_path / "bad.log"
    bad.write_text("(1.0) can0 110#C413F401\n(1.01) can0 1G0#00\n")
    with pytest.raises(TraceError, match="line 2"):
        export_trace(bad, tmp_path / "signals.csv")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["bad.log"]


def test_the_cli_writes_the_table(tmp_path: Path, trace: Path) -> None:
    target = tmp_path / "signals.csv"
    done = subprocess.run([sys.executable, "-m", "tools.cli", "trace", "decode", str(trace), "--to", str(target),
                           "--quiet"], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"{target}: {len(pd.read_csv(target)):,} frames of 10 messages")


def test_a_missing_folder_of_the_table_is_created(tmp_path: Path, trace: Path) -> None:
    target = tmp_path / "tables" / "run" / "signals.parquet"
    assert export_trace(trace, target).rows == len(pd.read_parquet(target)) > 0


@pytest.mark.parametrize("values", [np.array([1.5, -2.0, np.inf, 4.0]), np.array([3, -7, 0, 2**40]),
                                    np.array([True, False, True, True]), np.arange(11, dtype=np.int32)[::2]])
def test_arrow_arrays_from_buffers_equal_pyarrows_own(values: np.ndarray) -> None:
    valid = np.arange(len(values)) % 3 != 1
    assert arrow_array(values).equals(pa.array(values))
    assert arrow_array(values, valid).equals(pa.array(values, mask=~valid))
    assert arrow_array(values, valid).null_count == int(np.count_nonzero(~valid))


def test_decode_does_not_import_pandas(tmp_path: Path) -> None:
    """pandas costs the decode 0.3-0.4 s and ~100 MiB of start-up; pyarrow imports it for pa.array."""
    trace = hil_trace("decode_pandas", duration_s=0.5)
    code = (f"import sys; from tools.trace.export import export_trace; export_trace({str(trace)!r}, "
            f"{str(tmp_path / 'out.parquet')!r}); print('pandas' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "False\n"


def test_rows_of_a_block_out_of_time_order_are_sorted_ties_by_message(tmp_path: Path, trace: Path) -> None:
    """A trace merged from several loggers: rows by time, the same time stamp by the DBC's message order."""
    lines = trace.read_text().splitlines(keepends=True)
    lines[10:40] = lines[10:40][::-1]  # 30 frames backwards in time
    stamp = lines[100][:lines[100].index(")") + 1]
    for row in (101, 102, 103):  # frames of other messages with the time stamp of frame 100
        lines[row] = stamp + lines[row][lines[row].index(")") + 1:]
    shuffled = tmp_path / "merged.log"
    shuffled.write_text("".join(lines))
    order = [message.name for message in load_trace_codec()]
    expected = sorted(cantools_rows(shuffled, scaling=True), key=lambda row: (row[0], order.index(row[1])))
    assert [row[1] for row in expected] != [row[1] for row in cantools_rows(shuffled, scaling=True)]
    export_trace(shuffled, tmp_path / "signals.parquet")
    assert_table_matches(pd.read_parquet(tmp_path / "signals.parquet"), expected, raw=False)


def test_a_bad_line_after_blocks_already_written_leaves_no_file(tmp_path: Path, trace: Path) -> None:
    lines = trace.read_text().splitlines(keepends=True)
    copies = -(-2 * CHUNK_BYTES // len("".join(lines)))  # blocks written in the background before the bad line
    long_trace = tmp_path / "long.log"
    long_trace.write_text("".join(lines) * copies + "(1.01) can0 1G0#00\n")
    with pytest.raises(TraceError, match=f"line {len(lines) * copies + 1}"):
        export_trace(long_trace, tmp_path / "signals.parquet")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["long.log"]


def test_a_failed_write_is_raised_and_leaves_no_file(tmp_path: Path, trace: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    class FullDisk:
        def __init__(self, path: Path, *_: object) -> None:
            self.path = path

        def write_table(self, table: pa.Table) -> None:
            raise OSError(28, "No space left on device")

        def close(self) -> None:
            Path(self.path).write_text("half a table")

    monkeypatch.setattr(export, "open_table_writer", FullDisk)
    with pytest.raises(OSError, match="No space left"):
        export_trace(trace, tmp_path / "signals.parquet")
    assert not list(tmp_path.iterdir())


def test_blocks_written_while_the_next_ones_are_built_keep_their_values(tmp_path: Path, codec,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Random values over several blocks, with a writer slow enough that block n + 1 is built while block n
    is written: each row as cantools decodes it (the column buffers are reused only once their block is out)."""
    frames = list(synthetic_frames(codec, 3 * CHUNK_BYTES // 36, seed=11))  # about 36 bytes a line: 3 blocks
    trace = write_candump(tmp_path / "random.log", frames)
    slow_writes = []

    def slow_writer(path: Path, suffix: str, schema: pa.Schema) -> export.TableWriter:
        writer = open_table_writer(path, suffix, schema)

        class Slow:
            def write_table(self, table: pa.Table) -> None:
                time.sleep(0.05)
                slow_writes.append(table.num_rows)
                writer.write_table(table)

            def close(self) -> None:
                writer.close()

        return Slow()

    monkeypatch.setattr(export, "open_table_writer", slow_writer)
    export_trace(trace, tmp_path / "signals.parquet")
    assert len(slow_writes) >= 3
    assert_table_matches(pd.read_parquet(tmp_path / "signals.parquet"), cantools_rows(trace, scaling=True), raw=False)
