"""Help texts of every verb, action and benchmark: plain text (no Sphinx markup), the lever
profiles listed where a scenario is taken, one spelling for the shared options."""
from __future__ import annotations

import argparse
import re

import pytest

from plant_emulator.lever import NAMED_PROFILES
from tools import argtypes, cli
from tools.bench import BENCHMARKS
from tools.commands import load_command

#: Sphinx roles and double backquotes, which a terminal shows as noise
MARKUP = re.compile(r":[a-z]+:`|``")


def actions_of(module_name: str) -> list[str]:
    """The names of the sub-commands a verb's module adds (tables generate, trace report, ...)."""
    parser = argparse.ArgumentParser()
    load_command(module_name, parser, "main")
    return [name for action in parser._actions if isinstance(action, argparse._SubParsersAction)
            for name in action.choices]


COMMANDS = ([[]] + [[verb] for verb in cli.VERBS]
            + [[verb, action] for verb in ("tables", "vectors", "trace") for action in actions_of(cli.VERBS[verb][0])]
            + [["bench", name] for name in BENCHMARKS])


def help_of(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as stopped:
        cli.main([*argv, "--help"])
    assert stopped.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda argv: " ".join(argv) or "ladder")
def test_help_is_plain_text(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    text = help_of(argv, capsys)
    assert text.startswith(f"usage: {' '.join(['ladder', *argv])} ")  # its own help, not its parent's
    assert not MARKUP.search(text), MARKUP.search(text)


def test_markup_becomes_plain_backquotes() -> None:
    assert argtypes.help_text("see :func:`~tools.bench.timings`, :mod:`tools.trace` and ``ladder``") == \
        "see `timings`, `tools.trace` and `ladder`"


@pytest.mark.parametrize("argv", [["run"], ["hil"], ["plant"]])
def test_every_verb_with_a_scenario_lists_the_profiles(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    text = " ".join(help_of(argv, capsys).split())  # argparse wraps the lines
    assert "--scenario FILE" in text
    for name in NAMED_PROFILES:
        assert name in text


def test_every_profile_has_a_summary() -> None:
    assert set(argtypes.PROFILE_SUMMARIES) == set(NAMED_PROFILES)
    assert argtypes.DEFAULT_PROFILE in NAMED_PROFILES


@pytest.mark.parametrize("argv", [argv for argv in COMMANDS if argv[:1] != ["run"] and argv[:2] != ["bench", "trace"]
                                  and argv[:1] != ["trace"]], ids=lambda argv: " ".join(argv) or "ladder")
def test_one_spelling_for_the_shared_options(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Output locations are --out (a folder or a file), --trace, --json, --html; a seed is N, seconds S."""
    text = help_of(argv, capsys)
    assert "--output" not in text
    assert "--seed SEED" not in text and not re.search(r"--duration (?!S\b)[A-Z]", text)


def test_descriptions_keep_paragraphs_list_items_and_examples() -> None:
    parser = argtypes.OneLineParser(prog="demo", description=(
        "First paragraph, long enough to be wrapped by the formatter at forty columns.\n\n"
        "Items:\n- one item that is long enough to wrap onto a second line here\n- two\n\n"
        "  demo --example   kept as written"))
    parser.formatter_class = lambda prog: argtypes.DocstringHelpFormatter(prog, width=40)
    text = parser.format_help()
    assert "\n- one item that is long enough to wrap\n  onto a second line here\n- two\n" in text
    assert "\n  demo --example   kept as written\n" in text
    assert "Items:\n- one" in text  # a list item starts its own line
    assert all(len(line) <= 40 for line in text.splitlines() if "kept as written" not in line)


def test_bench_trace_help_lists_its_commands_one_a_line(capsys: pytest.CaptureFixture[str]) -> None:
    text = help_of(["bench", "trace"], capsys)
    assert "\n- `ladder trace report LOG --quiet`" in text
    assert "\n- `python -m cantools decode DBC < LOG`" in text
