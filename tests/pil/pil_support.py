"""Helpers of the pil tier's tests (tests/pil): ``ladder`` in process."""
from __future__ import annotations

import contextlib
import io

import tools.cli


def ladder(*args: object) -> tuple[int, str, str]:
    """``ladder ARGS`` in process: (exit code, stdout, stderr); never a traceback."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = tools.cli.main([str(arg) for arg in args])
    assert "Traceback" not in err.getvalue()
    return code, out.getvalue(), err.getvalue()
