"""The project's one atomic file writer, the check of an output location, and the one file hash
(:func:`sha256_of`: traces, parameter files and tables are named by it).

Every file a command writes (traces, reports, plots, metrics, generated tables, build
manifests) goes through :class:`StagedFile`: it is written to a hidden temporary file
beside its target (``.NAME.XXXXXXXX.partial``), flushed to disk (fsync), given the mode
a plain ``open`` would give it (0666 & ~umask: 0644 under umask 022, 0600 under 077),
renamed over the target and the folder fsynced; on failure the temporary file is
removed. So a reader sees the old file or the whole new one, never a half-written one.

It lives in ``can_io`` (the lowest layer that writes files: the trace writer) so that
``tools`` uses the same one; ``firmware_ref`` and ``plant_emulator`` write no files.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path

from can_io.errors import CanIoError

#: the suffix of every temporary file (tests look for leftovers by it)
PARTIAL_SUFFIX = ".partial"
#: folders whose file systems are the kernel's, not storage
VIRTUAL_FILE_SYSTEMS = ("/proc", "/sys", "/dev")

_umask_lock = threading.Lock()


class OutputError(CanIoError):
    """An output file or folder that cannot be written where it was asked for; ``reason``
    is the system's word for why (``No space left on device``), or the whole message."""

    def __init__(self, message: str, reason: str | None = None) -> None:
        super().__init__(message)
        self.reason = message if reason is None else reason


def file_mode(folder: bool = False) -> int:
    """The mode of a new file (0o666 & ~umask) or ``folder`` (0o777 & ~umask) under the
    current umask."""
    with _umask_lock:  # reading the umask means setting it; no other thread may see the temporary 0o077
        mask = os.umask(0o077)
        os.umask(mask)
    return (0o777 if folder else 0o666) & ~mask


def _fsync_folder(folder: Path) -> None:
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass  # some file systems cannot sync a folder; the rename is done all the same
    finally:
        os.close(handle)


def _cannot_write(target: Path, error: OSError) -> OutputError:
    reason = error.strerror or str(error)
    return OutputError(f"cannot write {target}: {reason}; choose a writable path", reason)


class StagedFile:
    """A file being written at ``path`` (hidden, beside ``target``) until :meth:`commit`
    puts it in place or :meth:`discard` removes it. OutputError when the folder does
    not take the temporary file."""

    def __init__(self, target: str | os.PathLike[str]) -> None:
        self.target = Path(target)
        try:
            handle, name = tempfile.mkstemp(prefix=f".{self.target.name}.", suffix=PARTIAL_SUFFIX,
                                            dir=self.target.parent)
        except OSError as error:
            raise _cannot_write(self.target, error) from None
        os.close(handle)
        self.path = Path(name)
        self._open = True

    def commit(self) -> None:
        """fsync the written file, give it the umask's mode, rename it over the target,
        fsync the folder. The file must be closed by its writer first."""
        if not self._open:
            return
        try:
            handle = os.open(self.path, os.O_RDONLY)
            try:
                os.fsync(handle)
            finally:
                os.close(handle)
            os.chmod(self.path, file_mode())
            os.replace(self.path, self.target)
        except OSError as error:
            self.discard()
            raise _cannot_write(self.target, error) from None
        self._open = False
        _fsync_folder(self.target.parent)

    def discard(self) -> None:
        """Remove the temporary file; the target stays as it was."""
        self._open = False
        self.path.unlink(missing_ok=True)


@contextlib.contextmanager
def staged_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """The path to write ``target``'s content to (python-can writers, ``savefig``): put in
    place when the block ends normally, removed when it ends by an exception."""
    staged = StagedFile(target)
    try:
        yield staged.path
    except BaseException:
        staged.discard()
        raise
    staged.commit()


@contextlib.contextmanager
def staged_folder(target: str | os.PathLike[str]) -> Iterator[Path]:
    """A hidden folder beside ``target`` to fill (``.NAME.XXXXXXXX.partial``): when the
    block ends normally it replaces ``target`` (a previous folder of that name is removed
    once the new one is in place, and put back if the rename fails); when it ends by an
    exception it is removed and ``target`` stays as it was. OutputError when it cannot be
    created or renamed."""
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=PARTIAL_SUFFIX, dir=target.parent))
    except OSError as error:
        raise _cannot_write(target, error) from None
    retired = staging.with_suffix(".old")
    try:
        yield staging  # an error of the caller's work passes through as it is
        try:  # only the folder's own operations are reported as "cannot write"
            os.chmod(staging, file_mode(folder=True))
            if target.exists():
                target.rename(retired)
            try:
                staging.rename(target)
            except OSError:
                if retired.exists():  # put the previous version back
                    retired.rename(target)
                raise
            _fsync_folder(target.parent)
        except OSError as error:
            raise _cannot_write(target, error) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        shutil.rmtree(retired, ignore_errors=True)


def write_files(outputs: Mapping[Path, str | bytes]) -> None:
    """Write every file (text as UTF-8), creating their folders: all are staged first and
    renamed only when all are written, so none is left half-written. OutputError naming
    the file that could not be written; when writing fails, none is put in place (a rename
    that fails leaves the files renamed before it in place)."""
    staged: list[StagedFile] = []
    try:
        for target, content in outputs.items():
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise _cannot_write(target, error) from None
            staged.append(StagedFile(target))
            try:
                staged[-1].path.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
            except OSError as error:
                raise _cannot_write(target, error) from None
        for file in staged:
            file.commit()
    except BaseException:
        for file in staged:
            file.discard()
        raise


def write_file(target: Path, content: str | bytes) -> None:
    """Write one file atomically (:func:`write_files`)."""
    write_files({target: content})


def check_output_location(path: str | os.PathLike[str], option: str, folder: bool = False) -> Path:
    """Refuse, before any work, an output that cannot be written: ``path`` (a file, or with
    ``folder`` a folder that is created if missing) under a file ("X is a file"), in a
    folder this process may not write, or on a kernel file system (/proc, /sys, /dev).
    ``option`` names it in the message (``--out``). Returns ``path``."""
    path = Path(path)
    where = f"{option} {path}"
    if path.is_dir() and not folder:
        raise OutputError(f"{where}: is a folder; give a file name")
    if path.exists() and not path.is_dir() and folder:
        raise OutputError(f"{where}: is a file; give a folder (or a new name)")
    resolved = path.resolve()
    if any(resolved == Path(root) or Path(root) in resolved.parents for root in VIRTUAL_FILE_SYSTEMS):
        raise OutputError(f"{where}: is on a kernel file system ({resolved}); choose a folder on disk")
    ancestor = path.parent if not (folder and path.is_dir()) else path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise OutputError(f"{where}: {ancestor} is a file; choose a path in a folder")
    if not os.access(ancestor if ancestor.exists() else Path.cwd(), os.W_OK | os.X_OK):
        raise OutputError(f"{where}: folder {ancestor} is not writable; choose a writable folder")
    return path


def sha256_of(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (OSError as reading raises it)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
