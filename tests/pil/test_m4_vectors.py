"""The C twin built for a Cortex-M4 (arm-none-eabi-gcc, picolibc) passes every controller
vector bit for bit under QEMU (MPS2 AN386, semihosting), at every optimization level the
firmware team builds; a wrong expected value fails; the harness's exit status under QEMU
surfaces as ``ladder vectors verify``'s exit 3; hand-made protocol input gets the host build's
answers; the example harness passes too; ``ladder bench m4`` prints its figures."""
from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest
from pil_support import ladder

from tools.bench.fixed_cycle import input_streams
from tools.pil.build import OPT_LEVELS, build_m4_single, qemu_command
from tools.pil.instructions import ICOUNT_SHIFT
from tools.vectors.format import find_cases, read_case, write_case
from tools.vectors.targets import TARGETS, build_c_harness

#: SysTick's 25 MHz (the AN386's processor clock in QEMU) times 2^shift ns per instruction
TICKS_PER_INSTRUCTION = 25e6 * 2**ICOUNT_SHIFT * 1e-9


@pytest.mark.parametrize("level", OPT_LEVELS)
def test_the_m4_build_passes_every_controller_vector(m4_build, qemu_implementation, controller_vectors: Path,
                                                     level: str) -> None:
    code, text, err = ladder("vectors", "verify", controller_vectors, "--implementation",
                             qemu_implementation(m4_build(level).harness))  # fmt: skip
    assert code == 0, text + err
    assert text.count("PASS ") == len(find_cases([controller_vectors])) and "FAIL" not in text


def test_a_wrong_expected_value_fails_under_qemu(m4_build, qemu_implementation, controller_vectors: Path,
                                                 tmp_path: Path) -> None:
    vector = read_case(find_cases([controller_vectors])[0])
    valve = vector.spec.outputs.index(next(column for column in vector.spec.outputs if column.name == "valve"))
    outputs = [list(row) for row in vector.outputs]
    cycle = len(outputs) // 2
    outputs[cycle][valve] += 1 if outputs[cycle][valve] < 0 else -1
    write_case(tmp_path, vector.spec, vector.case, outputs, vector.provenance)
    code, text, _ = ladder("vectors", "verify", tmp_path, "--implementation", qemu_implementation(m4_build().harness))
    assert code == 1
    assert f"FAIL {vector.case.name}: cycle {cycle}, signal valve" in text


def test_the_harness_exit_status_under_qemu_is_verify_exit_3(m4_build, controller_vectors: Path) -> None:
    """argv through semihosting (-append), stderr and the exit status through SYS_EXIT_EXTENDED."""
    command = shlex.join(qemu_command(m4_build().harness, arguments=["--bench", "0", "1", "1"]))
    code, _, err = ladder("vectors", "verify", find_cases([controller_vectors])[0], "--implementation", command)
    assert code == 3
    assert "exited before answering RESET" in err and "exit status 2" in err
    assert "--bench: REPEATS '0' is not 1..64" in err


def test_bench_m4_prints_size_stack_instructions_and_cycle_time(m4_build, controller_vectors: Path,
                                                                tmp_path: Path) -> None:
    m4_build()
    for folder in find_cases([controller_vectors])[:2]:
        (tmp_path / folder.name).symlink_to(folder.resolve())
    code, text, err = ladder("bench", "m4", "--vectors", tmp_path, "--duration", "1")
    assert code == 0, err
    cycle_size = re.search(r"the cycle \(its objects\)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)", text)
    assert cycle_size is not None and int(cycle_size[1]) >= int(cycle_size[2]) > 0, text  # text holds .rodata
    stack = re.search(r"worst-case stack of ladder_step \(the cycle\): (\d+) bytes: ladder_step \((\d+)\)", text)
    assert stack is not None and int(stack[1]) >= int(stack[2]) > 0, text
    ticks = re.search(r"SysTick, ([\d.]+) ticks per instruction", text)
    assert ticks is not None and float(ticks[1]) == pytest.approx(TICKS_PER_INSTRUCTION, rel=1e-3), text
    counted = re.search(r"\n    all\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)", text)
    assert counted is not None, text
    cycles, mean, least, most = map(int, counted.groups())
    assert cycles == sum(len(read_case(path).case.inputs) for path in tmp_path.iterdir())
    assert 0 < least <= mean <= most
    worst = re.search(r"worst \(vector cases\): (\d+) instructions x CPI 1\.\.2 = ([\d.]+)\.\.([\d.]+) us = ", text)
    assert worst is not None and int(worst[1]) == most, text
    assert float(worst[2]) == pytest.approx(most / 168.0, abs=0.06)
    assert float(worst[3]) == pytest.approx(2 * most / 168.0, abs=0.06)
    streams = [re.search(rf"\n    {re.escape(label)}\s+100\s+(\d+)", text) for label in input_streams(1.0)]
    assert all(streams), text
    every_cycle, on_the_bus, held = (int(match[1]) for match in streams if match is not None)
    assert every_cycle > on_the_bus > held, "each interpolation of the schedule costs instructions"


def test_the_example_harness_passes_its_vectors_on_the_m4(m4_build, qemu_implementation, tmp_path: Path) -> None:
    """tools/vectors/harness_example.c, unchanged, built with the same port: a harness of one file."""
    m4_build()
    elf = build_m4_single(TARGETS["iir_lowpass"].c_harness)
    code, _, err = ladder("vectors", "generate", "--target", "iir_lowpass", "--implementation", "python",
                          "--out", tmp_path)  # fmt: skip
    assert code == 0, err
    code, text, err = ladder("vectors", "verify", tmp_path, "--implementation", qemu_implementation(elf))
    assert code == 0, text + err
    assert text.count("PASS ") == len(find_cases([tmp_path])) > 0


@pytest.mark.parametrize("protocol_input", [
    "",
    "RESET a law=1 observer=0\nEND",
    "RESET a law=1 observer=0\n" + "0" * 5000 + "\n",
    "RESET a law=3 observer=0\n",
    "END\n",
], ids=["empty", "last_line_without_newline", "line_too_long", "unknown_law", "end_before_reset"])  # fmt: skip
def test_the_m4_harness_answers_hand_made_input_as_the_host_build(m4_build, tmp_path: Path,
                                                                   protocol_input: str) -> None:
    """The port (streams over semihosting, the standard fgets) changes nothing the protocol sees."""
    host = build_c_harness(TARGETS["controller"].c_harness, tmp_path)
    answers = [subprocess.run(command, input=protocol_input, capture_output=True, text=True, timeout=60, check=False)
               for command in ([str(host)], qemu_command(m4_build().harness))]  # fmt: skip
    assert [(done.stdout, done.returncode) for done in answers[1:]] == [(answers[0].stdout, answers[0].returncode)]
