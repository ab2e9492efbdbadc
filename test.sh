#!/usr/bin/env bash
# The whole test suite: builds the workspace, runs the Rust tests, builds the
# API documentation, packs the plant FMU and runs the Python (fmpy) tests
# against it.
# Self-sufficient: creates .venv with the Python test dependencies if needed.
set -euo pipefail
cd "$(dirname "$0")"

VENV=.venv
REQUIREMENTS=tests/python/requirements.txt

if [[ ! -x "$VENV/bin/python" ]] || ! cmp -s "$REQUIREMENTS" "$VENV/requirements.txt"; then
    python3 -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$REQUIREMENTS"
    cp "$REQUIREMENTS" "$VENV/requirements.txt"
fi

cargo build --release --workspace
cargo test --release --workspace
# The documentation, private items included, builds without a warning (a
# unit in brackets, [K], reads as a broken link unless escaped).
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --workspace --document-private-items --quiet

FMU=target/fmu/dhn_plant.fmu
target/release/dhn fmu --out "$FMU"

DHN_FMU="$PWD/$FMU" "$VENV/bin/python" -m pytest tests/python -q "$@"
