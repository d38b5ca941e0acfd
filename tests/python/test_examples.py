"""Every shipped example model compiles and simulates, and its energy audit closes at the file's
own tolerance (examples are documentation: one that stops working is a defect)."""

from __future__ import annotations

from pathlib import Path

import pytest

import drivefeel

REPO = Path(__file__).resolve().parents[2]


def _runnable(path: Path) -> bool:
    """Model and experiment files run; a vehicle file runs through an experiment that names it,
    an engine data block is included by presets, a sweep file runs in test_sweep.py, a
    measurement's channel map and a fit's parameters file in test_measured.py and test_fit.py,
    a converter block (no [model] or [experiment]: calibrate-tc's --base) in
    test_calibrate_tc.py."""
    head = "\n" + path.read_text(encoding="utf-8")
    tables = ("\n[vehicle]", "\n[sweep]", "\n[channels]", "\n[fit]")
    runs = "\n[model]" in head or "\n[experiment]" in head
    return runs and not any(t in head for t in tables) and "engines" not in path.parts


EXAMPLES = sorted(p for p in (REPO / "examples").rglob("*.toml") if _runnable(p))


def test_there_are_examples() -> None:
    assert len(EXAMPLES) >= 10


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: str(p.relative_to(REPO / "examples")))
def test_example_runs(path: Path) -> None:
    r = drivefeel.load(path).simulate(energy_audit=True)
    assert r.rows > 1
    # the audit's residual is integration error at the file's tolerance (1e-6 .. 1e-7)
    assert r.energy["relative_residual"] < 1e-4, r.energy
