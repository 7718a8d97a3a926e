#!/usr/bin/env bash
# Runs an experiment as M shards in parallel processes on this machine, then
# merges them: the same result as one unsharded `rendezvous run`.
#
#   scripts/sharded-run.sh EXPERIMENT.json M OUTDIR [extra `run` flags…]
#
# `--force` is passed to every shard and to the merge. Logs go to
# OUTDIR/logs/, outside the shard-* folders the merge reads.
# RENDEZVOUS names the binary (default: `rendezvous` on PATH). On a cluster,
# run the same `run --shard I/M` lines as array tasks (docs/cluster.md).
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 EXPERIMENT.json M OUTDIR [run flags…]" >&2
  exit 2
fi
bin=${RENDEZVOUS:-rendezvous}
exp=$1 m=$2 out=$3
shift 3
force=()
for a in "$@"; do
  if [ "$a" = "--force" ]; then force=(--force); fi
done
mkdir -p "$out/logs"
pids=()
for i in $(seq 1 "$m"); do
  "$bin" run "$exp" --shard "$i/$m" --out "$out/shard-$i" "$@" >"$out/logs/shard-$i.log" 2>&1 &
  pids+=("$!")
done
status=0
for p in "${pids[@]}"; do
  wait "$p" || status=$?
done
if [ "$status" -ne 0 ]; then
  echo "a shard failed (exit $status); see $out/logs/shard-*.log" >&2
  exit "$status"
fi
shards=()
for i in $(seq 1 "$m"); do shards+=("$out/shard-$i"); done
"$bin" merge "${shards[@]}" --out "$out/merged" "${force[@]}"
