#!/usr/bin/env bash
# Lists the dependencies whose features differ between the CI's builds
# (see "One build of every dependency" in Cargo.toml): `cargo test` of this
# crate against the python package's build, and the workspace with and
# without dev-dependencies (clippy --all-targets against doc). Each line
# is a dependency that CI compiles twice; no output: none.
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --prefix none --no-dedupe -f '{p} {f}' "$@" | sort -u; }
compare() {
  python3 - "$1" "$2" "$3" <<'PY'
import sys
def load(path):
    d = {}
    for line in open(path):
        parts = line.split()
        if len(parts) >= 2:
            d[" ".join(parts[:2])] = line.strip()
    return d
a, b = load(sys.argv[2]), load(sys.argv[3])
for k in sorted(set(a) & set(b)):
    if a[k] != b[k]:
        print(f"{sys.argv[1]}: {a[k]}  <>  {b[k]}")
PY
}
dir=$(mktemp -d)
tree -e normal,build,dev -p rendezvous > "$dir/test"
tree -e normal,build -p rendezvous-python > "$dir/pip"
tree -e normal,build,dev --workspace > "$dir/clippy"
tree -e normal,build --workspace > "$dir/doc"
compare "test/pip" "$dir/test" "$dir/pip"
compare "clippy/doc" "$dir/clippy" "$dir/doc"
rm -rf "$dir"
