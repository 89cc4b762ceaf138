#!/usr/bin/env bash
# Install what the real-SocketCAN test tier needs; idempotent (a no-op when all is there).
#
#   tools/vcan/install.sh host   can-utils, iproute2, kmod: enough on a host whose kernel has vcan
#   tools/vcan/install.sh vm     the above plus QEMU, a Debian kernel with the vcan module,
#                                virtme-ng's guest tools, and virtme-ng in the project's venv
#
# Debian packages come from apt-get (root needed, `apt-get update` runs only when something
# is missing); virtme-ng comes from the project's optional extra `vcan` (pyproject.toml).
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
venv_bin="$repo_root/.venv/bin"
log="$repo_root/build/vcan/install.log"
mode="${1:-}"

die() { echo "tools/vcan/install.sh: error: $*" >&2; exit 3; }
logged() {  # run "$@" with its output in $log; on failure show the end of it
    mkdir -p "$(dirname "$log")"
    echo "+ $*" >>"$log"
    "$@" >>"$log" 2>&1 || { tail -n 20 "$log" >&2; return 1; }
}

# command (or file) that proves the package is installed -> Debian package
declare -A host_needs=(
    [cansend]=can-utils [candump]=can-utils [canplayer]=can-utils [log2asc]=can-utils [log2long]=can-utils
    [ip]=iproute2 [modprobe]=kmod
)
declare -A vm_needs=(
    [qemu-system-x86_64]=qemu-system-x86 [busybox]=busybox-static [file]=file
)

case "$mode" in
    host) ;;
    vm)
        [ "$(uname -m)" = x86_64 ] ||
            die "the VM path supports x86_64 hosts only (this is $(uname -m)); use a host whose kernel has vcan (docs/vcan.md)"
        ;;
    *) die "usage: tools/vcan/install.sh host|vm (got '${mode}')" ;;
esac

has_vcan_kernel() {  # a /boot/vmlinuz-VERSION whose modules (vcan among them) are installed
    local image
    for image in /boot/vmlinuz-*; do
        compgen -G "/lib/modules/${image#/boot/vmlinuz-}/kernel/drivers/net/can/vcan.ko*" >/dev/null && return 0
    done
    return 1
}

missing=()
add_missing() {  # $1 = name of an associative array: command -> package
    local -n needs="$1"
    local command
    for command in "${!needs[@]}"; do
        PATH="$PATH:/usr/sbin:/sbin" command -v "$command" >/dev/null || missing+=("${needs[$command]}")
    done
}
add_missing host_needs
if [ "$mode" = vm ]; then
    add_missing vm_needs
    has_vcan_kernel || missing+=(linux-image-amd64)
fi

if [ "${#missing[@]}" -gt 0 ]; then
    readarray -t missing < <(printf '%s\n' "${missing[@]}" | sort -u)
    [ "$(id -u)" -eq 0 ] ||
        die "missing Debian packages: ${missing[*]}; run as root, or: sudo apt-get install ${missing[*]}"
    echo "tools/vcan/install.sh: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    logged apt-get update -q || die "apt-get update failed (no access to Debian's package archive?); log: $log"
    logged apt-get install -y -q --no-install-recommends "${missing[@]}" ||
        die "apt-get install ${missing[*]} failed; log: $log"
fi

if [ "$mode" = vm ] && [ ! -x "$venv_bin/vng" ]; then
    [ -x "$venv_bin/pip" ] || die "no venv at $venv_bin: run 'make .venv/.installed' first"
    echo "tools/vcan/install.sh: installing virtme-ng into the venv (extra 'vcan')"
    logged "$venv_bin/pip" install --quiet -e "$repo_root[vcan]" || die "pip install -e '.[vcan]' failed; log: $log"
fi
