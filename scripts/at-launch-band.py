#!/usr/bin/env python3
"""The dynamic converter's effect on the paper's launch (examples/paper/ATLaunchSteady.toml
against ATLaunchDynamic.toml: brake released from 5 to 7 s, 100 % pedal from 7.5 s) over the
uncertainty of the converter's torus (docs/vehicle-templates.md, "The paper's AT launch").

    python scripts/at-launch-band.py

For the nominal 258 mm torus of examples/paper/ATCar.toml and each of the 16 corners of d
+-10 %, core 0.4/0.6, blockage 0.85/0.95, stator_arc 0.2/0.4 (the blade angles and losses kept):
the steady run gets that torus's own steady curves (K, TR on the car's SR grid, the coupling
point replaced by the corner's), the dynamic run the torus itself, so that each pair differs
only by the dynamics. Prints the delay (`delay_time`), the peak jerk of the build-up
(`jerk_max`), the RMS jerk and the vibration dose value over the record after the pedal step
(`jerk_rms`, `vdv`: the 1-2 and 2-3 shifts included) of both runs and their differences, at the
nominal torus and as the band over the corners.
"""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path
from typing import Any

import drivefeel
from drivefeel import calibrate_tc

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "examples" / "paper"
CORNERS = {
    "d": (0.108, 0.132),
    "core": (0.4, 0.6),
    "blockage": (0.85, 0.95),
    "stator_arc": (0.2, 0.4),
}
GRID = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95]
KEYS = ("delay_time", "jerk_max", "jerk_rms", "vdv")


def converter() -> dict[str, Any]:
    """The car's converter block: its dynamic keys (angles, losses, metal inertias, torus)."""
    with open(PAPER / "ATCar.toml", "rb") as f:
        eng = tomllib.load(f)["engagement"]
    skip = {"type", "model", "SR", "TR", "K", "lockup", "Q_start"}
    return {k: v for k, v in eng.items() if k not in skip}


def curves(block: dict[str, Any]) -> dict[str, list[float]]:
    """The block's own steady curves on GRID plus its coupling point (SR, TR, K)."""
    sr = sorted({*GRID, round(calibrate_tc.coupling_point(block), 4)})
    k, tr, _ = calibrate_tc.steady_curves(block, sr)
    return {"SR": sr, "TR": [round(float(x), 4) for x in tr], "K": [round(float(x), 2) for x in k]}


def pair(geometry: dict[str, float]) -> dict[str, dict[str, float]]:
    """Delay and peak jerk of the steady and the dynamic launch on `geometry`."""
    block = {**converter(), "geometry": geometry}
    steady = {f"engagement.{k}": v for k, v in curves(block).items()}
    steady["engagement.geometry"] = geometry
    out = {}
    for name, params in (
        ("steady", steady),
        ("dynamic", {"engagement.geometry": geometry}),
    ):
        path = PAPER / f"ATLaunch{name.capitalize()}.toml"
        m = drivefeel.load(path, params=params).simulate().metrics()
        out[name] = {k: float(m[k]) for k in KEYS}
    return out


def main() -> None:
    nominal = converter()["geometry"]
    base = pair(nominal)
    rows = []
    for values in itertools.product(*CORNERS.values()):
        g = {**nominal, **dict(zip(CORNERS, values, strict=True))}
        rows.append((g, pair(g)))

    def diff(r: dict[str, dict[str, float]], k: str) -> float:
        return r["dynamic"][k] - r["steady"][k]

    units = (("delay_time", "ms", 1e3), ("jerk_max", "m/s^3", 1.0))
    units += (("jerk_rms", "m/s^3", 1.0), ("vdv", "m/s^1.75", 1.0))
    for k, unit, scale in units:
        band = [diff(r, k) * scale for _, r in rows]
        print(
            f"{k}: steady {base['steady'][k] * scale:.4g}, dynamic {base['dynamic'][k] * scale:.4g}"
            f" {unit}; dynamic - steady {diff(base, k) * scale:+.4g} {unit} at the nominal torus,"
            f" {min(band):+.4g} to {max(band):+.4g} over the 16 corners"
        )
    for g, r in rows:
        corner = ", ".join(f"{c} {g[c]:g}" for c in CORNERS)
        d = [f"{diff(r, k) * s:+.4g}" for k, s in (("delay_time", 1e3), ("jerk_max", 1.0))]
        print(f"  {corner}: delay {d[0]} ms, peak jerk {d[1]} m/s^3")


if __name__ == "__main__":
    main()
