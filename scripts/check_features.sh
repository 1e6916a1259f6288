#!/usr/bin/env bash
# Fails when a dependency would build with different features in the builds that CI (and a
# developer) runs one after another: `cargo run` (the workspace without dev-dependencies),
# `cargo test --workspace` (with them) and the Python wheel (its package alone). A package
# whose features differ is compiled once per set, and with it every crate above it: burn
# three times over costs a cold build about half an hour on 2 cores.
# The fix is to name the missing features in crates/net/Cargo.toml's unifying block.
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --locked --prefix none -f '{p} [{f}]' "$@" | sed 's/ (\*)$//' | sort -u; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tree --workspace -e normal,build,dev > "$tmp/test"
tree --workspace -e normal,build > "$tmp/run"
tree -p wildhand-python -e normal,build > "$tmp/python"
# Lines read "name vX.Y.Z [features]" (a package can appear once as a host and once as a
# target dependency): each line of a package that the test build also has must be one of its.
status=0
for build in run python; do
  out=$(awk -v build="$build" '
    { key = $1 " " $2; f = substr($0, index($0, "[")) }
    NR == FNR { have[$0] = 1; test[key] = test[key] " " f; next }
    (key in test) && !($0 in have) { printf "%s: %s builds with %s under `%s`, with%s under `cargo test --workspace`\n", "scripts/check_features.sh", key, f, build, test[key] }
  ' "$tmp/test" "$tmp/$build")
  if [ -n "$out" ]; then echo "$out"; status=1; fi
done
if [ "$status" = 0 ]; then echo "features unified: cargo run, cargo test --workspace and the Python wheel share one build of every dependency"; fi
exit "$status"
