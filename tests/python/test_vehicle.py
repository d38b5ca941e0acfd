"""The vehicle as a whole (issue 6): the shipped launch experiment, brakes holding against
creep, the acceleration in a fixed gear against F/m_eff, the shuffle frequency of a tip-in
against the modal analysis, and the command line. Element-level checks (tyre, chassis,
engine, mounts, brakes) are in the Rust tests of each element."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import drivefeel
from drivefeel import experiment, metrics

REPO = Path(__file__).resolve().parents[2]
VEH = REPO / "examples" / "vehicles"
KMH = 3.6


def write_pair(tmp: Path, vehicle_edits: dict[str, str], exp_text: str, name: str = "exp") -> Path:
    """The shipped vehicle with `vehicle_edits` (old -> new text) beside an experiment."""
    veh = (VEH / "Car1500FR.toml").read_text(encoding="utf-8")
    for old, new in vehicle_edits.items():
        assert old in veh, old
        veh = veh.replace(old, new)
    (tmp / "Car1500FR.toml").write_text(veh, encoding="utf-8")
    path = tmp / f"{name}.toml"
    path.write_text(exp_text, encoding="utf-8")
    return path


def experiment_text(
    driver: str, stop: float, outputs: list[str] | None = None, oil_c: float = 80.0
) -> str:
    outs = "" if outputs is None else "outputs = [" + ", ".join(f'"{o}"' for o in outputs) + "]"
    return f"""
[experiment]
name = "test"
vehicle = "Car1500FR.toml"

[driver]
{driver}

[[signal]]
type = "Constant"
name = "oil_temperature"
k = {oil_c}

[simulation]
stop_time = {stop}
output_interval = 0.005
rtol = 1e-7
atol = 1e-9
{outs}
"""


@pytest.fixture(scope="module")
def launch() -> drivefeel.Result:
    return drivefeel.load(VEH / "Launch.toml").simulate()


def test_launch_reaches_20_kmh_in_5_s(launch: drivefeel.Result) -> None:
    """Issue 6: the first-gear launch reaches 20 km/h within 5 +- 1 s (of the pedal event)."""
    t, v = launch["time"], launch["chassis.v"] * KMH
    t0 = float(t[np.nonzero(launch["pedal.y"] > 0.05)[0][0]])
    above = np.nonzero(v >= 20.0)[0]
    assert above.size, f"the launch reaches only {v.max():.2f} km/h"
    t20 = float(t[above[0]]) - t0
    print(f"[vehicle] launch: 20 km/h at {t20:.3f} s after the pedal event (t0 = {t0} s)")
    assert 4.0 <= t20 <= 6.0, t20


def test_launch_energy_audit(launch: drivefeel.Result) -> None:
    e = launch.energy
    print(f"[vehicle] launch energy audit: relative residual {e['relative_residual']:.2e}")
    assert e["relative_residual"] < 1e-4, e


def test_launch_metrics_are_finite(launch: drivefeel.Result) -> None:
    assert launch.metrics_config is not None
    m = launch.metrics()
    for k in ("delay_time", "a_peak", "jerk_max", "jerk_rms", "time_to_speed"):
        assert k in m and np.isfinite(m[k]), (k, m.get(k))


def test_brakes_hold_against_creep(tmp_path: Path) -> None:
    """Engine idling in gear with the clutch at a creep demand, brakes applied: less than 1e-6 m
    of travel in 5 s (issue 6)."""
    path = write_pair(
        tmp_path,
        {},
        experiment_text(
            "brake = [[0.0, 1.0], [5.0, 1.0]]\npedal = [[0.0, 0.0], [5.0, 0.0]]\n"
            "clutch = [[0.0, 0.0], [1.0, 0.1], [5.0, 0.1]]",
            5.0,
            ["chassis.x", "chassis.v", "engagement.tau", "engine.w", "brake_rl.mode"],
        ),
    )
    r = drivefeel.load(path).simulate()
    travel = float(np.max(np.abs(r["chassis.x"] - r["chassis.x"][0])))
    creep = float(np.max(np.abs(r["engagement.tau"])))
    print(f"[vehicle] brakes on, creep torque up to {creep:.1f} N m: travel {travel:.2e} m in 5 s")
    assert creep > 5.0, "the test needs a creep torque to hold against"
    assert travel < 1e-6, travel
    applied = r["time"] >= 0.2  # the line pressure builds up through its 50 ms lag first
    assert np.all(r["brake_rl.mode"][applied] == 0), "the rear brakes must stay stuck"


def shuffle_mode(model: drivefeel.Model, t: float) -> tuple[float, float]:
    """The shuffle mode of the linearized vehicle at time t: the least-damped oscillatory mode
    in the 2-8 Hz driveability band (physics.md section 4); its damped frequency and zeta."""
    band = [
        md
        for md in model.modes(t).oscillatory
        if md.damped_frequency is not None and 2.0 <= md.damped_frequency <= 8.0
    ]
    assert band, "no oscillatory mode in the 2-8 Hz band"
    md = min(band, key=lambda m: m.damping_ratio or 1.0)
    return float(md.damped_frequency), float(md.damping_ratio)


def test_tip_in_shuffle_matches_the_modal_analysis() -> None:
    """Issue 6: the shuffle frequency seen in a tip-in matches the modal analysis of the
    linearized vehicle within 3 %."""
    path = VEH / "TipIn.toml"
    model = drivefeel.load(path)
    r = model.simulate()
    assert r.metrics_config is not None
    m = r.metrics()
    f_seen = m["shuffle_frequency"]
    f_mode, zeta = shuffle_mode(model, m["t0"] + 1.0)
    err = f_seen / f_mode - 1.0
    print(
        f"[vehicle] tip-in shuffle {f_seen:.4f} Hz (zeta {m['shuffle_damping']:.3f} from the "
        f"log decrement) vs mode {f_mode:.4f} Hz (zeta {zeta:.3f}): {err:+.2%}"
    )
    assert abs(err) < 0.03, err


def test_fixed_gear_acceleration_is_f_over_m_eff(tmp_path: Path) -> None:
    """Issue 6: a constant wheel torque in a fixed gear gives a = F/m_eff (rotating inertias
    reflected) within 0.5 % once transients have settled. The engine gives a flat 50 N m
    (flat curves, no idle control), the road load is off, the clutch stays closed."""
    edits = {
        'preset = "I4_2.0T"': 'preset = "I4_2.0T"\nfull_load = [[0.0, 50.0], [9000.0, 50.0]]\n'
        "motoring = [[0.0, 0.0], [9000.0, 0.0]]\nidle_kp = 0.0\nidle_ki = 0.0\nT_lag = 0.05",
        'type = "Chassis"': 'type = "Chassis"\ncd_A = 0.0\nc_rr = 0.0',
    }
    text = experiment_text(
        "pedal = [[0.0, 1.0], [8.0, 1.0]]\nbrake = [[0.0, 0.0], [8.0, 0.0]]\n"
        "clutch = [[0.0, 1.0], [8.0, 1.0]]",
        6.0,
        ["chassis.a", "chassis.v", "engine.tau", "engagement.w_rel", "engagement.mode"],
    ).replace('name = "test"', 'name = "test"\nv_start = 3.0')
    r = drivefeel.load(write_pair(tmp_path, edits, text)).simulate()
    t = r["time"]
    late = t >= 4.0
    assert np.all(r["engagement.mode"][late] == 0), "the clutch must be locked"
    assert np.allclose(r["engine.tau"][late], 50.0, rtol=1e-6)
    # rotating inertias reflected to the wheel (vehicle file): J_wheel 1.22 x 4, carrier 0.05,
    # side gears 0.005 x 2 at wheel speed; pinion 0.005 and gearbox output 0.01 at i_fd;
    # gearbox input 0.02 and the engine's crank 0.15 (preset) at i_g i_fd
    i_g, i_fd, r_w = 3.91, 3.62, 0.318
    j_red = (
        4 * 1.22 + 0.05 + 2 * 0.005 + (0.005 + 0.01) * i_fd**2 + (0.02 + 0.15) * (i_g * i_fd) ** 2
    )
    m_eff = 1500.0 + j_red / r_w**2
    a_pred = 50.0 * i_g * i_fd / r_w / m_eff
    a = float(np.mean(r["chassis.a"][late]))
    err = a / a_pred - 1.0
    print(f"[vehicle] fixed gear: a = {a:.5f} m/s^2 vs F/m_eff = {a_pred:.5f} m/s^2: {err:+.3%}")
    assert abs(err) < 0.005, err


def test_cold_launch_jerks_harder() -> None:
    """Issue 5 judged where the driver feels it (issue 6): the same launch with the oil at -10
    degC and at 80 degC. Cold, the clutch torque rises earlier and its peak rate of rise is
    higher, at every filter cutoff from 5 Hz to none, and so is the car's jerk (the source
    paper: 2.5 times); warm, the torque rises later and smoother."""
    runs = {}
    for name in ("Launch", "LaunchCold"):
        path = VEH / f"{name}.toml"
        r = drivefeel.load(path).simulate()
        assert r.metrics_config is not None
        runs[name] = (r, r.metrics())
    (warm, mw), (cold, mc) = runs["Launch"], runs["LaunchCold"]

    def t_torque(r: drivefeel.Result, level: float) -> float:
        i = np.nonzero(np.abs(r["engagement.tau"]) >= level)[0]
        return float(r["time"][i[0]])

    t_w, t_c = t_torque(warm, 20.0), t_torque(cold, 20.0)
    print(f"[vehicle] clutch torque reaches 20 N m: cold {t_c:.3f} s, warm {t_w:.3f} s")
    assert t_c < t_w
    for fc in (5.0, 10.0, 15.0, None):
        cfg = metrics.MetricsConfig(accel_cutoff=fc, jerk_cutoff=fc)
        rates = []
        for r in (cold, warm):
            s = metrics.signals(r["time"], np.abs(r["engagement.tau"]), cfg)
            rates.append(float(np.max(s["jerk"][(s["t"] > 1.0) & (s["t"] < 3.0)])))
        print(
            f"[vehicle] peak rate of torque rise, cutoff {fc} Hz: cold {rates[0]:.0f}, "
            f"warm {rates[1]:.0f} N m/s"
        )
        assert rates[0] > rates[1]
    ratio = mc["jerk_max"] / mw["jerk_max"]
    print(
        f"[vehicle] jerk_max cold {mc['jerk_max']:.1f}, warm {mw['jerk_max']:.1f} m/s^3 "
        f"(x{ratio:.2f}); jerk_rms cold {mc['jerk_rms']:.2f}, warm {mw['jerk_rms']:.2f}"
    )
    assert ratio > 1.5
    assert mc["jerk_rms"] > mw["jerk_rms"]


def test_cli_run_writes_metrics_and_figure(tmp_path: Path) -> None:
    out = tmp_path / "out"
    p = subprocess.run(
        [sys.executable, "-m", "drivefeel", "run", str(VEH / "Launch.toml"), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert p.returncode == 0, p.stderr
    for f in ("result.csv", "summary.json", "metrics.json", "plot.png"):
        assert (out / f).is_file(), f
    m = json.loads((out / "metrics.json").read_text())
    assert m["time_to_speed"] is not None


def test_cli_compare(tmp_path: Path) -> None:
    a = VEH / "Launch.toml"
    b = tmp_path / "LaunchFirm.toml"
    text = a.read_text(encoding="utf-8").replace('"Car1500FR.toml"', f'"{VEH / "Car1500FR.toml"}"')
    assert "[1.5, 0.35]" in text
    b.write_text(re.sub(r"\[1\.5, 0\.35\]", "[1.2, 0.35]", text), encoding="utf-8")
    out = tmp_path / "cmp"
    p = subprocess.run(
        [sys.executable, "-m", "drivefeel", "compare", str(a), str(b), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert p.returncode == 0, p.stderr
    assert "jerk_max" in p.stdout
    for f in ("compare.png", "metrics.json", "metrics.csv", "Launch.csv", "LaunchFirm.csv"):
        assert (out / f).is_file(), f
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) == {"Launch", "LaunchFirm"}


def test_launch_figure_filters_each_run_with_its_own_config() -> None:
    # two runs of one acceleration record, drawn with different jerk filters (as `compare`
    # does for experiments with different [metrics] tables): each jerk line is the one the
    # metrics of that run see
    t = np.linspace(0.0, 4.0, 2001)
    a = np.tanh(3.0 * (t - 1.0)) + 0.2 * np.sin(2 * np.pi * 15.0 * t)
    run = {"time": t, "chassis.a": a}
    cfgs = [metrics.MetricsConfig(jerk_cutoff=5.0), metrics.MetricsConfig(jerk_cutoff=None)]
    fig = experiment.launch_figure([("soft", run), ("raw", run)], None, cfgs)
    lines = fig.axes[3].get_lines()
    assert len(lines) == 2
    for line, cfg in zip(lines, cfgs, strict=True):
        expected = metrics.signals(t, a, cfg)["jerk"]
        assert np.array_equal(line.get_ydata(), expected)
    assert not np.allclose(lines[0].get_ydata(), lines[1].get_ydata())
    with pytest.raises(ValueError, match="2 metrics configs for 1 runs"):
        experiment.launch_figure([("soft", run)], None, cfgs)


def test_metrics_module_is_the_one_used() -> None:
    assert experiment.metrics is metrics


DRIVELINE_RWD = """[driveline]
type = "Driveline"
final_drive = 3.62
propshaft = { c = 3.3e4, d = 20.0 }      # 75 x 2 mm tube, 1.5 m (physics.md 5.5)
halfshaft = { c = 5.1e3, d = 25.0 }      # 25 mm solid, 0.6 m (physics.md 5.5)
J_pinion = 0.005
J_carrier = 0.05
J_side = 0.005
"""
AXLE = (
    "{ final_drive = 3.62, propshaft = { c = 3.3e4, d = 20.0 }, "
    "halfshaft = { c = 5.1e3, d = 25.0 }, J_pinion = 0.005, J_carrier = 0.05, J_side = 0.005 }"
)
# without a propshaft (the final drive sits in the gearbox case): no propshaft, no pinion shaft
DRIVELINE_IN_CASE = DRIVELINE_RWD.replace(
    "propshaft = { c = 3.3e4, d = 20.0 }      # 75 x 2 mm tube, 1.5 m (physics.md 5.5)\n", ""
).replace("J_pinion = 0.005\n", "")
TEMPLATES = {
    "mid_engine_rwd": DRIVELINE_IN_CASE,
    "front_wheel_drive": DRIVELINE_IN_CASE,
    "four_wheel_drive": (
        '[driveline]\ntype = "Driveline"\ntorque_split = 0.4\nJ_transfer = 0.01\n'
        f"front = {AXLE}\nrear = {AXLE}\n"
    ),
}


@pytest.mark.parametrize("template", sorted(TEMPLATES))
def test_every_template_launches(template: str, tmp_path: Path) -> None:
    """The other three templates on the same car: the launch runs, the energy audit closes, and
    the driven axle pushes (front for front-wheel drive, rear for the rear drives, both for
    four-wheel drive with the centre differential's 40/60 split)."""
    edits = {
        'template = "front_engine_rwd"': f'template = "{template}"',
        DRIVELINE_RWD: TEMPLATES[template],
    }
    text = experiment_text(
        "pedal = [[0.0, 0.0], [0.2, 0.35], [4.0, 0.35]]\nbrake = [[0.0, 0.0], [4.0, 0.0]]\n"
        "clutch = [[0.0, 0.0], [0.3, 0.0], [0.6, 0.08], [2.0, 0.3], [3.0, 1.0], [4.0, 1.0]]",
        4.0,
        ["chassis.v", "chassis.Fx_fl", "chassis.Fx_fr", "chassis.Fx_rl", "chassis.Fx_rr"],
    )
    r = drivefeel.load(write_pair(tmp_path, edits, text)).simulate()
    late = r["time"] >= 3.0
    front = float(np.mean(r["chassis.Fx_fl"][late] + r["chassis.Fx_fr"][late]))
    rear = float(np.mean(r["chassis.Fx_rl"][late] + r["chassis.Fx_rr"][late]))
    v_end = float(r["chassis.v"][-1])
    print(
        f"[vehicle] {template}: v(4 s) = {v_end * KMH:.2f} km/h, tyre forces front {front:.0f} N, "
        f"rear {rear:.0f} N, energy residual {r.energy['relative_residual']:.1e}"
    )
    assert r.energy["relative_residual"] < 1e-4, r.energy
    assert v_end > 1.0
    if template == "front_wheel_drive":
        assert front > 0.0 and rear < 0.0  # the rear wheels only roll (rolling resistance)
    elif template == "mid_engine_rwd":
        assert rear > 0.0 and front < 0.0
    else:
        share = front / (front + rear)
        assert 0.3 < share < 0.5, share


CONVERTER = """[engagement]
type = "TorqueConverter"
model = "steady"
SR = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95]
TR = [2.00, 1.88, 1.77, 1.66, 1.55, 1.43, 1.32, 1.21, 1.10, 1.04, 1.00, 1.00]
K = [144.4, 146.6, 149.4, 152.5, 157.4, 163.7, 172.2, 183.3, 197.3, 210.7, 227.2, 304.4]
J_impeller = 0.109
J_turbine = 0.056

[engagement.lockup]
p_max = 5.0e5
T_actuator = 0.05
p_release = 0.5e5
A_piston = 0.03
n_surfaces = 2
R_inner = 0.10
R_outer = 0.13
damper = { c = 1500.0, d = 5.0, J = 0.02 }
"""


def converter_car(tmp: Path, driver: str, stop: float, outputs: list[str]) -> drivefeel.Result:
    """The car with the converter instead of the wet clutch (its brake lines start at the
    pedal's pressure, `p_start = "steady"`)."""
    veh = (VEH / "Car1500FR.toml").read_text(encoding="utf-8")
    start = veh.index("[engagement]")
    end = veh.index("[gearset]")
    edits = {veh[start:end]: CONVERTER + "\n"}
    return drivefeel.load(write_pair(tmp, edits, experiment_text(driver, stop, outputs))).simulate()


def test_converter_car_holds_on_the_brakes_and_locks_up(tmp_path: Path) -> None:
    """The automatic: the converter (GM 4L60E curves) creeps at idle in gear; the brakes hold the
    car (< 1e-6 m in 5 s); released, the car creeps away; the driver's clutch demand applies the
    lock-up clutch, which locks the engine to the gearbox input."""
    held = converter_car(
        tmp_path,
        "brake = [[0.0, 1.0], [5.0, 1.0]]\npedal = [[0.0, 0.0], [5.0, 0.0]]\n"
        "clutch = [[0.0, 0.0], [5.0, 0.0]]",
        5.0,
        ["chassis.x", "engagement.tau_turbine", "brake_rr.mode"],
    )
    # travel: where the car is after 5 s; the rocking on tyres and suspension while the stall
    # load pulls the idle down (750 -> 540 rpm, the idle controller brings it back) is reported
    travel = abs(float(held["chassis.x"][-1] - held["chassis.x"][0]))
    rock = float(np.max(np.abs(held["chassis.x"])))
    creep = float(np.max(np.abs(held["engagement.tau_turbine"][held["time"] > 1.0])))
    print(
        f"[vehicle] converter car on the brakes: creep {creep:.1f} N m, travel in 5 s "
        f"{travel:.1e} m (largest excursion {rock:.1e} m)"
    )
    assert creep > 10.0 and travel < 1e-6 and rock < 1e-5
    run = converter_car(
        tmp_path,
        "brake = [[0.0, 1.0], [0.5, 1.0], [0.7, 0.0], [8.0, 0.0]]\n"
        "pedal = [[0.0, 0.0], [1.0, 0.0], [1.5, 0.3], [8.0, 0.3]]\n"
        "clutch = [[0.0, 0.0], [5.0, 0.0], [5.5, 1.0], [8.0, 1.0]]",
        8.0,
        ["chassis.v", "engine.w", "gearset_in.w", "engagement_lockup.mode"],
    )
    t = run["time"]
    slip_before = float(
        np.mean(run["engine.w"][(t > 4.0) & (t < 5.0)] - run["gearset_in.w"][(t > 4.0) & (t < 5.0)])
    )
    late = t > 7.0
    print(
        f"[vehicle] converter slip before lock-up {slip_before:.1f} rad/s; "
        f"v(8 s) {run['chassis.v'][-1] * KMH:.1f} km/h; "
        f"energy {run.energy['relative_residual']:.1e}"
    )
    assert slip_before > 5.0
    assert np.all(run["engagement_lockup.mode"][late] == 0), "the lock-up clutch must be locked"
    assert run.energy["relative_residual"] < 1e-4
