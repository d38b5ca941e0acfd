# Sourced by scripts/setup.sh and scripts/test.sh: the RUSTFLAGS of development builds, the same
# for both, because cargo rebuilds everything when they differ between the maturin build of
# setup.sh and the cargo commands of test.sh.
#
# Unset RUSTFLAGS: code for the CPU of this machine on x86-64 (`-C target-cpu=native`: 9 % fewer
# instructions per launch run on this project's Xeon, the same results to the bit; BENCHMARKS.md,
# 2026-12-15, seventh session). Such a build may not run on an older CPU, so it is never the
# default of a wheel: .cargo/config.toml sets nothing, and `pip install .` and `maturin build`
# are portable. RUSTFLAGS="" (set and empty) is the portable build here too; any other value is
# used as it is.
if [ -z "${RUSTFLAGS+set}" ] && [ "$(uname -m)" = x86_64 ]; then
    export RUSTFLAGS="-C target-cpu=native"
fi
