"""Sub-commands whose modules load only when the command line chooses them.

The ``ladder`` command's verbs (``tools/cli.py``) and ``ladder bench``'s benchmarks
(``tools/bench``) are tables of name -> (module, one-line help). :func:`add_commands`
adds them as argparse sub-commands: the help lists every name with its one line, and
only the chosen sub-command's module is imported, adds its options
(``add_arguments(parser)``) and becomes the namespace's ``command`` entry (its function
named ``entry``). So ``ladder --help`` imports no verb, and ``ladder VERB ...`` only
VERB's module (``ladder bench cli`` measures the start-up).
"""
from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

from tools.argtypes import help_text

#: name -> (module, one-line help)
CommandTable = dict[str, tuple[str, str]]


def load_command(module_name: str, parser: argparse.ArgumentParser, entry: str) -> Callable[..., Any]:
    """Import ``module_name``, let it add its options to ``parser`` (its docstring, without
    Sphinx markup, is the description) and return its function ``entry``."""
    module: ModuleType = importlib.import_module(module_name)
    parser.description = help_text(module.__doc__)
    module.add_arguments(parser)
    function: Callable[..., Any] = getattr(module, entry)
    return function


class _LazySubcommands(argparse._SubParsersAction):
    """The sub-parsers action that loads the chosen sub-command's module just before parsing its arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.modules: dict[str, str] = {}
        self.entry = "main"
        self.target = "_command"

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Sequence[Any] | str | None, option_string: str | None = None) -> None:
        name = values[0] if isinstance(values, list) else None
        module_name = self.modules.pop(name, None)  # popped: a second parse finds the options added
        if module_name is not None:
            chosen = self._name_parser_map[name]
            chosen.set_defaults(**{self.target: load_command(module_name, chosen, self.entry)})
        super().__call__(parser, namespace, values, option_string)


def add_commands(parser: argparse.ArgumentParser, commands: CommandTable, *, dest: str, metavar: str, entry: str,
                 target: str, required: bool = True) -> None:
    """Add ``commands`` as sub-commands of ``parser`` (the chosen name in ``dest``, the chosen
    module's function ``entry`` in ``target``), each module imported only when chosen."""
    action = parser.add_subparsers(dest=dest, metavar=metavar, required=required, action=_LazySubcommands)
    assert isinstance(action, _LazySubcommands)
    action.entry, action.target = entry, target
    for name, (module_name, one_line) in commands.items():
        action.add_parser(name, help=one_line)
        action.modules[name] = module_name
