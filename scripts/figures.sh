#!/usr/bin/env bash
# Regenerates docs/figures/ (the figures the README shows) with the release
# binary: run 0 of four thesis scenarios and five sweeps.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/rendezvous
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p docs/figures
rm -f docs/figures/*.svg
one() { # experiment figure…
  local exp=$1
  shift
  "$bin" run "experiments/$exp.json" --runs 1 --trace 1 --out "$tmp/$exp" >/dev/null
  for f in "$@"; do cp "$tmp/$exp/plots/point0-run0-$f.svg" "docs/figures/$exp-$f.svg"; done
}
sweep() { # experiment runs figure…
  local exp=$1 runs=$2
  shift 2
  "$bin" run "experiments/$exp.json" --runs "$runs" --trace "${TRACE:-0}" --out "$tmp/$exp" >/dev/null
  for f in "$@"; do cp "$tmp/$exp/plots/sweep-$f.svg" "docs/figures/$exp-$f.svg"; done
}
one thesis-3.1.1 positions
one thesis-3.1.2-all-to-all positions tf
one thesis-3.2.2 trajectories
one thesis-3.2.3b trajectories tf
sweep thesis-3.3.1-disturbance-sweep 1000 success overlay
sweep thesis-3.3.2-delay-sweep 1000 success spread ecdf
sweep central-downlink-delay 1000 success
sweep thesis-3.1.1-actuation-sweep 1000 rendezvous success
sweep protocol-delay-comparison 2000 success
sweep protocol-delay-comparison-central 2000 success
sweep ns3-range-sweep 100 success
sweep csma-density-sweep 200 success
TRACE=20 sweep csma-vs-ns3 200 delays
sweep target-tracking 2000 success
