"""External validation against the Modelica Standard Library reference results.

For each MSL example rebuilt in ``examples/msl/`` (the MSL example of the same name) this
module simulates the model and checks it against the Modelica Association's reference CSV
(``tests/data/msl/<Domain>_<Name>/``, provenance in its ``SOURCES.md``):

* every comparison signal (``comparisonSignals.txt`` without the start flags, plus the derived
  speeds the spec asks for) passes the csv-compare tube at tolerance 2e-3, as MA's regression
  test does (``test_tube``);
* the same signals use at most 10 % of the tube's half-height (``test_tube_10x_inside``): our
  goal, stricter than MA's test;
* the mode change times match the reference events within 1e-4 s (``test_mode_events``);
* the energy audit closes (``test_energy_audit``);
* the closed forms of the spec hold where it gives them.

The worst fractions are collected in ``TUBE_RESULTS`` and written as a markdown table to
``out/validation/msl_report.md`` when the module finishes.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import drivefeel
from drivefeel.csvcompare import (
    TubeReport,
    read_comparison_signals,
    read_events,
    read_reference,
    tube_check,
)

REPO = Path(__file__).resolve().parents[2]
REFDATA = Path(__file__).resolve().parents[1] / "data" / "msl"
EXAMPLES = REPO / "examples" / "msl"
REPORT = REPO / "out" / "validation" / "msl_report.md"

TOL = 2e-3  # csv-compare --tolerance used by the Modelica Association
GOAL_FRACTION = 0.1  # we aim to stay 10x inside the MA tube
EVENT_TOL = 1e-4  # mode change times against the reference events [s]
MERGE_TOL = 1e-6  # mode changes closer than this are one change (MSL's transient start phases)
CLOSED_FORM_EVENT_TOL = 1e-5  # event times against the spec's closed forms [s]
ENERGY_TOL = 1e-6  # bound on r.energy["relative_residual"]
START_FLAGS = (".startForward", ".startBackward")


@dataclass(frozen=True)
class Case:
    """One MSL example: its model file, its reference folder and what to compare."""

    name: str
    ref: str
    signals: tuple[str, ...]
    derived: dict[str, tuple[str, ...]] = field(default_factory=dict)
    modes: tuple[str, ...] = ()
    # comparison signals that the spec says not to compare (with its reason in CASES)
    skip: tuple[str, ...] = ()

    @property
    def model_file(self) -> Path:
        return EXAMPLES / f"{self.name}.toml"

    @property
    def ref_dir(self) -> Path:
        return REFDATA / self.ref


CASES: dict[str, Case] = {
    c.name: c
    for c in (
        Case(
            "CoupledClutches",
            "Rotational_CoupledClutches",
            signals=(
                "J1.phi",
                "J1.w",
                "clutch1.phi_rel",
                "clutch1.w_rel",
                "clutch2.phi_rel",
                "clutch2.w_rel",
                "clutch3.phi_rel",
                "clutch3.w_rel",
                "clutch1.mode",
                "clutch2.mode",
                "clutch3.mode",
            ),
            # spec §4.1: J2.w = J1.w + clutch1.w_rel, J3.w = J2.w + clutch2.w_rel, ...
            derived={
                "J2.w": ("J1.w", "clutch1.w_rel"),
                "J3.w": ("J1.w", "clutch1.w_rel", "clutch2.w_rel"),
                "J4.w": ("J1.w", "clutch1.w_rel", "clutch2.w_rel", "clutch3.w_rel"),
            },
            modes=("clutch1.mode", "clutch2.mode", "clutch3.mode"),
        ),
        Case(
            "OneWayClutch",
            "Rotational_OneWayClutch",
            signals=("inertiaIn.phi", "inertiaIn.w", "oneWayClutch.phi_rel", "oneWayClutch.w_rel"),
            derived={"inertiaOut.w": ("inertiaIn.w", "oneWayClutch.w_rel")},
        ),
        Case(
            "OneWayClutchDisengaged",
            "Rotational_OneWayClutchDisengaged",
            signals=("inertiaIn.phi", "inertiaIn.w", "oneWayClutch.phi_rel", "oneWayClutch.w_rel"),
            derived={"inertiaOut.w": ("inertiaIn.w", "oneWayClutch.w_rel")},
        ),
        Case(
            "Backlash",
            "Rotational_Backlash",
            signals=(
                "elastoBacklash.phi_rel",
                "elastoBacklash.w_rel",
                "springDamper.phi_rel",
                "springDamper.w_rel",
            ),
        ),
        Case(
            "ElasticBearing",
            "Rotational_ElasticBearing",
            signals=(
                "load.phi",
                "load.w",
                "shaft.phi",
                "shaft.w",
                "springDamper.phi_rel",
                "springDamper.w_rel",
            ),
        ),
        Case(
            "First",
            "Rotational_First",
            signals=("damper.phi_rel", "damper.w_rel", "inertia3.phi", "inertia3.w"),
        ),
        Case(
            "Brake",
            "Translational_Brake",
            signals=("mass1.s", "mass1.v", "mass2.s", "mass2.v", "brake.mode", "brake1.mode"),
            modes=("brake.mode", "brake1.mode"),
        ),
        Case(
            "LossyGearDemo1",
            "Rotational_LossyGearDemo1",
            signals=("Inertia2.phi", "Inertia2.w", "gear.mode"),
            # spec §4.7: w1 = 2 w2 through the gear (ratio 2)
            derived={"Inertia1.w": ("Inertia2.w", "Inertia2.w")},
            modes=("gear.mode",),
        ),
        Case(
            "LossyGearDemo2",
            "Rotational_LossyGearDemo2",
            signals=("Inertia2.phi", "Inertia2.w"),
            # spec §4.8: while the shaft stands still the gear and the bearing lock one motion and
            # the split between them (hence their modes) is not unique: compare only the motion
            skip=("bearingFriction.mode", "gear.mode"),
        ),
        Case(
            "LossyGearDemo3",
            "Rotational_LossyGearDemo3",
            signals=("Inertia2.phi", "Inertia2.w", "gear.mode"),
            modes=("gear.mode",),
        ),
    )
}

# Energy residual per case at the audit tolerance (filled by test_energy_audit, for the report).
ENERGY_RESULTS: dict[str, float] = {}

# Model files that deviate from rtol 1e-6, with the reason in the file.
RTOL = {"ElasticBearing": 1e-7}

# Share of the tube half-height that the *exact* solution uses, i.e. the reference's own error,
# where it is a large part of the 10x budget. Measured against an independent high-accuracy
# solution of the spec's linear equations (scipy DOP853, rtol 1e-13) on the reference's grid.
REFERENCE_OWN_FRACTION: dict[tuple[str, str], float] = {
    ("First", "inertia3.w"): 0.128,  # the reference deviates 2.1e-4 (Y = 1.36e-3)
    ("ElasticBearing", "springDamper.w_rel"): 0.107,  # the reference deviates 2.1e-7 (Y = 1.75e-6)
}

SIGNAL_PARAMS = [
    pytest.param(case.name, sig, id=f"{case.name}-{sig}")
    for case in CASES.values()
    for sig in (*case.signals, *case.derived)
]

# (case, signal) -> tube report at TOL, filled by test_tube / test_tube_10x_inside
TUBE_RESULTS: dict[tuple[str, str], TubeReport] = {}
# case -> worst |t - t_ref| of the matched mode changes (or the failure message)
EVENT_RESULTS: dict[str, str] = {}
# case -> why the simulation did not give a result
SIM_ERRORS: dict[str, str] = {}


# ------------------------------------------------------------------------------------------------
# helpers


def _require_refdata() -> None:
    if not REFDATA.is_dir():
        pytest.fail(
            f"MSL reference data not found at {REFDATA}: it ships with the repository "
            "(tests/data/msl, see its SOURCES.md)",
            pytrace=False,
        )


@functools.cache
def _reference_cached(name: str) -> dict[str, np.ndarray]:
    case = CASES[name]
    ref = read_reference(case.ref_dir)
    for derived, terms in case.derived.items():
        ref[derived] = np.sum([ref[t] for t in terms], axis=0)
    return ref


def reference(name: str) -> dict[str, np.ndarray]:
    """Reference columns of a case (all rows, duplicated times kept) plus the derived speeds."""
    _require_refdata()
    case = CASES[name]
    if not case.ref_dir.is_dir():
        pytest.fail(f"reference folder {case.ref_dir} is missing", pytrace=False)
    return _reference_cached(name)


# case -> simulation result, shared by the case's tests
RESULTS: dict[str, Any] = {}


def simulate(name: str) -> Any:
    """Simulate a case once per test session (the result is shared by its tests)."""
    if name not in RESULTS:
        try:
            RESULTS[name] = drivefeel.load(CASES[name].model_file).simulate()
        except Exception as exc:
            SIM_ERRORS[name] = f"{type(exc).__name__}: {exc}"
            raise
    return RESULTS[name]


def column(r: Any, name: str) -> np.ndarray:
    assert name in r.names, f"result has no column {name!r} (it has {list(r.names)})"
    return np.asarray(r[name], dtype=float)


def tube_report(case: str, sig: str) -> TubeReport:
    """Tube check of one signal at TOL, computed once and recorded in TUBE_RESULTS."""
    key = (case, sig)
    if key not in TUBE_RESULTS:
        ref = reference(case)
        r = simulate(case)
        rep = tube_check(
            ref["time"], ref[sig], np.asarray(r.time, dtype=float), column(r, sig), TOL
        )
        TUBE_RESULTS[key] = rep
        print(f"[msl] {case} {sig}: {rep.summary()}")
    return TUBE_RESULTS[key]


def mode_changes(time: np.ndarray, mode: np.ndarray) -> list[tuple[float, float, float]]:
    """Net mode changes ``(t, old, new)`` of one mode column after ``time[0]``.

    Changes closer than MERGE_TOL to the previous one are merged into one net old -> new change
    (MSL's transient "start" phases put two changes ~1e-10 s apart); a merged change that ends
    where it began is dropped. Changes at the start time itself (initialization) are ignored.
    """
    t0 = time[0] + MERGE_TOL
    raw = [
        (float(time[i]), float(mode[i - 1]), float(mode[i]))
        for i in range(1, len(time))
        if mode[i] != mode[i - 1] and time[i] > t0
    ]
    return _merge(raw)


def _merge(raw: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    merged: list[list[float]] = []
    last_t = -math.inf
    for t, old, new in raw:
        if merged and t - last_t < MERGE_TOL:
            merged[-1][2] = new
        else:
            merged.append([t, old, new])
        last_t = t
    return [(t, old, new) for t, old, new in merged if old != new]


def reference_mode_changes(name: str, variable: str) -> list[tuple[float, float, float]]:
    """The ``change`` rows of events.csv for one mode variable, merged like ours."""
    t0 = float(reference(name)["time"][0]) + MERGE_TOL
    raw = [
        (float(e["time"]), float(e["old"]), float(e["new"]))
        for e in read_events(CASES[name].ref_dir)
        if e["kind"] == "change" and e["variable"] == variable and float(e["time"]) > t0
    ]
    return _merge(sorted(raw))


def initial_value(time: np.ndarray, y: np.ndarray) -> float:
    """Value right after initialization: the last row within MERGE_TOL of the start time (MSL
    may leave a stuck element in a transient start phase for ~1e-10 s after the start, as in
    LossyGearDemo1, where the gear is stuck at t = 0 and slides backward from 4.75e-11 s)."""
    return float(y[np.flatnonzero(time <= time[0] + MERGE_TOL)[-1]])


def first_change_to(
    time: np.ndarray, mode: np.ndarray, new: float, after: float = -math.inf
) -> float:
    for t, _old, m in mode_changes(time, mode):
        if m == new and t > after:
            return t
    raise AssertionError(f"mode never changes to {new} after t={after}")


def first_change_from(
    time: np.ndarray, mode: np.ndarray, old: float, after: float = -math.inf
) -> float:
    for t, o, _new in mode_changes(time, mode):
        if o == old and t > after:
            return t
    raise AssertionError(f"mode never leaves {old} after t={after}")


# ------------------------------------------------------------------------------------------------
# static checks (run without a simulator)


def test_refdata_present() -> None:
    _require_refdata()
    for case in CASES.values():
        assert case.ref_dir.is_dir(), f"reference folder {case.ref_dir} is missing"


@pytest.mark.parametrize("name", list(CASES))
def test_signals_match_comparison_signals(name: str) -> None:
    """The signals checked here are exactly MA's comparison signals without the start flags."""
    _require_refdata()
    case = CASES[name]
    listed = [s for s in read_comparison_signals(case.ref_dir) if not s.endswith(START_FLAGS)]
    assert sorted(listed) == sorted((*case.signals, *case.skip))
    ref = reference(name)
    missing = [s for s in case.signals if s not in ref]
    assert not missing, f"reference CSV lacks {missing}"


@pytest.mark.parametrize("name", list(CASES))
def test_example_lists_outputs(name: str) -> None:
    """The model file asks for every compared column (so angles are integrated) and its settings
    follow the reference run (stop time, output interval, rtol 1e-6)."""
    case = CASES[name]
    assert case.model_file.is_file(), f"{case.model_file} is missing"
    spec = tomllib.loads(case.model_file.read_text())
    sim = spec["simulation"]
    outputs = sim.get("outputs", [])
    wanted = [*case.signals, *case.derived, *case.modes]
    missing = [s for s in wanted if s not in outputs]
    assert not missing, f"{case.model_file.name}: outputs lack {missing}"
    if REFDATA.is_dir():
        t = reference(name)["time"]
        assert sim["stop_time"] == pytest.approx(t[-1])
        assert sim.get("start_time", 0.0) == pytest.approx(t[0])
        # the grid spacing (event rows sit between grid rows)
        assert sim["output_interval"] == pytest.approx(float(np.median(np.diff(np.unique(t)))))
    assert sim["rtol"] == pytest.approx(RTOL.get(name, 1e-6))


# ------------------------------------------------------------------------------------------------
# against the reference CSVs


@pytest.mark.parametrize(("name", "sig"), SIGNAL_PARAMS)
def test_tube(name: str, sig: str) -> None:
    """MA's regression criterion: csv-compare tube, tolerance 2e-3."""
    rep = tube_report(name, sig)
    assert rep.passed, f"{name} {sig} leaves the csv-compare tube (tol {TOL}): {rep.summary()}"


@pytest.mark.parametrize(("name", "sig"), SIGNAL_PARAMS)
def test_tube_10x_inside(name: str, sig: str) -> None:
    """Our goal: stay 10x inside the MA tube (at most 10 % of its half-height used)."""
    rep = tube_report(name, sig)
    own = REFERENCE_OWN_FRACTION.get((name, sig))
    note = (
        f" NOTE: the exact solution itself uses {own:.3f} of this tube (the reference's own "
        "error), so this goal may be out of reach for this signal; to be discussed."
        if own is not None
        else " If the reference's own error (~1e-5 of the range) explains it, discuss before "
        "relaxing."
    )
    assert rep.fraction <= GOAL_FRACTION, (
        f"NOT 10x INSIDE THE MA TUBE: {name} {sig} uses {rep.fraction:.3f} of the tube "
        f"half-height Y={rep.Y:.3g} (goal <= {GOAL_FRACTION}) at t={rep.t_worst:.9g}: "
        f"{rep.summary()}.{note}"
    )


@pytest.mark.parametrize("name", [c.name for c in CASES.values() if c.modes])
def test_mode_events(name: str) -> None:
    """Mode change times and old -> new values match events.csv (within EVENT_TOL)."""
    case = CASES[name]
    ref = reference(name)
    r = simulate(name)
    time = np.asarray(r.time, dtype=float)
    problems: list[str] = []
    worst = 0.0
    for var in case.modes:
        ours_col = column(r, var)
        want0 = initial_value(ref["time"], ref[var])
        got0 = initial_value(time, ours_col)
        if got0 != want0:
            problems.append(f"{var}: initial mode {got0:g}, reference {want0:g}")
        ours = mode_changes(time, ours_col)
        theirs = reference_mode_changes(name, var)
        fmt = "; ".join
        if [(o, n) for _, o, n in ours] != [(o, n) for _, o, n in theirs]:
            problems.append(
                f"{var}: changes {fmt(f'{t:.9g}: {o:g}->{n:g}' for t, o, n in ours)} "
                f"but reference {fmt(f'{t:.9g}: {o:g}->{n:g}' for t, o, n in theirs)}"
            )
            continue
        for (t, o, n), (t_ref, _, _) in zip(ours, theirs, strict=True):
            worst = max(worst, abs(t - t_ref))
            if abs(t - t_ref) > EVENT_TOL:
                problems.append(
                    f"{var}: {o:g}->{n:g} at {t:.9g} s, reference {t_ref:.9g} s "
                    f"(off by {t - t_ref:.3g} s > {EVENT_TOL})"
                )
    EVENT_RESULTS[name] = "; ".join(problems) if problems else f"worst time deviation {worst:.3g} s"
    assert not problems, f"{name} mode events: " + " | ".join(problems)


# The audit's residual is integration error (the bookkeeping is exact: it converges to 0 with
# the tolerance), about 1e-6..1e-5 of the throughput at the files' rtol 1e-6. It is asserted at
# rtol 1e-8, atol 1e-12, where every case must close to ENERGY_TOL, and it must shrink from the
# file's tolerance to the tight one.
AUDIT_RTOL = 1e-8
AUDIT_ATOL = 1e-12


@pytest.mark.parametrize("name", list(CASES))
def test_energy_audit(name: str) -> None:
    model = drivefeel.load(CASES[name].model_file)
    tight = model.simulate(rtol=AUDIT_RTOL, atol=AUDIT_ATOL)
    residual = float(tight.energy["relative_residual"])
    ENERGY_RESULTS[name] = residual
    assert residual < ENERGY_TOL, (
        f"{name}: energy relative residual {residual:.3g} >= {ENERGY_TOL} at rtol {AUDIT_RTOL}"
    )
    loose = float(simulate(name).energy["relative_residual"])
    assert residual <= loose or residual < 1e-9, (
        f"{name}: residual {residual:.3g} at rtol {AUDIT_RTOL} is not below {loose:.3g} at the "
        "file's tolerance: it does not behave as integration error"
    )


# ------------------------------------------------------------------------------------------------
# against the closed forms of the spec


def test_coupled_clutches_closed_form() -> None:
    """Spec §4.1, phase 0 <= t < 0.7096 (clutch1 sliding backward, clutch2 from 0.4 s).

    A check of the model equations, so it runs at a tight tolerance (the accuracy at the file's
    rtol 1e-6 is what the tube tests against the reference measure): 1e-6 rad/s absolute.
    """
    model = drivefeel.load(CASES["CoupledClutches"].model_file)
    r = model.simulate(rtol=1e-10, atol=1e-12)
    t = np.asarray(r.time, dtype=float)
    m = t < 0.7096
    tm = t[m]
    expect = {
        "J1.w": 10 + (1 - np.cos(10 * np.pi * tm)) / np.pi - 25 / np.pi * np.sin(0.4 * np.pi * tm),
        "J2.w": 25 / np.pi * np.sin(0.4 * np.pi * tm) - 10 * np.maximum(0.0, tm - 0.4),
        "J3.w": 10 * np.maximum(0.0, tm - 0.4),
        "J4.w": np.zeros_like(tm),  # clutch3 is free until 0.9 s
    }
    atol = {"J1.w": 1e-6, "J2.w": 1e-6, "J3.w": 1e-6, "J4.w": 1e-8}
    for sig, y in expect.items():
        err = np.abs(column(r, sig)[m] - y)
        k = int(np.argmax(err))
        assert err[k] <= atol[sig], f"{sig} deviates {err[k]:.3g} from the closed form at t={tm[k]}"


def test_coupled_clutches_clutch2_stick_time() -> None:
    """Spec §4.1: clutch2 sticks when J2.w = J3.w, at t = 0.70962147 s."""
    r = simulate("CoupledClutches")
    t_stick = first_change_to(np.asarray(r.time, dtype=float), column(r, "clutch2.mode"), 0.0)
    assert abs(t_stick - 0.70962147) <= CLOSED_FORM_EVENT_TOL, f"clutch2 sticks at {t_stick:.9g}"


def test_one_way_clutch_first_lock() -> None:
    """Spec §4.2: inertiaIn catches inertiaOut (at rest) when cos(6 pi t) = 1 - 0.3 pi."""
    r = simulate("OneWayClutch")
    t = np.asarray(r.time, dtype=float)
    t_lock_exact = math.acos(1 - 0.3 * math.pi) / (6 * math.pi)  # 0.0802800
    t_lock = first_change_to(t, column(r, "oneWayClutch.mode"), 0.0)
    assert abs(t_lock - t_lock_exact) <= CLOSED_FORM_EVENT_TOL, f"first lock at {t_lock:.9g}"
    # before the lock the freewheel is open and disengaged: inertiaOut stays at rest
    m = t < t_lock_exact - 1e-6
    w_in = -0.5 + 10 / (6 * np.pi) * (1 - np.cos(6 * np.pi * t[m]))
    assert np.max(np.abs(column(r, "inertiaIn.w")[m] - w_in)) <= 1e-5
    assert np.max(np.abs(column(r, "inertiaOut.w")[m])) <= 1e-8


def test_one_way_clutch_disengaged_first_release() -> None:
    """Spec §4.3: locked, the freewheel releases when sin(4 pi t) < -0.06 - 3e-5 (0.2547799 s)."""
    r = simulate("OneWayClutchDisengaged")
    t = np.asarray(r.time, dtype=float)
    mode = column(r, "oneWayClutch.mode")
    t_lock = first_change_to(t, mode, 0.0)
    assert abs(t_lock - 0.088862) <= 1e-5, f"first lock at {t_lock:.9g}"
    t_release_exact = 0.25 + math.asin(0.06 + 3e-5) / (4 * math.pi)
    t_release = first_change_from(t, mode, 0.0, after=t_lock)
    assert abs(t_release - t_release_exact) <= CLOSED_FORM_EVENT_TOL, f"release at {t_release:.9g}"


def test_backlash_spring_damper_closed_form() -> None:
    """Spec §4.6: springDamper -> inertia1 is a damped linear oscillator from pi/2 at rest."""
    r = simulate("Backlash")
    t = np.asarray(r.time, dtype=float)
    wd = math.sqrt(3975.0)
    phi = math.pi / 2 * np.exp(-5 * t) * (np.cos(wd * t) + 5 / wd * np.sin(wd * t))
    w = -math.pi / 2 * (4000.0 / wd) * np.exp(-5 * t) * np.sin(wd * t)
    err_phi = np.max(np.abs(column(r, "springDamper.phi_rel") - phi))
    err_w = np.max(np.abs(column(r, "springDamper.w_rel") - w))
    assert err_phi <= 5e-5, f"springDamper.phi_rel deviates {err_phi:.3g} rad from the closed form"
    assert err_w <= 3e-3, f"springDamper.w_rel deviates {err_w:.3g} rad/s from the closed form"


def test_brake_closed_form() -> None:
    """Spec §4.12: v = 1, then 1.1 - t on [0.1, 1.1], then stuck; s = t, t - (t-0.1)^2/2, 0.6."""
    r = simulate("Brake")
    t = np.asarray(r.time, dtype=float)
    tc = np.clip(t, 0.1, 1.1)
    v = np.where(t < 0.1, 1.0, 1.1 - tc)
    s = np.minimum(t, 0.1) + (tc - 0.1) - (tc - 0.1) ** 2 / 2
    # at the duplicated rows of the 0.1 s event both sides have v = 1; at 1.1 s both v = 0
    for mass in ("mass1", "mass2"):
        err_v = np.max(np.abs(column(r, f"{mass}.v") - v))
        err_s = np.max(np.abs(column(r, f"{mass}.s") - s))
        assert err_v <= 1e-6, f"{mass}.v deviates {err_v:.3g} from the closed form"
        assert err_s <= 1e-6, f"{mass}.s deviates {err_s:.3g} from the closed form"
    for brake in ("brake", "brake1"):
        mode = column(r, f"{brake}.mode")
        assert initial_value(t, mode) == 2
        changes = [(o, n) for _, o, n in mode_changes(t, mode)]
        assert changes == [(2, 1), (1, 0)], f"{brake}.mode changes {changes}"
        t_slide = first_change_to(t, mode, 1.0)
        t_stop = first_change_to(t, mode, 0.0)
        assert abs(t_slide - 0.1) <= CLOSED_FORM_EVENT_TOL, f"{brake} engages at {t_slide:.9g}"
        assert abs(t_stop - 1.1) <= CLOSED_FORM_EVENT_TOL, f"{brake} sticks at {t_stop:.9g}"


# ------------------------------------------------------------------------------------------------
# report


def _write_report() -> None:
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    lines = [
        "# MSL validation: worst deviations",
        "",
        f"csv-compare tube (tol {TOL}, X = tol·StopTime, Y = tol·max(range, |min|)); "
        f"'fraction' is the worst share of the half-height Y used (goal <= {GOAL_FRACTION}).",
        "",
        "| case | signal | X [s] | Y | worst fraction | at t [s] | max violation | "
        f"tube {TOL} | 10x inside | exact solution's fraction |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (case, sig), rep in TUBE_RESULTS.items():
        own = REFERENCE_OWN_FRACTION.get((case, sig))
        lines.append(
            f"| {case} | {sig} | {rep.X:.3g} | {rep.Y:.3g} | {rep.fraction:.3g} | "
            f"{rep.t_worst:.9g} | {rep.max_violation:.3g} | {'pass' if rep.passed else 'FAIL'} | "
            f"{'yes' if rep.fraction <= GOAL_FRACTION else 'NO'} | "
            f"{'' if own is None else f'{own:.3g}'} |"
        )
    if not TUBE_RESULTS:
        lines.append("| (no results) | | | | | | | | | |")
    if EVENT_RESULTS:
        lines += ["", "## Mode events", "", "| case | result |", "|---|---|"]
        lines += [f"| {case} | {text} |" for case, text in EVENT_RESULTS.items()]
    if RESULTS:
        lines += [
            "",
            "## Energy audit",
            "",
            f"| case | relative residual at the file's rtol | at rtol {AUDIT_RTOL} "
            f"(asserted < {ENERGY_TOL}) |",
            "|---|---|---|",
        ]
        for case, r in RESULTS.items():
            res = float(r.energy["relative_residual"])
            tight = ENERGY_RESULTS.get(case)
            lines.append(f"| {case} | {res:.3g} | {'' if tight is None else f'{tight:.3g}'} |")
    if SIM_ERRORS:
        lines += ["", "## Simulation errors", "", "| case | error |", "|---|---|"]
        lines += [
            f"| {case} | {err.splitlines()[0] if err else ''} |" for case, err in SIM_ERRORS.items()
        ]
    REPORT.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module", autouse=True)
def _msl_report() -> Any:
    """Writes out/validation/msl_report.md after the module's tests have run."""
    yield
    _write_report()


def test_first_against_an_exact_solution() -> None:
    """First (spec §4.11) is linear: (J2 + i^2 J1) phi2'' = i T - d phi2' - c (phi2 - phi3),
    J3 phi3'' = c (phi2 - phi3), T = 10 sin(2 pi 5 t), i = 10. Solved here by scipy's DOP853 at
    rtol 1e-12; drivefeel at rtol 1e-10 must agree to 1e-7 of each signal's range. (The MSL
    reference's own error uses 0.128 of the csv-compare tube on inertia3.w, so the reference
    cannot show drivefeel's accuracy on this case; this test does.)"""
    from scipy.integrate import solve_ivp

    j1, j2, j3, i, c, d = 0.1, 2.0, 2.0, 10.0, 1.0e4, 10.0
    jr = j2 + i * i * j1

    def rhs(t: float, s: np.ndarray) -> list[float]:
        p2, w2, p3, w3 = s
        torque = 10.0 * math.sin(2 * math.pi * 5 * t)
        return [w2, (i * torque - d * w2 - c * (p2 - p3)) / jr, w3, c * (p2 - p3) / j3]

    r = drivefeel.load(CASES["First"].model_file).simulate(rtol=1e-10, atol=1e-13)
    t = np.asarray(r.time, dtype=float)
    sol = solve_ivp(
        rhs,
        (0.0, 1.0),
        [0.0, 0.0, 0.0, 0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        t_eval=t,
        dense_output=False,
    )
    assert sol.success
    p2, w2, p3, w3 = sol.y
    # damper: flange_a on inertia2, flange_b on ground -> phi_rel = -phi2
    exact = {"damper.phi_rel": -p2, "damper.w_rel": -w2, "inertia3.phi": p3, "inertia3.w": w3}
    for name, y in exact.items():
        ours = column(r, name)
        scale = float(np.ptp(y))
        err = float(np.max(np.abs(ours - y))) / scale
        assert err < 1e-7, f"{name}: {err:.3g} of its range off the exact solution"


def test_lossy_gear_demo2_motion_times() -> None:
    """LossyGearDemo2 (spec §4.8): the shaft moves backward from 0, stands still from 0.0635911
    to 0.2303740, moves forward to 0.3083068, stands still to 0.4727383, then moves backward.
    Those times are the reference's events (events.csv) and must be reproduced within EVENT_TOL;
    the internal modes are not unique and are not compared."""
    events = read_events(CASES["LossyGearDemo2"].ref_dir)
    spec_times = [0.0635911045847, 0.230374015885, 0.308306846101, 0.472738310501]
    ref_times = sorted({float(e["time"]) for e in events if e["kind"] == "change"})
    for ts in spec_times:
        assert min(abs(ts - x) for x in ref_times) < 1e-9, f"{ts} is not a reference event"
    r = simulate("LossyGearDemo2")
    ours = [t for t, _, _ in mode_changes(np.asarray(r.time, dtype=float), column(r, "gear.mode"))]
    assert len(ours) == len(spec_times), f"gear mode changes at {ours}"
    for t, ts in zip(ours, spec_times, strict=True):
        assert abs(t - ts) < EVENT_TOL, f"motion change at {t:.9g} s, reference {ts:.9g} s"
    w = column(r, "Inertia2.w")
    time = np.asarray(r.time, dtype=float)
    for lo, hi in ((spec_times[0], spec_times[1]), (spec_times[2], spec_times[3])):
        still = (time > lo + 1e-6) & (time < hi - 1e-6)
        assert np.max(np.abs(w[still])) < 1e-12, "the shaft must stand still between the events"


def test_lossy_gear_demo3_closed_form() -> None:
    """LossyGearDemo3 (spec §4.9): on the driving-side boundary both quadrants give
    dw/dt = -500 rad/s^2, so w2 = 10 - 500 t, the gear stops at t = 0.02 s with phi2 = 0.1 rad and
    stays stuck although 1 N m is applied from 0.5 s (holding limit 2.5)."""
    r = drivefeel.load(CASES["LossyGearDemo3"].model_file).simulate(rtol=1e-10, atol=1e-12)
    time = np.asarray(r.time, dtype=float)
    w, phi = column(r, "Inertia2.w"), column(r, "Inertia2.phi")
    stop = first_change_to(time, column(r, "gear.mode"), 0.0)
    assert abs(stop - 0.02) < CLOSED_FORM_EVENT_TOL
    rolling, stuck = time < stop, time > stop
    np.testing.assert_allclose(w[rolling], 10.0 - 500.0 * time[rolling], atol=1e-9)
    np.testing.assert_allclose(
        phi[rolling], 10.0 * time[rolling] - 250.0 * time[rolling] ** 2, atol=1e-9
    )
    assert np.all(np.abs(w[stuck]) < 1e-12)
    np.testing.assert_allclose(phi[stuck], 0.1, atol=1e-9)
    # the loss never drives (to the root-location level at the stop event)
    p_loss = column(r, "gear.P_loss")
    assert np.all(p_loss >= -1e-9 * np.max(p_loss))
