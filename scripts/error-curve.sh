#!/bin/bash
# The error-versus-bytes curves of docs/error.md ("Column groups", "Entropy coding"): `skysvd
# compress` of TABLE at budgets from 400 KB to 3 MB with one basis, six bands and eight bands
# stored as they are, and eight bands deflated (format version 4); one CSV line each.
#   scripts/error-curve.sh earth.skytable > curve.csv
# (about 20 minutes for the default table on 2 cores; the model written is scratch.)
set -euo pipefail
table=${1:?usage: scripts/error-curve.sh TABLE}
bin=${SKYSVD_BIN:-target/release/skysvd}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
echo "representation,budget,bytes,terms,fixed_max,adaptive_max,adaptive_p999,relative_rms,seconds"
six=0-27,28-29,30-31,32-33,34-35,36-63
eight=0-27,28-29,30-31,32-33,34-35,36-39,40-47,48-63
for budget in 400000 600000 800000 1200000 1600000 2000000 2500000 3000000; do
  for representation in one:one:none six:$six:none eight:$eight:none eight-deflate:$eight:deflate; do
    IFS=: read -r name groups codec <<< "$representation"
    log=$("$bin" compress "$table" -o "$scratch/m.skysvd" --no-aerial --offgrid-skies 0 -q \
      --max-bytes "$budget" --max-error 1 --max-terms 200 --column-groups "$groups" --codec "$codec" 2>&1)
    summary=$(echo "$log" | sed -n 's/.*L = \([0-9+]*\) terms, \([0-9]*\) bytes .* KB), \([0-9.]*\) s$/\2,\1,\3/p')
    errors=$(echo "$log" | sed -n 's/errors: fixed exposure max \([0-9.]*\) codes; adaptive max \([0-9.]*\), p99.9 \([0-9.]*\) codes; relative RMS \(.*\)$/\1,\2,\3,\4/p')
    IFS=, read -r bytes terms seconds <<< "$summary"
    echo "$name,$budget,$bytes,$terms,$errors,$seconds"
  done
done
