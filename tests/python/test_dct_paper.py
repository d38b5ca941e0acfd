"""The source paper's dual-clutch car (examples/paper, issue 20) through the Python layer: the
shift metrics of a run with three up-shifts against the controller's own phase times and event
log, the launch clutch's engagement energy, and `drivefeel compare` of the warm and the cold
launch writing the Fig 9 / Fig 10 layout and the comparison table."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import drivefeel
from drivefeel import experiment

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper"


def test_upshift_metrics_follow_the_controller() -> None:
    r = drivefeel.load(PAPER / "DCTUpshifts.toml").simulate()
    m = experiment.compute_metrics(r)
    shifts = m["shifts"]
    assert [(s["from"], s["to"]) for s in shifts] == [(1, 2), (2, 3), (3, 4)]
    # the event log's shift starts and lock-ups bound each shift
    starts = [e["time"] for e in r.events if "gear_selection: shift" in e["description"]]
    ends = [e["time"] for e in r.events if "gear_selection: in gear" in e["description"]]
    for s, t0, t1 in zip(shifts, starts, ends, strict=True):
        # phases from the phase column: torque phase = fill pulse (K2 0.206 s, K1 0.141 s at
        # 80 degC) + 0.15 s; inertia phase up to the on-coming clutch's lock
        fill = 0.206 if s["to"] % 2 == 0 else 0.141
        assert abs(s["torque_phase"] - (fill + 0.15)) < 0.011, s
        assert abs(s["torque_phase"] + s["inertia_phase"] - (t1 - t0)) < 0.011, (s, t0, t1)
        assert s["clutch_energy"] > 0.0 and s["peak_clutch_power"] > 0.0
    launch = [e for e in m["clutch_engagements"] if e["clutch"] == "engagement_K1"][0]
    assert launch["locked"] and launch["energy"] > 1000.0, launch


def test_compare_draws_the_paper_figures(tmp_path: Path) -> None:
    out = tmp_path / "fig9"
    cmd = [
        sys.executable,
        "-m",
        "drivefeel",
        "compare",
        str(PAPER / "DCTLaunchWarm.toml"),
        str(PAPER / "DCTLaunchCold.toml"),
        "-o",
        str(out),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    for f in ("fig9.png", "fig10.png", "comparison.csv", "comparison.md"):
        assert (out / f).is_file(), f
    rows = list(csv.reader((out / "comparison.csv").open()))
    names = [r[0] for r in rows[1:]]
    assert names[:2] == ["DCTLaunchWarm", "DCTLaunchCold"], names
    assert len(names) == 3 and "/" in names[2], names
