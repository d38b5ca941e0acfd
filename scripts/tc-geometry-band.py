#!/usr/bin/env python3
"""The dynamic converter's lag behind the steady model, with its flow terms from a torus
geometry, over the geometry's uncertainty (docs/torque-converter.md, "Parameters from
geometry").

    python scripts/tc-geometry-band.py

The experiment is the lag test of tests/torque_converter_dynamic.rs: an engine inertia
(0.25 kg m^2) at 120 rad/s against the converter at stall (turbine fixed), its torque stepped
from the stall torque to 250 N m at 0.1 s; the delay is the time by which the dynamic model's
turbine torque reaches half-way after the steady model's. The steady model has the dynamic
one's own stall K and TR (so the two differ only by the dynamics). Blade angles and losses are
the calibrated 4L60E set's; the torus is the nominal 258 mm one (D = 0.258, d = 0.12 m,
core 0.5, blockage 0.9, stator_arc 0.3) and the corners of d +-10 %, core 0.4/0.6, blockage
0.85/0.95, stator_arc 0.2/0.4 (16 corners). Prints the delay at the nominal torus, its band
over the corners and the inertance of each.
"""

from __future__ import annotations

import itertools

import numpy as np

import drivefeel
from drivefeel import _core

# The calibrated 4L60E set's angles and losses (docs/torque-converter.md, "Parameter sets").
ANGLES = """alpha_impeller = 0.0
alpha_turbine = -38.1452
alpha_stator = 54.611
alpha_in_stator = -38.2986
C_shock_turbine = 0.848136
C_friction = 0.5
rho = 850.0
J_impeller = 0.109
J_turbine = 0.056
J_stator = 0.01
"""
NOMINAL = {"D": 0.258, "d": 0.12, "core": 0.5, "blockage": 0.9, "stator_arc": 0.3}
CORNERS = {
    "d": (0.108, 0.132),
    "core": (0.4, 0.6),
    "blockage": (0.85, 0.95),
    "stator_arc": (0.2, 0.4),
}
W_P = 120.0
T_STEP = 250.0


def geometry_line(g: dict[str, float]) -> str:
    return "geometry = { " + ", ".join(f"{k} = {v!r}" for k, v in g.items()) + " }\n"


def stall_point(block: str) -> tuple[float, float, float]:
    """Impeller torque, torque ratio and torus flow of the dynamic block at stall, W_P."""
    r = _core.converter_steady(block, np.array([W_P]), np.array([0.0]), "held")
    return (
        float(r["tau_impeller"][0]),
        float(r["tau_turbine"][0] / r["tau_impeller"][0]),
        float(r["Q"][0]),
    )


def model(converter: str, t0: float, q0: float) -> str:
    return f"""
[simulation]
stop_time = 0.6
output_interval = 0.0001
rtol = 1e-9
atol = 1e-11
outputs = ["tc.tau_turbine"]
[network]
connections = [
  ["drive.flange", "engine.flange_a"], ["engine.flange_b", "tc.impeller"],
  ["tc.turbine", "fix.flange"], ["case.flange", "owc.flange_a"], ["owc.flange_b", "tc.stator"],
]
[[element]]
type = "Torque"
name = "drive"
tau = "eng"
[[element]]
type = "Inertia"
name = "engine"
J = 0.25
w_start = {W_P}
[[element]]
type = "Fixed"
name = "fix"
[[element]]
type = "Fixed"
name = "case"
[[element]]
type = "OneWayClutch"
name = "owc"
fn_max = 1.0
f_normalized = 0.0
[[element]]
type = "TorqueConverter"
name = "tc"
{converter}
Q_start = {q0!r}
[[signal]]
type = "Step"
name = "eng"
offset = {t0!r}
height = {T_STEP - t0!r}
start_time = 0.1
"""


def half_way(text: str, level: float) -> float:
    r = drivefeel.loads(text).simulate()
    t, y = r.time, r["tc.tau_turbine"]
    i = int(np.argmax(y >= level))
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def delay(g: dict[str, float]) -> float:
    """Dynamic minus steady half-way time (s) for the torus `g`."""
    block = ANGLES + geometry_line(g)
    tp, tr, q0 = stall_point(block)
    k = float(W_P / np.sqrt(tp))
    steady = (
        f'model = "steady"\nSR = [0.0, 0.5]\nTR = [{tr!r}, 1.0]\nK = [{k!r}, {k!r}]\n'
        'K_unit = "rad/s/sqrt(Nm)"\nJ_impeller = 0.109\nJ_turbine = 0.056\nJ_stator = 0.01\n'
    )
    level = 0.5 * tr * (tp + T_STEP)
    dyn = half_way(model('model = "dynamic"\n' + block, tp, q0), level)
    return dyn - half_way(model(steady, tp, q0), level)


def main() -> None:
    nominal = delay(NOMINAL)
    print(f"nominal torus: delay {nominal * 1e3:.2f} ms")
    values = []
    for combo in itertools.product(*CORNERS.values()):
        g = dict(NOMINAL, **dict(zip(CORNERS, combo, strict=True)))
        values.append(delay(g))
        print("  " + ", ".join(f"{k} {g[k]}" for k in CORNERS) + f": {values[-1] * 1e3:.2f} ms")
    print(f"band over the 16 corners: {min(values) * 1e3:.2f} to {max(values) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
