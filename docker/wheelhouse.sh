#!/bin/sh
# The wheelhouse the image installs from, with no network in the image:
#   out/docker/wheels/deps/     every dependency's wheel (at the versions of PYTHON's venv)
#                               and the native module hw_native; cached under
#                               ${HIL_CACHE:-$HOME/.cache/humanoid-hil}, keyed by a hash of
#                               pyproject.toml, those versions and native/'s sources
#   out/docker/wheels/project/  the humanoid-hil wheel itself (rebuilt every time: seconds)
# Run from the repository root: PYTHON (default .venv/bin/python) needs pip; the native
# wheel is built by maturin from PyPI (cargo from crates.io), as `make setup` does.
set -eu
PYTHON=${PYTHON:-.venv/bin/python}
CACHE=${HIL_CACHE:-$HOME/.cache/humanoid-hil}
OUT=out/docker/wheels
# the versions the host's venv runs (the in-process reference of the tests): the image gets
# the same ones, so that a trace computed in a container equals the host's
mkdir -p "$CACHE"
PINS="$CACHE/constraints.$$.txt"
"$PYTHON" -m pip freeze --exclude-editable | grep -v -E '^(hw[-_]native|humanoid[-_]hil)\b| @ ' > "$PINS"
key=$(cat pyproject.toml "$PINS" native/Cargo.toml native/Cargo.lock native/pyproject.toml \
      native/hw_native.pyi native/src/*.rs | sha256sum | cut -c1-16)
DEPS="$CACHE/wheels-$key"
if [ ! -f "$DEPS/.complete" ]; then
  rm -rf "$DEPS.part" && mkdir -p "$DEPS.part"
  "$PYTHON" -m pip wheel --quiet --wheel-dir "$DEPS.part" ./native
  "$PYTHON" -m pip wheel --quiet --constraint "$PINS" --wheel-dir "$DEPS.part" .
  rm -f "$DEPS.part"/humanoid_hil-*.whl   # the project's own wheel goes to project/
  touch "$DEPS.part/.complete"
  rm -rf "$DEPS" && mv "$DEPS.part" "$DEPS"
fi
rm -f "$PINS"
rm -rf "$OUT" && mkdir -p "$OUT/project"
cp -al "$DEPS" "$OUT/deps" 2>/dev/null || cp -r "$DEPS" "$OUT/deps"
# fixed zip timestamps: the same sources give the same wheel, and Docker reuses its layer
SOURCE_DATE_EPOCH=315532800 "$PYTHON" -m pip wheel --quiet --no-deps --wheel-dir "$OUT/project" .
echo "wheelhouse: $OUT ($(ls "$OUT/deps" | wc -l) dependency wheels from $DEPS, $(ls "$OUT/project"))"
