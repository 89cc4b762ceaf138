"""tools.progress: the shared --quiet option and the tqdm bars on stderr."""
from __future__ import annotations

import argparse
import io

from progress_support import Terminal

from tools import progress


def test_a_bar_is_drawn_on_a_terminal_and_erased_at_the_end() -> None:
    terminal = Terminal()
    with progress.bar(total=3, desc="ladder vectors verify", unit="case", file=terminal) as shown:
        shown.update(3)
    drawn = terminal.getvalue()
    assert "ladder vectors verify:   0%|" in drawn and "0/3 [" in drawn
    assert drawn.endswith("\r")  # erased: the report that follows starts on a clean line


def test_no_bar_with_quiet_or_when_not_a_terminal() -> None:
    terminal, pipe = Terminal(), io.StringIO()
    with progress.bar(total=2, desc="quiet", unit="s", quiet=True, file=terminal) as shown:
        shown.update(2)
    with progress.bar(total=2, desc="pipe", unit="s", file=pipe) as shown:
        shown.update(2)
    assert terminal.getvalue() == "" and pipe.getvalue() == ""


def test_stdout_lines_keep_their_text_while_a_bar_is_drawn(capsys) -> None:
    terminal = Terminal()
    with progress.bar(total=1, desc="bench", unit="benchmark", file=terminal) as shown:
        print("== ladder bench cli")
        shown.update(1)
    assert capsys.readouterr().out == "== ladder bench cli\n"
    assert "bench" in terminal.getvalue()


def test_quiet_counts_before_or_after_a_nested_command() -> None:
    parser = argparse.ArgumentParser()
    progress.add_quiet_argument(parser)
    nested = parser.add_subparsers(dest="name").add_parser("cli")
    progress.add_quiet_argument(nested, default=argparse.SUPPRESS)
    assert progress.is_quiet(parser.parse_args(["--quiet", "cli"]))
    assert progress.is_quiet(parser.parse_args(["cli", "--quiet"]))
    assert not progress.is_quiet(parser.parse_args(["cli"]))
