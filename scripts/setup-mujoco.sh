#!/usr/bin/env bash
# Installs MuJoCo 3.17.0 (the exact version mujoco-rs 7.0.0 accepts) for wtw-sim, from the PyPI
# wheel's libmujoco, and the unversioned link the mujoco-rs build script looks for.
#
#   .mujoco/mujoco/libmujoco.so.3.17.0   (pip install --no-deps --target .mujoco mujoco==3.17.0)
#   mjlib/libmujoco.so -> ../.mujoco/mujoco/libmujoco.so.3.17.0
#
# .cargo/config.toml points MUJOCO_DYNAMIC_LINK_DIR at mjlib/; sim-harness/build.rs adds the rpath.
# Only wtw-sim needs this: wtw-core and wtw-hal-go1 build without it. Also installs EGL + Mesa
# (Debian) for offscreen rendering.
# Idempotent: an installed 3.17.0 is left alone. Safe to call from .ci/run before cargo.
# Environment: PYTHON (default python3) — any Python with pip; the wheel is only unpacked.
set -euo pipefail

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
version=3.17.0
target="$repo_root/.mujoco"
lib="$target/mujoco/libmujoco.so.$version"
link_dir="$repo_root/mjlib"
python="${PYTHON:-python3}"

if [ -f "$lib" ]; then
    echo "setup-mujoco: MuJoCo $version already in $target"
else
    echo "setup-mujoco: installing the mujoco==$version wheel into $target"
    rm -rf "$target"
    "$python" -m pip install -q --disable-pip-version-check --no-deps --target "$target" "mujoco==$version"
    if [ ! -f "$lib" ]; then
        echo "setup-mujoco: the wheel has no $lib (a platform without a manylinux x86_64/aarch64 wheel?)" >&2
        exit 1
    fi
fi

# Offscreen rendering (`wtw-sim run --video`): EGL with Mesa's software rasteriser, so a
# headless machine renders too. Debian packages; skipped when present or WTW_SKIP_EGL=1.
if [ "${WTW_SKIP_EGL:-0}" != 1 ] && ! dpkg -s libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null 2>&1; then
    echo "setup-mujoco: installing Debian libegl1 libegl-mesa0 libgl1-mesa-dri (offscreen rendering)"
    as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
        echo "setup-mujoco: need root (or sudo) for: $*" >&2; return 1; fi; }
    as_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
fi

mkdir -p "$link_dir"
ln -sfn "../.mujoco/mujoco/libmujoco.so.$version" "$link_dir/libmujoco.so"
echo "setup-mujoco: $link_dir/libmujoco.so -> $(readlink "$link_dir/libmujoco.so")"
