#!/usr/bin/env bash
# Regenerates tests/golden/ from scripts/golden-cases.txt with the release
# binary. Only for a deliberate semantic change; say so in the commit.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
grep -v '^#' scripts/golden-cases.txt | while read -r name file runs rest; do
  [ -n "$name" ] || continue
  args=()
  for a in $rest; do args+=("$a"); done
  target/release/rendezvous run "$file" --runs "$runs" --seed 7 --threads 2 \
    --out "$tmp/$name" "${args[@]}" >/dev/null
  mkdir -p "tests/golden/$name"
  cp "$tmp/$name/runs.csv" "$tmp/$name/metrics.csv" "tests/golden/$name/"
done
