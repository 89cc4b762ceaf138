#!/usr/bin/env bash
# Install what the processor-in-the-loop tier (make test-pil, docs/pil.md) needs; idempotent
# (a no-op when all is there): Debian's QEMU for ARM (qemu-system-arm: the MPS2 AN386 board),
# the bare-metal ARM GCC (gcc-arm-none-eabi, with binutils-arm-none-eabi: size, objdump, nm)
# and picolibc for it (picolibc-arm-none-eabi: crt0, picolibc.ld, semihosting). apt-get, as
# root; `apt-get update` only when something is missing.
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
source "$repo_root/tools/debian_packages.sh"

# file that proves the package is installed -> Debian package
declare -A needs=(
    [/usr/bin/qemu-system-arm]=qemu-system-arm
    [/usr/bin/arm-none-eabi-gcc]=gcc-arm-none-eabi
    [/usr/bin/arm-none-eabi-objdump]=binutils-arm-none-eabi
    [/usr/lib/picolibc/arm-none-eabi/picolibc.specs]=picolibc-arm-none-eabi
)
missing=()
for file in "${!needs[@]}"; do
    [ -e "$file" ] || missing+=("${needs[$file]}")
done
install_debian_packages tools/pil/install.sh "$repo_root/build/pil/install.log" "${missing[@]}"
