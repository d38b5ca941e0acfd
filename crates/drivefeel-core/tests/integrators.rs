//! The project's BDF (`bdf.rs`, the default) against diffsol's BDF (`method = "diffsol_bdf"`,
//! the reference it replaced) on stiff models of every family: the same events at the same
//! times and the same outputs, within what two integrators at the file's tolerances may differ
//! by. Also the 40-DOF chain's Newton matrix takes the banded path of `linalg.rs`.

use drivefeel_core::model::Method;
use drivefeel_core::{Model, SimOptions, SimResult};
use std::path::PathBuf;

fn model(rel: &str) -> Model {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(rel);
    Model::from_file(&p).expect("example compiles")
}

fn run(m: &mut Model, method: Method, stop: Option<f64>) -> SimResult {
    m.settings_mut().method = method;
    let o = SimOptions {
        stop_time: stop,
        ..Default::default()
    };
    m.simulate_with(&o).expect("runs")
}

/// Same event log (kind, description, time within `dt_ev`) and every output column within
/// `rel` of its range (plus `abs`), row by row.
fn agree(rel_path: &str, stop: Option<f64>, dt_ev: f64, rel: f64) {
    let mut m = model(rel_path);
    let a = run(&mut m, Method::Bdf, stop);
    let b = run(&mut m, Method::DiffsolBdf, stop);
    assert_eq!(a.events.len(), b.events.len(), "{rel_path}: event counts");
    for (ea, eb) in a.events.iter().zip(&b.events) {
        assert_eq!(
            (&ea.kind, &ea.description),
            (&eb.kind, &eb.description),
            "{rel_path}"
        );
        assert!(
            (ea.time - eb.time).abs() <= dt_ev,
            "{rel_path}: event {} at {} vs {}",
            ea.description,
            ea.time,
            eb.time
        );
    }
    assert_eq!(a.columns[0].len(), b.columns[0].len(), "{rel_path}: rows");
    for (k, name) in a.names.iter().enumerate().skip(1) {
        let (ca, cb) = (&a.columns[k], &b.columns[k]);
        let lo = cb.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = cb.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let tol = rel * (hi - lo).max(hi.abs()).max(1e-12);
        // rows at events sit at slightly different times: compare the grid rows only
        let worst = ca
            .iter()
            .zip(cb)
            .zip(a.columns[0].iter().zip(&b.columns[0]))
            .filter(|(_, (ta, tb))| ta == tb)
            .map(|((x, y), _)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= tol,
            "{rel_path}: {name} differs by {worst:e} (allowed {tol:e})"
        );
    }
}

#[test]
fn msl_backlash_and_elastic_bearing_agree() {
    // event times within 1e-5 s: ten times inside what the MSL comparison allows (1e-4 s)
    agree("msl/Backlash.toml", None, 1e-5, 1e-4);
    agree("msl/ElasticBearing.toml", None, 1e-5, 1e-4);
    agree("msl/First.toml", None, 1e-5, 1e-4);
}

#[test]
fn chain40_agrees() {
    agree("bench/Chain40.toml", Some(5.0), 1e-6, 1e-4);
}

#[test]
fn vehicle_launch_agrees() {
    agree("vehicles/Launch.toml", Some(6.0), 1e-5, 1e-3);
}

#[test]
fn dynamic_converter_and_wet_clutch_agree() {
    agree("converter/Launch10sDynamic.toml", Some(5.0), 1e-5, 1e-3);
    agree("wetclutch/ColdVsWarm_warm.toml", None, 1e-5, 1e-3);
}

#[test]
fn chain40_newton_matrix_is_banded() {
    let m = model("bench/Chain40.toml");
    let (sys, _y, _t) = m.operating_point(Some(2.0)).unwrap();
    let n = sys.n_y;
    let mut pat = vec![false; n * n];
    sys.jacobian_pattern(&mut pat);
    let mut lu = drivefeel_core::linalg::Lu::new(n);
    lu.analyse(&pat);
    let (kl, ku) = lu.bandwidths();
    assert!(lu.is_banded() && kl <= 3 && ku <= 3, "{kl} {ku}");
    // a spring reaches two velocities and its twist: a handful of groups for 79 columns
    let g = sys.jacobian_groups();
    eprintln!("chain40: {n} states, {g} column groups, bandwidths ({kl}, {ku})");
    assert!(g <= 8, "{g} groups");
}
