"""Unit tests of drivefeel.csvcompare, the re-implementation of MA's csv-compare tube test."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
REFDATA = Path(__file__).resolve().parents[1] / "data" / "msl"


def _load_csvcompare() -> ModuleType:
    """drivefeel.csvcompare, or the same file on its own when the compiled core is not built
    (csvcompare is pure numpy; drivefeel/__init__.py needs the core)."""
    try:
        from drivefeel import csvcompare
    except ImportError:
        path = REPO / "python" / "drivefeel" / "csvcompare.py"
        spec = importlib.util.spec_from_file_location("_drivefeel_csvcompare", path)
        assert spec is not None and spec.loader is not None
        csvcompare = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = csvcompare
        spec.loader.exec_module(csvcompare)
    return csvcompare


cc = _load_csvcompare()
tube_check = cc.tube_check
tube_size = cc.tube_size
tube_envelopes = cc.tube_envelopes
read_reference = cc.read_reference


def _smooth() -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 2.0, 4001)
    return t, np.sin(2 * np.pi * 1.3 * t) + 0.5 * t


def _step(t_event: float, n: int = 2001, stop: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """0 before t_event, 1 after, with the duplicated (left, right) rows at the event."""
    t = np.linspace(0.0, stop, n)
    t = np.sort(np.concatenate([t[np.abs(t - t_event) > 1e-12], [t_event, t_event]]))
    y = (t > t_event).astype(float)
    i = np.flatnonzero(t == t_event)
    y[i[0]], y[i[-1]] = 0.0, 1.0
    return t, y


# ------------------------------------------------------------------------------------------------
# tube size


def test_tube_size_former_base() -> None:
    t = np.linspace(0.0, 1.5, 101)
    X, Y = tube_size(t, np.linspace(-3.0, -1.0, 101), tol=2e-3)
    assert X == pytest.approx(3e-3)  # tol * StopTime
    assert Y == pytest.approx(2e-3 * 3.0)  # max(range 2, |min| 3)
    _, Y = tube_size(t, np.linspace(2.0, 7.0, 101))
    assert Y == pytest.approx(2e-3 * 5.0)  # max(range 5, |min| 2)
    _, Y = tube_size(t, np.zeros(101))
    assert Y == pytest.approx(2e-3 * 1e-12)  # v2.0.3 floor
    _, Y = tube_size(t, np.zeros(101), nominal=1e-3)
    assert Y == pytest.approx(2e-6)  # v2.1.0 nominal


def test_tube_size_with_start_time() -> None:
    X, _ = tube_size(np.linspace(2.0, 3.0, 11), np.ones(11))
    assert X == pytest.approx(2e-3 * 2.0)  # max(t_end - t_start, |t_start|)


# ------------------------------------------------------------------------------------------------
# pass / fail and the fraction of the tube used


def test_self_comparison_passes_at_fraction_zero() -> None:
    t, y = _smooth()
    rep = tube_check(t, y, t, y)
    assert rep.passed
    assert rep.fraction == 0.0
    assert rep.max_violation == 0.0
    assert rep.n_checked == t.size
    assert rep.n_failed == 0


def test_offset_by_one_and_a_half_tube_heights_fails() -> None:
    t, y = _smooth()
    _, Y = tube_size(t, y)
    rep = tube_check(t, y, t, y + 1.5 * Y)
    assert not rep.passed
    assert rep.fraction == pytest.approx(1.5, rel=1e-6)
    assert rep.max_violation == pytest.approx(0.5 * Y, rel=1e-5)
    assert rep.n_failed > 0


def test_offset_inside_the_tube_gives_its_fraction() -> None:
    t, y = _smooth()
    _, Y = tube_size(t, y)
    rep = tube_check(t, y, t, y - 0.5 * Y)
    assert rep.passed
    assert rep.fraction == pytest.approx(0.5, rel=1e-6)
    rep = tube_check(t, y, t, y + 0.09 * Y)
    assert rep.passed and rep.fraction <= 0.1


def test_boundary_passes_just_outside_fails() -> None:
    t = np.linspace(0.0, 1.0, 11)
    y = np.full_like(t, 5.0)
    _, Y = tube_size(t, y)
    assert tube_check(t, y, t, y + Y).passed
    assert not tube_check(t, y, t, y + Y * (1 + 1e-9)).passed


def test_smooth_signal_shifted_in_time_within_x_uses_no_height() -> None:
    t, y = _smooth()
    X, _ = tube_size(t, y)
    f = lambda s: np.sin(2 * np.pi * 1.3 * s) + 0.5 * s  # noqa: E731
    ts = t[t >= X]  # the shifted signal's values before t = 0.9 X are not the reference's
    rep = tube_check(t, y, ts, f(ts - 0.9 * X))
    assert rep.passed
    assert rep.fraction < 1e-3  # the time half-width absorbs the shift (up to interpolation)


def test_step_shifted_by_less_than_x_passes() -> None:
    t_ref, y_ref = _step(0.5)
    X, _ = tube_size(t_ref, y_ref)
    for shift in (0.9 * X, -0.9 * X):
        t_test, y_test = _step(0.5 + shift, n=1001)
        rep = tube_check(t_ref, y_ref, t_test, y_test)
        assert rep.passed, rep.summary()
        assert rep.fraction == 0.0


def test_step_shifted_by_more_than_x_fails() -> None:
    t_ref, y_ref = _step(0.5)
    X, _ = tube_size(t_ref, y_ref)
    for shift in (1.5 * X, -1.5 * X):
        t_test, y_test = _step(0.5 + shift, n=1001)
        rep = tube_check(t_ref, y_ref, t_test, y_test)
        assert not rep.passed
        assert abs(rep.t_worst - 0.5) > X  # the failing points lie beyond the time tolerance
        assert rep.fraction > 100


def test_duplicated_rows_both_sides_allowed_within_x() -> None:
    """At an event both the left and the right value are inside the tube for |t - t_e| <= X,
    and neither side is smeared beyond X (no interpolation across the duplicated time)."""
    t_ref, y_ref = _step(0.5)
    X, Y = tube_size(t_ref, y_ref)
    for t_probe in (0.5 - 0.99 * X, 0.5, 0.5 + 0.99 * X):
        for value in (0.0, 1.0, 0.5):
            assert tube_check(t_ref, y_ref, [t_probe], [value]).passed
    assert not tube_check(t_ref, y_ref, [0.5 + 1.01 * X], [0.0]).passed
    assert not tube_check(t_ref, y_ref, [0.5 - 1.01 * X], [1.0]).passed
    # a test signal with the reference's own duplicated rows passes at fraction 0
    assert tube_check(t_ref, y_ref, t_ref, y_ref).fraction == 0.0
    lower, upper, _ = tube_envelopes(t_ref, y_ref, [0.5 + 2 * X], X, Y)
    assert lower[0] == pytest.approx(1.0 - Y) and upper[0] == pytest.approx(1.0 + Y)


def test_non_finite_test_values_fail() -> None:
    t, y = _smooth()
    y_test = y.copy()
    y_test[100] = np.nan
    rep = tube_check(t, y, t, y_test)
    assert not rep.passed
    assert rep.n_failed == 1
    assert rep.max_violation == np.inf


def test_points_beyond_the_tube_are_not_checked() -> None:
    t = np.linspace(0.0, 1.0, 101)
    y = t.copy()
    X, _ = tube_size(t, y)
    rep = tube_check(t, y, [0.5, 1.0 + 2 * X], [0.5, 100.0])
    assert rep.passed and rep.n_checked == 1


def test_reference_must_be_non_decreasing() -> None:
    with pytest.raises(ValueError):
        tube_check([0.0, 2.0, 1.0], [0.0, 1.0, 2.0], [0.5], [0.5])


def test_envelopes_match_brute_force() -> None:
    """The sparse-table envelopes equal a direct max/min of the polyline over each window."""
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.0, 0.01, 400))
    t[[50, 51, 200, 201]] = t[[50, 50, 200, 200]]  # two events with duplicated rows
    t = np.sort(t)
    y = np.cumsum(rng.normal(0.0, 1.0, t.size))
    X, Y = 0.013, 0.2
    s = np.concatenate([rng.uniform(t[0] - 2 * X, t[-1] + 2 * X, 300), t[:20], t[195:205]])
    lower, upper, inside = tube_envelopes(t, y, s, X, Y)
    for si, lo_i, up_i, ok in zip(s, lower, upper, inside, strict=True):
        assert ok == (t[0] - X <= si <= t[-1] + X)
        if not ok:
            continue
        a, b = max(si - X, t[0]), min(si + X, t[-1])
        vals = list(y[(t >= a) & (t <= b)])
        for i in range(t.size - 1):  # clip every segment to [a, b]
            t0, t1 = t[i], t[i + 1]
            if t1 <= t0 or t1 < a or t0 > b:
                continue
            for e in (max(a, t0), min(b, t1)):
                vals.append(y[i] + (y[i + 1] - y[i]) * (e - t0) / (t1 - t0))
        assert up_i == pytest.approx(max(vals) + Y, abs=1e-12)
        assert lo_i == pytest.approx(min(vals) - Y, abs=1e-12)


# ------------------------------------------------------------------------------------------------
# reading the reference files


def test_read_reference_keeps_duplicated_rows(tmp_path: Path) -> None:
    case = tmp_path / "Rotational_Demo"
    case.mkdir()
    (case / "Demo.csv").write_text('"time","a.w","a.mode"\n0,1,2\n0.5,2,2\n0.5,2,0\n1,3,0\n1,3,0\n')
    (case / "events.csv").write_text("time,kind,variable,old,new\n0.5,change,a.mode,2,0\n")
    (case / "comparisonSignals.txt").write_text("time\na.w\na.mode\n")
    ref = read_reference(case)
    assert list(ref) == ["time", "a.w", "a.mode"]
    np.testing.assert_array_equal(ref["time"], [0, 0.5, 0.5, 1, 1])
    np.testing.assert_array_equal(ref["a.mode"], [2, 2, 0, 0, 0])
    assert cc.read_comparison_signals(case) == ["a.w", "a.mode"]
    events = cc.read_events(case)
    assert events == [{"time": 0.5, "kind": "change", "variable": "a.mode", "old": 2.0, "new": 0.0}]


def _require_refdata() -> None:
    if not REFDATA.is_dir():
        pytest.fail(f"MSL reference data not found at {REFDATA} (it ships in tests/data/msl)")


def test_reference_tube_sizes_of_the_spec() -> None:
    """The tube sizes quoted in msl_cases.md §5 (computed there from the stored CSVs)."""
    _require_refdata()
    expect = [
        ("Rotational_CoupledClutches", "J1.w", 3e-3, 0.0148),
        ("Rotational_CoupledClutches", "clutch2.w_rel", 3e-3, 0.0077),
        ("Rotational_CoupledClutches", "clutch1.mode", 3e-3, 0.006),
        ("Rotational_OneWayClutch", "inertiaIn.w", 4e-3, 0.0021),
        ("Rotational_Backlash", "elastoBacklash.w_rel", 2e-3, 0.24),
        ("Rotational_ElasticBearing", "springDamper.phi_rel", 20e-3, 3.4e-6),
        ("Translational_Brake", "mass1.v", 4e-3, 0.002),
    ]
    for folder, sig, x, y in expect:
        ref = read_reference(REFDATA / folder)
        X, Y = tube_size(ref["time"], ref[sig])
        assert X == pytest.approx(x, rel=1e-9), (folder, sig)
        assert Y == pytest.approx(y, rel=0.03), (folder, sig)


def test_every_reference_signal_passes_against_itself() -> None:
    _require_refdata()
    folders = sorted(p for p in REFDATA.iterdir() if p.is_dir())
    assert folders
    for folder in folders:
        ref = read_reference(folder)
        t = ref["time"]
        assert np.all(np.diff(t) >= 0)
        assert np.any(np.diff(t) == 0), f"{folder.name}: no duplicated rows kept"
        for name, y in ref.items():
            rep = tube_check(t, y, t, y)
            assert rep.passed and rep.fraction == 0.0, (folder.name, name, rep.summary())


def test_coupled_clutches_row_count() -> None:
    _require_refdata()
    ref = read_reference(REFDATA / "Rotational_CoupledClutches")
    assert ref["time"].size == 3021  # SOURCES.md, duplicated rows included
    assert ref["time"][-1] == ref["time"][-2] == 1.5
