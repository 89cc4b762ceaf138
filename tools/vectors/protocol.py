"""Running an implementation on a case: in process, or an executable over the harness
line protocol (docs/vectors.md, "Harness protocol", version 1).

The protocol, host to harness (ASCII lines, LF):

- ``RESET <case> <name>=<decimal> ...``: start a case, parameters in declared order;
- one line of input fields per cycle (the format of ``inputs.hex`` rows);
- ``END`` after the last cycle of a case. End of input: the harness exits, status 0.

Harness to host: ``READY`` after RESET, one line of output fields per input line,
``DONE`` after END, or ``ERROR <text>`` instead of any answer (the host stops). Lines
starting with ``#`` are ignored (debug output). The host may send cycle lines ahead (at most
``BATCH_BYTES`` unanswered): a harness answers each line in order and flushes each answer,
it never waits for more input before answering.
"""
from __future__ import annotations

import operator
import os
import selectors
import signal
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import IO, Protocol

from tools.vectors.spec import Case, CycleSpec, RowError, format_row, parse_row

RESET, READY, END, DONE, ERROR = "RESET", "READY", "END", "DONE", "ERROR"
_STDERR_TAIL_CHARS = 2000
#: most bytes of cycle lines sent before their answers are read: well below a pipe's
#: capacity (64 KiB on Linux, 16 KiB on macOS), so the host's write never waits for the
#: harness and the two can never block each other
BATCH_BYTES = 4096


class Implementation(Protocol):
    """An in-process implementation of a cycle: ``reset`` at the start of each case with
    the raw parameter values, then ``step`` once per cycle with the raw input values (in
    the spec's column order), returning the raw output values (same order)."""

    def reset(self, params: Mapping[str, int]) -> None: ...

    def step(self, inputs: tuple[int, ...]) -> Sequence[int]: ...


class ImplementationError(RuntimeError):
    """The implementation cannot be run: not found, crashed, timed out, or broke the
    protocol; the message says which, where (case, cycle) and what it printed. The
    ``ladder`` command prints ``user_message`` and exits with ``exit_code`` 3."""

    exit_code = 3

    @property
    def user_message(self) -> str:
        return f"the implementation cannot be run: {self}"


def run_case(implementation: Implementation | Executable, spec: CycleSpec,
             case: Case) -> list[tuple[int, ...]]:
    """The output rows of ``implementation`` on ``case``'s inputs, one per cycle."""
    if isinstance(implementation, Executable):
        return implementation.run_case(spec, case)
    return _run_in_process(implementation, spec, case)


def label(implementation: Implementation | Executable) -> str:
    """A short name of the implementation for reports."""
    if isinstance(implementation, Executable):
        return implementation.name
    return f"python {type(implementation).__module__}.{type(implementation).__qualname__}"


def _run_in_process(implementation: Implementation, spec: CycleSpec,
                    case: Case) -> list[tuple[int, ...]]:
    name = label(implementation)
    try:
        implementation.reset(dict(case.params))
    except Exception as error:  # the implementation's own bug: report, do not trace
        raise ImplementationError(f"{name}: reset of case '{case.name}' raised "
                                  f"{type(error).__name__}: {error}") from error
    rows = []
    for cycle, inputs in enumerate(case.inputs):
        where = f"cycle {cycle} of case '{case.name}'"
        try:
            outputs = implementation.step(tuple(inputs))
        except Exception as error:
            raise ImplementationError(f"{name}: step raised {type(error).__name__} at "
                                      f"{where}: {error}") from error
        try:
            rows.append(checked_outputs(spec, outputs))
        except ValueError as error:
            raise ImplementationError(f"{name}: step's answer at {where}: {error}") from None
    return rows


def checked_outputs(spec: CycleSpec, outputs: Sequence[int]) -> tuple[int, ...]:
    """``outputs`` as a tuple of ints, one per output column, each fitting its word;
    raises ValueError saying what is wrong."""
    try:
        values = tuple(operator.index(value) for value in outputs)
    except TypeError:
        raise ValueError(f"{outputs!r} is not a sequence of integers") from None
    if len(values) != len(spec.outputs):
        raise ValueError(f"{len(values)} values, expected {len(spec.outputs)} "
                         f"({' '.join(column.name for column in spec.outputs)})")
    for column, value in zip(spec.outputs, values):
        if not column.fits(value):
            raise ValueError(f"column '{column.name}': {value} does not fit its "
                             f"{column.type_name} word")
    return values


class Executable:
    """A harness program driven over the line protocol: one process for all cases of a
    run, at most ``timeout_s`` seconds for each answer; ``name`` labels it in reports
    (default: the command line). Use it as a context manager; leaving the block closes
    its input and waits for exit status 0."""

    def __init__(self, command: Sequence[str], timeout_s: float = 10.0,
                 name: str | None = None) -> None:
        if not command:
            raise ValueError("empty harness command")
        self.command = [os.fspath(part) for part in command]
        self.timeout_s = timeout_s
        self.name = name or subprocess.list2cmdline(self.command)
        self._process: subprocess.Popen[bytes] | None = None
        self._stderr: IO[bytes] | None = None
        self._selector: selectors.BaseSelector | None = None
        self._buffer = bytearray()

    def __enter__(self) -> Executable:
        self._stderr = tempfile.TemporaryFile()
        try:
            self._process = subprocess.Popen(self.command, stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=self._stderr,
                                             bufsize=0)
        except FileNotFoundError:
            self._release()
            raise ImplementationError(f"cannot start harness '{self.command[0]}': not "
                                      "found; build it or give its path") from None
        except PermissionError:
            self._release()
            raise ImplementationError(f"cannot start harness '{self.command[0]}': not "
                                      "executable (chmod +x?)") from None
        except OSError as error:
            self._release()
            raise ImplementationError(f"cannot start harness '{self.command[0]}': "
                                      f"{error.strerror}") from None
        self._selector = selectors.DefaultSelector()
        assert self._process.stdout is not None
        self._selector.register(self._process.stdout, selectors.EVENT_READ)
        return self

    def __exit__(self, exc_type: object, exc: object, traceback: object) -> None:
        if exc_type is not None:
            self._kill()
            self._release()
            return
        process = self._running()
        assert process.stdin is not None
        try:
            process.stdin.close()
            process.wait(timeout=self.timeout_s)
        except (BrokenPipeError, subprocess.TimeoutExpired):
            raise self._failure("did not exit after the end of its input") from None
        if process.returncode != 0:
            raise self._failure("failed after the last case")
        self._release()

    def run_case(self, spec: CycleSpec, case: Case) -> list[tuple[int, ...]]:
        """The output rows of the harness on ``case``'s inputs. Cycle lines go out in
        batches of at most ``BATCH_BYTES`` (pipes hold them), each batch answered line
        by line before the next is sent."""
        params = "".join(f" {column.name}={case.params[column.name]}"
                         for column in spec.parameters)
        reset = f"RESET of case '{case.name}'"
        self._send(f"{RESET} {case.name}{params}\n", reset)
        self._answer(reset, expected=READY)
        lines = [format_row(spec.inputs, inputs) + "\n" for inputs in case.inputs]
        rows: list[tuple[int, ...]] = []
        while len(rows) < len(lines):
            first = len(rows)
            end, size = first + 1, len(lines[first])
            while end < len(lines) and size + len(lines[end]) <= BATCH_BYTES:
                size += len(lines[end])
                end += 1
            self._send("".join(lines[first:end]), f"cycle {first} of case '{case.name}'")
            for cycle in range(first, end):
                where = f"cycle {cycle} of case '{case.name}'"
                answer = self._answer(where)
                try:
                    rows.append(parse_row(spec.outputs, answer))
                except RowError as error:
                    raise self._failure(f"protocol error: answer {answer!r} to {where}: "
                                        f"{error}") from None
        done = f"END of case '{case.name}'"
        self._send(END + "\n", done)
        self._answer(done, expected=DONE)
        return rows

    def _send(self, text: str, where: str) -> None:
        process = self._running()
        assert process.stdin is not None
        data = memoryview(text.encode("ascii"))
        try:
            while data:  # a pipe may take part of a write
                data = data[os.write(process.stdin.fileno(), data):]
        except BrokenPipeError:
            raise self._failure(f"exited before answering {where}") from None

    def _answer(self, where: str, expected: str | None = None) -> str:
        """The next answer line (which must be ``expected`` if given)."""
        answer = self._read_answer(where)
        if answer == ERROR or answer.startswith(ERROR + " "):
            raise self._failure(f"reported an error at {where}: {answer[len(ERROR):].strip()}")
        if expected is not None and answer != expected:
            raise self._failure(f"protocol error: answered {answer!r} to {where}, "
                                f"expected {expected!r}")
        return answer

    def _read_answer(self, where: str) -> str:
        """The next line that is not a '#' comment, without its line end."""
        process = self._running()
        assert process.stdout is not None and self._selector is not None
        deadline = time.monotonic() + self.timeout_s
        while True:
            end = self._buffer.find(b"\n")
            if end >= 0:
                line = self._buffer[:end].decode("ascii", errors="replace").rstrip("\r")
                del self._buffer[:end + 1]
                if not line.startswith("#"):
                    return line
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._selector.select(remaining):
                raise self._failure(f"timeout: no answer to {where} within "
                                    f"{self.timeout_s:g} s (hung, or waiting for input?)")
            chunk = os.read(process.stdout.fileno(), 65536)
            if not chunk:
                raise self._failure(f"exited before answering {where}")
            self._buffer += chunk

    def _running(self) -> subprocess.Popen[bytes]:
        if self._process is None:
            raise RuntimeError("Executable used outside its 'with' block")
        return self._process

    def _failure(self, problem: str) -> ImplementationError:
        """The error to raise, with the exit status and the end of stderr; the process
        is ended first."""
        process = self._running()
        if process.poll() is None:
            try:
                process.wait(timeout=0.2)  # a crashing process may still be exiting
            except subprocess.TimeoutExpired:
                pass
        status = process.poll()
        self._kill()
        details = ""
        if status is not None and status != 0:
            details = f"; exit status {status}{_signal_name(status)}"
        stderr = self._stderr_text()
        if stderr:
            details += f"; its stderr ends with:\n{stderr}"
        self._release()
        return ImplementationError(f"harness '{self.name}' {problem}{details}")

    def _stderr_text(self) -> str:
        if self._stderr is None:
            return ""
        self._stderr.seek(0, os.SEEK_END)
        size = self._stderr.tell()
        self._stderr.seek(max(0, size - _STDERR_TAIL_CHARS))
        return self._stderr.read().decode("utf-8", errors="replace").strip()

    def _kill(self) -> None:
        process = self._process
        if process is not None and process.poll() is None:
            process.kill()
            process.wait()

    def _release(self) -> None:
        """Closes pipes, selector and the stderr file (the process has ended)."""
        if self._selector is not None:
            self._selector.close()
            self._selector = None
        if self._process is not None:
            for stream in (self._process.stdin, self._process.stdout):
                if stream is not None:
                    try:
                        stream.close()
                    except BrokenPipeError:
                        pass
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None


def _signal_name(status: int) -> str:
    """`` (SIGSEGV)`` for a process killed by a signal (negative status), else ''."""
    try:
        return f" ({signal.Signals(-status).name})" if status < 0 else ""
    except ValueError:
        return ""
