"""Support of the vector tests: doubles of the example low-pass (tools/vectors/iir.py),
served over the harness protocol when run as a script
(``python vectors_support.py ties_to_even|commented``), the gcc requirement, and a case
folder's manifest edited in place."""
from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Callable, Mapping
from fractions import Fraction
from pathlib import Path

from tools.vectors.harness import serve
from tools.vectors.iir import SPEC, IirLowpass


class TiesToEvenIir:
    """The low-pass written independently with the classic slip: the state is
    requantized with Python's round(), which sends ties to even instead of to +inf."""

    def reset(self, params: Mapping[str, int]) -> None:
        self.alpha, self.state, self.saturations = params["alpha"], params["initial"], 0

    def step(self, inputs: tuple[int, ...]) -> tuple[int, int, int]:
        (sample,) = inputs
        error = sample * 256 - self.state  # |error| < 2^24: never saturates
        self.state = round(Fraction(self.state * 32768 + self.alpha * error, 32768))
        output = (self.state + 128) >> 8
        if output > 32767:
            output = 32767
            self.saturations += 1
        return output, self.state, self.saturations


def require_gcc() -> None:
    """Fails (never skips) the calling test when gcc is missing."""
    import pytest

    if shutil.which("gcc") is None:
        pytest.fail("gcc not found on PATH: the C harness tests need it (Debian: apt-get "
                    "install gcc); they never skip")


def double_command(kind: str) -> list[str]:
    """The command line that serves the double ``kind`` over the protocol."""
    return [sys.executable, str(Path(__file__).resolve()), kind]


def edit_manifest(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    """``corrupt(folder)``: the case folder's manifest.json read, changed by ``edit`` and
    written back (compact JSON; the data files and their hashes stay)."""
    def corrupt(folder: Path) -> None:
        manifest = json.loads((folder / "manifest.json").read_text())
        edit(manifest)
        (folder / "manifest.json").write_text(json.dumps(manifest))
    return corrupt


class CommentingWriter:
    """An answer stream that puts a '#' debug line before every answer."""

    def __init__(self, stream) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        self.stream.write("# debug: about to answer\n" + text)

    def flush(self) -> None:
        self.stream.flush()


if __name__ == "__main__":
    if sys.argv[1:] == ["ties_to_even"]:
        sys.exit(serve(TiesToEvenIir(), SPEC, sys.stdin, sys.stdout))
    if sys.argv[1:] == ["commented"]:
        sys.exit(serve(IirLowpass(), SPEC, sys.stdin, CommentingWriter(sys.stdout)))
    sys.exit(f"usage: {sys.argv[0]} ties_to_even|commented")
