"""`ladder trace decode TRACE --to OUT.parquet|OUT.csv`: the decoded signals as a table, for pandas/polars.

One row per frame of a DBC message with the DBC's length, in time order (within each block
the reader yields; frames with the same time stamp in the DBC's message order, then in file
order), streamed block by block (bounded memory) through pyarrow into a hidden file that
replaces ``OUT`` when complete; pyarrow writes one block in a background thread while the
next is read and decoded. Columns:

- ``timestamp [s]`` float64, the trace's time stamp; ``message`` the DBC message's name;
  ``crc_ok`` the E2E CRC-8 check (use ``crc_ok`` rows for trusted values; true for a
  message without E2E signals);
- ``<Message>.<alive counter>`` int64, the alive counter of the message's rows (messages
  with E2E signals);
- ``<Message>.<Signal> [<unit>]`` float64, the physical value raw * factor + offset
  (no ``[unit]`` for a unitless signal), or with ``raw`` ``<Message>.<Signal>`` int64,
  the raw integer the firmware sees.

A signal's column is empty (null) in the rows of other messages. Parquet columns also
carry ``unit``, ``message`` and ``signal`` in their field metadata.
"""
from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pyarrow as pa

from can_io.files import OutputError, StagedFile, check_output_location
from tools.trace.analyse import Progress, decoded_slices
from tools.trace.dbc import load_trace_codec
from tools.trace.decode import MessageSlice, TraceDecoder
from tools.trace.errors import TraceError

TABLE_FORMATS = {".parquet": "Parquet", ".csv": "CSV"}
TIME_COLUMN = "timestamp [s]"


@dataclass(frozen=True)
class ExportSummary:
    """What was written: ``rows`` (frames), ``columns`` (names, in order), ``messages`` with rows."""

    path: Path
    rows: int
    columns: tuple[str, ...]
    messages: tuple[str, ...]


def check_table_path(path: str | os.PathLike[str]) -> Path:
    """``path`` when it names a Parquet or CSV file that can be written; TraceError otherwise."""
    path = Path(path)
    if path.suffix.lower() not in TABLE_FORMATS:
        raise TraceError(f"--to {path}: unknown table format {path.suffix or '(none)'!r}; name the file "
                         f"{' or '.join('OUT' + suffix for suffix in TABLE_FORMATS)}")
    try:
        return check_output_location(path, "--to")
    except OutputError as error:
        raise TraceError(str(error)) from None


def signal_column(message: str, signal: str, unit: str, raw: bool) -> str:
    """The column name of a signal: ``Message.Signal [unit]``, without the unit for raw or unitless values."""
    return f"{message}.{signal}" + (f" [{unit}]" if unit and not raw else "")


def table_schema(decoder: TraceDecoder, raw: bool) -> pa.Schema:
    """The columns of the table (see the module doc)."""
    fields = [pa.field(TIME_COLUMN, pa.float64(), metadata={"unit": "s"}), pa.field("message", pa.string()),
              pa.field("crc_ok", pa.bool_())]
    for message in decoder.messages:
        name, counter = message.codec.name, message.codec.counter_name
        if counter is not None:
            fields.append(pa.field(f"{name}.{counter}", pa.int64(),
                                   metadata={"message": name, "signal": counter, "unit": ""}))
        fields += [pa.field(signal_column(name, signal, message.units[signal], raw),
                            pa.int64() if raw else pa.float64(),
                            metadata={"message": name, "signal": signal, "unit": "" if raw else message.units[signal]})
                   for signal in message.fields]
    return pa.schema(fields)


class ColumnBuffers:
    """The numpy buffers of the signal columns, used again every other block.

    A fresh array per column and block costs more in page faults than the scatter into it
    (0.14 ms against 0.005 ms for a column of 23,000 rows); the buffers of block n serve
    block n + 2, which :func:`export_trace` builds only once block n is written (pyarrow's
    writers keep no reference to a table they have written).
    """

    def __init__(self) -> None:
        self._turns: tuple[dict[str, np.ndarray], dict[str, np.ndarray]] = ({}, {})
        self._turn = 0

    def next_block(self) -> None:
        """The buffers of the block before the last one are free again."""
        self._turn ^= 1

    def column(self, name: str, rows: int, dtype: np.dtype) -> np.ndarray:
        """An array of ``rows`` elements for the column ``name`` in this block (its content undefined)."""
        buffers = self._turns[self._turn]
        found = buffers.get(name)
        if found is None or len(found) < rows or found.dtype != dtype:
            found = buffers[name] = np.empty(rows, dtype)
        return found[:rows]


def block_table(decoder: TraceDecoder, slices: list[MessageSlice | None], schema: pa.Schema,
                raw: bool, buffers: ColumnBuffers | None = None) -> pa.Table | None:
    """The rows of one block, in time order (frames of the same time stamp by message in DBC order, then in
    file order), None when it holds no decodable frame. Each message's values are scattered into its
    columns at the rows of its frames: no sort or gather when the block is in time order already.
    The signal columns are arrays of ``buffers`` (see :class:`ColumnBuffers`), or new ones."""
    present = [(number, decoder.messages[number], piece) for number, piece in enumerate(slices)
               if piece is not None and len(piece.timestamp)]
    if not present:
        return None
    file_message = np.full(max(int(piece.rows[-1]) for _, _, piece in present) + 1, -1, np.int64)
    for number, _, piece in present:
        file_message[piece.rows] = number
    chosen = file_message >= 0
    rank = np.cumsum(chosen) - 1
    positions = [rank[piece.rows] for _, _, piece in present]
    message_number = file_message[chosen]
    timestamp = _scattered([piece.timestamp for _, _, piece in present], positions, len(message_number))
    step = np.diff(timestamp)
    if (step < 0).any() or ((step == 0) & (np.diff(message_number) < 0)).any():
        order = np.lexsort((message_number, timestamp))  # stable: ties in file order
        row_of = np.empty_like(order)
        row_of[order] = np.arange(len(order))
        positions = [row_of[rows] for rows in positions]
        timestamp, message_number = timestamp[order], message_number[order]
    columns: dict[str, pa.Array] = {
        TIME_COLUMN: arrow_array(timestamp),
        "message": _strings([message.codec.name for message in decoder.messages], message_number),
        "crc_ok": arrow_array(_scattered([piece.crc_ok for _, _, piece in present], positions, len(timestamp))),
    }
    total = len(timestamp)

    def spread(column: str, values: np.ndarray, rows: np.ndarray, validity: tuple[pa.Buffer, int]) -> None:
        """``values`` at ``rows`` of ``column``, null elsewhere (the values under a null are not set: Arrow
        leaves them undefined, no writer reads them)."""
        array = np.empty(total, values.dtype) if buffers is None else buffers.column(column, total, values.dtype)
        array[rows] = values
        columns[column] = _from_buffers(array, validity)

    for (number, message, piece), rows in zip(present, positions):
        valid = _validity(message_number == number)
        name, counter = message.codec.name, message.codec.counter_name
        if counter is not None:
            spread(f"{name}.{counter}", piece.counter, rows, valid)
        for signal, values in piece.raw.items():
            spread(signal_column(name, signal, message.units[signal], raw),
                   values if raw else message.physical(signal, values), rows, valid)
    arrays = [columns[field.name] if field.name in columns else pa.nulls(total, field.type) for field in schema]
    return pa.Table.from_arrays(arrays, schema=schema)


def arrow_array(values: np.ndarray, valid: np.ndarray | None = None) -> pa.Array:
    """The numeric or bool numpy array ``values`` as an Arrow array (null where ``valid`` is false), built
    from its buffers: ``pa.array`` of a numpy array imports pandas (0.3-0.4 s, ~100 MiB) when installed."""
    return _from_buffers(values, None if valid is None else _validity(valid))


def _validity(valid: np.ndarray) -> tuple[pa.Buffer, int]:
    """The Arrow validity bitmap of the bool array ``valid`` and its null count."""
    return _bits(valid), len(valid) - int(np.count_nonzero(valid))


def _bits(flags: np.ndarray) -> pa.Buffer:
    return pa.py_buffer(np.packbits(flags, bitorder="little"))


def _from_buffers(values: np.ndarray, validity: tuple[pa.Buffer, int] | None) -> pa.Array:
    """``values`` as an Arrow array with the (bitmap, null count) ``validity`` (None: no nulls)."""
    if values.dtype == np.bool_:
        data, kind = _bits(values), pa.bool_()
    else:
        values = np.ascontiguousarray(values)
        data, kind = pa.py_buffer(values), pa.from_numpy_dtype(values.dtype)
    bitmap, nulls = (None, 0) if validity is None else validity
    return pa.Array.from_buffers(kind, len(values), [bitmap, data], null_count=nulls)


def _strings(texts: list[str], index: np.ndarray) -> pa.Array:
    """The Arrow string array of ``texts[i]`` for every ``i`` of ``index``, from its buffers (as
    :func:`arrow_array`; ``Array.take`` would import pyarrow.compute, 0.05-0.1 s)."""
    encoded = [text.encode() for text in texts]
    lengths = np.array([len(data) for data in encoded], np.int32)
    padded = np.zeros((len(encoded), int(lengths.max(initial=0))), np.uint8)
    for row, data in enumerate(encoded):
        padded[row, :len(data)] = np.frombuffer(data, np.uint8)
    row_lengths = lengths[index]
    offsets = np.concatenate(([0], np.cumsum(row_lengths))).astype(np.int32)
    chars = padded[index][np.arange(padded.shape[1]) < row_lengths[:, None]]
    return pa.Array.from_buffers(pa.string(), len(index), [None, pa.py_buffer(offsets), pa.py_buffer(chars)])


def _scattered(parts: list[np.ndarray], positions: list[np.ndarray], total: int) -> np.ndarray:
    """One array of ``total`` elements holding each of ``parts`` at its ``positions`` (together: all)."""
    joined = np.empty(total, parts[0].dtype)
    for values, rows in zip(parts, positions):
        joined[rows] = values
    return joined


class TableWriter(Protocol):
    """pyarrow's Parquet and CSV writers."""

    def write_table(self, table: pa.Table) -> None: ...

    def close(self) -> None: ...


def open_table_writer(path: Path, suffix: str, schema: pa.Schema) -> TableWriter:
    """The writer of the table file ``path`` in the format of ``suffix`` (a key of :data:`TABLE_FORMATS`).

    Parquet: Snappy-compressed with column statistics (pyarrow's defaults), dictionary encoding for
    ``message`` alone (the only column whose values repeat: tried on every column, it costs an eighth of
    the write for nothing); the table read back is the same."""
    if suffix == ".parquet":
        import pyarrow.parquet

        return pyarrow.parquet.ParquetWriter(path, schema, use_dictionary=["message"])
    import pyarrow.csv

    return pyarrow.csv.CSVWriter(path, schema)


def export_trace(trace: str | os.PathLike[str], target: str | os.PathLike[str], *,
                 dbc: str | os.PathLike[str] | None = None, channel: str | None = None, raw: bool = False,
                 partial: bool = False, progress: Progress | None = None) -> ExportSummary:
    """Decode ``trace`` into the table ``target`` (``.parquet`` or ``.csv``; physical values, or raw with
    ``raw``; a missing folder is created); a bad trace leaves no file (and an older ``target`` as it was)."""
    path = check_table_path(target)
    codec = load_trace_codec(dbc)
    decoder = TraceDecoder(codec)
    schema = table_schema(decoder, raw)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        staged = StagedFile(path)
    except OSError as error:
        raise TraceError(f"--to {path}: cannot create folder {path.parent} ({error.strerror}); choose a writable "
                         "folder") from None
    except OutputError as error:
        raise TraceError(str(error)) from None
    rows, messages = 0, set[str]()
    try:
        writer = open_table_writer(staged.path, path.suffix.lower(), schema)
        try:
            # pyarrow writes block n (without the GIL) in a thread while block n + 1 is read and decoded
            with ThreadPoolExecutor(1, thread_name_prefix="table-writer") as background:
                written: Future[None] | None = None
                buffers = ColumnBuffers()
                for slices in decoded_slices(trace, codec, decoder, channel=channel, progress=progress,
                                             partial=partial):
                    table = block_table(decoder, slices, schema, raw, buffers)
                    if table is None:
                        continue
                    if written is not None:
                        written.result()  # at most one block waits: bounded memory; a write error raised here
                    written = background.submit(writer.write_table, table)
                    buffers.next_block()  # the next block's buffers: those of the block just written
                    rows += table.num_rows
                    messages.update(message.codec.name for message, piece in zip(decoder.messages, slices)
                                    if piece is not None and len(piece.timestamp))
                if written is not None:
                    written.result()
        finally:
            writer.close()
    except BaseException:
        staged.discard()
        raise
    try:
        staged.commit()
    except OutputError as error:
        raise TraceError(str(error)) from None
    return ExportSummary(path, rows, tuple(schema.names),
                         tuple(m.codec.name for m in decoder.messages if m.codec.name in messages))


def export_text(summary: ExportSummary, raw: bool) -> str:
    """One line saying what was written."""
    values = "raw integers" if raw else "physical values, units in the column names"
    return (f"{summary.path}: {summary.rows:,} frames of {len(summary.messages)} messages, "
            f"{len(summary.columns)} columns ({values})\n")

