//! Shaft joint kinematics (docs/shafts.md, "Joint kinematics"): a cardan joint at bend angle 0
//! is constant velocity (the same run as a CV joint, bit for bit), and the keys whose law is not
//! modelled yet (a cardan joint at a bend angle, a plunging shaft) are clear errors naming the
//! file, line, element and key, as are a bend angle of 90 degrees or more and a negative length.

use drivefeel_core::Model;

mod common;
use common::{check_error, col, line_of, load_or_run_error, run};

/// An inertia driven by a torque through a shaft with a compliant tube and a rigid joint_b of
/// the kind `KIND` (the tests replace the marker lines).
const SHAFT: &str = r#"
[simulation]
stop_time = 0.2
output_interval = 0.002

[network]
connections = [["src.flange", "J1.flange_a"], ["J1.flange_b", "s.flange_a"], ["s.flange_b", "J2.flange_a"]]

[[signal]]
type = "Sine"
name = "drive"
amplitude = 50.0
frequency = 10.0

[[element]]
type = "Torque"
name = "src"
tau = "drive"

[[element]]
type = "Inertia"
name = "J1"
J = 0.05
w_start = 100.0

[[element]]
type = "Inertia"
name = "J2"
J = 0.2

[[element]]
type = "Shaft"
name = "s"
# LENGTH

[element.tube]
model = "linear"
d = 1.0
outer_diameter = 0.075
wall = 0.002
length = 1.5
material = "steel"

[element.joint_b]
model = "rigid"
kind = "cardan"
# ANGLE
"#;

#[test]
fn cardan_at_zero_bend_is_constant_velocity_as_cv() {
    let cardan = run(&SHAFT.replace("# ANGLE", "bend_angle = 0.0"));
    let cv = run(&SHAFT.replace("kind = \"cardan\"", "kind = \"CV\""));
    let (a, b) = (col(&cardan, "J2.w"), col(&cv, "J2.w"));
    assert!(a.len() > 50);
    // the run moves: the load's speed changes by more than 1 rad/s
    let span =
        a.iter().cloned().fold(f64::MIN, f64::max) - a.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 1.0, "span {span}");
    assert_eq!(
        a, b,
        "a cardan joint at bend angle 0 must be the CV joint's run"
    );
}

#[test]
fn cardan_at_a_bend_angle_is_not_modelled() {
    let src = SHAFT.replace("# ANGLE", "bend_angle = 0.349");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "bend_angle = 0.349"),
        Some("s"),
        Some("joint_b.bend_angle"),
        "a cardan joint at a bend angle (0.349 rad) is not modelled yet",
    );
}

#[test]
fn bend_angle_of_90_degrees_or_more_or_negative() {
    for v in ["1.5707963267948966", "2.0", "-0.1"] {
        let line = format!("bend_angle = {v}");
        let src = SHAFT.replace("# ANGLE", &line);
        let e = load_or_run_error(&src);
        check_error(
            &e,
            line_of(&src, &line),
            Some("s"),
            Some("joint_b.bend_angle"),
            "must be >= 0 and < pi/2 rad (90 degrees)",
        );
    }
}

#[test]
fn bend_angle_on_a_cv_joint_does_nothing_so_is_an_error() {
    let src = SHAFT
        .replace("kind = \"cardan\"", "kind = \"CV\"")
        .replace("# ANGLE", "bend_angle = 0.1");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "bend_angle = 0.1"),
        Some("s"),
        Some("joint_b.bend_angle"),
        "a CV joint is constant velocity at any bend angle",
    );
}

#[test]
fn plunging_shaft_is_not_modelled_and_fixed_is_accepted() {
    let src = SHAFT.replace("# LENGTH", "length_mode = \"plunging\"");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "length_mode = \"plunging\""),
        Some("s"),
        Some("length_mode"),
        "a plunging shaft is not modelled yet",
    );
    let fixed = SHAFT.replace("# LENGTH", "length_mode = \"fixed\"");
    Model::from_str(&fixed, "fixed.toml").expect("a fixed-length shaft is accepted");
}

#[test]
fn negative_tube_length() {
    let src = SHAFT.replace("length = 1.5", "length = -1.5");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "length = -1.5"),
        Some("s"),
        Some("tube.length"),
        "must be > 0, found -1.5",
    );
}
