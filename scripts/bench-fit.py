#!/usr/bin/env python3
"""Benchmark of `drivefeel fit` on the launch (docs/fit.md, BENCHMARKS.md).

    PYTHONPATH=python python scripts/bench-fit.py [--seeds N]

1. The two-parameter fit of examples/measured/LaunchFit.toml on the shipped
   examples/measured/LaunchLog.mf4: wall time, number of simulations, one simulation's time
   measured here (median of 10 runs of the loaded model), the ratio wall / (simulations x one
   simulation), and where the time goes: simulate (with the overrides' recompile), residual
   building (on_grid, per channel), scipy (the rest: least_squares, the confidence).
2. Coverage: the same fit on N synthetic logs (write_log, the shipped map, noise of the
   shipped log) that differ only in their noise seed: how often the 95 % interval holds the
   truth, for the corrected (reported) and the white intervals, per parameter; once with the
   log aligned by the map's [align] (the pedal crossing, as `drivefeel fit` does) and once
   shifted by its known clock offset (the alignment's own error left out).
"""

from __future__ import annotations

import argparse
import runpy
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "examples/vehicles/Launch.toml"
LOG = REPO / "examples/measured/LaunchLog.mf4"
MAP = REPO / "examples/measured/LaunchLog.map.toml"
PARAMS = REPO / "examples/measured/LaunchFit.toml"

#: scripts/make-launch-log.py's names: the truth, rates, noise and offset of the shipped log,
#: which the coverage logs share.
LAUNCH_LOG = SimpleNamespace(**runpy.run_path(str(REPO / "scripts/make-launch-log.py")))
TRUTH, RATES, NOISE, OFFSET = (
    LAUNCH_LOG.TRUTH,
    LAUNCH_LOG.RATES,
    LAUNCH_LOG.NOISE,
    LAUNCH_LOG.OFFSET,
)
FACTOR, C = LAUNCH_LOG.FACTOR, LAUNCH_LOG.C  # the fitted quantities' true values


def one_fit() -> None:
    import drivefeel
    from drivefeel.measured import read_map

    model = drivefeel.load(MODEL)
    cmap = read_map(MAP)
    m = drivefeel.read_measurement(LOG, map=cmap)
    model.simulate()  # warm-up
    times = []
    for _ in range(10):
        t0 = time.perf_counter()
        model.simulate(params={"driveline.halfshaft.c": 5100.0})
        times.append(time.perf_counter() - t0)
    one = statistics.median(times)
    res = drivefeel.fit(model, m, PARAMS, map=cmap)
    w = res.wall_time
    print(res.summary())
    print(
        f"fit: wall {w['total']:.3f} s, {res.simulations} simulations; one simulation "
        f"(with overrides) {one * 1e3:.1f} ms median of 10; ratio wall / (n x one) = "
        f"{w['total'] / (res.simulations * one):.2f}"
    )
    print(
        f"time: simulate {w['simulate']:.3f} s ({w['simulate'] / w['total']:.0%}), residuals "
        f"{w['residual']:.3f} s ({w['residual'] / w['total']:.0%}), scipy and the rest "
        f"{w['optimizer']:.3f} s ({w['optimizer'] / w['total']:.0%}); "
        f"{res.measurement.time.size} points x {len(res.spec.channels)} channels"
    )


def coverage(seeds: int) -> None:
    import drivefeel
    from drivefeel.measured import read_map, write_log

    model = drivefeel.load(MODEL)
    cmap = read_map(MAP)
    truth_run = drivefeel.load(MODEL, params=TRUTH).simulate()
    truth = {"driveline.halfshaft.c": C, "engagement.mu_pos": FACTOR}
    kinds = ("corrected", "white")
    ways = ("aligned by the map", "known offset")
    hits = {(w, p, k): 0 for w in ways for p in truth for k in kinds}
    z: dict[tuple[str, str], list[float]] = {(w, p): [] for w in ways for p in truth}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(1000, 1000 + seeds):
            log = write_log(
                truth_run,
                Path(tmp) / f"log{seed}.mf4",
                cmap,
                rate=RATES,
                offset=OFFSET,
                noise=NOISE,
                seed=seed,
            )
            m = drivefeel.read_measurement(log, map=cmap)
            fits = {
                ways[0]: drivefeel.fit(model, m, PARAMS, map=cmap),
                ways[1]: drivefeel.fit(model, m.shifted(-OFFSET), PARAMS, window=cmap.window),
            }
            for way, res in fits.items():
                for i, p in enumerate(res.spec.parameters):
                    for k in kinds:
                        lo, hi = res.interval(i, white=k == "white")
                        hits[(way, p.path, k)] += lo <= truth[p.path] <= hi
                    z[(way, p.path)].append(
                        (res.fitted[i] - truth[p.path]) / res.stats.std_error[i]
                    )
            res = fits[ways[0]]
            shown = ", ".join(
                f"{p.path} {res.fitted[i]:.6g} +- {res.stats.std_error[i]:.3g} "
                f"(white {res.stats.std_error_white[i]:.3g})"
                for i, p in enumerate(res.spec.parameters)
            )
            print(f"seed {seed}: {shown}; {res.simulations} simulations")
    for (way, path, k), n in hits.items():
        print(f"coverage of the 95 % interval, {way}, {k}, {path}: {n}/{seeds}")
    for (way, path), zs in z.items():
        rms = (sum(x * x for x in zs) / len(zs)) ** 0.5
        print(f"{way}, {path}: RMS of (fitted - truth) / std_error = {rms:.2f} (1 if honest)")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="coverage logs (default 10)")
    args = ap.parse_args(argv)
    one_fit()
    if args.seeds > 0:
        coverage(args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
