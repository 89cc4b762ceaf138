# Sourced by the installers of the test tiers (tools/browser/install.sh, tools/toolchains/install.sh):
#   install_debian_packages NAME LOG PACKAGE...
# installs the Debian packages with apt-get (`apt-get update` first), as root, their output in LOG;
# a no-op without packages. On failure: the end of LOG, a one-line error naming NAME, exit 3.
install_debian_packages() {
    local name="$1" log="$2"
    shift 2
    [ "$#" -eq 0 ] && return 0
    [ "$(id -u)" -eq 0 ] || {
        echo "$name: error: missing Debian packages: $*; run as root, or: sudo apt-get install $*" >&2
        exit 3
    }
    echo "$name: installing Debian packages: $*"
    mkdir -p "$(dirname "$log")"
    { DEBIAN_FRONTEND=noninteractive apt-get update -q &&
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "$@"; } >"$log" 2>&1 || {
        tail -n 20 "$log" >&2
        echo "$name: error: apt-get install $* failed (no access to Debian's package archive?); log: $log" >&2
        exit 3
    }
}
