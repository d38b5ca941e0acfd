#!/bin/bash
# Does a change alter any result? Runs every example model that `examples/run` accepts with two
# builds and compares their result files, solver statistics, events and energy audits byte for
# byte (the first output line, the wall time, is left out). Build the old one from a worktree
# with its own target directory, so that it cannot be a leftover of an experiment:
#   git worktree add /tmp/basewt REV && (cd /tmp/basewt && cargo build --release --example run --target-dir /tmp/tbase)
#   scripts/same-bits.sh /tmp/tbase/release/examples/run [target/release/examples/run]
# Exit status 1 if any model differs.
set -uo pipefail
OLD=$1
NEW=${2:-target/release/examples/run}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
n=0
bad=0
for m in examples/*/*.toml; do
    "$OLD" "$m" "$tmp/a.csv" > "$tmp/a.txt" 2> /dev/null || continue
    "$NEW" "$m" "$tmp/b.csv" > "$tmp/b.txt" 2> /dev/null
    n=$((n + 1))
    if ! cmp -s "$tmp/a.csv" "$tmp/b.csv" || ! cmp -s <(tail -n +2 "$tmp/a.txt") <(tail -n +2 "$tmp/b.txt"); then
        echo "differs: $m"
        bad=$((bad + 1))
    fi
done
echo "$n models compared, $bad differ"
[ "$bad" -eq 0 ]
