"""drivefeel fit (docs/fit.md): two perturbed parameters of the launch recovered from a
synthetic logger file (write_log: logger names and units, noise, a clock offset, other rates),
with 95 % intervals that hold the truth; the fitted overrides reproduce the fitted run through
`-s @fitted.toml` and `load(params=path)`; bad input gives one error line and writes nothing;
the autocorrelation correction of the intervals on noise of known correlation."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import drivefeel
from drivefeel.fit import FitError, confidence, read_params
from drivefeel.fit_confidence import _tau
from drivefeel.measured import write_log

REPO = Path(__file__).resolve().parents[2]
MODEL = REPO / "examples/vehicles/Launch.toml"
MAP = REPO / "examples/measured/LaunchLog.map.toml"
PARAMS = REPO / "examples/measured/LaunchFit.toml"
#: The truth of the synthetic log: the clutch's friction curve x 0.94 and a stiffer
#: half-shaft (the fit starts from the model's 1.0 and 5100 N m/rad).
MU = [[0.0, 0.11], [20.0, 0.13]]
FACTOR = 0.94
C = 5800.0
TRUTH = {
    "engagement.mu_pos": [[w, mu * FACTOR] for w, mu in MU],
    "driveline.halfshaft.c": C,
}
#: Logger rates (Hz), noise (logger units: %, rpm, km/h, g) and clock offset (s).
RATES = {"pedal.y": 50.0, "brake.y": 50.0, "clutch.y": 50.0, "engine.w": 200.0}
RATES |= {"gearset_in.w": 200.0, "chassis.v": 50.0, "chassis.a": 500.0}
NOISE = {"pedal.y": 0.1, "brake.y": 0.1, "clutch.y": 0.1, "engine.w": 5.0}
NOISE |= {"gearset_in.w": 5.0, "chassis.v": 0.1, "chassis.a": 0.005}
OFFSET = 1.234
SEED = 11


def cli(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "drivefeel", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
        timeout=300,
    )


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic measurement: the launch at the truth, as a logger records it."""
    result = drivefeel.load(MODEL, params=TRUTH).simulate()
    out = tmp_path_factory.mktemp("log") / "Launch.mf4"
    return write_log(result, out, MAP, rate=RATES, offset=OFFSET, noise=NOISE, seed=SEED)


@pytest.fixture(scope="module")
def measured(log: Path) -> tuple[drivefeel.Measurement, Any]:
    """The synthetic log read with the shipped map (the map too, for its [align] and window)."""
    cmap = drivefeel.measured.read_map(MAP)
    return drivefeel.read_measurement(log, map=cmap), cmap


@pytest.fixture(scope="module")
def fitted(log: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """`drivefeel fit` of the shipped parameters file on the synthetic log."""
    out = tmp_path_factory.mktemp("fit") / "out"
    p = cli("fit", MODEL, "--measured", log, "--map", MAP, "--params", PARAMS, "-o", out)
    assert p.returncode == 0, p.stderr
    assert "driveline.halfshaft.c" in p.stdout and "95 % interval" in p.stdout
    return out, json.loads((out / "fit.json").read_text(encoding="utf-8"))


def test_fit_recovers_two_parameters_within_2_percent_inside_the_intervals(
    fitted: tuple[Path, dict],
) -> None:
    out, report = fitted
    by_path = {p["path"]: p for p in report["parameters"]}
    for path, truth in (("driveline.halfshaft.c", C), ("engagement.mu_pos", FACTOR)):
        p = by_path[path]
        assert abs(p["fitted"] - truth) <= 0.02 * truth, (path, p["fitted"], truth)
        assert p["ci95"][0] <= truth <= p["ci95"][1], (path, p["ci95"], truth)
        assert p["ci95"][0] < p["fitted"] < p["ci95"][1]
        assert not p["at_bound"]
    assert by_path["engagement.mu_pos"]["kind"] == "factor"
    assert by_path["engagement.mu_pos"]["start"] == 1.0
    assert report["success"] and report["cost_after"] < 0.5 * report["cost_before"]
    for ch in report["channels"].values():
        assert ch["rms_after"] < ch["rms_before"]
    assert report["simulations"] <= 60
    corr = np.array(report["correlation"])
    assert corr.shape == (2, 2) and np.allclose(np.diag(corr), 1.0)
    assert (out / "overlay.png").stat().st_size > 10_000


def test_fitted_overrides_reproduce_the_fitted_run(fitted: tuple[Path, dict], tmp_path: Path):
    out, report = fitted
    toml = out / "fitted.toml"
    factor = next(p["fitted"] for p in report["parameters"] if p["kind"] == "factor")
    c = next(p["fitted"] for p in report["parameters"] if p["path"] == "driveline.halfshaft.c")
    # fitted.toml holds the fitted values to the bit: the factor as the scaled table
    expected = {"driveline.halfshaft.c": c, "engagement.mu_pos": [[w, m * factor] for w, m in MU]}
    assert report["overrides"] == expected
    by_file = drivefeel.load(MODEL, params=toml).simulate()
    by_path = drivefeel.load(MODEL, params=Path(toml)).simulate()
    by_dict = drivefeel.load(MODEL, params=expected).simulate()
    p = cli("run", MODEL, "-s", f"@{toml}", "-o", tmp_path / "run", "--no-plot")
    assert p.returncode == 0, p.stderr
    by_dict.to_csv(tmp_path / "dict.csv")
    assert (tmp_path / "run/result.csv").read_bytes() == (tmp_path / "dict.csv").read_bytes()
    for r in (by_file, by_path):
        for name in by_dict.names:
            assert np.array_equal(r[name], by_dict[name]), name


def test_python_fit_gives_the_run_at_the_fitted_values(measured: tuple) -> None:
    model = drivefeel.load(MODEL)
    m, cmap = measured
    res = drivefeel.fit(model, m, PARAMS, map=cmap)
    again = model.simulate(params=res.overrides)
    for name in again.names:
        assert np.array_equal(again[name], res.after[name]), name
    assert res.to_toml().count("\n") == 2
    assert res.wall_time["simulate"] < res.wall_time["total"]


FIT = 'channels = { "chassis.a" = 0.05 }'
PARAM = '"driveline.halfshaft.c" = { start = 5.1e3, bounds = [2e3, 1e4] }'
#: case: ([fit] table, [parameters] table, the error line's pattern)
BAD = {
    "unknown path": (
        FIT,
        '"driveline.halfshaft.cc" = { start = 5.1e3, bounds = [2e3, 1e4] }',
        r"LaunchFit.toml:4: fit error \(key 'parameters.driveline.halfshaft.cc'\): the model "
        r"has no path 'driveline.halfshaft.cc'; did you mean 'driveline.halfshaft.c'",
    ),
    "bound excludes the start": (
        FIT,
        '"driveline.halfshaft.c" = { start = 5.1e3, bounds = [6e3, 1e4] }',
        r"LaunchFit.toml:4: .*halfshaft.c.bounds.*\[6000, 10000\] excludes the start value 5100",
    ),
    "lo >= hi": (
        FIT,
        '"driveline.halfshaft.c" = { start = 5.1e3, bounds = [1e4, 2e3] }',
        r"LaunchFit.toml:4: .*needs LO < HI, found \[10000, 2000\]",
    ),
    "no number": (
        FIT,
        '"engine.preset" = { start = 1.0, bounds = [0.5, 2] }',
        r"LaunchFit.toml:4: .*the model's value is 'I4_2.0T', not a number",
    ),
    "channel the measurement lacks": (
        'channels = { "chassis.pitch_angle" = 0.01 }',
        PARAM,
        r"LaunchFit.toml:2: fit error \(key 'fit.channels.chassis.pitch_angle'\): .*"
        r"Launch.mf4 has no channel 'chassis.pitch_angle'",
    ),
    "window outside the measurement": (
        FIT + "\nwindow = [0.5, 12.0]",
        PARAM,
        r"LaunchFit.toml:3: fit error \(key 'fit.window'\): the window \[0.5, 12\] s "
        r"reaches outside .*Launch.mf4, which covers",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_one_line_exit_2_nothing_written(case: str, log: Path, tmp_path: Path) -> None:
    fit_table, params, pattern = BAD[case]
    f = tmp_path / "LaunchFit.toml"
    f.write_text(f"[fit]\n{fit_table}\n[parameters]\n{params}\n", encoding="utf-8")
    if "window" in fit_table:  # one more line before [parameters]
        pattern = pattern.replace(":4:", ":5:")
    out = tmp_path / "out"
    p = cli("fit", MODEL, "--measured", log, "--map", MAP, "--params", f, "-o", out)
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr
    assert p.stdout == ""
    assert re.search(pattern, p.stderr), p.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [f]


def test_a_channel_the_model_lacks_is_one_error_line(log: Path, tmp_path: Path):
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        MAP.read_text(encoding="utf-8").replace('"gearset_in.w"', '"gearbox.w"'), "utf-8"
    )
    f = tmp_path / "p.toml"
    f.write_text(
        '[fit]\nchannels = { "gearbox.w" = 0.5 }\n[parameters]\n'
        '"driveline.halfshaft.c" = { start = 5.1e3, bounds = [2e3, 1e4] }\n',
        encoding="utf-8",
    )
    p = cli("fit", MODEL, "--measured", log, "--map", cmap, "--params", f, "-o", tmp_path / "o")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "p.toml:2: fit error (key 'fit.channels.gearbox.w'): the model has no result " in (
        p.stderr
    )
    assert not (tmp_path / "o").exists()


def test_a_model_that_fails_during_the_fit_stops_it_naming_the_values(measured: tuple) -> None:
    m, cmap = measured
    params = {
        "fit": {"channels": {"chassis.a": 0.05}},
        "parameters": {"engagement.r_inner": {"start": 0.09, "bounds": [0.05, 0.1]}},
    }
    with pytest.raises(FitError, match="the model at engagement.r_inner = 0.09 failed: ") as e:
        drivefeel.fit(drivefeel.load(MODEL), m, params, map=cmap)
    assert "r_inner = 0.09 m must be below r_outer" in str(e.value)


def test_a_signal_column_logged_in_percent_can_be_fitted(measured: tuple) -> None:
    """clutch.y has no unit in the model (a signal) and "1" in the measurement (from %)."""
    m, cmap = measured
    assert m.units["clutch.y"] == "1"
    params = {
        "fit": {"channels": {"clutch.y": 0.001, "chassis.a": 0.05}, "max_simulations": 3},
        "parameters": {"driveline.halfshaft.c": {"bounds": [2e3, 1e4]}},
    }
    res = drivefeel.fit(drivefeel.load(MODEL), m, params, map=cmap)
    assert res.to_dict()["channels"]["clutch.y"]["unit"] == "1"


def test_overrides_file_errors_name_the_file_and_line(tmp_path: Path) -> None:
    f = tmp_path / "o.toml"
    f.write_text('# fitted\n"simulation.stop_time" = 2.0\n"engine.idle_rpm" = -5\n', "utf-8")
    p = cli("params", MODEL, "-s", f"@{f}")
    assert p.returncode == 2, p.stderr
    assert f"override 'engine.idle_rpm' (from {f}:3): must be > 0" in p.stderr
    f.write_text("driveline.halfshaft.c = 5.0e3\n", "utf-8")
    p = cli("params", MODEL, "-s", f"@{f}")
    assert p.returncode == 2 and p.stderr.startswith(f"{f}:1: overrides file error (key 'drive")
    p = cli("params", MODEL, "-s", f"@{tmp_path / 'none.toml'}")
    assert p.returncode == 2 and "none.toml: overrides file error: cannot read it" in p.stderr
    with pytest.raises(drivefeel.ModelError, match=r"o.toml:1: overrides file error"):
        drivefeel.load(MODEL, params=f)


def test_an_override_after_a_table_over_several_lines_is_named_by_its_line(tmp_path: Path):
    """A row of a multi-line array alone on its line (`[20.0, 0.13]`) is no table header."""
    f = tmp_path / "o.toml"
    f.write_text(
        '"engagement.mu_pos" = [\n  [0.0, 0.11],\n  [20.0, 0.13]\n]\n"engine.idle_rpm" = -5\n',
        "utf-8",
    )
    with pytest.raises(
        drivefeel.ModelError, match=rf"'engine.idle_rpm' \(from {re.escape(str(f))}:5\)"
    ):
        drivefeel.load(MODEL, params=f)


def test_the_parameters_file_is_checked_before_any_simulation() -> None:
    model = drivefeel.load(MODEL)
    spec = read_params(PARAMS, model)
    assert [p.path for p in spec.parameters] == ["driveline.halfshaft.c", "engagement.mu_pos"]
    mu = spec.parameters[1]
    assert mu.factor and mu.column == 1 and mu.base == MU
    assert mu.override(2.0) == [[0.0, 0.22], [20.0, 0.26]]  # the value column only
    mounts = read_params(
        {
            "fit": {"channels": {"chassis.a": 0.05}},
            "parameters": {"mounts.mounts": {"factor": {"bounds": [0.5, 2.0]}, "column": 0}},
        },
        model,
    ).parameters[0]
    assert mounts.override(0.5)[0] == [1.0e5, 600.0, 0.25]
    with pytest.raises(drivefeel.ModelError, match="a table of 3 columns: say which"):
        read_params(
            {
                "fit": {"channels": {"chassis.a": 0.05}},
                "parameters": {"mounts.mounts": {"factor": {"bounds": [0.5, 2.0]}}},
            },
            model,
        )


def test_tau_and_the_corrected_interval_on_noise_of_known_correlation() -> None:
    rng = np.random.default_rng(3)
    n, rho = 20_000, 0.8
    e = rng.normal(size=n)
    ar = np.empty(n)
    ar[0] = e[0]
    for k in range(1, n):
        ar[k] = rho * ar[k - 1] + np.sqrt(1 - rho**2) * e[k]
    assert _tau(e) == pytest.approx(1.0, abs=0.1)
    assert _tau(ar) == pytest.approx((1 + rho) / (1 - rho), rel=0.15)  # 9
    # a mean fitted to AR(1) noise: the corrected error is sqrt(tau) times the white one
    jac = np.ones((n, 1))
    st = confidence(jac, ar - ar.mean(), np.ones(1), [slice(0, n)])
    assert st.std_error[0] / st.std_error_white[0] == pytest.approx(3.0, rel=0.1)
    assert st.effective_points == pytest.approx(n / 9, rel=0.15)
