#!/usr/bin/env bash
# Installs the real LCM (the reference peer for wtw-hal-go1's interop tests).
#
#   Debian liblcm-dev + liblcm-bin (1.3.1): C library, lcm-gen, lcm-logger, lcm-logplayer
#   PyPI lcm==1.5.3 into a venv (see WTW_LCM_VENV): Python module + its own lcm-logger binary
#
# Idempotent: anything already present is left alone. Safe to call from .ci/run.
# Environment:
#   WTW_LCM_VENV   where to make the Python venv (default: <repo>/target/lcm-venv: git-ignored; `cargo clean` removes it)
#   WTW_LCM_SKIP_APT=1 / WTW_LCM_SKIP_PIP=1   skip one half
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${WTW_LCM_VENV:-$repo_root/target/lcm-venv}"

as_root() {
    if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
        echo "setup-lcm: need root (or sudo) for: $*" >&2; return 1; fi
}

if [ "${WTW_LCM_SKIP_APT:-0}" != 1 ]; then
    if dpkg -s liblcm-dev liblcm-bin >/dev/null 2>&1; then
        echo "setup-lcm: Debian liblcm-dev/liblcm-bin already installed"
    else
        echo "setup-lcm: installing Debian liblcm-dev liblcm-bin"
        as_root apt-get update -qq
        DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq liblcm-dev liblcm-bin iproute2
    fi
fi

if [ "${WTW_LCM_SKIP_PIP:-0}" != 1 ]; then
    if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import lcm' >/dev/null 2>&1; then
        echo "setup-lcm: PyPI lcm already in $venv"
    else
        echo "setup-lcm: installing PyPI lcm==1.5.3 into $venv"
        mkdir -p "$(dirname "$venv")"
        python3 -m venv "$venv"
        "$venv/bin/pip" install -q lcm==1.5.3
    fi
fi

echo "setup-lcm: done (lcm-logplayer: $(command -v lcm-logplayer || echo missing); python: $venv/bin/python)"
