#!/usr/bin/env bash
# Draws the figures of docs/vehicle.md (rotor-out recovery, wind hold) with `octosim scenario hover`:
# the vehicle's simulation (typical sensors and the EKF, the rotor monitor, the cascade) in a 10 m
# hover, once with rotor 3 switched off at 10 s, once in 8 m/s of wind from the north-east with
# 2 m/s of turbulence. Usage: bash scripts/vehicle_figures.sh [path/to/octosim]
set -euo pipefail
cd "$(dirname "$0")/.."
octosim="${1:-target/release/octosim}"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
"$octosim" scenario hover --sensors typical --seed 3 --fail motor:3:off@10 --out "$out/rotor-out" >/dev/null
cp "$out/rotor-out/rotors.svg" docs/figures/rotor-out-rotors.svg
cp "$out/rotor-out/positions.svg" docs/figures/rotor-out-positions.svg
"$octosim" scenario hover --sensors typical --seed 3 --wind 8 --wind-dir 45 --turbulence 2 --out "$out/wind" >/dev/null
cp "$out/wind/path.svg" docs/figures/wind-hold-path.svg
cp "$out/wind/positions.svg" docs/figures/wind-hold-positions.svg
cp "$out/rotor-out/summary.json" "$out/wind/summary.json" "$out/" 2>/dev/null || true
echo "wrote docs/figures/rotor-out-rotors.svg, rotor-out-positions.svg, wind-hold-path.svg, wind-hold-positions.svg"
