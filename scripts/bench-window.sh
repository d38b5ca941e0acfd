#!/bin/bash
# Wall time of whole runs of MODEL, sampled over a window of MINUTES: this VM's speed changes by
# a factor of about 2 within the hour (other tenants on the host), so a benchmark verdict needs
# the distribution over time, not one run. Every EVERY seconds (default 15) one sample: the first
# simulation in a fresh process ("first", what `drivefeel run` sees) and the mean of REPEAT more
# in a second process (default 20; `examples/run` with REPEAT). A sample counts as "busy" when
# other processes kept more than 10 % of the CPUs busy during the pause before it (from
# /proc/stat; the pauses are idle for this script); the summary lists the quiet samples and all.
# usage: scripts/bench-window.sh [BIN] MODEL.toml MINUTES [EVERY] [REPEAT]
#   BIN defaults to target/release/examples/run (cargo build --release --example run); build it
#   with RUSTFLAGS="-C target-cpu=native" for the code that scripts/setup.sh builds and that
#   BENCHMARKS.md measured from its seventh session on, without for the portable code of a wheel
#   TARGET_MS=20 (default) sets the threshold whose share of samples is reported
# Writes one line per sample to stdout, then the summary.
set -euo pipefail
if [[ "${1:-}" == *.toml ]]; then BIN=target/release/examples/run; else BIN=$1; shift; fi
MODEL=$1
MINUTES=$2
EVERY=${3:-15}
REPEAT=${4:-20}
TARGET=${TARGET_MS:-20}
[ -x "$BIN" ] || { echo "bench-window.sh: $BIN is not built" >&2; exit 2; }
"$BIN" "$MODEL" > /dev/null || { echo "bench-window.sh: $MODEL does not run" >&2; exit 2; }

# busy and total jiffies of all CPUs (user nice system irq softirq steal; total adds idle iowait)
jiffies() { awk '/^cpu /{b=$2+$3+$4+$7+$8+$9; print b, b+$5+$6}' /proc/stat; }
# the wall time a run prints ("wall 12.3ms ..."), in ms
wall_ms() {
    "$@" 2> /dev/null | awk 'NR==1 {
        v = $2; u = v; sub(/[0-9.]+/, "", u); sub(/[a-zµ]+$/, "", v)
        f = (u == "ms") ? 1 : (u == "s") ? 1000 : 0.001; printf "%.3f", v * f }'
}

log=$(mktemp)
trap 'rm -f "$log"' EXIT
end=$(awk -v now="$(date +%s)" -v m="$MINUTES" 'BEGIN {printf "%d", now + 60 * m}')
echo "# time first_ms mean${REPEAT}_ms others_busy"
while [ "$(date +%s)" -lt "$end" ]; do
    read -r b0 t0 < <(jiffies)
    sleep "$EVERY"
    read -r b1 t1 < <(jiffies)
    others=$(awk -v db=$((b1 - b0)) -v dt=$((t1 - t0)) 'BEGIN {printf "%.3f", (dt > 0 ? db / dt : 0)}')
    first=$(wall_ms "$BIN" "$MODEL")
    mean=$(wall_ms env REPEAT="$REPEAT" "$BIN" "$MODEL")
    echo "$(date +%H:%M:%S) $first $mean $others" | tee -a "$log"
done

summary() {
    awk -v col="$1" -v quiet="$2" -v target="$TARGET" -v name="$3" '
        quiet == 0 || $4 <= 0.10 { v[n++] = $col }
        END {
            if (n == 0) { printf "%-22s no samples\n", name; exit }
            for (i = 0; i < n; i++) for (j = i + 1; j < n; j++) if (v[j] < v[i]) { t = v[i]; v[i] = v[j]; v[j] = t }
            under = 0; for (i = 0; i < n; i++) if (v[i] < target) under++
            printf "%-22s n %3d  min %6.2f  median %6.2f  p90 %6.2f  p95 %6.2f  max %6.2f ms  under %g ms: %.0f %%\n",
                name, n, v[0], v[int(0.5 * n)], v[int(0.9 * n)], v[int(0.95 * n)], v[n - 1], target, 100 * under / n
        }' "$log"
}
echo "# summary ($MODEL, $(date +%F), $MINUTES min, one sample every $EVERY s)"
summary 3 1 "mean of $REPEAT, quiet"
summary 3 0 "mean of $REPEAT, all"
summary 2 1 "first run, quiet"
summary 2 0 "first run, all"
