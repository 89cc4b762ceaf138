# Sourced by the installers (tools/browser/install.sh, tools/pil/install.sh, tools/toolchains/install.sh):
#
#   install_debian_packages SCRIPT LOG PACKAGE...
#
# installs the missing Debian PACKAGEs with apt-get (`apt-get update` first), as root; SCRIPT
# names the installer in messages, LOG gets apt-get's output (its end is shown on failure).
# Exits 3 (environment) when not root or when apt-get fails, with what to do.

install_debian_packages() {
    local script="$1" log="$2"
    shift 2
    [ "$#" -eq 0 ] && return 0
    [ "$(id -u)" -eq 0 ] || {
        echo "$script: error: missing Debian packages: $*; run as root, or: sudo apt-get install $*" >&2
        exit 3
    }
    echo "$script: installing Debian packages: $*"
    mkdir -p "$(dirname "$log")"
    export DEBIAN_FRONTEND=noninteractive
    { apt-get update -q && apt-get install -y -q --no-install-recommends "$@"; } >"$log" 2>&1 || {
        tail -n 20 "$log" >&2
        echo "$script: error: apt-get install $* failed (no access to Debian's package archive?); log: $log" >&2
        exit 3
    }
}
