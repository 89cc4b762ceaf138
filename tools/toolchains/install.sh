#!/usr/bin/env bash
# Install the C compilers the suite builds the C twin with; idempotent (a no-op when all is there):
# gcc (the native builds), gcc-multilib (gcc -m32, 32-bit x86; on x86_64 hosts only) and clang.
# apt-get, as root; `apt-get update` only when something is missing. docs/c_twin.md, "Targets".
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
log="$repo_root/build/toolchains/install.log"

die() { echo "tools/toolchains/install.sh: error: $*" >&2; exit 3; }

links_32_bit() {  # gcc -m32 links a program: the multilib's libc and libgcc are there
    command -v gcc >/dev/null &&
        printf 'int main(void) { return 0; }\n' | gcc -m32 -x c - -o /dev/null >/dev/null 2>&1
}

missing=()
command -v gcc >/dev/null || missing+=(gcc)
command -v clang >/dev/null || missing+=(clang)
if [ "$(uname -m)" = x86_64 ]; then
    links_32_bit || missing+=(gcc-multilib)
else
    echo "tools/toolchains/install.sh: no gcc -m32 on $(uname -m) (gcc-multilib is x86_64's): its tests skip, and fail under CI=true" >&2
fi
source "$repo_root/tools/debian_packages.sh"
install_debian_packages tools/toolchains/install.sh "$log" "${missing[@]}"
if [ "$(uname -m)" = x86_64 ] && ! links_32_bit; then
    die "gcc -m32 still cannot link after installing gcc-multilib; log: $log"
fi
