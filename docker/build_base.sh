#!/bin/sh
# Build the base image hil-base:bookworm from Debian's own packages (no registry pull):
# debootstrap a minimal bookworm with Python 3, then `docker import` it.
# Cached: does nothing when the image exists; re-imports a cached root tarball
# (${HIL_CACHE:-$HOME/.cache/humanoid-hil}/hil-base-bookworm-<key>.tar, keyed by the package list) when only the image is gone.
# Needs root (debootstrap; `apt-get install debootstrap` if missing) and a Docker engine.
set -eu
IMAGE=${HIL_BASE_IMAGE:-hil-base:bookworm}
CACHE=${HIL_CACHE:-$HOME/.cache/humanoid-hil}
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
# python3 + venv for the project's venv; libgl1, libglib2.0-0 (MuJoCo), libgomp1 (OpenMP)
PACKAGES=python3,python3-venv,libgl1,libglib2.0-0,libgomp1,ca-certificates
KEY=$(printf %s "$PACKAGES" | sha256sum | cut -c1-12)
TAR="$CACHE/hil-base-bookworm-$KEY.tar"

if [ "$(docker image inspect -f '{{index .Config.Labels "hil.base"}}' "$IMAGE" 2>/dev/null)" = "$KEY" ]; then
  echo "build_base: $IMAGE exists ($PACKAGES)"; exit 0
fi
mkdir -p "$CACHE"
if [ ! -s "$TAR" ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "build_base: debootstrap needs root (or put a root tarball at $TAR)" >&2; exit 1
  fi
  command -v debootstrap >/dev/null 2>&1 || {
    export DEBIAN_FRONTEND=noninteractive
    apt="apt-get -o DPkg::Lock::Timeout=600"
    $apt install -y -q debootstrap || { $apt update -q && $apt install -y -q debootstrap; }
  }
  ROOT=$(mktemp -d "$CACHE/rootfs.XXXXXX")
  trap 'rm -rf "$ROOT"' EXIT
  debootstrap --variant=minbase --include="$PACKAGES" bookworm "$ROOT" "$MIRROR"
  rm -rf "$ROOT"/var/cache/apt/archives/*.deb "$ROOT"/var/lib/apt/lists/*
  tar -C "$ROOT" -c . > "$TAR.part"
  mv "$TAR.part" "$TAR"
fi
docker import --change "LABEL hil.base=$KEY" "$TAR" "$IMAGE" >/dev/null
echo "build_base: imported $IMAGE from $TAR"
