"""The one atomic writer (can_io/files.py): modes under the umask, nothing half-written,
no temporary file left, output locations refused before any work."""
from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from can_io.files import (
    PARTIAL_SUFFIX, OutputError, StagedFile, check_output_location, staged_folder, staged_path, write_file,
)
from can_io.errors import BusFaultError
from can_io.nodes.frames import Frame
from can_io.nodes.trace import TraceWriter


@pytest.fixture
def umask() -> Iterator[None]:
    previous = os.umask(0o022)
    os.umask(previous)
    yield
    os.umask(previous)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize(("mask", "file_mode", "folder_mode"), [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700)])
def test_files_and_folders_get_the_umask_mode(tmp_path: Path, umask: None, mask: int, file_mode: int,
                                              folder_mode: int) -> None:
    os.umask(mask)
    write_file(tmp_path / "a.json", "{}")
    with staged_path(tmp_path / "b.png") as temporary:
        temporary.write_bytes(b"png")
    with staged_folder(tmp_path / "run") as folder:
        write_file(folder / "metrics.json", "{}")
    with TraceWriter(tmp_path / "t.log") as writer:
        writer.record(0.0, Frame(0x100, b"\x01"))
    for name in ("a.json", "b.png", "run/metrics.json", "t.log"):
        assert _mode(tmp_path / name) == file_mode, name
    assert _mode(tmp_path / "run") == folder_mode
    assert not list(tmp_path.rglob(f"*{PARTIAL_SUFFIX}*"))


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "plot.png"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), staged_path(target) as temporary:
        temporary.write_bytes(b"half")
        raise RuntimeError("the renderer failed")
    assert target.read_bytes() == b"old" and sorted(tmp_path.iterdir()) == [target]
    staged = StagedFile(target)
    staged.path.write_bytes(b"new")
    staged.commit()
    assert target.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [target]


def test_a_staged_folder_replaces_the_old_one_only_when_complete(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with staged_folder(out) as folder:
        (folder / "first").write_text("1")
    with pytest.raises(KeyboardInterrupt), staged_folder(out) as folder:
        (folder / "second").write_text("2")
        raise KeyboardInterrupt
    assert [path.name for path in out.iterdir()] == ["first"] and [path.name for path in tmp_path.iterdir()] == ["run"]
    with staged_folder(out) as folder:
        (folder / "second").write_text("2")
    assert [path.name for path in out.iterdir()] == ["second"] and [path.name for path in tmp_path.iterdir()] == ["run"]


def test_an_error_of_the_work_in_a_staged_folder_is_not_called_a_write_error(tmp_path: Path) -> None:
    """BusFaultError is an OSError: it must reach the caller as it is (exit 3, its own advice)."""
    out = tmp_path / "run"
    with pytest.raises(BusFaultError, match="vcan0 is gone"), staged_folder(out) as folder:
        (folder / "half").write_text("1")
        raise BusFaultError("vcan0 is gone")
    assert list(tmp_path.iterdir()) == []


def test_a_trace_is_kept_on_interruption_and_discarded_on_failure(tmp_path: Path) -> None:
    kept, failed = tmp_path / "kept.log", tmp_path / "failed.log"
    with pytest.raises(KeyboardInterrupt), TraceWriter(kept) as writer:
        writer.record(0.0, Frame(0x100, b"\x01"))
        raise KeyboardInterrupt
    with pytest.raises(RuntimeError), TraceWriter(failed) as writer:
        writer.record(0.0, Frame(0x100, b"\x01"))
        raise RuntimeError("the run failed")
    assert [path.name for path in tmp_path.iterdir()] == ["kept.log"] and "100#01" in kept.read_text()


def test_output_locations_are_refused_with_what_is_wrong(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cases = [
        (blocker / "sub", True, f"--out {blocker / 'sub'}: {blocker} is a file; choose a path in a folder"),
        (blocker, True, f"--out {blocker}: is a file; give a folder"),
        (tmp_path, False, f"--out {tmp_path}: is a folder; give a file name"),
        (Path("/proc/x"), True, "--out /proc/x: is on a kernel file system"),
    ]
    for path, folder, message in cases:
        with pytest.raises(OutputError) as refused:
            check_output_location(path, "--out", folder=folder)
        assert str(refused.value).startswith(message) and "\n" not in str(refused.value)
    assert check_output_location(tmp_path / "new" / "deeper", "--out", folder=True) == tmp_path / "new" / "deeper"
    assert sorted(tmp_path.iterdir()) == [blocker]  # a check writes nothing
