"""Measured data in (issue 23): a synthetic launch log read, aligned and scored.

The measurement is a drivefeel launch with known parameters (scripts/make-launch-log.py's
TRUTH), written by `write_log` as MDF4 with logger names and units (%, rpm, km/h, g), Gaussian
noise, a logger clock 2.345 s ahead and two sample rates (100 Hz and 1 kHz); it is read through
a channel map, aligned by the pedal crossing and compared with the same model.
"""

from __future__ import annotations

import math
import runpy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import drivefeel
from drivefeel import cli, overlay, unitconv
from drivefeel.measured import MeasurementError, align_to_map, read_map, read_measurement

REPO = Path(__file__).resolve().parents[2]
MAP = REPO / "examples/measured/LaunchLog.map.toml"
MODEL = REPO / "examples/vehicles/Launch.toml"
OFFSET = 2.345
SEED = 1
#: Seeds of the noise that estimate each metric's spread (none of them is SEED).
SPREAD_SEEDS = (11, 12, 13, 14, 15, 16)


#: scripts/make-launch-log.py's names: TRUTH, RATES, NOISE of the shipped log.
MK = SimpleNamespace(**runpy.run_path(str(REPO / "scripts/make-launch-log.py")))


@pytest.fixture(scope="module")
def truth():
    model = drivefeel.load(MODEL, params=MK.TRUTH)
    return model, model.simulate()


def _log(tmp: Path, result, seed: int) -> Path:
    return drivefeel.measured.write_log(
        result, tmp / f"log{seed}.mf4", MAP, rate=MK.RATES, offset=OFFSET, noise=MK.NOISE, seed=seed
    )


@pytest.fixture(scope="module")
def log(tmp_path_factory, truth):
    return _log(tmp_path_factory.mktemp("log"), truth[1], SEED)


def test_offset_recovered_within_its_noise_bound(log, truth):
    # The pedal ramps 0 -> 0.35 over 0.5 s (slope 0.7 /s), logged at 100 Hz with sigma 0.1 %.
    # The crossing of 0.05 comes from a line through the samples within +-0.025 of it
    # (n = 0.05 / 0.7 * 100 = 7 samples): sigma_t = sigma / (slope sqrt(n)) = 0.54 ms; the
    # bound is 4 sigma_t (2.2 ms), under one pedal sample (10 ms) and about two grid steps.
    slope, sigma, rate = 0.35 / 0.5, MK.NOISE["pedal.y"] / 100.0, MK.RATES["pedal.y"]
    n = 2 * 0.025 / slope * rate
    bound = 4.0 * sigma / (slope * math.sqrt(n))
    m = read_measurement(log, map=MAP, units=truth[1].units)
    # unshifted: the channels' common span starts at the 100 Hz clock's first tick >= 2.345 s
    assert m.offset == 0.0 and m.time[0] == pytest.approx(math.ceil(OFFSET * rate) / rate)
    a = align_to_map(m, truth[1], read_map(MAP))
    assert abs(a.offset + OFFSET) <= bound < 1.0 / rate
    assert a.time[0] == pytest.approx(m.time[0] + a.offset)


def test_units_converted_into_si(log, truth):
    m = read_measurement(log, map=MAP)
    assert m.units["engine.w"] == "rad/s" and m.units["chassis.a"] == "m/s^2"
    assert m.units["chassis.v"] == "m/s" and m.units["pedal.y"] == "1"
    steps = np.diff(m.time)
    assert np.allclose(steps, 1e-3, rtol=0, atol=1e-9)  # the map's grid, over both rates
    assert unitconv.convert([3.6], "km/h", "m/s")[0] == pytest.approx(1.0)


def _comparison(model, result, path: Path) -> overlay.Comparison:
    return overlay.compare(model, path, MAP, result=result)


def test_metric_differences_under_noise_bounds(tmp_path, log, truth):
    """Each metric's measured - model difference lies within 4 sigma of the noise, sigma the
    metric's standard deviation over six other noise seeds through the same pipeline (write,
    read, align, metrics). A bias of the pipeline (units, resampling, alignment) moves every
    seed alike: it is not in sigma and fails the bound."""
    model, result = truth
    c = _comparison(model, result, log)
    diffs = []
    for seed in SPREAD_SEEDS:
        ci = _comparison(model, result, _log(tmp_path, result, seed))
        diffs.append([d for *_, d in ci.rows()])
    sigma = np.std(np.array(diffs), axis=0, ddof=1)
    checked = 0
    for (key, _, a, b, d), s in zip(c.rows(), sigma, strict=True):
        assert math.isfinite(a) and math.isfinite(b), key
        assert abs(d) <= 4.0 * s, f"{key}: model {a:.6g}, measured {b:.6g}, sigma {s:.3g}"
        checked += 1
    assert checked == len(drivefeel.metrics.UNITS)


def test_rms_error_per_channel_close_to_the_noise(log, truth):
    """RMS of measured - model is the noise sigma (in SI) for the 1 kHz channel; a 100 Hz
    channel interpolated linearly onto the 1 ms grid has variance sigma^2 ((1-w)^2 + w^2),
    whose mean over the position w in [0, 1) is 2/3: RMS sigma sqrt(2/3). With ~900
    independent samples the RMS estimate scatters by ~2.4 %: 10 % is a 4 sigma band."""
    model, result = truth
    c = _comparison(model, result, log)
    for name, e in c.errors.items():
        unit = read_map(MAP).channels[name].unit
        sigma = (
            unitconv.convert([MK.NOISE[name]], unit, e["unit"])[0]
            - unitconv.convert([0.0], unit, e["unit"])[0]
        )
        expect = sigma * (1.0 if MK.RATES[name] == 1000.0 else math.sqrt(2.0 / 3.0))
        assert e["rms"] == pytest.approx(expect, rel=0.10), name
        assert e["peak"] > e["rms"]


def test_csv_with_unit_headers_reads_the_same(tmp_path, log, truth):
    from asammdf import MDF

    cmap = read_map(MAP)
    with MDF(log) as mdf:
        sigs = {col: mdf.get(ch.name) for col, ch in cmap.channels.items()}
    fast = sigs["chassis.a"].timestamps
    rows = {"time [s]": fast}
    for col, sig in sigs.items():
        head = f"{cmap.channels[col].name} [{cmap.channels[col].unit}]"
        y = np.full(fast.size, np.nan)
        y[np.searchsorted(fast, sig.timestamps)] = sig.samples
        assert np.array_equal(fast[np.searchsorted(fast, sig.timestamps)], sig.timestamps)
        rows[head] = y
    import pandas as pd

    csv = tmp_path / "log.csv"
    pd.DataFrame(rows).to_csv(csv, index=False, float_format="%.17g")
    no_units = {c: {"name": ch.name} for c, ch in cmap.channels.items()}
    a = read_measurement(log, map=MAP, units=truth[1].units)
    b = read_measurement(csv, {"channels": no_units, "grid": 0.001}, units=truth[1].units)
    assert a.names == b.names and a.units == b.units
    for name in a:
        assert np.allclose(a[name], b[name], rtol=1e-12, atol=1e-12), name


def test_compare_cli_writes_the_overlay(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["compare", str(MODEL), "--measured", str(REPO / "examples/measured/LaunchLog.mf4")]
    assert cli.main([*argv, "--map", str(MAP), "-o", str(out)]) == 0
    for name in ("metrics.json", "comparison.csv", "comparison.md", "errors.csv", "compare.png"):
        assert (out / name).stat().st_size > 0, name
    text = capsys.readouterr().out
    assert "| delay_time | s |" in text and "offset -2.34" in text
    header = (out / "errors.csv").read_text().splitlines()[0]
    assert header == "channel,unit,rms,peak,window_start,window_stop"


def _bad_map(tmp_path: Path, **changes: str) -> Path:
    text = MAP.read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / "bad.map.toml"
    p.write_text(text)
    return p


BAD = {
    "missing channel": (
        {'name = "VehSpd"': 'name = "VehSpeed"'},
        ["bad.map.toml:26:", "channels.chassis.v", "'VehSpeed'", "did you mean 'VehSpd'"],
    ),
    "unit that cannot convert": (
        {
            '"engine.w" = { name = "EngSpd", unit = "rpm" }': (
                '"engine.w" = { name = "VehSpd", unit = "km/h" }'
            )
        },
        ["bad.map.toml:24:", "channels.engine.w", "cannot convert 'km/h'", "'rad/s'"],
    ),
    "shorter than the window": (
        {"window = [0.5, 9.5]": "window = [0.5, 20.0]"},
        ["bad.map.toml:18:", "key 'window'", "shorter than the window [0.5, 20] s"],
    ),
    "not a model column": (
        {'"chassis.v" = {': '"chassis.vel" = {'},
        ["bad.map.toml:26:", "channels.chassis.vel", "not a column of the model", "chassis.v"],
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_clear_line(tmp_path, capsys, case):
    changes, words = BAD[case]
    bad = _bad_map(tmp_path, **changes)
    out = tmp_path / "out"
    log = REPO / "examples/measured/LaunchLog.mf4"
    code = cli.main(
        ["compare", str(MODEL), "--measured", str(log), "--map", str(bad), "-o", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    with pytest.raises(MeasurementError) as info:
        overlay.compare(drivefeel.load(MODEL), log, bad)
    assert isinstance(info.value, drivefeel.ModelError) and str(info.value) == err.strip()


def test_non_monotonic_time_is_named(tmp_path, capsys):
    csv = tmp_path / "log.csv"
    csv.write_text("time [s],VehSpd [km/h]\n0.0,0\n0.1,1\n0.3,2\n0.2,3\n0.4,4\n")
    with pytest.raises(
        MeasurementError,
        match=r"log\.csv: .*'VehSpd': time is not increasing "
        r"at sample 3 \(0\.3 s then 0\.2 s\)",
    ):
        read_measurement(csv, {"chassis.v": {"name": "VehSpd"}})
    mp = tmp_path / "m.map.toml"
    mp.write_text('[channels]\n"chassis.v" = { name = "VehSpd" }\n')
    out = tmp_path / "out"
    code = cli.main(
        ["compare", str(MODEL), "--measured", str(csv), "--map", str(mp), "-o", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2 and not out.exists() and len(err.strip().splitlines()) == 1
    assert "time is not increasing" in err


def test_map_errors_name_line_and_key(tmp_path):
    p = tmp_path / "m.map.toml"
    p.write_text('grid = 0.001\n[channels]\n"chassis.v" = { name = "V", unt = "km/h" }\n')
    with pytest.raises(
        MeasurementError,
        match=r"m\.map\.toml:3: .*key 'channels\.chassis\.v'.*"
        r"unknown key 'unt'",
    ):
        read_map(p)
    p.write_text('[channels]\n"chassis.v" = "V"\n[align]\nchannel = "pedal.y"\n')
    with pytest.raises(MeasurementError, match=r"m\.map\.toml:3: .*key 'align'.*threshold"):
        read_map(p)
    with pytest.raises(unitconv.UnitError, match="cannot convert 'km/h'"):
        unitconv.converter("km/h", "rad/s")


def _api_cases(tmp: Path) -> dict:
    """Bad calls of the Python API, each as a thunk: a MeasurementError, never a bare
    KeyError or ValueError from inside numpy or a dict."""
    t = np.linspace(0.0, 1.0, 11)
    m = drivefeel.Measurement(t, {"pedal.y": t, "chassis.v": 2 * t}, {"chassis.v": "m/s"})
    cmap = {"chassis.v": {"name": "V", "unit": "km/h"}}
    return {
        "time not increasing": lambda: drivefeel.Measurement([0.0, 0.0], {}),
        "values of another length": lambda: drivefeel.Measurement(t, {"x": t[:3]}),
        "window without points": lambda: m.window(5.0, 6.0),
        "window stop before start": lambda: drivefeel.measured.score_window(m, m, (0.8, 0.2)),
        "align on a missing channel": lambda: m.aligned(m, "brake.y", 0.5),
        "errors of a missing channel": lambda: drivefeel.measured.errors(m, m, ["engine.w"]),
        "model outside its times": lambda: drivefeel.measured.on_grid(m, "pedal.y", [2.0]),
        "grid not positive": lambda: read_measurement(tmp / "x.csv", cmap, grid=0.0),
        "units of other dimensions": lambda: unitconv.convert([1.0], "rpm", "km/h"),
        "log of a missing column": lambda: drivefeel.measured.write_log(
            m, tmp / "a.mf4", {"engine.w": {"name": "N", "unit": "rpm"}}
        ),
        "log at a rate of zero": lambda: drivefeel.measured.write_log(
            m, tmp / "b.mf4", cmap, rate=0
        ),
        "log in a unit that does not convert": lambda: drivefeel.measured.write_log(
            m, tmp / "c.mf4", {"chassis.v": {"name": "V", "unit": "rpm"}}
        ),
    }


@pytest.mark.parametrize("case", list(_api_cases(Path("unused"))))
def test_python_api_errors_are_drivefeel_errors(tmp_path, case):
    (tmp_path / "x.csv").write_text("time,V\n0,1\n1,2\n", encoding="utf-8")
    call = _api_cases(tmp_path)[case]
    inputs = set(tmp_path.iterdir())
    with pytest.raises(drivefeel.ModelError) as info:
        call()
    assert "\n" not in str(info.value)
    assert set(tmp_path.iterdir()) == inputs  # no log half-written


@pytest.mark.parametrize(
    "value,source,target,want",
    [
        (30.0, "rpm", "rad/s", math.pi),  # 1 rpm = 2 pi / 60 rad/s
        (math.pi, "rad/s", "rpm", 30.0),
        (36.0, "km/h", "m/s", 10.0),
        (1.0, "g", "m/s^2", 9.80665),  # standard gravity, by definition
        (50.0, "%", "1", 0.5),
        (180.0, "deg", "rad", math.pi),
        (2.5, "bar", "Pa", 2.5e5),
        (273.15, "K", "degC", 0.0),
        (212.0, "degF", "degC", 100.0),
        (100.0, "degC", "K", 373.15),
        (1.0, "mph", "km/h", 1.609344),  # 1 mile = 1609.344 m
        (50.0, "%", "", 0.5),  # "" (a signal's column): the SI unit of the source's dimension
    ],
)
def test_unit_conversions_by_their_definitions(value, source, target, want):
    got = unitconv.convert([value], source, target)[0]
    assert got == pytest.approx(want, rel=4e-16, abs=1e-13)  # a few float64 roundings
