#!/usr/bin/env bash
# Regenerates the golden results of the paper scenarios (tests/golden/<name>/results.csv,
# checked by cosim/tests/golden.rs) after an intended change to the solver,
# a tuning or the plant: builds the release binary, runs each scenario, copies
# its results.csv. Review `git diff --stat tests/golden` before committing.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --workspace
for name in decmpc-10h dmpc-10h dmpc-24h; do
    out="target/golden/$name"
    TIMEFORMAT="$name: %1R s"
    time target/release/dhn run "scenarios/paper/$name.json" --out "$out" --quiet
    mkdir -p "tests/golden/$name"
    cp "$out/results.csv" "tests/golden/$name/results.csv"
done
