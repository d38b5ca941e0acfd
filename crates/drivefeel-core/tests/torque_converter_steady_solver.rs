//! The dynamic converter's steady-state solver (`Params::steady`, docs/torque-converter.md
//! "Calibration"): at the solution the torus equation's residual vanishes and the hydrodynamic
//! torques balance (angular momentum in a steady state); the stall point matches its closed
//! form; the torques are homogeneous of degree 2 in the speeds; a settled simulation of the
//! element gives the same state; the one-way clutch logic picks the consistent stator state;
//! bad parameters and a missing root give errors, not panics.

use drivefeel_core::elements::torque_converter_dynamic::{Params, Stator};
use drivefeel_core::Model;

const RHO: f64 = 850.0;
const RPM: f64 = std::f64::consts::PI / 30.0;

/// The illustrative parameter set of docs/torque-converter.md (before calibration).
const BLOCK: &str = r#"
R_impeller = 0.115
R_turbine = 0.070
R_stator = 0.065
alpha_impeller = 0.0
alpha_turbine = -50.0
alpha_stator = 48.0
alpha_in_stator = -40.0
S_impeller = 0.0
S_turbine = -0.0054
S_stator = 0.00035
A_flow = 0.0084
L_flow = 0.30
C_friction = 0.5
rho = 850.0
J_impeller = 0.109
J_turbine = 0.056
J_stator = 0.01
"#;

fn params(text: &str) -> Params {
    Params::from_toml(text, "p.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn residual_vanishes_and_torques_balance() {
    let p = params(BLOCK);
    let wp = 200.0;
    // the pump head's scale rho R_p^2 w_p^2 (Pa)
    let head = RHO * 0.115_f64.powi(2) * wp * wp;
    let mut worst = (0.0_f64, 0.0_f64);
    for i in 0..=19 {
        let sr = 0.05 * i as f64;
        for mode in [Stator::Held, Stator::Free, Stator::Auto] {
            let s = p
                .steady(wp, sr * wp, mode)
                .unwrap_or_else(|e| panic!("{e}"));
            let res = s.residual.abs() / head;
            let bal = s.tau.iter().sum::<f64>().abs() / s.tau[0].abs();
            worst = (worst.0.max(res), worst.1.max(bal));
            assert!(res < 1e-12, "SR {sr} {mode:?}: residual {res:e}");
            assert!(bal < 1e-12, "SR {sr} {mode:?}: torque sum {bal:e}");
            assert!(s.q > 0.0 && s.tau[0] > 0.0, "SR {sr}: {s:?}");
            assert!(s.p_loss >= 0.0);
            match mode {
                Stator::Held => assert_eq!(s.w_stator, 0.0),
                Stator::Free => assert!(s.tau[2].abs() < 1e-12 * s.tau[0]),
                Stator::Auto => assert!(s.consistent, "SR {sr}: {s:?}"),
            }
        }
    }
    println!(
        "worst torus residual {:e}, torque sum {:e}",
        worst.0, worst.1
    );
}

#[test]
fn stall_matches_the_closed_form_and_torques_scale_with_speed_squared() {
    // with w_t = w_s = 0 and x = v / w_p the torus balance is a quadratic in x
    let t = |a: f64| a.to_radians().tan();
    let (tp, tt, ts, tis) = (t(0.0), t(-50.0), t(48.0), t(-40.0));
    let (rp, rt, rs) = (0.115, 0.070, 0.065);
    let (d1, d2, d3) = (ts, tp, tt - tis);
    let a = -0.5 * (d1 * d1 + d2 * d2 + d3 * d3 + 0.5);
    let b = (rp * tp - rs * ts) + d1 * rs - rp * d2;
    let c = rp * rp - 0.5 * (rs * rs + rp * rp);
    let x = (-b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    let g = rp * rp + x * (rp * tp - rs * ts);
    let cap = RHO * 0.0084 * x * g;
    let tr = (rp * rp + x * (rp * tp - rt * tt)) / g;
    let p = params(BLOCK);
    let wp = 200.0;
    let s = p.steady(wp, 0.0, Stator::Auto).unwrap();
    assert!(!s.stator_free);
    assert!(
        (s.q - x * wp * 0.0084).abs() < 1e-13 * s.q,
        "{} vs {}",
        s.q,
        x * wp * 0.0084
    );
    assert!((s.tau[0] - cap * wp * wp).abs() < 1e-12 * s.tau[0]);
    assert!((-s.tau[1] / s.tau[0] - tr).abs() < 1e-12 * tr);
    let k = wp / s.tau[0].sqrt() / RPM;
    println!("stall K {k} rpm/sqrt(Nm), TR {}", -s.tau[1] / s.tau[0]);
    assert!((k - 149.59).abs() < 0.01);
    // homogeneity: both speeds x3 -> flow x3, torques x9 (also past the coupling point)
    for sr in [0.0, 0.5, 0.9] {
        let a = p.steady(wp, sr * wp, Stator::Auto).unwrap();
        let b = p.steady(3.0 * wp, 3.0 * sr * wp, Stator::Auto).unwrap();
        assert!((b.q - 3.0 * a.q).abs() < 1e-13 * b.q);
        for k in 0..3 {
            assert!(
                (b.tau[k] - 9.0 * a.tau[k]).abs() < 1e-12 * b.tau[0],
                "SR {sr} {k}"
            );
        }
        // (reversing both speeds does not reverse the flow: the centrifugal head
        // rho sum w_i b_i is even in the speeds, the loss odd in Q)
    }
}

#[test]
fn coupling_point_switches_the_stator_and_matches_a_settled_simulation() {
    let p = params(BLOCK);
    let wp = 200.0;
    // below the coupling point the held stator takes a positive torque; above, the clutch
    // would have to pull it: the stator freewheels forward
    let low = p.steady(wp, 0.7 * wp, Stator::Auto).unwrap();
    let high = p.steady(wp, 0.9 * wp, Stator::Auto).unwrap();
    assert!(!low.stator_free && low.tau[2] > 0.0);
    assert!(high.stator_free && high.w_stator > 0.0 && high.consistent);
    let held = p.steady(wp, 0.9 * wp, Stator::Held).unwrap();
    assert!(held.tau[2] < 0.0 && !held.consistent);
    // the element itself, settled at fixed speeds (huge inertias), stator on a freewheel
    let mid = p.steady(wp, 0.5 * wp, Stator::Auto).unwrap();
    for (sr, st) in [(0.5, mid), (0.9, high)] {
        let src = format!(
            r#"
[simulation]
stop_time = 3.0
output_interval = 0.01
rtol = 1e-10
atol = 1e-10
outputs = ["tc.tau_impeller", "tc.tau_turbine", "tc.tau_stator", "tc.w_stator", "tc.Q"]
[network]
connections = [["P.flange_b", "tc.impeller"], ["tc.turbine", "T.flange_a"],
  ["case.flange", "owc.flange_a"], ["owc.flange_b", "tc.stator"]]
[[element]]
type = "Inertia"
name = "P"
J = 1e12
w_start = {wp}
[[element]]
type = "Inertia"
name = "T"
J = 1e12
w_start = {wt}
[[element]]
type = "Fixed"
name = "case"
[[element]]
type = "OneWayClutch"
name = "owc"
fn_max = 1.0
f_normalized = 0.0
[[element]]
type = "TorqueConverter"
name = "tc"
model = "dynamic"
Q_start = {q}
{BLOCK}
"#,
            wt = sr * wp,
            q = st.q,
        );
        let r = Model::from_str(&src, "settle.toml")
            .unwrap_or_else(|e| panic!("{e}"))
            .simulate()
            .unwrap_or_else(|e| panic!("{e}"));
        let last = |n: &str| *r.column(n).unwrap().last().unwrap();
        let dq = (last("tc.Q") - st.q).abs() / st.q;
        let dp = (last("tc.tau_impeller") - st.tau[0]).abs() / st.tau[0];
        let dt = (last("tc.tau_turbine") + st.tau[1]).abs() / st.tau[0];
        let ds = (last("tc.w_stator") - st.w_stator).abs();
        println!("SR {sr}: Q {dq:e}, tau_p {dp:e}, tau_t {dt:e}, w_s {ds:e} rad/s");
        assert!(dq < 1e-6 && dp < 1e-6 && dt < 1e-6, "SR {sr}");
        // the freewheel's residual hold (5e-5 N m) shifts the free stator speed slightly
        assert!(
            ds < 1e-3,
            "SR {sr}: w_s {} vs {}",
            last("tc.w_stator"),
            st.w_stator
        );
    }
}

#[test]
fn errors_name_the_key_and_a_missing_root_is_reported() {
    let e = Params::from_toml(&BLOCK.replace("A_flow = 0.0084", "A_flow = -1.0"), "p.toml")
        .expect_err("must fail");
    assert_eq!(e.key.as_deref(), Some("A_flow"), "{e}");
    assert_eq!(e.file.as_deref(), Some("p.toml"));
    let e = Params::from_toml(&format!("{BLOCK}\nbogus = 1\n"), "p.toml").expect_err("must fail");
    assert_eq!(e.key.as_deref(), Some("bogus"), "{e}");
    let e = Params::from_toml(&format!("model = \"steady\"\n{BLOCK}"), "p.toml")
        .expect_err("must fail");
    assert_eq!(e.key.as_deref(), Some("model"), "{e}");
    // an [[element]] block is accepted as it stands in a model file
    let el = format!(
        "[[element]]\ntype = \"TorqueConverter\"\nname = \"tc\"\nmodel = \"dynamic\"\n{BLOCK}"
    );
    params(&el);
    // without losses and with a stator turning the flow backward the head grows with the flow
    // at stall: no steady flow exists
    let lossless = BLOCK
        .replace("alpha_stator = 48.0", "alpha_stator = -48.0")
        .replace("C_friction = 0.5", "C_friction = 0.0")
        + "C_shock_impeller = 0.0\nC_shock_turbine = 0.0\nC_shock_stator = 0.0\n";
    let e = params(&lossless)
        .steady(200.0, 0.0, Stator::Held)
        .expect_err("must fail");
    assert!(e.to_string().contains("no torus flow"), "{e}");
    let e = params(BLOCK)
        .steady(f64::NAN, 0.0, Stator::Held)
        .expect_err("must fail");
    assert!(e.to_string().contains("finite"), "{e}");
    // at rest: no flow, no torque
    let s = params(BLOCK).steady(0.0, 0.0, Stator::Auto).unwrap();
    assert_eq!((s.q, s.tau), (0.0, [0.0; 3]));
}

/// The fluid density from the oil model (oil.rs) instead of `rho`: every hydrodynamic torque
/// and the flow's head scale with the density at the given temperature, Q does not.
#[test]
fn density_from_the_oil_model() {
    let with_oil = BLOCK.replace("rho = 850.0", "oil = \"DexronVI\"\ntemperature = 80.0");
    let rho_80 = drivefeel_core::elements::oil::Oil::preset("DexronVI")
        .unwrap()
        .density(80.0);
    let (a, b) = (params(BLOCK), params(&with_oil));
    for sr in [0.0, 0.4, 0.8] {
        let wp = 2000.0 * RPM;
        let sa = a.steady(wp, sr * wp, Stator::Auto).unwrap();
        let sb = b.steady(wp, sr * wp, Stator::Auto).unwrap();
        assert!((sb.q / sa.q - 1.0).abs() < 1e-9, "{} {}", sa.q, sb.q);
        for k in 0..3 {
            let want = sa.tau[k] * rho_80 / RHO;
            assert!(
                (sb.tau[k] - want).abs() <= 1e-9 * sa.tau[0].abs(),
                "{k}: {} vs {want}",
                sb.tau[k]
            );
        }
    }
    assert!((rho_80 - 829.0 / (1.0 + 7e-4 * 65.0)).abs() < 1e-9);
    // bad: both rho and an oil; a temperature signal; no temperature
    let both = with_oil.clone() + "rho = 850.0\n";
    let e = Params::from_toml(&both, "p.toml").unwrap_err();
    assert_eq!(e.key.as_deref(), Some("rho"), "{e}");
    let sig = with_oil.replace("temperature = 80.0", "temperature = \"oil_t\"");
    let e = Params::from_toml(&sig, "p.toml").unwrap_err();
    assert_eq!(e.key.as_deref(), Some("temperature"), "{e}");
    assert!(e.message.contains("mass matrix"), "{e}");
    let none = with_oil.replace("temperature = 80.0", "");
    let e = Params::from_toml(&none, "p.toml").unwrap_err();
    assert_eq!(e.key.as_deref(), Some("temperature"), "{e}");
}
