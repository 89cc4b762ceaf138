"""The resumable results store of a campaign: a folder OUT (docs/campaign.md, "Results").

- ``OUT/campaign.json``: which campaign the folder belongs to (its name and the sha256 of its spec
  file); a folder of another campaign is refused unless it is opened ``fresh`` (``--fresh``);
- ``OUT/rows.jsonl``: the journal, one JSON line a finished run, appended and flushed to the kernel
  as each run finishes, so a campaign stopped by any signal, SIGKILL included, loses no finished
  run. JSON keeps every value exactly (floats by ``repr``, NaN as ``NaN``); a last line cut short
  by a kill is dropped when the store is opened;
- ``OUT/runs.parquet``: every finished row of the campaign sorted by ``index``
  (:meth:`Store.write_parquet`), written atomically. Its bytes depend only on the rows, not on the
  order in which they finished, the engine or the worker count: the column order is the first
  row's, each column's type is inferred from the whole column, and the file carries no time stamp.

One process writes a store at a time (a lock file, ``OUT/.lock``).
"""
from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from can_io.files import check_output_location, staged_path, write_file
from tools.campaign.runs import Campaign, Run
from tools.errors import UserError

#: a value of a result row
Value = str | int | float | bool | None
#: one run's results: column -> value
Row = dict[str, Value]

MANIFEST_NAME = "campaign.json"
JOURNAL_NAME = "rows.jsonl"
RUNS_NAME = "runs.parquet"
LOCK_NAME = ".lock"
#: the Parquet compression of runs.parquet (fixed: the bytes must not depend on a default)
COMPRESSION = "zstd"


def _plain(value: object, column: str, key: str) -> Value:
    """``value`` as a plain Python scalar (numpy scalars become theirs); ValueError otherwise."""
    item = getattr(value, "item", None)  # numpy scalars
    if item is not None and not isinstance(value, (str, int, float, bool)):
        value = item()
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise ValueError(f"run {key}: column {column!r} = {value!r} is not a str, int, float, bool or None")


@dataclass(frozen=True)
class Written:
    """What :meth:`Store.write_parquet` wrote: ``rows`` (the campaign's finished runs), ``passed``
    (those whose ``pass`` column is True) and ``ignored`` (journal rows of keys that are no run of
    the campaign: not written)."""

    rows: int
    passed: int
    ignored: int


class Store:
    """The store of ``campaign`` in the folder ``out`` (created if missing), locked for this
    process until :meth:`close`. ``fresh`` discards the results of a previous store in the folder
    (of any campaign) first. UserError for a folder that holds another campaign's store, or files that are no
    store's."""

    def __init__(self, out: Path, campaign: Campaign, *, fresh: bool = False) -> None:
        from filelock import FileLock, Timeout

        self.out = Path(out)
        self.campaign = campaign
        first_of: dict[str, int] = {}
        for run in campaign.runs:
            if first_of.setdefault(run.key, run.index) != run.index:
                raise UserError(f"campaign {campaign.name!r}: runs {first_of[run.key]} and {run.index} have the same "
                                "inputs (one key); make every run's inputs differ (e.g. a sample number)")
        check_output_location(self.out, "--out", folder=True)
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock = FileLock(str(self.out / LOCK_NAME))
        try:
            self._lock.acquire(timeout=0)
        except Timeout:
            raise UserError(f"--out {self.out}: another `ladder campaign` process is writing this folder; "
                            "wait for it to end or choose another --out") from None
        try:
            self._open(fresh)
        except BaseException:
            self._lock.release()
            raise
        self._journal: IO[str] = open(self.out / JOURNAL_NAME, "a", encoding="utf-8")

    def _open(self, fresh: bool) -> None:
        manifest = self.out / MANIFEST_NAME
        wanted = {"name": self.campaign.name, "source_sha256": self.campaign.source_sha256}
        if not manifest.is_file():
            strangers = sorted(path.name for path in self.out.iterdir() if path.name != LOCK_NAME)
            if strangers:
                raise UserError(f"--out {self.out}: is a folder that holds no campaign ({MANIFEST_NAME} missing, "
                                f"found {', '.join(strangers[:3])}); choose a new or empty folder")
        elif fresh:  # the folder's report is rewritten by the campaign's
            for name in (JOURNAL_NAME, RUNS_NAME):
                (self.out / name).unlink(missing_ok=True)
        else:
            try:
                found = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError) as error:
                raise UserError(f"--out {self.out}: {MANIFEST_NAME} is not readable ({error}); "
                                "start again with --fresh") from None
            if {name: found.get(name) for name in wanted} != wanted:
                raise UserError(
                    f"--out {self.out}: holds the results of another campaign spec (campaign {found.get('name')!r}, "
                    f"spec sha256 {str(found.get('source_sha256'))[:12]}, this one {self.campaign.name!r}, "
                    f"{self.campaign.source_sha256[:12]}); choose another --out, or --fresh to discard them")
        write_file(manifest, json.dumps(wanted, indent=2) + "\n")
        self._drop_cut_line()

    def _drop_cut_line(self) -> None:
        """Cut the journal after its last complete line (a kill may have cut the last one short)."""
        journal = self.out / JOURNAL_NAME
        if not journal.is_file():
            return
        with open(journal, "rb+") as handle:
            data = handle.read()
            if data and not data.endswith(b"\n"):
                handle.truncate(data.rfind(b"\n") + 1)

    def _journal_rows(self) -> Iterator[Row]:
        journal = self.out / JOURNAL_NAME
        with open(journal, encoding="utf-8") as handle:
            for number, line in enumerate(handle, 1):
                try:
                    row = json.loads(line)
                    if not isinstance(row, dict) or not isinstance(row.get("key"), str):
                        raise ValueError("not a row with a key")
                except ValueError as error:
                    raise UserError(f"{journal}, line {number}: is not a result row ({error}); "
                                    "start again with --fresh") from None
                yield row

    def rows(self) -> dict[str, Row]:
        """Every finished row in the journal, by key (the first row of a key counts)."""
        found: dict[str, Row] = {}
        for row in self._journal_rows():
            found.setdefault(str(row["key"]), row)
        return found

    def done_keys(self) -> set[str]:
        """The keys of the campaign's runs that finished (rows of other keys are not counted)."""
        wanted = {run.key for run in self.campaign.runs}
        return set(self.rows()) & wanted

    def add(self, run: Run, row: Mapping[str, object]) -> None:
        """Record ``run``'s finished ``row`` (it must carry the run's key): one journal line,
        flushed to the kernel before this returns. ValueError for a row that is not one of the run's
        or has a value that is not a scalar."""
        if row.get("key") != run.key:
            raise ValueError(f"run {run.index} (key {run.key}): its row has the key {row.get('key')!r}")
        plain = {column: _plain(value, column, run.key) for column, value in row.items()}
        self._journal.write(json.dumps(plain, separators=(",", ":")) + "\n")
        self._journal.flush()

    def write_parquet(self) -> Written:
        """Write ``OUT/runs.parquet``: the campaign's finished rows sorted by index, atomically."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        order = {run.key: run.index for run in self.campaign.runs}
        found = self.rows()
        rows = sorted((row for key, row in found.items() if key in order), key=lambda row: order[str(row["key"])])
        columns = list(rows[0]) if rows else ["index", "key", "seed"]
        columns += sorted({column for row in rows for column in row} - set(columns))
        table = pa.table({column: pa.array([row.get(column) for row in rows]) for column in columns})
        with staged_path(self.out / RUNS_NAME) as staged:
            pq.write_table(table, staged, compression=COMPRESSION)
        return Written(len(rows), sum(1 for row in rows if row.get("pass") is True), len(found) - len(rows))

    def close(self) -> None:
        """Close the journal and release the folder."""
        self._journal.close()
        self._lock.release()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
