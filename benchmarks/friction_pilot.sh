#!/bin/sh
# The friction pilot (issue 19): the four studies examples/friction-2d-mu*.toml, one after the other, each in
# OUT/mu<mu> (resumable: run it again on the same OUT), on one worker. Then tabulate and fit:
#   python benchmarks/friction_pilot.py OUT --json docs/results/friction-pilot/summary.json
# Usage: sh benchmarks/friction_pilot.sh OUT [grainshear executable]
set -e
OUT=${1:?usage: friction_pilot.sh OUT}
GS=${2:-grainshear}
HERE=$(dirname "$0")/..
for mu in 0 0.1 0.3 1; do
    "$GS" sweep "$HERE/examples/friction-2d-mu$mu.toml" --out "$OUT/mu$mu" --workers 1
done
