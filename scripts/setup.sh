#!/usr/bin/env bash
# Developer setup, idempotent: a .venv in the repository with drivefeel installed in development
# mode (the compiled core built in release mode into python/drivefeel/, the Python sources of
# python/ used in place) plus the `test` extra.
#
#   bash scripts/setup.sh            # then: source .venv/bin/activate
#
# The core is built for this machine's CPU (`-C target-cpu=native` on x86-64, from
# scripts/rustflags.sh) unless RUSTFLAGS is set: RUSTFLAGS="" gives the portable build that
# `pip install .` and wheels get. Without the cargo feature `diffsol`, like users' builds
# (scripts/test.sh switches it on for the Rust tests only).
#
# Cheap when nothing changed: the build is skipped while the Rust sources, the Cargo and
# pyproject files (with .cargo/config.toml), RUSTFLAGS (unset and empty differ: empty is the
# portable build) and the toolchains hash the same as at the last successful build (edits to
# python/ need no rebuild). DRIVEFEEL_REBUILD=1 forces it. PYTHON overrides the interpreter
# that creates the venv (default: python3, >= 3.11).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# shellcheck source=scripts/rustflags.sh
source scripts/rustflags.sh
MATURIN_VERSION=1.16.0
PY=${PYTHON:-python3}
STAMP=.venv/.drivefeel-build-stamp

if ! .venv/bin/python -c 'import sys; assert sys.version_info >= (3, 11)' 2>/dev/null; then
    "$PY" -c 'import sys; assert sys.version_info >= (3, 11), f"drivefeel needs Python >= 3.11, {sys.executable} is {sys.version.split()[0]}"'
    rm -rf .venv
    "$PY" -m venv .venv
fi

export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
unset CONDA_PREFIX PYTHONHOME

stamp=$(
    {
        python -VV
        rustc -vV
        echo "maturin $MATURIN_VERSION RUSTFLAGS=${RUSTFLAGS-(unset)} CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-}"
        find Cargo.toml Cargo.lock pyproject.toml .cargo crates -type f -not -path '*/target/*' -print0 |
            LC_ALL=C sort -z | xargs -0 sha256sum
    } | sha256sum | cut -d' ' -f1
)
if [ -z "${DRIVEFEEL_REBUILD:-}" ] && [ "$(cat "$STAMP" 2>/dev/null || true)" = "$stamp" ] &&
    [ -f python/drivefeel/_core.abi3.so ] && [ -x .venv/bin/drivefeel ]; then
    echo "setup: .venv and drivefeel._core are up to date"
    exit 0
fi
rm -f "$STAMP"

if [ "$(maturin --version 2>/dev/null || true)" != "maturin $MATURIN_VERSION" ]; then
    python -m pip install --disable-pip-version-check -q "maturin==$MATURIN_VERSION"
fi

# Builds crates/drivefeel-py (cargo, release profile), writes python/drivefeel/_core.abi3.so,
# installs a .pth that points at python/ plus the `drivefeel` console script, and installs the
# dependencies and the `test` extra from pyproject.toml.
export PIP_DISABLE_PIP_VERSION_CHECK=1
maturin develop --release --extras test
echo "$stamp" >"$STAMP"
