#!/usr/bin/env bash
# Install what the browser test tier needs; idempotent (a no-op when all is there):
# Debian's chromium, its matching chromium-driver and one font family (so pages render
# with the same glyph widths everywhere). apt-get, as root; `apt-get update` only when
# something is missing. Selenium itself is in the project's `test` extra (pyproject.toml).
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
log="$repo_root/build/browser/install.log"

# file that proves the package is installed -> Debian package
declare -A needs=(
    [/usr/bin/chromium]=chromium [/usr/bin/chromedriver]=chromium-driver
    [/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf]=fonts-dejavu-core
)
missing=()
for file in "${!needs[@]}"; do
    [ -e "$file" ] || missing+=("${needs[$file]}")
done
source "$repo_root/tools/debian_packages.sh"
install_debian_packages tools/browser/install.sh "$log" "${missing[@]}"
