#!/usr/bin/env bash
# Install what the browser test tier needs; idempotent (a no-op when all is there):
# Debian's chromium, its matching chromium-driver and one font family (so pages render
# with the same glyph widths everywhere). apt-get, as root; `apt-get update` only when
# something is missing. Selenium itself is in the project's `test` extra (pyproject.toml).
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
log="$repo_root/build/browser/install.log"

die() { echo "tools/browser/install.sh: error: $*" >&2; exit 3; }

# file that proves the package is installed -> Debian package
declare -A needs=(
    [/usr/bin/chromium]=chromium [/usr/bin/chromedriver]=chromium-driver
    [/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf]=fonts-dejavu-core
)
missing=()
for file in "${!needs[@]}"; do
    [ -e "$file" ] || missing+=("${needs[$file]}")
done
[ "${#missing[@]}" -eq 0 ] && exit 0

[ "$(id -u)" -eq 0 ] ||
    die "missing Debian packages: ${missing[*]}; run as root, or: sudo apt-get install ${missing[*]}"
echo "tools/browser/install.sh: installing Debian packages: ${missing[*]}"
mkdir -p "$(dirname "$log")"
export DEBIAN_FRONTEND=noninteractive
{ apt-get update -q && apt-get install -y -q --no-install-recommends "${missing[@]}"; } >"$log" 2>&1 || {
    tail -n 20 "$log" >&2
    die "apt-get install ${missing[*]} failed (no access to Debian's package archive?); log: $log"
}
