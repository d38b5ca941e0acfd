"""Tests of the Python API layer (drivefeel.load / Model / Result) that do not depend on the
physics: error mapping, zero-copy hand-over, the Result container, CSV and plots."""

from __future__ import annotations

import csv
import math
import pickle
import threading
from pathlib import Path

import numpy as np
import pytest

import drivefeel
from drivefeel import ModelError, Result, SimulationError
from drivefeel.plotting import group_columns

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "msl" / "CoupledClutches.toml"

STATS_KEYS = {
    "steps",
    "error_test_failures",
    "newton_iterations",
    "newton_failures",
    "jacobian_evaluations",
    "factorizations",
    "rhs_evaluations",
    "time_events",
    "state_events",
    "mode_changes",
    "restarts",
}
ENERGY_KEYS = {
    "kinetic_start",
    "kinetic_end",
    "stored_start",
    "stored_end",
    "dissipated",
    "source_work",
    "throughput",
    "residual",
    "relative_residual",
}

VALID_TOML_INVALID_MODEL = """\
[model]
name = "bad"

[simulation]
stop_time = 1.0
output_interval = 0.01

[[element]]
type = "Inertia"
name = "J1"
J = "heavy"
"""


@pytest.fixture(scope="module")
def model() -> drivefeel.Model:
    return drivefeel.load(EXAMPLE)


@pytest.fixture(scope="module")
def result(model: drivefeel.Model) -> Result:
    return model.simulate()


def synthetic(columns: dict[str, list[float]]) -> Result:
    """A Result built without the simulator, as the core hands it over."""
    return Result(
        {
            "names": list(columns),
            "columns": {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()},
            "stats": {k: 0.0 for k in sorted(STATS_KEYS)},
            "energy": {k: 0.0 for k in sorted(ENERGY_KEYS)},
            "events": [{"time": 0.0, "kind": "initial", "description": ""}],
        },
        model_name="synthetic",
    )


# Errors ------------------------------------------------------------------------------------


def test_exception_hierarchy_and_defaults() -> None:
    assert issubclass(ModelError, ValueError)
    assert issubclass(SimulationError, RuntimeError)
    assert not issubclass(ModelError, SimulationError)
    for cls in (ModelError, SimulationError):
        assert cls.__module__ == "drivefeel"
        e = cls("raised from Python")
        for attr in ("file", "line", "element", "key", "time", "kind", "message"):
            assert getattr(e, attr) is None, attr


def test_malformed_toml_raises_model_error_with_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('[model]\nname = "broken"\n\n[simulation\nstop_time = 1.0\n')
    with pytest.raises(ModelError) as info:
        drivefeel.load(path)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.file == str(path)
    assert e.line == 4
    assert e.kind == "parse"
    assert e.message and e.message in str(e)
    assert str(e).startswith(f"{path}:4:")


def test_loads_names_the_label(tmp_path: Path) -> None:
    with pytest.raises(ModelError) as info:
        drivefeel.loads("x = = 1\n", file="inline.toml")
    assert info.value.file == "inline.toml"
    assert info.value.line == 1


def test_missing_file_raises_model_error(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ModelError) as info:
        drivefeel.load(path)
    assert info.value.file == str(path)
    assert info.value.kind == "parse"
    assert str(path) in str(info.value)


def test_invalid_model_names_file_line_element_key(tmp_path: Path) -> None:
    path = tmp_path / "invalid.toml"
    path.write_text(VALID_TOML_INVALID_MODEL)
    with pytest.raises(ModelError) as info:
        drivefeel.load(path)
    e = info.value
    assert e.kind == "model"
    assert e.file == str(path)
    assert e.element == "J1"
    assert e.key == "J"
    assert e.line == VALID_TOML_INVALID_MODEL.splitlines().index('J = "heavy"') + 1


def test_model_error_pickles_with_its_attributes() -> None:
    with pytest.raises(ModelError) as info:
        drivefeel.loads("[model\n", file="p.toml")
    e = pickle.loads(pickle.dumps(info.value))
    assert type(e) is ModelError
    assert (e.file, e.line, e.kind) == ("p.toml", 1, "parse")
    assert str(e) == str(info.value)


# Model and Result --------------------------------------------------------------------------


def test_model_properties(model: drivefeel.Model) -> None:
    assert model.name == "CoupledClutches"
    assert model.path == EXAMPLE
    assert "CoupledClutches" in repr(model)


def test_result_columns(result: Result) -> None:
    names = result.names
    assert names[0] == "time"
    assert len(set(names)) == len(names)
    assert list(result) == names
    assert list(result.columns) == names
    assert len(result) == len(names)
    n = result.rows
    assert n > 1
    for name in names:
        col = result[name]
        assert isinstance(col, np.ndarray)
        assert col.dtype == np.float64
        assert col.shape == (n,)
        assert result.columns[name] is col
    assert result.time is result["time"]
    assert np.all(np.diff(result.time) >= 0.0)
    assert "time" in result
    assert "no.such" not in result


def test_columns_are_handed_over_without_copy(result: Result) -> None:
    for name in result.names:
        col = result[name]
        assert col.flags.owndata is False, name
        assert col.base is not None, name
        assert type(col.base).__name__ == "PySliceContainer"


def test_unknown_column_suggests_names(result: Result) -> None:
    with pytest.raises(KeyError, match="did you mean 'J1.w'"):
        result["J1.ww"]


def test_stats_energy_events(result: Result) -> None:
    stats = result.stats
    assert set(stats) == STATS_KEYS
    assert all(isinstance(v, int) and v >= 0 for v in stats.values())
    energy = result.energy
    assert set(energy) == ENERGY_KEYS
    assert all(isinstance(v, float) for v in energy.values())
    events = result.events
    assert isinstance(events, list)
    for ev in events:
        assert set(ev) == {"time", "kind", "description"}
        assert isinstance(ev["time"], float)
        assert ev["kind"] in {"initial", "time", "state"}
        assert isinstance(ev["description"], str)
    # the accessors hand out copies: the result cannot be changed through them
    result.stats["steps"] = -1
    result.events.clear()
    assert result.stats == stats
    assert result.events == events


def test_simulate_twice_and_from_threads(model: drivefeel.Model, result: Result) -> None:
    again = model.simulate()
    assert again.names == result.names
    for name in result.names:
        np.testing.assert_array_equal(again[name], result[name])

    outs: list[Result] = []
    errors: list[BaseException] = []

    def work() -> None:
        try:
            outs.append(model.simulate())
        except BaseException as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(outs) == 4
    for r in outs:
        np.testing.assert_array_equal(r["J1.w"], result["J1.w"])


def test_simulate_overrides_settings_for_one_run(model: drivefeel.Model, result: Result) -> None:
    t_end = float(result.time[-1])
    short = model.simulate(stop_time=t_end / 2, output_interval=0.01)
    assert short.names == result.names
    assert short.time[-1] == pytest.approx(t_end / 2)
    assert short.rows < result.rows
    # the model itself is unchanged
    again = model.simulate()
    np.testing.assert_array_equal(again.time, result.time)


def test_invalid_override_is_a_model_error(model: drivefeel.Model) -> None:
    with pytest.raises(ModelError) as info:
        model.simulate(rtol=-1.0)
    assert info.value.key == "rtol"
    with pytest.raises(TypeError):
        model.simulate(1e-6)  # type: ignore[misc]  # keyword-only


def test_to_pandas_time_first_and_shares_memory(result: Result) -> None:
    df = result.to_pandas()
    assert list(df.columns) == result.names
    assert df.columns[0] == "time"
    assert len(df) == result.rows
    for name in result.names:
        assert np.shares_memory(df[name].to_numpy(), result[name]), name


# CSV ---------------------------------------------------------------------------------------


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_to_csv_round_trips_exactly(tmp_path: Path) -> None:
    values = [0.1, 1.0 / 3.0, -0.0, 1e-300, 5e-324, 1.7976931348623157e308, math.pi, 2.0**60]
    r = synthetic(
        {
            "time": [float(i) for i in range(len(values))],
            "x.y": values,
            "z.w": [math.nan, math.inf, -math.inf, 0.0, 1.0, 2.0, 3.0, 4.0],
        }
    )
    out = r.to_csv(tmp_path / "r.csv")
    header, rows = read_csv(out)
    assert header == ["time", "x.y", "z.w"]
    assert len(rows) == len(values)
    assert [row[1] for row in rows] == [repr(v) for v in values]
    for j, name in enumerate(header):
        back = np.array([float(row[j]) for row in rows])
        # bit for bit, including the sign of zero and NaN
        assert back.tobytes() == r[name].tobytes(), name
    assert rows[0][2] == "nan" and rows[1][2] == "inf" and rows[2][2] == "-inf"


def test_to_csv_of_a_run(result: Result, tmp_path: Path) -> None:
    header, rows = read_csv(result.to_csv(tmp_path / "run.csv"))
    assert header == result.names
    assert len(rows) == result.rows
    t = np.array([float(row[0]) for row in rows])
    assert np.array_equal(t, result.time)


# Plots -------------------------------------------------------------------------------------


def test_group_columns_by_family() -> None:
    names = [
        "time",
        "J1.w",
        "clutch1.tau",
        "clutch1.w_rel",
        "clutch1.mode",
        "J1.phi",
        "clutch1.phi_rel",
        "clutch1.fn",
        "sine.y",
        "pump.weird",
    ]
    groups = group_columns(names)
    assert [g[0] for g in groups] == [
        "speed",
        "torque",
        "mode",
        "angle",
        "normal_force",
        "signal",
        "weird",
    ]
    assert groups[0][2] == ["J1.w", "clutch1.w_rel"]
    assert groups[3][2] == ["J1.phi", "clutch1.phi_rel"]


def test_plot_default_and_selection(result: Result, tmp_path: Path) -> None:
    from matplotlib.figure import Figure

    fig = result.plot(tmp_path / "all.png")
    assert isinstance(fig, Figure)
    assert (tmp_path / "all.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(fig.axes) == len(group_columns(result.names))

    modes = [n for n in result.names if n.endswith(".mode")]
    speeds = [n for n in result.names if n.endswith(".w")]
    fig = result.plot(tmp_path / "sel.svg", columns=speeds[:1] + modes)
    assert len(fig.axes) == (1 if speeds else 0) + (1 if modes else 0)
    assert b"<svg" in (tmp_path / "sel.svg").read_bytes()[:400]

    with pytest.raises(KeyError):
        result.plot(columns=["no.such"])


def test_plot_without_columns_is_an_error() -> None:
    r = synthetic({"time": [0.0, 1.0]})
    with pytest.raises(ValueError, match="nothing to plot"):
        r.plot()


def test_rust_panic_becomes_simulation_error() -> None:
    from drivefeel import _core

    with pytest.raises(SimulationError) as info:
        _core._panic_for_tests()
    e = info.value
    assert e.kind == "internal"
    assert "panicked" in str(e)
    assert "deliberate panic" in str(e)
