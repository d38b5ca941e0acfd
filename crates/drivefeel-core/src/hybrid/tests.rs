//! Unit tests of the hybrid layer's own logic: the small dense solves, the redundant-row split
//! and the event iteration's decision, each against a closed form.

use super::constraints::chol_of;
use super::dynamics::solve_in_place;
use super::System;
use crate::elements::switching::Mode;
use nalgebra::DMatrix;

/// `J1 = 2` driven by `tau` (N m) and joined to `J2 = 3` by the clutches given (TOML).
fn two_inertias(tau: f64, clutches: &str, connections: &str) -> System {
    let src = format!(
        r#"
[simulation]
stop_time = 1.0

[[element]]
name = "torque"
type = "ConstantTorque"
tau_constant = {tau}

[[element]]
name = "J1"
type = "Inertia"
J = 2.0

[[element]]
name = "J2"
type = "Inertia"
J = 3.0
{clutches}
[network]
connections = [["torque.flange", "J1.flange_a"], {connections}]
"#
    );
    let c = crate::model::compile(&src, "two_inertias.toml").expect("compiles");
    let sys = c.system.lock().expect("not poisoned").clone();
    sys
}

fn clutch(name: &str, fn_max: f64) -> String {
    format!(
        "\n[[element]]\nname = \"{name}\"\ntype = \"Clutch\"\nmu_pos = [[0.0, 0.5]]\nfn_max = {fn_max}\nf_normalized = 1.0\n"
    )
}

/// At rest the initial event decides: stuck clutches carry the multipliers.
fn settle(sys: &mut System) -> Vec<f64> {
    let mut y = sys.initial_state(0.0, &vec![0.0; sys.n_u]);
    sys.handle_event(0.0, &mut y, true, None).expect("settles");
    y
}

#[test]
fn gaussian_elimination_pivots_and_solves() {
    // the first pivot is 0: without a row swap the elimination divides by zero
    let mut k = vec![0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0];
    let x = [1.0, -2.0, 0.5];
    let mut r: Vec<f64> = (0..3)
        .map(|i| (0..3).map(|j| k[i * 3 + j] * x[j]).sum())
        .collect();
    solve_in_place(&mut k, &mut r, 3);
    for i in 0..3 {
        assert!((r[i] - x[i]).abs() < 1e-14, "{r:?}");
    }
}

#[test]
fn dependent_rows_have_no_cholesky_factor() {
    // rows g1 = (1, -1), g2 = 2 g1: S = G G' is singular
    let g = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, 2.0, -2.0]);
    let s = &g * g.transpose();
    assert!(chol_of(&s, &[0]).is_some());
    assert!(chol_of(&s, &[0, 1]).is_none());
}

#[test]
fn a_clutch_holds_below_its_capacity_and_carries_the_closed_form_torque() {
    // stuck: both inertias accelerate at tau / (J1 + J2); the clutch carries J2 a
    let tau = 10.0;
    let cl = clutch("c", 100.0); // capacity mu fn = 50 N m
    let mut sys = two_inertias(
        tau,
        &cl,
        r#"["J1.flange_b", "c.flange_a"], ["c.flange_b", "J2.flange_a"]"#,
    );
    let y = settle(&mut sys);
    assert_eq!(sys.frictions[0].mode, Mode::Stuck);
    let (lam, dy) = sys.multipliers(0.0, &y);
    let a = tau / 5.0;
    assert!(
        (dy[0] - a).abs() < 1e-12 && (dy[1] - a).abs() < 1e-12,
        "{dy:?}"
    );
    assert!((lam[0][0].abs() - 3.0 * a).abs() < 1e-12, "{lam:?}");
}

#[test]
fn a_clutch_breaks_away_above_its_capacity_in_the_direction_of_its_slip() {
    // capacity 0.5 * 10 = 5 N m < the 6 N m it would carry: it slides, J2 lags J1, so
    // w_rel = w_b - w_a decreases: backward, and J2 accelerates at cap / J2
    let tau = 10.0;
    let cl = clutch("c", 10.0);
    let mut sys = two_inertias(
        tau,
        &cl,
        r#"["J1.flange_b", "c.flange_a"], ["c.flange_b", "J2.flange_a"]"#,
    );
    let y = settle(&mut sys);
    assert_eq!(sys.frictions[0].mode, Mode::Backward);
    let (_, dy) = sys.multipliers(0.0, &y);
    let accel = |name: &str| {
        let k = sys
            .dof_names
            .iter()
            .position(|n| n.contains(name))
            .expect("named DOF");
        dy[k]
    };
    assert!((accel("J2") - 5.0 / 3.0).abs() < 1e-12, "{dy:?}");
    assert!((accel("J1") - 5.0 / 2.0).abs() < 1e-12, "{dy:?}");
}

#[test]
fn two_clutches_locking_one_motion_share_the_torque_within_both_capacities() {
    // both stuck: one row is redundant. The split maximizes the smaller hold margin
    // min(cap_k - |lam_k|) with lam_1 + lam_2 = 6 N m: the weak clutch (5 N m) keeps its whole
    // margin at lam_1 = 0 and the strong one (50 N m) carries all 6 N m.
    let cls = clutch("c1", 10.0) + &clutch("c2", 100.0);
    let conns = r#"["J1.flange_b", "c1.flange_a", "c2.flange_a"], ["c1.flange_b", "c2.flange_b", "J2.flange_a"]"#;
    let mut sys = two_inertias(10.0, &cls, conns);
    let y = settle(&mut sys);
    assert!(sys.redundant.is_some());
    assert_eq!(sys.frictions[0].mode, Mode::Stuck);
    assert_eq!(sys.frictions[1].mode, Mode::Stuck);
    let (lam, _) = sys.multipliers(0.0, &y);
    let (l1, l2) = (lam[0][0], lam[1][0]);
    assert!(l1.abs() < 1e-12, "{l1} {l2}");
    assert!((l2.abs() - 6.0).abs() < 1e-12, "{l1} {l2}");
}

#[test]
fn three_clutches_locking_one_motion_are_an_error_that_names_them() {
    // two of the three rows are implied by the third: the split is undetermined
    let cls = clutch("c1", 100.0) + &clutch("c2", 100.0) + &clutch("c3", 100.0);
    let conns = r#"["J1.flange_b", "c1.flange_a", "c2.flange_a", "c3.flange_a"], ["c1.flange_b", "c2.flange_b", "c3.flange_b", "J2.flange_a"]"#;
    let mut sys = two_inertias(10.0, &cls, conns);
    let mut y = sys.initial_state(0.0, &vec![0.0; sys.n_u]);
    let Err(e) = sys.handle_event(0.0, &mut y, true, None) else {
        panic!("three stuck clutches on one motion must be refused");
    };
    assert!(
        e.message
            .contains("stuck elements c1, c2, c3 lock the same motion"),
        "{e}"
    );
    // the error names the first row that the ones before it imply
    assert_eq!(e.element.as_deref(), Some("c2"), "{e}");
}
