#!/usr/bin/env bash
# The desktop GLSL 3.30 shaders (shaders/desktop/) run on a headless OpenGL context (Mesa's
# llvmpipe through EGL; no GPU needed) against the conformance vectors. Installs Mesa's EGL
# driver (apt) and moderngl (pinned, in a venv under target/) when missing.
#   SKYSVD_TEST_MODEL=... SKYSVD_TEST_VECTORS=... bash scripts/test-desktop-shaders.sh
set -euo pipefail
cd "$(dirname "$0")/.."
: "${SKYSVD_TEST_MODEL:?set SKYSVD_TEST_MODEL}" "${SKYSVD_TEST_VECTORS:?set SKYSVD_TEST_VECTORS}"
if ! ldconfig -p | grep -q libEGL_mesa; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
fi
venv=target/desktop-shaders-venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import moderngl' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q moderngl==5.13.0 glcontext==3.1.0
fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
node tests/desktop_shaders/prepare.mjs "$dir"
"$venv/bin/python" tests/desktop_shaders/run.py "$dir"
