#!/usr/bin/env python3
"""Benchmark: read a 10-minute 1 kHz MDF4 log with 50 channels through read_measurement.

    PYTHONPATH=python python scripts/bench-read-mdf.py [--minutes 10] [--channels 50]

Writes the log first with asammdf (one data group, float64 channels Ch00..Ch49 in rpm, on one
1 kHz master), then times, best of three each, in the same process:

    read_measurement(path, map)      with a 50-channel map (each channel into rad/s, resampled
                                     onto the 1 ms grid)
    MDF(path).to_dataframe()         asammdf's own read of the same file into pandas

and prints the ratio and where read_measurement's time goes (cProfile, top functions).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def write(path: Path, minutes: float, channels: int) -> None:
    from asammdf import MDF, Signal

    t = np.arange(int(minutes * 60 * 1000)) / 1000.0
    rng = np.random.default_rng(0)
    sigs = [
        Signal(
            800.0 + 10.0 * np.sin(0.1 * (k + 1) * t) + rng.normal(0, 1, t.size),
            t,
            name=f"Ch{k:02d}",
            unit="rpm",
        )
        for k in range(channels)
    ]
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    mdf.save(path, overwrite=True)
    mdf.close()


def best(fn: Callable[[], object], n: int = 3) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--channels", type=int, default=50)
    args = ap.parse_args()
    from asammdf import MDF

    from drivefeel import read_measurement

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mf4"
        t0 = time.perf_counter()
        write(path, args.minutes, args.channels)
        print(f"wrote {path.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - t0:.2f} s")
        cmap = {f"c{k}.w": {"name": f"Ch{k:02d}", "unit": "rpm"} for k in range(args.channels)}
        m = read_measurement(path, cmap)
        print(f"read_measurement: {len(m) - 1} channels x {m.time.size} points")
        ours = best(lambda: read_measurement(path, cmap))

        def theirs_read() -> None:
            with MDF(path) as mdf:
                mdf.to_dataframe()

        theirs = best(theirs_read)
        print(f"read_measurement      {ours:.3f} s (best of 3)")
        print(f"MDF().to_dataframe()  {theirs:.3f} s (best of 3)")
        print(f"ratio                 {ours / theirs:.2f}")
        prof = cProfile.Profile()
        prof.runcall(read_measurement, path, cmap)
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
        print(out.getvalue())


if __name__ == "__main__":
    main()
