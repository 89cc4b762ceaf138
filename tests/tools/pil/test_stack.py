"""The worst-case stack analysis (tools/pil/stack.py) on gcc's and objdump's text forms:
frames from .su lines and from the prologue's push/sub sp, edges from .ci files, the
deepest path, recursion and a missing frame as errors."""
from __future__ import annotations

from pathlib import Path

import pytest

from tools.pil import stack
from tools.pil.stack import Frame


@pytest.mark.parametrize(("op", "args", "allocated"), [
    ("push", "{r4, r5, r6, lr}", 16),
    ("push.w", "{r4, r5, r6, r7, r8, r9, sl, fp, lr}", 36),
    ("stmdb", "sp!, {r4-r11, lr}", 36),
    ("vpush", "{d8-d15}", 64),
    ("sub", "sp, #264", 264),
    ("sub.w", "sp, sp, #0x208", 520),
    ("sub", "r0, r1, #4", 0),
    ("ldr", "r0, [sp, #4]", 0),
])  # fmt: skip
def test_a_prologue_instruction_allocates_its_bytes(op: str, args: str, allocated: int) -> None:
    assert stack._frame_bytes(op, args) == allocated


def test_su_and_ci_files_give_frames_and_plain_edges(tmp_path: Path) -> None:
    su = tmp_path / "a.su"
    su.write_text("/src/a.c:3:5:step\t256\tstatic\n/src/a.h:9:12:run.constprop\t48\tdynamic,bounded\n")
    ci = tmp_path / "a.ci"
    ci.write_text('graph: { title: "a.c"\n'
                  'edge: { sourcename: "step" targetname: "/src/a.c:helper" label: "a.c:4:1" }\n'
                  'edge: { sourcename: "/src/a.h:run.constprop.0" targetname: "__builtin_memset" }\n}\n')
    assert stack.read_su([su]) == {"step": Frame(256, "su static"), "run.constprop": Frame(48, "su dynamic,bounded")}
    assert stack.read_ci_edges([ci]) == {"step": {"helper"}, "run.constprop": {"__builtin_memset"}}


def test_a_line_that_is_not_stack_usage_is_an_error(tmp_path: Path) -> None:
    su = tmp_path / "b.su"
    su.write_text("nonsense\n")
    with pytest.raises(ValueError, match="not a -fstack-usage line"):
        stack.read_su([su])


def test_the_deepest_path_is_the_one_with_most_bytes_not_most_calls() -> None:
    frames = {name: Frame(size, "su static") for name, size in
              {"step": 100, "a": 8, "a1": 8, "a2": 8, "b": 64}.items()}  # fmt: skip
    edges = {"step": {"a", "b"}, "a": {"a1"}, "a1": {"a2"}}
    path = stack.deepest_path("step", frames, edges)
    assert (path.total_bytes, path.functions) == (164, ("step", "b"))
    assert path.describe(frames) == "step (100) -> b (64)"


def test_recursion_and_unknown_frames_are_errors() -> None:
    frames = {"f": Frame(8, "su static"), "g": Frame(8, "su static")}
    with pytest.raises(ValueError, match="recursion: f -> g -> f"):
        stack.deepest_path("f", frames, {"f": {"g"}, "g": {"f"}})
    with pytest.raises(ValueError, match="no stack figure for h .called by g"):
        stack.deepest_path("f", frames, {"f": {"g"}, "g": {"h"}})


def test_gcc_figures_override_the_disassembly_and_wrapped_calls_land_in_their_wrapper(tmp_path: Path,
                                                                                      monkeypatch) -> None:
    library = {"memset": Frame(0, "disassembly"), "__wrap_fgets": Frame(12, "disassembly"),
               "main": Frame(4, "disassembly")}  # fmt: skip
    monkeypatch.setattr(stack, "disassembly_graph", lambda elf: (dict(library), {"__wrap_fgets": {"memset"}}))
    (tmp_path / "m.su").write_text("/src/m.c:1:5:main\t24\tstatic\n")
    (tmp_path / "m.ci").write_text('edge: { sourcename: "main" targetname: "fgets" }\n'
                                   'edge: { sourcename: "main" targetname: "__builtin_memset" }\n')
    frames, edges = stack.merged_graph([tmp_path / "m.su"], [tmp_path / "m.ci"], tmp_path / "image.elf", ["fgets"])
    assert frames["main"] == Frame(24, "su static") and edges["main"] == {"__wrap_fgets", "memset"}
    assert stack.deepest_path("main", frames, edges).functions == ("main", "__wrap_fgets", "memset")
