"""Worst-case stack depth of a function of the Cortex-M4 build (docs/pil.md, "Stack").

A function's own frame comes from gcc's ``-fstack-usage`` (``.su`` files: bytes,
``static`` when the frame does not depend on run-time values), its callees from gcc's
``-fcallgraph-info=su`` (``.ci`` files, VCG edges). Library functions (libgcc's
``__aeabi_ldivmod``, picolibc's ``memset``...) have no ``.su``: their frames and callees
are read from the linked image's disassembly (``arm-none-eabi-objdump -d``: the bytes of
``push``/``stmdb sp!``/``vpush`` and ``sub sp``, the targets of ``bl`` and ``b.w``). The
worst case is the deepest path of the call graph; calls through pointers are not edges
(the cycle makes none) and recursion is an error.
"""
from __future__ import annotations

import re
import subprocess
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from tools.pil.build import tool

_SU_LINE = re.compile(r"^.*:\d+:\d+:(?P<name>\S+)\t(?P<bytes>\d+)\t(?P<kind>\S+)$")
_CI_EDGE = re.compile(r'edge: \{ sourcename: "(?P<source>[^"]+)" targetname: "(?P<target>[^"]+)"')
_FUNCTION = re.compile(r"^(?P<address>[0-9a-f]+) <(?P<name>[^>]+)>:$")
_INSTRUCTION = re.compile(r"^\s*[0-9a-f]+:\s+(?P<op>\S+)\s*(?P<args>[^@;]*)")
_CALL_TARGET = re.compile(r"^(?P<address>[0-9a-f]+) <[^>+]+>")
#: gcc's clones: ``harness_run.constprop.0`` in .ci and the image, ``harness_run.constprop`` in .su
_CLONE_SUFFIX = re.compile(r"\.\d+$")
_SYMBOL = re.compile(r"^(?P<address>[0-9a-f]+) [TtWw] (?P<name>\S+)$")
_REGISTER_RANGE = re.compile(r"[rds](\d+)-[rds](\d+)")


@dataclass(frozen=True)
class Frame:
    """A function's own stack bytes and where the figure comes from."""

    bytes: int
    source: str  # "su static", "su dynamic,bounded", "disassembly"


@dataclass(frozen=True)
class StackPath:
    """The deepest call path from a function: total bytes, the functions in call order."""

    total_bytes: int
    functions: tuple[str, ...]

    def describe(self, frames: Mapping[str, Frame]) -> str:
        return " -> ".join(f"{name} ({frames[name].bytes})" for name in self.functions)


def read_su(files: Iterable[Path]) -> dict[str, Frame]:
    """Frames of the ``-fstack-usage`` files (``file:line:col:name<TAB>bytes<TAB>kind`` lines)."""
    frames = {}
    for path in files:
        for line in path.read_text().splitlines():
            match = _SU_LINE.match(line)
            if match is None:
                raise ValueError(f"{path}: not a -fstack-usage line: {line!r}")
            frames[match["name"]] = Frame(int(match["bytes"]), f"su {match['kind']}")
    return frames


def _plain(name: str) -> str:
    """A .ci node's function name: static functions are ``path:name`` there, ``name`` in .su."""
    return _CLONE_SUFFIX.sub("", name.rsplit(":", 1)[-1])


def read_ci_edges(files: Iterable[Path]) -> dict[str, set[str]]:
    """Caller -> callees of the ``-fcallgraph-info`` files (``__builtin_`` names as called)."""
    edges: dict[str, set[str]] = {}
    for path in files:
        for match in _CI_EDGE.finditer(path.read_text()):
            edges.setdefault(_plain(match["source"]), set()).add(_plain(match["target"]))
    return edges


def _pushed_bytes(args: str) -> int:
    registers = args[args.find("{") + 1:args.find("}")].split(",")
    count = 0
    for register in (item.strip() for item in registers):
        span = _REGISTER_RANGE.fullmatch(register)
        count += int(span[2]) - int(span[1]) + 1 if span else 1
    return 4 * count


def _frame_bytes(op: str, args: str) -> int:
    """Stack bytes one instruction allocates (push, stmdb sp!, vpush, sub sp)."""
    if op in {"push", "push.w"} or (op.startswith("stmdb") and args.startswith("sp!")):
        return _pushed_bytes(args)
    if op == "vpush":
        return 2 * _pushed_bytes(args)  # d registers: 8 bytes each
    if op.startswith("sub") and args.replace(" ", "").startswith(("sp,#", "sp,sp,#")):
        return int(args.rsplit("#", 1)[1].strip(), 0)
    return 0


def disassembly_graph(elf: Path) -> tuple[dict[str, Frame], dict[str, set[str]]]:
    """Frames and direct callees (bl, b.w) of every function of the linked image, under
    each of its names (``__aeabi_dadd`` and ``__adddf3`` are one function)."""
    objdump = tool("arm-none-eabi-objdump", "binutils-arm-none-eabi")
    nm = tool("arm-none-eabi-nm", "binutils-arm-none-eabi")
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)], capture_output=True, text=True,
                          check=True).stdout  # fmt: skip
    symbols = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    frame_at: dict[int, int] = {}
    callees_at: dict[int, set[int]] = {}
    current = None
    for line in text.splitlines():
        header = _FUNCTION.match(line)
        if header is not None:
            current = int(header["address"], 16) & ~1
            frame_at[current], callees_at[current] = 0, set()
        elif current is not None and (instruction := _INSTRUCTION.match(line)) is not None:
            op, args = instruction["op"], instruction["args"].strip()
            frame_at[current] += _frame_bytes(op, args)
            target = _CALL_TARGET.match(args)
            if op in {"bl", "b.w", "blx"} and target is not None and int(target["address"], 16) != current:
                callees_at[current].add(int(target["address"], 16))
    names_at: dict[int, list[str]] = {}
    for line in symbols.splitlines():
        if (symbol := _SYMBOL.match(line)) is not None:
            names_at.setdefault(int(symbol["address"], 16) & ~1, []).append(_plain(symbol["name"]))
    frames: dict[str, Frame] = {}
    edges: dict[str, set[str]] = {}
    for address, names in names_at.items():
        callees = {names_at[callee][0] for callee in callees_at.get(address, ()) if callee in names_at}
        for name in names:
            frames[name] = Frame(frame_at.get(address, 0), "disassembly")
            edges[name] = callees
    return frames, edges


def deepest_path(function: str, frames: Mapping[str, Frame], edges: Mapping[str, set[str]]) -> StackPath:
    """The call path from ``function`` with the most stack bytes; ValueError on recursion or
    on a function with no known frame."""
    memo: dict[str, StackPath] = {}

    def walk(name: str, active: tuple[str, ...]) -> StackPath:
        if name in active:
            raise ValueError(f"recursion: {' -> '.join((*active, name))}")
        if name not in memo:
            if name not in frames:
                raise ValueError(f"no stack figure for {name} (called by {active[-1] if active else 'nobody'})")
            callees = [walk(callee, (*active, name)) for callee in sorted(edges.get(name, ()))]
            deepest = max(callees, key=lambda path: path.total_bytes, default=StackPath(0, ()))
            memo[name] = StackPath(frames[name].bytes + deepest.total_bytes, (name, *deepest.functions))
        return memo[name]

    return walk(function, ())


def merged_graph(su_files: Iterable[Path], ci_files: Iterable[Path], elf: Path,
                 wrapped: Iterable[str] = ()) -> tuple[dict[str, Frame], dict[str, set[str]]]:
    """gcc's frames and edges for the compiled sources, the disassembly's for the rest
    (``__builtin_memset`` is ``memset``; a call of a ``wrapped`` function, linked with
    ``-Wl,--wrap=NAME``, lands in ``__wrap_NAME``)."""
    frames, edges = disassembly_graph(elf)
    frames.update(read_su(su_files))
    renamed = {name: f"__wrap_{name}" for name in wrapped}
    for caller, callees in read_ci_edges(ci_files).items():
        plain = (callee.removeprefix("__builtin_") for callee in callees)
        edges[caller] = {renamed.get(callee, callee) for callee in plain}
    return frames, edges
