"""The portable C ECU (firmware_ref/c/ecu/ladder_ecu.c, docs/c_twin.md "The C ECU") built for the
Cortex-M4 of the pil tier: no floating point in what the firmware runs."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

from tools.pil.build import tool
from tools.tables import dbc_codec
from tools.vectors.targets import C_INCLUDE_FLAGS, C_OPS_DIR, STRICT_C99

ECU_DIR = C_OPS_DIR / "ecu"


def test_the_portable_part_builds_for_a_cortex_m4_without_floating_point(m4_build, tmp_path: Path) -> None:
    """arm-none-eabi-gcc, the strict flags, one function a section: the ECU, the cycle and the codec's
    pack/unpack reference no floating-point helper (cantools' unused *_is_in_phys_range do; a
    --gc-sections link drops them)."""
    m4_build()  # the tier's toolchain: skips, or fails where the tier is required, with the reason
    compiler = tool("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    objdump = tool("arm-none-eabi-objdump", "binutils-arm-none-eabi")
    sources = [ECU_DIR / "ladder_ecu.c", C_OPS_DIR / "ladder_cycle.c", C_OPS_DIR / "ladder_state_machine.c",
               dbc_codec.SOURCE_PATH]
    float_users: set[str] = set()
    for source in sources:
        target = tmp_path / f"{source.stem}.o"
        subprocess.run([compiler, "-mcpu=cortex-m4", "-mthumb", *STRICT_C99, "-Os", "-ffunction-sections",
                        *C_INCLUDE_FLAGS, "-c", str(source), "-o", str(target)], check=True)
        relocations = subprocess.run([objdump, "-r", str(target)], capture_output=True, text=True,
                                     check=True).stdout
        for section in re.split(r"^RELOCATION RECORDS FOR ", relocations, flags=re.M)[1:]:
            if re.search(r"__aeabi_[df]\w+", section):
                float_users.add(section.split("]", 1)[0].removeprefix("[.text."))
    assert float_users and all(name.endswith("_is_in_phys_range") for name in float_users)
