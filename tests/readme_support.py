"""The README's shell examples: found in its fenced blocks, run verbatim with the repo's
interpreter as `ladder` (tests/test_readme.py, tests/vcan/test_readme_over_vcan.py)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: a fenced shell block of the README: ```sh ... ```
SHELL_BLOCK = re.compile(r"^```(?:sh|bash)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def example_lines(text: str | None = None) -> list[str]:
    """Every line of the README's shell blocks that starts with `ladder` or `make`, in order."""
    text = README.read_text(encoding="utf-8") if text is None else text
    return [line.strip() for block in SHELL_BLOCK.findall(text) for line in block.splitlines()
            if line.split(maxsplit=1)[:1] in (["ladder"], ["make"])]


def run_verbatim(lines: list[str], cwd: Path, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """Run ``lines`` as one bash script in ``cwd`` (stopping at the first that fails, then
    waiting for the ones sent to the background), `ladder` being this interpreter's
    ``python -m tools.cli`` on this repo."""
    shim = cwd / ".bin"
    shim.mkdir()
    (shim / "ladder").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m tools.cli "$@"\n', encoding="utf-8")
    (shim / "ladder").chmod(0o755)
    script = "\n".join(["set -euo pipefail", *lines, 'for job in $(jobs -p); do wait "$job"; done'])
    environment = {**os.environ, "PATH": f"{shim}{os.pathsep}{os.environ['PATH']}",
                   "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    return subprocess.run(["bash", "-c", script], cwd=cwd, env=environment, capture_output=True, text=True,
                          timeout=timeout_s, check=False)
