#!/usr/bin/env bash
# The Python package's tests: a fresh virtual environment in a temporary directory,
# `pip install "./python[distributed]" pytest` (maturin builds the extension into the shared
# target/; the extra is Dask, for the family bake on a local cluster), then
# pytest over python/tests with the small test model and its conformance vectors.
#
# SKYSVD_TEST_MODEL / SKYSVD_TEST_VECTORS default to target/test-model/small.{skysvd,conformance}
# (scripts/test.sh makes them); SKYSVD_BIN to target/release/skysvd when it exists (the
# reference is then compared with `skysvd query`). PYTHON picks the interpreter (python3).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

export SKYSVD_TEST_MODEL="${SKYSVD_TEST_MODEL:-target/test-model/small.skysvd}"
export SKYSVD_TEST_VECTORS="${SKYSVD_TEST_VECTORS:-target/test-model/small.conformance}"
for f in "$SKYSVD_TEST_MODEL" "$SKYSVD_TEST_VECTORS"; do
  if [ ! -f "$f" ]; then
    echo "test-python.sh: $f is missing (scripts/test.sh makes the small model and its vectors)" >&2
    exit 1
  fi
done
# Absolute paths: pytest and the example run from other directories.
SKYSVD_TEST_MODEL=$(realpath "$SKYSVD_TEST_MODEL")
SKYSVD_TEST_VECTORS=$(realpath "$SKYSVD_TEST_VECTORS")
if [ -z "${SKYSVD_BIN:-}" ] && [ -x target/release/skysvd ]; then
  export SKYSVD_BIN="$root/target/release/skysvd"
fi

venv=$(mktemp -d "${TMPDIR:-/tmp}/skysvd-venv.XXXXXX")
trap 'rm -rf "$venv"' EXIT
"${PYTHON:-python3}" -m venv "$venv"
echo "== pip install ./python[distributed] pytest (fresh venv $venv)"
start=$(date +%s)
"$venv/bin/python" -m pip install -q --disable-pip-version-check "./python[distributed]" pytest
echo "installed in $(( $(date +%s) - start )) s"

echo "== pytest python/tests"
status=0
(cd "$venv" && "$venv/bin/python" -m pytest -q -p no:cacheprovider "$root/python/tests") || status=$?
if [ "$status" -eq 5 ]; then
  echo "test-python.sh: pytest collected no tests" >&2
  exit 1
fi
exit "$status"
