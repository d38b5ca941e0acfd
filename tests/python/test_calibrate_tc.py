"""Two-stage calibration of the dynamic torque converter (docs/torque-converter.md,
"Calibration"): the steady-state solver through the bindings, stage 1 on the GM 4L60E curves
of physics.md table A, stage 2 on a noisy synthetic transient, the command line."""

from __future__ import annotations

import math
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import drivefeel
from drivefeel import calibrate_tc as ctc

REPO = Path(__file__).resolve().parents[2]
CURVES = REPO / "examples" / "converter" / "4L60E_curves.csv"
EXAMPLE = REPO / "examples" / "converter" / "ConverterSteadyVsDynamic.toml"

# physics.md table A (GM 4L60E), typed here independently of the CSV
SR_A = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95]
TR_A = [2.00, 1.88, 1.77, 1.66, 1.55, 1.43, 1.32, 1.21, 1.10, 1.04, 1.00, 1.00]
K_A = [144.4, 146.6, 149.4, 152.5, 157.4, 163.7, 172.2, 183.3, 197.3, 210.7, 227.2, 304.4]


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "drivefeel", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )


def example_block(name: str = "tc_d") -> dict[str, float]:
    doc = tomllib.loads(EXAMPLE.read_text())
    el = next(e for e in doc["element"] if e["name"] == name)
    return {
        k: float(v)
        for k, v in el.items()
        if k in ctc.BASE and isinstance(v, int | float) and not isinstance(v, bool)
    }


def test_steady_solver_reproduces_the_illustrative_sets_table() -> None:
    # docs/torque-converter.md's table of the illustrative set, computed when that set was
    # made by a separate solver (rounded to 0.1 and 0.001)
    sr = [0.0, 0.2, 0.4, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95]
    k_tab = [149.6, 153.3, 160.3, 174.3, 187.0, 208.5, 223.4, 244.9, 283.1]
    tr_tab = [2.321, 1.998, 1.665, 1.334, 1.171, 1.009, 1.0, 1.0, 1.0]
    k, tr, free = ctc.steady_curves(ctc.BASE, sr)
    assert np.max(np.abs(k - k_tab)) < 0.051
    assert np.max(np.abs(tr - tr_tab)) < 5.1e-4
    assert list(free) == [0, 0, 0, 0, 0, 0, 1, 1, 1]
    assert abs(ctc.coupling_point(ctc.BASE) - 0.81) < 0.01


def test_steady_solver_closes_the_balances() -> None:
    wp = np.full(20, 300.0)
    wt = np.linspace(0.0, 0.95, 20) * 300.0
    r = ctc.steady(ctc.BASE, wp, wt)
    head = 850.0 * 0.115**2 * 300.0**2
    assert np.max(np.abs(r["residual"])) < 1e-12 * head
    # angular momentum, steady state: absorbed = delivered + taken by the stator's support
    bal = r["tau_impeller"] - r["tau_turbine"] + r["tau_stator"]
    assert np.max(np.abs(bal)) < 1e-12 * np.max(r["tau_impeller"])
    assert np.all(r["consistent"] == 1.0)
    # energy: the input power minus the output power is the torus loss Q P_L
    p_diss = r["tau_impeller"] * wp - r["tau_turbine"] * wt
    assert np.allclose(p_diss, r["P_loss"], rtol=1e-10, atol=1e-9 * np.max(p_diss))


def test_steady_solver_errors() -> None:
    with pytest.raises(drivefeel.ModelError) as e:
        ctc.steady({**ctc.BASE, "A_flow": -1.0}, [100.0], [0.0])
    assert e.value.key == "A_flow"
    with pytest.raises(drivefeel.ModelError) as e:
        ctc.steady({**ctc.BASE, "bogus": 1.0}, [100.0], [0.0])
    assert e.value.key == "bogus"
    with pytest.raises(ValueError, match="stator"):
        ctc.steady(ctc.BASE, [100.0], [0.0], stator="locked")
    lossless = {**ctc.BASE, "alpha_stator": -48.0, "C_friction": 0.0}
    lossless.update({f"C_shock_{n}": 0.0 for n in ("impeller", "turbine", "stator")})
    with pytest.raises(drivefeel.ModelError, match="no torus flow"):
        ctc.steady(lossless, [100.0], [0.0], stator="held")


def test_read_curves_units_and_errors(tmp_path: Path) -> None:
    c = ctc.read_curves(CURVES)
    assert list(c.sr) == SR_A and list(c.tr) == TR_A and list(c.k) == K_A
    assert c.coupling_point() == pytest.approx(0.9) and c.stall_tr == 2.0
    us = tmp_path / "us.csv"
    us.write_text(
        "K,SR,TR\n"
        + "".join(
            f"{k * math.sqrt(1.3558179483)},{s},{t}\n"
            for s, t, k in zip(SR_A, TR_A, K_A, strict=True)
        )
    )
    assert np.allclose(ctc.read_curves(us, "rpm/sqrt(lbf ft)").k, K_A, rtol=1e-9)
    bad = tmp_path / "bad.csv"
    bad.write_text("SR,TR\n0,2\n")
    with pytest.raises(ValueError, match="missing"):
        ctc.read_curves(bad)
    bad.write_text("SR,TR,K\n0,2,100\n0.5,x,120\n0.8,1,130\n")
    with pytest.raises(ValueError, match=":3: column TR"):
        ctc.read_curves(bad)


@pytest.fixture(scope="module")
def stage1() -> ctc.SteadyFit:
    return ctc.fit_steady(ctc.read_curves(CURVES))


def test_stage1_fits_the_4L60E_curves(stage1: ctc.SteadyFit) -> None:
    # independent evaluation of the fitted set against physics.md table A, SR 0 to 0.9
    sel = [i for i, s in enumerate(SR_A) if s <= 0.9]
    k, tr, _ = ctc.steady_curves(stage1.params, [SR_A[i] for i in sel])
    rms_k = float(np.sqrt(np.mean((k / np.array(K_A)[sel] - 1) ** 2)))
    rms_tr = float(np.sqrt(np.mean((tr / np.array(TR_A)[sel] - 1) ** 2)))
    cp = ctc.coupling_point(stage1.params)
    print(stage1.summary(), stage1.fitted, stage1.nfev)
    assert rms_k < 0.03 and rms_tr < 0.03, (rms_k, rms_tr)
    assert abs(tr[0] - 2.0) < 0.05
    # the data's coupling point: TR reaches 1 at SR 0.9
    assert abs(cp - 0.9) < 0.05
    # the fit reports what it achieved
    assert stage1.rms_k == pytest.approx(rms_k) and stage1.rms_tr == pytest.approx(rms_tr)
    assert stage1.coupling == pytest.approx(cp)
    # the fitted keys differ from the start (the fit moved) and the fixed ones did not
    assert any(stage1.params[n] != ctc.BASE[n] for n in stage1.fitted)
    assert all(stage1.params[n] == ctc.BASE[n] for n in ctc.BASE if n not in stage1.fitted)


def test_shipped_example_is_the_calibrated_set(stage1: ctc.SteadyFit) -> None:
    # the examples' dynamic block is the stage-1 result on the 4L60E curves
    p = example_block()
    for n in stage1.fitted:
        assert p[n] == pytest.approx(stage1.params[n], rel=1e-3, abs=1e-3), n
    # and the steady block beside it holds that set's own steady-state curves
    doc = tomllib.loads(EXAMPLE.read_text())
    el = next(e for e in doc["element"] if e["name"] == "tc_s")
    k, tr, _ = ctc.steady_curves(p, el["SR"])
    assert np.max(np.abs(k - np.array(el["K"]))) < 0.051
    assert np.max(np.abs(tr - np.array(el["TR"]))) < 5.1e-4


def test_calibrate_tc_command(tmp_path: Path) -> None:
    out = run_cli("calibrate-tc", CURVES, "-o", tmp_path / "converter.toml")
    assert out.returncode == 0, out.stderr
    text = (tmp_path / "converter.toml").read_text()
    assert (tmp_path / "fit.png").read_bytes().startswith(b"\x89PNG")
    assert "# K RMS" in text and 'model = "dynamic"' in text
    # the block drops into a model file as it stands
    el = tomllib.loads(text)["element"][0]
    assert el["type"] == "TorqueConverter" and el["model"] == "dynamic"
    k, tr, _ = ctc.steady_curves({k: v for k, v in el.items() if k in ctc.BASE}, [0.0, 0.5])
    assert abs(tr[0] - 2.0) < 0.05 and abs(k[1] / 163.7 - 1) < 0.03
    model = text + (
        '[simulation]\nstop_time = 0.1\n[network]\nconnections = [["case.flange", '
        '"owc.flange_a"], ["owc.flange_b", "tc.stator"], ["tc.impeller", "P.flange_a"]]\n'
        '[[element]]\ntype = "Fixed"\nname = "case"\n[[element]]\ntype = "OneWayClutch"\n'
        'name = "owc"\nfn_max = 1.0\nf_normalized = 0.0\n[[element]]\ntype = "Inertia"\n'
        'name = "P"\nJ = 1.0\nw_start = 50.0\n'
    )
    drivefeel.loads(model).simulate()
    bad = run_cli("calibrate-tc", tmp_path / "missing.csv", "-o", tmp_path / "x.toml")
    assert bad.returncode == 2 and "missing.csv" in bad.stderr


def test_stage1_on_a_stated_torus_fits_only_what_the_geometry_leaves(tmp_path: Path) -> None:
    # a base with `geometry`: its radii, coupling terms, area and length come from the torus,
    # so stage 1 fits the angles and the turbine's shock only; the block keeps the torus
    base_file = REPO / "examples" / "converter" / "Torus258.toml"
    out = run_cli(
        "calibrate-tc", CURVES, "--base", base_file, "-o", tmp_path / "c.toml", "--no-plot"
    )
    assert out.returncode == 0, out.stderr
    el = tomllib.loads((tmp_path / "c.toml").read_text())["element"][0]
    assert el["geometry"] == tomllib.loads(base_file.read_text())["element"][0]["geometry"]
    assert not set(ctc.GEOMETRY_REPLACES) & set(el)
    fitted = (tmp_path / "c.toml").read_text().split("# fitted: ")[1].split("\n")[0]
    assert fitted.split(", ") == [k for k in ctc.STEADY_FIT if k not in ctc.GEOMETRY_REPLACES]
    # the written block's own curves against physics.md table A (the errors it reports)
    params = {k: v for k, v in el.items() if k not in ("type", "name", "model")}
    sel = [i for i, s in enumerate(SR_A) if s <= 0.9]
    k, tr, _ = ctc.steady_curves(params, [SR_A[i] for i in sel])
    rms_k = float(np.sqrt(np.mean((k / np.array(K_A)[sel] - 1) ** 2)))
    rms_tr = float(np.sqrt(np.mean((tr / np.array(TR_A)[sel] - 1) ** 2)))
    print(out.stdout, rms_k, rms_tr)
    assert f"K RMS {100 * rms_k:.2f} %, TR RMS {100 * rms_tr:.2f} %" in out.stdout
    assert rms_k < 0.03 and rms_tr < 0.03, (rms_k, rms_tr)


def test_help_explains_every_option() -> None:
    out = run_cli("calibrate-tc", "--help")
    assert out.returncode == 0, out.stderr
    for word in (
        "CURVES.csv",
        "--output",
        "--plot",
        "--no-plot",
        "--K-unit",
        "--sr-max",
        "--weight-stall",
        "--weight-coupling",
        "--base",
        "--fit",
        "--name",
        "rpm/sqrt(lbf ft)",
        "coupling point",
        "A_flow",
        "exit status",
    ):
        assert word in out.stdout, word
    out = run_cli("calibrate-tc-transient", "--help")
    assert out.returncode == 0, out.stderr
    for word in (
        "TRANSIENT.csv",
        "CONVERTER.toml",
        "tau_impeller",
        "tau_load",
        "--fit",
        "--impeller-side-inertia",
        "--turbine-side-inertia",
        "L_flow",
        "S_i",
    ):
        assert word in out.stdout, word


# stage 2 -----------------------------------------------------------------------------------

#: The known inertial parameters of the synthetic test.
TRUE = {"J_impeller": 0.109, "J_turbine": 0.056, "L_flow": 0.30}
#: Gaussian noise on both speeds (rad/s, about 1 rpm) and the generator's seed.
NOISE = 0.1
SEED = 20261215


def synthetic(params: dict[str, float]) -> ctc.Transient:
    """0.6 s at 1 kHz from SR 0.5 at 150 rad/s: a torque step, then a 12 Hz oscillation of
    the impeller torque (the flow lag shows), against a constant load torque."""
    t = np.linspace(0.0, 0.6, 601)
    s = ctc.steady(params, [150.0], [75.0])
    tp0, tl0 = float(s["tau_impeller"][0]), float(s["tau_turbine"][0])
    tau_p = tp0 * (1 + 0.5 * (t >= 0.05) + 0.3 * np.sin(2 * np.pi * 12 * t) * (t >= 0.25))
    tau_l = np.full_like(t, -tl0)
    return ctc.synthetic_transient(params, t, tau_p, tau_l, 150.0, 75.0, noise=NOISE, seed=SEED)


def test_stage2_recovers_the_inertial_terms(stage1: ctc.SteadyFit, tmp_path: Path) -> None:
    truth = {**stage1.params, **TRUE}
    data = synthetic(truth)
    start = {**truth, "J_impeller": 0.15, "J_turbine": 0.04, "L_flow": 0.5}
    t0 = time.perf_counter()
    fit = ctc.fit_transient(data, start)
    wall = time.perf_counter() - t0
    print(fit.summary(), f"{wall:.1f} s")
    for k, v in TRUE.items():
        assert abs(fit.params[k] / v - 1) < 0.05, (k, fit.params[k], v)
    # the residual is the noise
    assert fit.rms_w_impeller < 1.5 * NOISE and fit.rms_w_turbine < 1.5 * NOISE
    # the command reads the CSV and the stage-1 block and writes the fitted block
    csv_path = tmp_path / "transient.csv"
    ctc.write_transient(data, csv_path)
    block = tmp_path / "stage1.toml"
    block.write_text(ctc.converter_block({**stage1.params, **{k: start[k] for k in TRUE}}))
    out = run_cli("calibrate-tc-transient", csv_path, block, "-o", tmp_path / "s2.toml")
    assert out.returncode == 0, out.stderr
    el = tomllib.loads((tmp_path / "s2.toml").read_text())["element"][0]
    for k, v in TRUE.items():
        assert abs(el[k] / v - 1) < 0.05, (k, el[k])
    assert (tmp_path / "transient_fit.png").exists()
