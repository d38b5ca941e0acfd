#!/usr/bin/env python3
"""Make examples/measured/LaunchLog.mf4: a synthetic measurement of the launch with known truth.

    PYTHONPATH=python python scripts/make-launch-log.py [OUT.mf4]

The "truth": examples/vehicles/Launch.toml simulated with two parameters perturbed (the
values `drivefeel fit` must recover; tests and the fit read them from TRUTH below):

    engagement.mu_pos    = [[0.0, 0.1188], [20.0, 0.1404]]   # the clutch's friction curve x 1.08
    driveline.halfshaft.c = 4500.0                           # N m/rad (the model's 5100)

written by drivefeel.measured.write_log through examples/measured/LaunchLog.map.toml (logger
names and units: %, rpm, km/h, g) as a logger would record it:

    rates   100 Hz for pedal, brake, clutch command and the speeds, 1 kHz for the
            acceleration (RATES)
    offset  +2.345 s: the logger's clock runs 2.345 s ahead of the model's (OFFSET)
    noise   Gaussian, sigma in logger units (NOISE): 0.1 % on the pedals and the clutch
            command, 5 rpm on the speeds, 0.1 km/h on the vehicle speed, 0.005 g on the
            acceleration
    seed    2315 (SEED)

The same inputs give the same data; the bytes differ only in the file-history block's save
time, which asammdf stamps from the wall clock.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "examples/vehicles/Launch.toml"
MAP = REPO / "examples/measured/LaunchLog.map.toml"
OUT = REPO / "examples/measured/LaunchLog.mf4"
#: The truth: the model's friction curve [[0, 0.11], [20, 0.13]] x FACTOR, the stiffness C.
FACTOR, C = 1.08, 4500.0
TRUTH = {
    "engagement.mu_pos": [[0.0, 0.11 * FACTOR], [20.0, 0.13 * FACTOR]],
    "driveline.halfshaft.c": C,
}
RATES = {
    "pedal.y": 100.0,
    "brake.y": 100.0,
    "clutch.y": 100.0,
    "engine.w": 100.0,
    "gearset_in.w": 100.0,
    "chassis.v": 100.0,
    "chassis.a": 1000.0,
}
OFFSET = 2.345
NOISE = {
    "pedal.y": 0.1,
    "brake.y": 0.1,
    "clutch.y": 0.1,
    "engine.w": 5.0,
    "gearset_in.w": 5.0,
    "chassis.v": 0.1,
    "chassis.a": 0.005,
}
SEED = 2315


def main(argv: list[str]) -> int:
    import drivefeel
    from drivefeel.measured import write_log

    out = Path(argv[1]) if len(argv) > 1 else OUT
    result = drivefeel.load(MODEL, params=TRUTH).simulate()
    path = write_log(result, out, MAP, rate=RATES, offset=OFFSET, noise=NOISE, seed=SEED)
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
