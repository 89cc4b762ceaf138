"""Processes whose output is read line by line: the `ladder ecu` process of a two-process
`ladder hil`, and (in the vcan tier) the can-utils peers."""
from __future__ import annotations

import ctypes
import queue
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from tools import interrupt
from tools.errors import UserError

CHILD_EXIT_TIMEOUT_S = 30.0
#: prctl option: the signal a process gets when its parent ends (linux/prctl.h)
PR_SET_PDEATHSIG = 1


def end_process(process: subprocess.Popen, timeout_s: float = 5.0) -> None:
    """Terminate ``process`` if it still runs, kill it after ``timeout_s`` s, and reap it."""
    if process.poll() is None:
        process.terminate()
    try:
        process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


class LineProcess:
    """A running program whose standard output a thread reads into a queue of lines
    (None once it has ended); ``popen`` goes to ``subprocess.Popen``."""

    def __init__(self, command: list[str], **popen: Any) -> None:
        self.command = command
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, **popen)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def read_line(self, timeout_s: float) -> str | None:
        """Next line of output, or None once the program has ended or after ``timeout_s`` s."""
        try:
            return self.lines.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def stop(self) -> None:
        """Terminate the program (if still running), reap it, close its pipes."""
        end_process(self.process)
        self._reader.join(timeout=5)
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()


class LadderProcess(LineProcess):
    """`ladder ARGV...` in a child process (this interpreter), its output lines collected.

    It runs in its own session (a Ctrl-C in the terminal reaches the parent only, which
    stops it) and receives SIGTERM when the parent dies, even by SIGKILL (Linux:
    ``PR_SET_PDEATHSIG``), so it never outlives the run."""

    def __init__(self, argv: list[str]) -> None:
        super().__init__([sys.executable, "-m", "tools.cli", *argv], start_new_session=True,
                         preexec_fn=_terminate_with_parent)
        self.name = f"the `ladder {argv[0]}` process"
        self.interrupted = False
        self._ready = ""

    def wait_ready(self, ready: str, timeout_s: float) -> None:
        """Wait for the line that starts with ``ready``; UserError (exit 3) if it does not come."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                line = self.lines.get(timeout=remaining)
            except queue.Empty:
                break
            if line is None:
                raise UserError(f"{self.name} ended before it was ready (exit {self.process.wait()})", 3)
            if line.startswith(ready):
                self._ready = ready
                return
        raise UserError(f"{self.name} was not ready within {timeout_s:g} s", 3)

    def finish(self) -> list[str]:
        """Wait for the process; its output lines after the ready line (UserError if it failed)."""
        try:
            code = self.process.wait(timeout=CHILD_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise UserError(f"{self.name} did not end within {CHILD_EXIT_TIMEOUT_S:g} s after the run", 3) from None
        self._reader.join(timeout=5)
        lines = []
        while (line := self.lines.get()) is not None:
            if not (self._ready and line.startswith(self._ready)):
                lines.append(line)
        if code != 0 and not (self.interrupted and code == interrupt.exit_code(signal.SIGTERM)):
            raise UserError(f"{self.name} failed (exit {code}); its error is printed above", 3)
        return lines

    def interrupt(self) -> None:
        """Stop the process as a stop signal stops a verb: it reports what it ran."""
        if self.process.poll() is None:
            self.interrupted = True
            self.process.send_signal(signal.SIGTERM)


def _terminate_with_parent() -> None:
    """In the child, before it runs: SIGTERM when the parent ends (Linux; elsewhere the
    parent's own stop handling ends it)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
