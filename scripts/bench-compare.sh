#!/usr/bin/env bash
# Runs the criterion benches of two commits side by side and prints each
# bench's median for both and the ratio HEAD/BASE.
#
#   scripts/bench-compare.sh BASE [HEAD] [-- criterion filter args]
#
# BASE and HEAD (default: the working tree's HEAD) are built in git
# worktrees under a shared target folder; each bench runs for BASE, then
# HEAD, then BASE again (the two BASE medians show the machine's noise).
# Benches: kernel, scenario, scaling, flow (those present in both commits).
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:?usage: scripts/bench-compare.sh BASE [HEAD] [-- filter]}
shift
head=HEAD
if [ $# -gt 0 ] && [ "$1" != "--" ]; then head=$1; shift; fi
[ "${1:-}" = "--" ] && shift
filter=("$@")
work=$(mktemp -d)
target=${CARGO_TARGET_DIR:-$PWD/target/bench-compare}
cleanup() {
  git worktree remove --force "$work/base" >/dev/null 2>&1 || true
  git worktree remove --force "$work/head" >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT
git worktree add --detach "$work/base" "$base" >/dev/null
git worktree add --detach "$work/head" "$head" >/dev/null
# Medians of earlier comparisons would be printed beside this one's when
# a filter leaves their benches out: forget every saved label first.
for tree in base head; do
  if [ -d "$target/$tree/criterion" ]; then
    find "$target/$tree/criterion" -depth -type d \( -name base1 -o -name head -o -name base2 \) -exec rm -rf {} +
  fi
done
benches=()
for b in kernel scenario scaling flow; do
  if [ -f "$work/base/benches/$b.rs" ] && [ -f "$work/head/benches/$b.rs" ]; then benches+=("$b"); fi
done
run() { # tree label bench
  (cd "$work/$1" && CARGO_TARGET_DIR="$target/$1" cargo bench --quiet --bench "$3" -- \
    --save-baseline "$2" --noplot --warm-up-time 1 --measurement-time 3 "${filter[@]}" >/dev/null)
}
for b in "${benches[@]}"; do
  (cd "$work/base" && CARGO_TARGET_DIR="$target/base" cargo bench --no-run --quiet --bench "$b")
  (cd "$work/head" && CARGO_TARGET_DIR="$target/head" cargo bench --no-run --quiet --bench "$b")
  run base base1 "$b"
  run head head "$b"
  run base base2 "$b"
done
python3 - "$target" <<'PY'
import json, os, sys
target = sys.argv[1]
def medians(tree, label):
    out = {}
    root = os.path.join(target, tree, "criterion")
    for dirpath, dirs, files in os.walk(root):
        if os.path.basename(dirpath) == label and "estimates.json" in files:
            name = os.path.relpath(os.path.dirname(dirpath), root)
            with open(os.path.join(dirpath, "estimates.json")) as f:
                out[name] = json.load(f)["median"]["point_estimate"]
    return out
b1, h, b2 = medians("base", "base1"), medians("head", "head"), medians("base", "base2")
def fmt(ns):
    for unit, s in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= s:
            return f"{ns / s:.3f} {unit}"
    return f"{ns:.1f} ns"
print(f"{'bench':<55} {'base':>12} {'head':>12} {'base again':>12} {'head/base':>10}")
for name in sorted(h):
    if name in b1:
        base = (b1[name] + b2.get(name, b1[name])) / 2
        print(f"{name:<55} {fmt(b1[name]):>12} {fmt(h[name]):>12} {fmt(b2.get(name, float('nan'))):>12} {h[name] / base:>10.3f}")
PY
