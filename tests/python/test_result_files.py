"""Result files out (docs/results.md): Parquet, MDF4 and the Modelica `dsres` .mat round trips
of real results (every row, repeated event times included, to the bit), their units, integer
mode columns, events, the .mat layout read by hand as Modelica tools read it, and
`drivefeel run --results`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from asammdf import MDF
from scipy.io import loadmat

import drivefeel
from drivefeel import cli, result_files
from drivefeel.result_files import integer_dtype, read_mat

REPO = Path(__file__).resolve().parents[2]
MODELS = {
    "launch": REPO / "examples" / "vehicles" / "Launch.toml",
    "coupled": REPO / "examples" / "msl" / "CoupledClutches.toml",
    "dct": REPO / "examples" / "paper" / "DCTLaunchWarm.toml",
}
#: Columns the integer rule must catch (modes, gear numbers, phase codes).
MODE_COLUMNS = {
    "launch": set(),
    "coupled": {"clutch1.mode", "clutch2.mode", "clutch3.mode"},
    "dct": {"gear_selection.gear", "gear_selection.target", "gear_selection.phase"},
}


@pytest.fixture(scope="module")
def results() -> dict[str, drivefeel.Result]:
    return {k: drivefeel.load(p).simulate() for k, p in MODELS.items()}


@pytest.fixture(params=list(MODELS))
def case(request: pytest.FixtureRequest, results: dict) -> tuple[str, drivefeel.Result]:
    return request.param, results[request.param]


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal as float64 to the bit (np.array_equal would let -0.0 pass for 0.0)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def integer_columns(r: drivefeel.Result) -> set[str]:
    return {n for n in r if integer_dtype(r[n], r.unit(n)) is not None}


def test_results_repeat_times_at_events(results: dict) -> None:
    """The round trips below are only worth something on results with repeated times."""
    for r in results.values():
        assert np.sum(np.diff(r.time) == 0.0) >= 5
        assert np.all(np.diff(r.time) >= 0.0)


# Parquet ------------------------------------------------------------------------------------


def test_parquet_round_trip(case: tuple[str, drivefeel.Result], tmp_path: Path) -> None:
    key, r = case
    path = r.to_parquet(tmp_path / "r.parquet")
    df = pd.read_parquet(path)
    assert list(df.columns) == r.names and len(df) == r.rows
    for n in r:
        assert same_bits(df[n].to_numpy(np.float64), r[n]), n
    schema = pq.read_schema(path)
    assert {f.name: f.metadata[b"unit"].decode() for f in schema} == r.units
    meta = schema.metadata
    assert json.loads(meta[b"drivefeel.units"]) == r.units
    assert json.loads(meta[b"drivefeel.events"]) == r.events
    assert json.loads(meta[b"drivefeel.result"])["model"] == r.model_name
    ints = {f.name for f in schema if str(f.type) in ("int8", "int32")}
    assert ints == integer_columns(r) and ints >= MODE_COLUMNS[key]
    assert all(str(f.type) == "double" for f in schema if f.name not in ints)


def test_sweep_store_series_carry_the_same_units(tmp_path: Path) -> None:
    """The store's series and Result.to_parquet share one table builder: field `unit` and
    schema `drivefeel.units`, float64 kept in the store."""
    from drivefeel import store

    cols = {"time": [0.0, 1.0], "c.mode": [0.0, 1.0], "J.w": [2.0, 3.0]}
    units = {"time": "s", "c.mode": "", "J.w": "rad/s"}
    store.write_series(tmp_path / "s.parquet", cols, units, {"case": 0})
    schema = pq.read_schema(tmp_path / "s.parquet")
    assert {f.name: f.metadata[b"unit"].decode() for f in schema} == units
    assert json.loads(schema.metadata[b"drivefeel.units"]) == units
    assert [str(f.type) for f in schema] == ["double"] * 3


# MDF4 ---------------------------------------------------------------------------------------


def test_mdf_round_trip(case: tuple[str, drivefeel.Result], tmp_path: Path) -> None:
    key, r = case
    path = r.to_mdf(tmp_path / "r.data")  # written under its own name, whatever the suffix
    assert path.is_file() and not (tmp_path / "r.mf4").exists()
    with MDF(path) as mdf:
        master = mdf.groups[0].channels[0]
        assert (master.name, master.unit) == ("time", "s")
        assert len(mdf.groups) == 1
        for n in r.names[1:]:
            sig = mdf.get(n)
            assert same_bits(sig.timestamps, r.time), n
            assert same_bits(sig.samples.astype(np.float64), r[n]), n
            assert sig.unit == r.unit(n), n
            assert (sig.samples.dtype.kind == "i") == (n in integer_columns(r)), n
        assert {n for n in r if n != "time" and mdf.get(n).samples.dtype.kind == "i"} >= (
            MODE_COLUMNS[key]
        )
        events = [(e.sync_base * e.sync_factor, e.name, e.comment) for e in mdf.events]
    assert events == [(e["time"], e["kind"], e["description"]) for e in r.events]
    assert len(events) >= 10


# Modelica .mat ------------------------------------------------------------------------------


def test_mat_round_trip_with_read_mat(case: tuple[str, drivefeel.Result], tmp_path: Path) -> None:
    _, r = case
    path = r.to_mat(tmp_path / "dsres")  # no .mat appended
    assert path == tmp_path / "dsres" and path.is_file()
    back = read_mat(path)
    assert list(back) == r.names
    for n in r:
        assert same_bits(back[n], r[n]), n
    assert back.units == r.units
    assert back.descriptions["time"] == "Time in [s]"


def dymat_style(path: Path) -> dict[str, tuple[int, np.ndarray, str]]:
    """The layout read by hand, as DyMat 0.7 reads a binTrans file: raw scipy.io.loadmat, names
    and descriptions as the columns of their char matrices, dataInfo rows (block, signed
    column), data_<block> rows; time from block 0's column 1 (the abscissa of every block)."""
    m = loadmat(path, chars_as_strings=False)
    aclass = ["".join(row).rstrip() for row in m["Aclass"]]
    assert aclass == ["Atrajectory", "1.1", "", "binTrans"]
    names = ["".join(s).rstrip() for s in zip(*m["name"], strict=True)]
    descr = ["".join(s).rstrip() for s in zip(*m["description"], strict=True)]
    info = m["dataInfo"]
    assert info.dtype == np.int32 and info.shape == (4, len(names))
    out = {}
    for i, name in enumerate(names):
        block, x = int(info[0][i]), int(info[1][i])
        c = abs(x) - 1
        if c == 0:
            out[name] = (block, m["data_2"][0], descr[i])
        else:
            values = m[f"data_{block}"][c] * (1 if x > 0 else -1)
            out[name] = (block, values, descr[i])
    return out


def test_mat_layout_read_by_hand(case: tuple[str, drivefeel.Result], tmp_path: Path) -> None:
    key, r = case
    path = r.to_mat(tmp_path / "r.mat")
    m = loadmat(path, chars_as_strings=False)
    assert [k for k in m if not k.startswith("__")] == [
        "Aclass",
        "name",
        "description",
        "dataInfo",
        "data_1",
        "data_2",
    ]
    assert m["data_2"].dtype == np.float64 and m["data_2"].shape[1] == r.rows
    assert list(m["dataInfo"][:, 0]) == [0, 1, 0, -1]
    assert same_bits(m["data_1"][0], r.time[[0, -1]])
    got = dymat_style(path)
    assert list(got) == r.names
    for n, (block, values, descr) in got.items():
        unit = r.unit(n)
        assert descr == ("Time in [s]" if n == "time" else f"[{unit}]" if unit else ""), n
        if block == 1:  # a constant: start and stop rows of data_1
            assert values.shape == (2,) and np.all(r[n] == values[0]), n
        else:
            assert same_bits(values, r[n]), n
    constants = {n for n, (block, _, _) in got.items() if block == 1}
    assert constants == ({"clutch.y"} if key == "dct" else set())


def test_read_mat_reads_the_binnormal_layout(results: dict, tmp_path: Path) -> None:
    """Dymola's "save as" layout: the same matrices untransposed, Aclass row 4 binNormal."""
    from scipy.io import savemat

    r = results["dct"]
    m = loadmat(r.to_mat(tmp_path / "trans.mat"), chars_as_strings=False)
    aclass = m["Aclass"].copy()
    aclass[3, :9] = list("binNormal")
    normal = {"Aclass": aclass}
    normal |= {k: np.ascontiguousarray(m[k].T) for k in ("name", "description", "dataInfo")}
    normal |= {k: np.ascontiguousarray(m[k].T) for k in ("data_1", "data_2")}
    savemat(tmp_path / "normal.mat", normal, format="4")
    back = read_mat(tmp_path / "normal.mat")
    assert list(back) == r.names and back.units == r.units
    assert all(same_bits(back[n], r[n]) for n in r)


def test_read_mat_refuses_another_file(tmp_path: Path) -> None:
    from scipy.io import savemat

    savemat(tmp_path / "x.mat", {"a": np.eye(2)}, format="4")
    with pytest.raises(drivefeel.ModelError, match=r"x\.mat: \.mat error: not a Modelica"):
        read_mat(tmp_path / "x.mat")
    (tmp_path / "y.mat").write_text("hello")
    with pytest.raises(result_files.ResultFileError, match=r"y\.mat: \.mat error"):
        read_mat(tmp_path / "y.mat")


# The integer rule ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "values,unit,want",
    [
        ([0.0, 1.0, -1.0, 2.0], "", np.int8),
        ([0.0, 1.0], "rad/s", None),  # a unit: a quantity, never an integer
        ([0.0, 0.5], "", None),
        ([0.0, -0.0], "", None),  # -0.0 would come back as +0.0
        ([0.0, np.nan], "", None),
        ([0.0, 300.0], "", np.int32),
        ([0.0, 2.0**31], "", None),
    ],
)
def test_integer_dtype(values: list[float], unit: str, want: type | None) -> None:
    got = integer_dtype(np.array(values), unit)
    assert got == (None if want is None else np.dtype(want))


# drivefeel run --results --------------------------------------------------------------------


def run(outdir: Path, *extra: str) -> int:
    return cli.main(["run", str(MODELS["coupled"]), "-o", str(outdir), "--no-plot", *extra])


def test_cli_results_subset(tmp_path: Path, results: dict) -> None:
    out = tmp_path / "out"
    assert run(out, "--results", "parquet,mat") == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.mat", "result.parquet", "summary.json"]
    assert same_bits(read_mat(out / "result.mat")["J1.w"], results["coupled"]["J1.w"])


def test_cli_unknown_format_exits_2_before_simulating(tmp_path: Path, capsys, monkeypatch) -> None:
    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated although --results was bad")

    monkeypatch.setattr(drivefeel.Model, "simulate", no_simulation)
    out = tmp_path / "out"
    assert run(out, "--results", "csv,xlsx") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown format 'xlsx'" in err and "mf4" in err
    assert list(tmp_path.iterdir()) == []


def test_cli_rerun_with_fewer_formats_removes_the_stale_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run(out, "--results", "csv,parquet,mf4,mat") == 0
    assert {p.name for p in out.iterdir()} >= set(result_files.FILES.values())
    assert run(out, "--results", "mf4") == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.mf4", "summary.json"]
    assert run(out) == 0  # the default: CSV alone
    assert sorted(p.name for p in out.iterdir()) == ["result.csv", "summary.json"]


def test_cli_failed_writer_leaves_the_earlier_output(tmp_path: Path, capsys, monkeypatch) -> None:
    out = tmp_path / "out"
    assert run(out, "--results", "csv,parquet") == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def half_then_fail(result: drivefeel.Result, path: Path) -> Path:
        Path(path).write_bytes(b"MDF     half")
        raise RuntimeError("asammdf gave up")

    monkeypatch.setattr(result_files, "write_mdf", half_then_fail)
    capsys.readouterr()
    assert run(out, "--results", "csv,parquet,mf4") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "asammdf gave up" in err and "result.mf4" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary folder left
