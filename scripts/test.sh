#!/usr/bin/env bash
# Everything CI checks: formatting, lints and tests of the Rust workspace and the Python layer.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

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
step cargo clippy
cargo clippy --workspace --all-targets --release -- -D warnings
step cargo test
cargo test --workspace --release
step ruff
ruff check python tests
step pytest
pytest -q tests/python
