"""Write examples/converter/transient.csv: a synthetic reference transient for stage 2 of the
torque converter calibration (`drivefeel calibrate-tc-transient`, docs/torque-converter.md).

Not a measurement: drivefeel's own dynamic converter model makes it. The converter is the
stage-1 result, `drivefeel calibrate-tc examples/converter/4L60E_curves.csv` (the calibrated
4L60E geometry and losses, rounded as that command writes them), with inertial terms chosen to
differ from the values that block starts stage 2 from (J_impeller 0.109, J_turbine 0.056 kg m^2,
L_flow 0.30 m), so that the fit has something to find. The torques are inputs of the file; the
speeds are what the model gives for them, plus Gaussian noise.

    .venv/bin/python scripts/gen_transient.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drivefeel import calibrate_tc as ctc

REPO = Path(__file__).resolve().parents[1]
CURVES = REPO / "examples" / "converter" / "4L60E_curves.csv"
OUT = REPO / "examples" / "converter" / "transient.csv"

#: The inertial terms of the reference converter (what stage 2 should recover).
TRUE = {"J_impeller": 0.13, "J_turbine": 0.07, "L_flow": 0.40}
W_IMPELLER0, W_TURBINE0 = 150.0, 75.0  # rad/s: a steady state at SR 0.5
DT, T_END = 0.002, 0.6  # s: 500 Hz for 0.6 s, 301 rows
STEP_AT, STEP = 0.05, 0.5  # impeller torque step: +50 % at 0.05 s
OSC_AT, OSC_HZ, OSC = 0.25, 12.0, 0.3  # then a 12 Hz oscillation of 30 % amplitude
NOISE, SEED = 0.1, 20261215  # rad/s (about 1 rpm) on both speeds; NumPy default_rng seed


def main() -> None:
    stage1 = ctc.rounded(ctc.fit_steady(ctc.read_curves(CURVES)).params)
    params = {**stage1, **TRUE}
    t = np.round(np.arange(0.0, T_END + DT / 2, DT), 9)
    s = ctc.steady(params, [W_IMPELLER0], [W_TURBINE0])
    tp0, tt0 = float(s["tau_impeller"][0]), float(s["tau_turbine"][0])
    wave = OSC * np.sin(2 * np.pi * OSC_HZ * t) * (t >= OSC_AT)
    tau_p = np.round(tp0 * (1 + STEP * (t >= STEP_AT) + wave), 4)
    tau_l = np.full_like(t, round(-tt0, 4))
    data = ctc.synthetic_transient(
        params, t, tau_p, tau_l, W_IMPELLER0, W_TURBINE0, noise=NOISE, seed=SEED
    )
    head = [
        "Synthetic reference transient for drivefeel calibrate-tc-transient: NOT a measurement.",
        "Made by scripts/gen_transient.py with drivefeel's dynamic (Hrovat-Tobler) converter:",
        "geometry and losses of the stage-1 fit to examples/converter/4L60E_curves.csv",
        f"(drivefeel calibrate-tc), inertial terms J_impeller = {TRUE['J_impeller']} kg m^2,",
        f"J_turbine = {TRUE['J_turbine']} kg m^2, L_flow = {TRUE['L_flow']} m;",
        "the stator on a one-way clutch to the case.",
        f"Start: steady state at w_impeller = {W_IMPELLER0:g}, w_turbine = {W_TURBINE0:g} rad/s"
        f" (SR 0.5), where tau_impeller = {tp0:.4f} N m.",
        f"tau_impeller (input): +{STEP:.0%} step at {STEP_AT} s, from {OSC_AT} s a {OSC_HZ:g} Hz"
        f" oscillation of {OSC:.0%} of the start torque.",
        "tau_load (input): constant, the steady turbine torque at the start (negative: it brakes).",
        f"w_impeller, w_turbine: the model's speeds plus Gaussian noise, sigma {NOISE} rad/s"
        f" (NumPy default_rng seed {SEED}).",
        "Units: s, rad/s, N m.",
    ]
    with OUT.open("w", encoding="utf-8", newline="\n") as f:
        f.writelines(f"# {line}\n" for line in head)
        f.write("time,w_impeller,w_turbine,tau_impeller,tau_load\n")
        for row in zip(
            data.t, data.w_impeller, data.w_turbine, data.tau_impeller, data.tau_load, strict=True
        ):
            f.write(f"{row[0]:.3f},{row[1]:.4f},{row[2]:.4f},{row[3]:.4f},{row[4]:.4f}\n")
    print(f"wrote {OUT.relative_to(REPO)}: {len(t)} rows")


if __name__ == "__main__":
    main()
