#!/usr/bin/env bash
# Runs every check and test of octosim on a fresh machine: installs what the tests need (the Rust
# crates through cargo, a Python venv with the pinned MAVLink clients), then format, lint, tests.
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${OCTOSIM_VENV:-$PWD/.venv}"
if ! "$venv/bin/python" -c 'import pymavlink, mavsdk, MAVProxy' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/clients/requirements.txt
fi
export OCTOSIM_PYTHON="$venv/bin/python"

cargo fmt --check
cargo clippy --all-targets --release -- -D warnings
cargo test --release
