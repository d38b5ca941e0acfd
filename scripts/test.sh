#!/usr/bin/env bash
# Everything CI checks: formatting, lints and tests of the Rust workspace and the Python layer,
# and what users install (scripts/check-wheel.sh).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# The RUSTFLAGS of setup.sh's maturin build (`-C target-cpu=native` unless RUSTFLAGS is set):
# cargo below must build with the same ones, or it rebuilds everything.
# shellcheck source=scripts/rustflags.sh
source scripts/rustflags.sh
bash scripts/setup.sh

export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"

# Give cargo the pyo3 settings that `maturin develop` (in setup.sh) builds with. pyo3's build
# script re-runs whenever these variables change, so without them every switch between
# maturin and plain cargo rebuilds pyo3, numpy and the bindings (about a minute on 2 cores).
# Only a speed-up: if maturin ever names things differently, the build is just slower.
export PYO3_PYTHON="$VIRTUAL_ENV/bin/python"
export PYTHON_SYS_EXECUTABLE="$PYO3_PYTHON"
pyver=$(python -c 'import sys; print("%d.%d" % sys.version_info[:2])')
for cfg in target/maturin/pyo3-config-*-"$pyver"-abi3.txt; do
    if [ -f "$cfg" ]; then
        export PYO3_CONFIG_FILE="$PWD/$cfg"
        export PYO3_BUILD_EXTENSION_MODULE=1
        export PYO3_ENVIRONMENT_SIGNATURE="cpython-$pyver-64bit"
    fi
done

step() { printf '\n==> %s\n' "$*"; }

step cargo fmt --check
cargo fmt --all --check
step check-layout: no cycles between rooms, short functions, small hybrid/ files
python3 scripts/check-layout.py
# diffsol, the reference solver of tests/integrators.rs, is a cargo feature that users' builds
# lack: lints and tests run with it; the lints also without it (a check build of the two crates
# of the workspace, its dependencies shared with the first), and the default build's own test
# (the error for `method = "diffsol_bdf"`, in tests/bad_inputs.rs) runs without it, reusing the
# drivefeel-core that setup.sh's maturin build made.
with_diffsol=(--features drivefeel-core/diffsol)
step cargo clippy "${with_diffsol[@]}"
cargo clippy --workspace --all-targets --release "${with_diffsol[@]}" -- -D warnings
step cargo clippy, default features
cargo clippy --workspace --all-targets --release -- -D warnings
step cargo test "${with_diffsol[@]}"
cargo test --workspace --release "${with_diffsol[@]}"
step cargo test, default features: tests/bad_inputs.rs
cargo test --workspace --release --test bad_inputs
step ruff
ruff check python tests scripts/check-layout.py
step pytest
pytest -q tests/python
step check-wheel: maturin build, pip install ., portable
bash scripts/check-wheel.sh
