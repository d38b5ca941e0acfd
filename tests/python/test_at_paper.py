"""The source paper's automatic car (examples/paper/ATCar.toml with its transmission controller,
issue 21) through the Python layer: `drivefeel compare` of the steady and the dynamic converter
launch writing the Fig 11 layout, with the dynamic converter's effect as the physics gives it;
the 1-2 up-shift's torque and inertia phases in the output torque and its metrics; the 6-3
kickdown; the four-wheel-drive variant's audit; an experiment's `set` under the command line's
`-s`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import drivefeel
from drivefeel import experiment

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper"


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "drivefeel", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_fig11_and_the_dynamic_converters_effect(tmp_path: Path) -> None:
    """The two launches differ only in the converter model: the dynamic one responds later (by
    about 1 ms, +0.9 to +2.1 ms over the torus' uncertainty: scripts/at-launch-band.py) while the
    build-up's peak jerk stays within 1 % (its sign changes over that band); the 1-2 shift that
    follows is harsher with the dynamic converter (jerk_rms over the record)."""
    out = tmp_path / "fig11"
    p = _cli(
        "compare",
        str(PAPER / "ATLaunchSteady.toml"),
        str(PAPER / "ATLaunchDynamic.toml"),
        "-o",
        str(out),
    )
    assert p.returncode == 0, p.stderr
    assert (out / "fig11.png").stat().st_size > 10_000
    m = json.loads((out / "metrics.json").read_text())
    s, d = m["ATLaunchSteady"], m["ATLaunchDynamic"]
    assert s["t0"] == d["t0"]
    delay = d["delay_time"] - s["delay_time"]
    assert 0.5e-3 < delay < 3e-3, delay
    assert abs(d["jerk_max"] / s["jerk_max"] - 1.0) < 0.01, (s["jerk_max"], d["jerk_max"])
    assert d["jerk_rms"] > 1.05 * s["jerk_rms"], (s["jerk_rms"], d["jerk_rms"])


def test_upshift_phases_in_the_output_torque_and_its_metrics() -> None:
    """ATUpshifts' 1-2 shift under load: the output torque falls in the torque phase (the
    off-going brake D hands over to C) and rises above its start in the inertia phase (the
    turbine and engine slowed to the new gear's speed); the shift's metrics are there."""
    outputs = [
        "chassis.a",
        "chassis.v",
        "pedal.y",
        "gear_selection.gear",
        "gear_selection.phase",
        "gearset_loss.tau_b",
        "gearset_C.tau",
        "gearset_C.w_rel",
        "gearset_D.tau",
        "gearset_D.w_rel",
    ]
    params = {"simulation.stop_time": 11.0, "simulation.outputs": outputs}
    r = drivefeel.load(PAPER / "ATUpshifts.toml", params=params).simulate()
    (shift,) = experiment.compute_metrics(r)["shifts"]
    assert (shift["from"], shift["to"], shift["clutch"]) == (1, 2, "gearset_C"), shift
    for key in ("shift_time", "torque_hole", "peak_jerk", "clutch_energy"):
        assert np.isfinite(shift[key]) and shift[key] > 0.0, (key, shift)
    # the controller's torque phase: the 50 ms fill and 150 ms of hand-over
    assert abs(shift["torque_phase"] - 0.2) < 0.005, shift
    t, tau = r["time"], np.abs(r["gearset_loss.tau_b"])
    t0, t1 = shift["t_start"], shift["t_start"] + shift["torque_phase"]
    start = float(np.interp(t0, t, tau))
    torque_end = float(np.interp(t1, t, tau))
    inertia = tau[(t > t1) & (t < shift["t_end"])]
    assert torque_end < 0.95 * start, (start, torque_end)
    assert inertia.max() > 1.3 * start, (start, inertia.max())
    # the on-coming element stuck from the end on
    after = (t > shift["t_end"] + 0.01) & (t < shift["t_end"] + 0.5)
    assert np.all(np.abs(r["gearset_C.w_rel"][after]) < 1e-9)


def test_kickdown_from_sixth_to_third() -> None:
    """Floored at 100 km/h in sixth: the controller goes 6-4-3 (two power-on down-shifts, each
    one swap), the first started within the pedal's rise."""
    r = drivefeel.load(PAPER / "ATKickdown.toml", params={"simulation.stop_time": 2.6}).simulate()
    done = [e["description"] for e in r.events if "gear_selection: in gear" in e["description"]]
    assert any("in gear 4 (from 6)" in d for d in done), done
    assert any("in gear 3 (from 4)" in d for d in done), done
    kick = [e["time"] for e in r.events if "kickdown on" in e["description"]]
    assert kick and 1.0 < kick[0] < 1.1, kick


def test_four_wheel_drive_launch_closes_its_audit() -> None:
    r = drivefeel.load(PAPER / "ATLaunchDynamicAWD.toml").simulate()
    assert abs(r.energy["relative_residual"]) < 1e-6, r.energy
    assert r["chassis.v"][-1] > 15.0


def test_the_command_line_overrides_an_experiments_set(tmp_path: Path) -> None:
    """ATLaunchDynamic's own `set` makes the converter dynamic; `-s` on the command line wins."""
    p = _cli(
        "params",
        str(PAPER / "ATLaunchDynamic.toml"),
        "-s",
        "engagement.model=steady",
    )
    assert p.returncode == 0, p.stderr
    line = next(x for x in p.stdout.splitlines() if x.startswith("engagement.model "))
    assert '"steady"' in line or " steady " in line, line
    p = _cli("params", str(PAPER / "ATLaunchDynamic.toml"))
    line = next(x for x in p.stdout.splitlines() if x.startswith("engagement.model "))
    assert "dynamic" in line, line
