#!/bin/bash
# Instructions executed by one simulation of MODEL (valgrind's cachegrind, no cache model):
# the count of a run with REPEAT=1 minus that of REPEAT=0, so that parsing, set-up and
# one-time tables drop out. Unlike wall time it does not move with the host's load, so it
# compares two builds on a busy machine (it does not see vector width or cache effects: check
# a change that could alter those with interleaved wall-time runs as well).
# usage: scripts/icount.sh [BIN] MODEL.toml [VAR=value ...]
#   BIN defaults to target/release/examples/run (cargo build --release --example run)
# valgrind cannot decode the AVX-512 and GFNI instructions that target-cpu=native (the default
# of scripts/setup.sh and test.sh, scripts/rustflags.sh) emits on this machine; a plain cargo
# build is portable (x86-64 baseline), which does not measure what developers run. Build the
# binaries to count with
#   RUSTFLAGS="-C target-cpu=x86-64-v3" cargo build --release --example run --target-dir DIR
set -euo pipefail
if [[ "${1:-}" == *.toml ]]; then BIN=target/release/examples/run; else BIN=$1; shift; fi
MODEL=$1; shift
command -v valgrind > /dev/null || { echo "icount.sh: valgrind is not installed" >&2; exit 2; }
count() {
  env "$@" valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file=/dev/null \
    "$BIN" "$MODEL" 2>&1 >/dev/null | awk '/I +refs/ {gsub(",", "", $4); print $4}'
}
a=$(count REPEAT=0 "$@")
b=$(count REPEAT=1 "$@")
echo "$(( (b - a) / 1000 )) k instructions per run  ($MODEL $*)"
