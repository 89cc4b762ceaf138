"""A stand-in for a user's terminal, for the tests of progress bars (tools.progress)."""
from __future__ import annotations

import io


class Terminal(io.StringIO):
    """A text stream that says it is a terminal, as a user's stderr does: tqdm draws on it."""

    def isatty(self) -> bool:
        return True
