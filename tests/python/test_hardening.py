"""The Python-side defects that a mutation campaign over the example models found (issue 18):
each case gave a traceback, a partial result or a misleading exit before its fix."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import drivefeel

REPO = Path(__file__).resolve().parents[2]
VEHICLES = REPO / "examples" / "vehicles"
LAUNCH = VEHICLES / "Launch.toml"
CC = REPO / "examples" / "msl" / "CoupledClutches.toml"


def run_cli(*args: str | os.PathLike[str], cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "drivefeel", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def no_traceback(out: subprocess.CompletedProcess[str]) -> None:
    assert "Traceback" not in out.stderr, out.stderr
    assert "this is a bug" not in out.stderr.lower(), out.stderr


def launch_variant(tmp_path: Path, edit: str, new: str, count: int = 1) -> Path:
    """Launch.toml with `edit` replaced, written beside the shipped vehicle (it names
    Car1500FR.toml by a relative path)."""
    text = LAUNCH.read_text()
    assert edit in text, edit
    path = VEHICLES / f"_test_{tmp_path.name}.toml"
    path.write_text(text.replace(edit, new, count))
    return path


@pytest.fixture()
def variant(tmp_path: Path):
    made: list[Path] = []

    def make(edit: str, new: str) -> Path:
        p = launch_variant(tmp_path, edit, new)
        made.append(p)
        return p

    yield make
    for p in made:
        p.unlink(missing_ok=True)


# [metrics] table -----------------------------------------------------------------------------


def test_a_misspelt_metrics_key_is_an_error_at_load_with_file_line_and_key(variant) -> None:
    path = variant("[metrics]\n", "[metrics]\ntarget_sped = 5.0\n")
    line = path.read_text().splitlines().index("target_sped = 5.0") + 1
    with pytest.raises(drivefeel.ModelError) as info:
        drivefeel.load(path)  # before any simulation
    e = info.value
    assert (e.file, e.line, e.key) == (str(path), line, "metrics.target_sped")
    assert "did you mean 'target_speed'" in str(e)
    assert str(e).startswith(f"{path}:{line}: model error (key 'metrics.target_sped'): ")


def test_a_bad_metrics_value_names_its_line(variant) -> None:
    path = variant("[metrics]\n", "[metrics]\njerk_cutoff = -5.0\n")
    line = path.read_text().splitlines().index("jerk_cutoff = -5.0") + 1
    out = run_cli("run", path, "-o", path.parent / "_never_written")
    no_traceback(out)
    assert out.returncode == 2
    assert f"{path}:{line}: model error (key 'metrics.jerk_cutoff'): " in out.stderr
    assert "must be > 0" in out.stderr
    assert not (path.parent / "_never_written").exists()


def test_metrics_that_is_not_a_table_is_an_error_at_load(variant) -> None:
    text = LAUNCH.read_text()
    table = re.search(r"\[metrics\]\n(?:[^\[].*\n|\n)*", text)
    assert table is not None
    path = variant(table.group(0), "")
    path.write_text("metrics = 5\n" + path.read_text())
    out = run_cli("run", path, "-o", path.parent / "_never_written")
    no_traceback(out)
    assert out.returncode == 2
    assert f"{path}:1: model error" in out.stderr and "'metrics' must be a table" in out.stderr


def test_metrics_come_from_the_cores_reading_of_the_file(variant) -> None:
    # TOML 1.1 (a \\x escape), which the core reads and Python 3.11's tomllib does not: the
    # [metrics] table is the core's, so the file loads as the command line runs it
    path = variant('name = "Launch"', 'name = "L\\x41unch"')
    path.write_text(
        path.read_text().replace("[metrics]\n", "[metrics]\nshuffle_band = [2.0, 7.0]\n")
    )
    model = drivefeel.load(path)
    assert model.name == "LAunch"
    assert model.metrics_config is not None
    assert model.metrics_config.shuffle_band == (2.0, 7.0)
    assert model.metrics_config.target_speed == 5.5556


def test_result_metrics_are_the_cli_metrics(tmp_path: Path) -> None:
    r = drivefeel.load(LAUNCH).simulate()
    m = r.metrics()
    # the experiment's own [metrics] table (target_speed 20 km/h), not the defaults (100 km/h)
    assert r.metrics_config is not None and r.metrics_config.target_speed == 5.5556
    assert 4.0 < m["time_to_speed"] < 6.5
    out = run_cli("run", LAUNCH, "-o", tmp_path / "o", "--no-plot")
    assert out.returncode == 0, out.stderr
    cli_m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    for k, v in m.items():
        if isinstance(v, float):
            assert (cli_m[k] is None and math.isnan(v)) or cli_m[k] == v, k
    # experiment.compute_metrics without a config uses the result's own table
    from drivefeel import experiment

    assert experiment.compute_metrics(r)["time_to_speed"] == m["time_to_speed"]


def test_a_run_too_short_for_metrics_reports_them_as_not_computable(variant, tmp_path) -> None:
    text = LAUNCH.read_text()
    stop = re.search(r"stop_time = [0-9.e+-]+", text)
    assert stop is not None
    path = variant(stop.group(0), "stop_time = 5e-324")
    out = run_cli("run", path, "-o", tmp_path / "o")  # with the launch figure
    no_traceback(out)
    assert out.returncode == 0, out.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["delay_time"] is None and m["time_to_speed"] is None
    assert "need at least 4" in m["notes"]["delay_time"]
    assert (tmp_path / "o" / "plot.png").stat().st_size > 0


# output directory ----------------------------------------------------------------------------


def test_an_empty_output_name_is_a_usage_error(tmp_path: Path) -> None:
    out = run_cli("run", CC, "-o", "", cwd=tmp_path)
    no_traceback(out)
    assert out.returncode == 2
    assert "empty directory name" in out.stderr
    assert list(tmp_path.iterdir()) == []


def test_an_output_name_too_long_is_a_clear_error(tmp_path: Path) -> None:
    out = run_cli("run", CC, "-o", "x" * 300, cwd=tmp_path)
    no_traceback(out)
    assert out.returncode == 2
    assert "File name too long" in out.stderr
    out = run_cli("compare", LAUNCH, LAUNCH, "-o", "y" * 300, cwd=tmp_path)
    no_traceback(out)
    assert out.returncode == 2 and "File name too long" in out.stderr


# warnings, --strict ------------------------------------------------------------------------


def test_an_energy_audit_that_does_not_close_warns_and_strict_refuses(tmp_path: Path) -> None:
    text = (REPO / "examples" / "msl" / "LossyGearDemo2.toml").read_text()
    peak = re.search(r"^peak = .*$", text, re.M)
    assert peak is not None
    bad = tmp_path / "LossyGearDemo2_huge_peak.toml"
    bad.write_text(text.replace(peak.group(0), "peak = 1e308", 1))
    out = run_cli("run", bad, "-o", tmp_path / "o", "--no-plot")
    no_traceback(out)
    assert out.returncode == 0
    assert "warning: the energy audit does not close" in out.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "energy audit" in summary["warnings"][0]
    strict = run_cli("run", bad, "-o", tmp_path / "s", "--no-plot", "--strict")
    no_traceback(strict)
    assert strict.returncode == 2 and "error: the energy audit does not close" in strict.stderr
    assert not (tmp_path / "s").exists()
    # a sound run has none
    ok = run_cli("run", CC, "-o", tmp_path / "cc", "--no-plot", "--strict")
    assert ok.returncode == 0, ok.stderr
    assert json.loads((tmp_path / "cc" / "summary.json").read_text())["warnings"] == []


# large outputs -------------------------------------------------------------------------------


def test_a_result_above_the_memory_limit_is_refused_before_the_run(tmp_path: Path) -> None:
    text = CC.read_text()
    interval = re.search(r"output_interval = [0-9.e+-]+", text)
    assert interval is not None
    path = tmp_path / "cc_fine.toml"
    path.write_text(text.replace(interval.group(0), "output_interval = 1.5e-7"))
    out = run_cli("run", path, "-o", tmp_path / "o", "--no-plot", "--max-output-mb", "50")
    no_traceback(out)
    assert out.returncode == 2
    assert "key 'max_output_mb'" in out.stderr and "above max_output_mb = 50" in out.stderr
    assert not (tmp_path / "o").exists()
    with pytest.raises(drivefeel.ModelError, match="max_output_mb"):
        drivefeel.load(path).simulate(max_output_mb=50)


def test_csv_numbers_read_back_to_the_bit_in_python_repr_form(tmp_path: Path) -> None:
    """Every number is written with the fewest digits that read back to the same bits, in
    repr's layout. Where two such numbers are equally near (an exact tie in the last digit,
    about 1 in 10,000 of random doubles) the core may take the other one than repr."""
    rng = np.random.default_rng(18)
    bits = rng.integers(0, 2**63 - 1, size=20000, dtype=np.int64)
    special = np.array(
        [0.0, -0.0, 1.0, 1e-4, 1e-5, 1e15, 1e16, 5e-324, 1.7976931348623157e308, np.nan, np.inf]
    )
    values = np.concatenate([bits.view(np.float64), special, -special])
    values = values[np.isfinite(values) | np.isnan(values)]
    r = drivefeel.Result(
        {
            "names": ["time", "x"],
            "columns": {"time": np.arange(values.size, dtype=np.float64), "x": values},
            "stats": {},
            "energy": {},
            "events": [],
        }
    )
    lines = r.to_csv(tmp_path / "r.csv").read_text().splitlines()
    assert lines[0] == "time,x"
    same_text = 0
    for i, (line, v) in enumerate(zip(lines[1:], values, strict=True)):
        t, x = line.split(",")
        assert t == repr(float(i))
        want = repr(float(v))
        same_text += x == want
        if math.isnan(v):
            assert x == "nan"
            continue
        assert np.float64(float(x)).view(np.int64) == np.float64(v).view(np.int64), (x, want)
        mantissa = re.sub(r"e.*|[-.]", "", x).strip("0")
        assert len(mantissa) == len(re.sub(r"e.*|[-.]", "", want).strip("0")), (x, want)
        assert ("e" in x) == ("e" in want), (x, want)
    assert same_text >= values.size - 10
