#!/usr/bin/env bash
# The whole test suite: Rust unit and integration tests (release profile: the physics is
# heavy), the runtime's example, the web package's Node tests, the browser tests of the viewer
# and the web package in Debian's headless Chromium, the desktop shaders on Mesa, and the Python
# package in a fresh venv — all against one small real model and its conformance vectors.
# Installs what it needs (chromium and Mesa via apt, npm ci, pip into venvs).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null 2>&1 && [ ! -x /usr/bin/chromium ]; then
  echo "== installing Debian's chromium"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq chromium >/dev/null
fi
# Reinstalled whenever the lock file changed since the last install (a stamp beside it).
if ! cmp -s package-lock.json node_modules/.skysvd-installed-lock 2>/dev/null; then
  echo "== npm ci"
  npm ci --no-audit --no-fund
  cp package-lock.json node_modules/.skysvd-installed-lock
fi

echo "== small model and its conformance vectors (for cargo test and the browser tests)"
cargo build --release -q
out=target/test-model
mkdir -p "$out"
if [ ! -f "$out/small.skysvd" ]; then
  ./target/release/skysvd bake -q --altitudes 8 --sun-elevations 24 --sky-map 32x32 -o "$out/small.skytable"
  # A single basis stored as it is (format version 1): the web, GPU and desktop tests cut
  # their own version-2 models from it (packages/skysvd-web/test/fixture.mjs `regroup`); the
  # coded tests compress the table again with the default codec (version 4).
  ./target/release/skysvd compress -q "$out/small.skytable" -o "$out/small.skysvd" --column-groups one --codec none
fi
# Rewritten every run (milliseconds): the vectors are this runtime's answers for the model.
./target/release/skysvd conformance "$out/small.skysvd" -o "$out/small.conformance"
# Absolute: cargo runs each test in its crate's directory.
export SKYSVD_TEST_MODEL="$PWD/$out/small.skysvd"
export SKYSVD_TEST_VECTORS="$PWD/$out/small.conformance"
export SKYSVD_TEST_TABLE="$PWD/$out/small.skytable"

echo "== cargo test"
cargo test --release --workspace

echo "== the runtime alone: its dependencies and its example"
# A renderer links skysvd-runtime alone: none of the solver's, codecs' or CLI's crates.
forbidden=$(cargo tree -q -p skysvd-runtime -e normal --prefix none | grep -E '^(faer|image|exr|toml|clap) ' || true)
if [ -n "$forbidden" ]; then
  echo "skysvd-runtime must not depend on: $forbidden"
  exit 1
fi
cargo run -q --release -p skysvd-runtime --example sky -- "$SKYSVD_TEST_MODEL" "$out/example.ppm"

echo "== C API (crates/skysvd-c): libskysvd.so, include/skysvd.h, the C examples on the test model"
# cargo test above also runs crates/skysvd-c/tests (header check, 70 bad-input cases in C); here
# the library is built as a user builds it and both examples run as a user runs them.
cargo build --release -q -p skysvd-c
cdir="$out/c"
mkdir -p "$cdir"
for prog in sky conformance; do
  cc -std=c99 -Wall -Wextra -Werror -O2 -Iinclude "examples/c/$prog.c" -Ltarget/release -lskysvd -lm \
    -Wl,-rpath,"$PWD/target/release" -o "$cdir/$prog"
done
"$cdir/sky" "$SKYSVD_TEST_MODEL" "$cdir/frame.ppm" >/dev/null
"$cdir/conformance" "$SKYSVD_TEST_MODEL" "$SKYSVD_TEST_VECTORS"

echo "== skysvd-web package (Node): reader, conformance vectors, generated shaders"
SKYSVD_BIN=target/release/skysvd node --test packages/skysvd-web/test/

echo "== browser tests"
SKYSVD_BIN=target/release/skysvd SKYSVD_TEST_MODEL="$out/small.skysvd" node --test tests/browser/

echo "== desktop GLSL 3.30 shaders on headless OpenGL (Mesa llvmpipe)"
bash scripts/test-desktop-shaders.sh

echo "== Python package tests"
bash scripts/test-python.sh
