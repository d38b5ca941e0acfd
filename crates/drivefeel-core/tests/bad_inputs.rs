//! Every bad input gives an error that names the file, the line, the element and the key,
//! and nothing panics.

use drivefeel_core::{ErrorKind, Model};

mod common;
use common::{check_error, line_of, load_or_run_error};

const BASE: &str = r#"
[simulation]
stop_time = 1.0
output_interval = 0.01

[network]
connections = [
  ["torque.flange", "J1.flange_a"],
  ["J1.flange_b", "clutch.flange_a"],
  ["clutch.flange_b", "J2.flange_a"],
]

[[signal]]
type = "Sine"
name = "drive"
amplitude = 10.0
frequency = 5.0

[[element]]
type = "Torque"
name = "torque"
tau = "drive"

[[element]]
type = "Inertia"
name = "J1"
J = 1.0
w_start = 10.0

[[element]]
type = "Clutch"
name = "clutch"
fn_max = 20.0
f_normalized = 1.0

[[element]]
type = "Inertia"
name = "J2"
J = 1.0
"#;

#[test]
fn the_base_model_is_valid() {
    let m = Model::from_str(BASE, "ok.toml").expect("valid");
    let r = m.simulate().expect("runs");
    assert!(r.columns[0].len() > 100);
}

#[test]
fn unknown_element_type() {
    let src = BASE.replace("type = \"Clutch\"", "type = \"Klutch\"");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "\"Klutch\""),
        Some("clutch"),
        Some("type"),
        "unknown element type 'Klutch'",
    );
}

#[test]
fn missing_required_parameter() {
    let src = BASE.replace("fn_max = 20.0\n", "");
    let e = load_or_run_error(&src);
    // reported at the element's header line
    let line = line_of(&src, "type = \"Clutch\"") - 1;
    check_error(
        &e,
        line,
        Some("clutch"),
        Some("fn_max"),
        "missing required parameter 'fn_max'",
    );
}

#[test]
fn zero_and_negative_inertia() {
    for bad in ["J = 0.0", "J = -2.0"] {
        let src = BASE.replacen("J = 1.0", bad, 1);
        let e = load_or_run_error(&src);
        check_error(&e, line_of(&src, bad), Some("J1"), Some("J"), "must be > 0");
    }
}

#[test]
fn connection_to_undefined_element_or_flange() {
    let src = BASE.replace(
        "[\"clutch.flange_b\", \"J2.flange_a\"]",
        "[\"clutch.flange_b\", \"J3.flange_a\"]",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "J3.flange_a"),
        Some("J3"),
        Some("connections"),
        "undefined element 'J3'",
    );
    let src = BASE.replace(
        "[\"clutch.flange_b\", \"J2.flange_a\"]",
        "[\"clutch.flange_c\", \"J2.flange_a\"]",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "clutch.flange_c"),
        Some("clutch"),
        Some("connections"),
        "has no flange 'flange_c'",
    );
}

#[test]
fn table_abscissa_not_increasing() {
    let src = BASE.replace(
        "fn_max = 20.0",
        "fn_max = 20.0\nmu_pos = [[0.0, 0.5], [1.0, 0.4], [0.5, 0.3]]",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "mu_pos"),
        Some("clutch"),
        Some("mu_pos"),
        "not strictly increasing",
    );
}

#[test]
fn network_part_without_inertia() {
    // a spring hanging from J2 with its other flange free: that flange has no inertia
    let src = BASE.to_string()
        + "\n[[element]]\ntype = \"Spring\"\nname = \"loose\"\nc = 100.0\n"
        + "\n[[element]]\ntype = \"Damper\"\nname = \"loose2\"\nd = 1.0\n";
    let src = src.replace(
        "[\"clutch.flange_b\", \"J2.flange_a\"],",
        "[\"clutch.flange_b\", \"J2.flange_a\"],\n  [\"J2.flange_b\", \"loose.flange_a\"],\n  [\"loose.flange_b\", \"loose2.flange_a\"],",
    );
    let e = load_or_run_error(&src);
    assert_eq!(e.kind, ErrorKind::Model);
    let msg = e.to_string();
    assert!(msg.contains("no inertia"), "{msg}");
    assert!(msg.contains("loose.flange_b"), "{msg}");
    assert_eq!(e.file.as_deref(), Some("bad.toml"));
    assert!(e.element.is_some(), "{msg}");
}

#[test]
fn algebraic_signal_loop() {
    let src = BASE.to_string()
        + "\n[[signal]]\ntype = \"Add\"\nname = \"a\"\ninputs = [\"drive\", \"b\"]\n"
        + "\n[[signal]]\ntype = \"Gain\"\nname = \"b\"\ninput = \"a\"\nk = 0.5\n";
    let e = load_or_run_error(&src);
    let msg = e.to_string();
    assert!(msg.contains("algebraic loop through signals"), "{msg}");
    assert!(
        msg.contains("a -> b -> a") || msg.contains("b -> a -> b"),
        "{msg}"
    );
    let el = e.element.clone().unwrap();
    let header = if el == "a" {
        "name = \"a\""
    } else {
        "name = \"b\""
    };
    // reported at the [[signal]] header, two lines above the name
    assert_eq!(e.line, Some(line_of(&src, header) - 2), "{msg}");
}

#[test]
fn malformed_toml() {
    let src = BASE.replace("J = 1.0\nw_start", "J = = 1.0\nw_start");
    let e = load_or_run_error(&src);
    assert_eq!(e.kind, ErrorKind::Parse);
    assert_eq!(e.file.as_deref(), Some("bad.toml"));
    assert_eq!(e.line, Some(line_of(&src, "J = = 1.0")), "{e}");
    assert!(e.to_string().contains("malformed TOML"), "{e}");
}

#[test]
fn misspelt_key_is_not_ignored() {
    let src = BASE.replace("fn_max = 20.0", "fn_max = 20.0\npaek = 1.1");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "paek"),
        Some("clutch"),
        Some("paek"),
        "unknown key 'paek'",
    );
}

#[test]
fn undefined_signal_reference() {
    let src = BASE.replace("tau = \"drive\"", "tau = \"drvie\"");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "\"drvie\""),
        Some("torque"),
        Some("tau"),
        "undefined signal 'drvie'",
    );
}

#[test]
fn unknown_output() {
    let src = BASE.replace(
        "output_interval = 0.01",
        "output_interval = 0.01\noutputs = [\"J1.w\", \"J1.omega\"]",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "outputs"),
        None,
        Some("outputs"),
        "has no output 'omega'",
    );
}

#[test]
fn inconsistent_initial_speeds_through_a_gear() {
    let src = r#"
[simulation]
stop_time = 0.1
[network]
connections = [["J1.flange_b", "gear.flange_a"], ["gear.flange_b", "J2.flange_a"]]
[[element]]
type = "Inertia"
name = "J1"
J = 1.0
w_start = 10.0
[[element]]
type = "IdealGear"
name = "gear"
ratio = 2.0
[[element]]
type = "Inertia"
name = "J2"
J = 1.0
w_start = 3.0
"#;
    let e = load_or_run_error(src);
    assert!(e.to_string().contains("inconsistent initial speeds"), "{e}");
    assert!(e.element.is_some());
}

#[test]
fn garbage_never_panics() {
    // every prefix of a valid file either compiles or errors; none panics
    for cut in (0..BASE.len()).step_by(7) {
        let src = &BASE[..cut];
        let r = std::panic::catch_unwind(|| {
            if let Ok(m) = Model::from_str(src, "cut.toml") {
                let _ = m.simulate();
            }
        });
        assert!(r.is_ok(), "panic on prefix of length {cut}");
    }
}

#[test]
fn friction_with_both_sides_on_one_body() {
    let src = BASE.replace(
        "[\"clutch.flange_b\", \"J2.flange_a\"],",
        "[\"clutch.flange_b\", \"J1.flange_a\"],",
    );
    let e = load_or_run_error(&src);
    let msg = e.to_string();
    assert!(msg.contains("can never slip"), "{msg}");
    assert_eq!(e.element.as_deref(), Some("clutch"), "{msg}");
    assert_eq!(
        e.line,
        Some(line_of(&src, "type = \"Clutch\"") - 1),
        "{msg}"
    );
}

// ---- gear sets (docs/gearsets.md) ----

const GEARSETS: &str = r#"
[simulation]
stop_time = 0.1
[network]
connections = [
  ["drive.flange", "J1.flange_a"],
  ["J1.flange_b", "pg.sun", "rv.sun1"],
  ["pg.carrier", "J2.flange_a"],
  ["pg.ring", "rv.ring", "diff.carrier"],
  ["diff.side_a", "wheel_a.flange_a"],
  ["diff.side_b", "wheel_b.flange_a"],
  ["J2.flange_b", "cd.carrier"],
  ["cd.front", "front.flange_a"],
  ["cd.rear", "rear.flange_a"],
]
[[element]]
type = "ConstantTorque"
name = "drive"
tau_constant = 10.0
[[element]]
type = "Inertia"
name = "J1"
J = 0.1
[[element]]
type = "Planetary"
name = "pg"
z_sun = 37
z_ring = 71
n_planets = 4
[[element]]
type = "Ravigneaux"
name = "rv"
z_sun1 = 31
z_sun2 = 38
z_ring = 85
n_planets = 3
[[element]]
type = "Inertia"
name = "J2"
J = 0.2
[[element]]
type = "Differential"
name = "diff"
[[element]]
type = "Inertia"
name = "wheel_a"
J = 1.0
[[element]]
type = "Inertia"
name = "wheel_b"
J = 1.0
[[element]]
type = "CentreDifferential"
name = "cd"
torque_split = 0.4
[[element]]
type = "Inertia"
name = "front"
J = 1.0
[[element]]
type = "Inertia"
name = "rear"
J = 1.0
"#;

#[test]
fn the_gearset_model_is_valid() {
    let r = Model::from_str(GEARSETS, "ok.toml").unwrap().simulate();
    assert!(r.is_ok(), "{:?}", r.err());
}

#[test]
fn tooth_counts_that_cannot_mesh() {
    let cases = [
        (
            "z_sun = 37",
            "z_sun = 36.5",
            "pg",
            "z_sun",
            "whole number of teeth",
        ),
        (
            "z_sun = 37",
            "z_sun = 0",
            "pg",
            "z_sun",
            "whole number of teeth >= 1, found 0",
        ),
        ("z_ring = 71", "z_ring = -71", "pg", "z_ring", "found -71"),
        (
            "z_sun2 = 38",
            "z_sun2 = \"38\"",
            "rv",
            "z_sun2",
            "expected a number",
        ),
        (
            "z_ring = 85",
            "z_ring = 85\nz_pinion_long = 23.5",
            "rv",
            "z_pinion_long",
            "whole number of teeth",
        ),
        (
            "n_planets = 4",
            "n_planets = 2.5",
            "pg",
            "n_planets",
            "whole number of planets",
        ),
    ];
    for (from, to, el, key, words) in cases {
        let src = GEARSETS.replacen(from, to, 1);
        let e = load_or_run_error(&src);
        let line = line_of(&src, to.lines().last().unwrap());
        check_error(&e, line, Some(el), Some(key), words);
    }
}

#[test]
fn ring_not_larger_than_the_sun() {
    let src = GEARSETS.replacen("z_ring = 71", "z_ring = 37", 1);
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "z_ring = 37"),
        Some("pg"),
        Some("z_ring"),
        "more teeth than the sun it surrounds (z_sun = 37), found 37",
    );
    let src = GEARSETS.replacen("z_ring = 85", "z_ring = 35", 1);
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "z_ring = 35"),
        Some("rv"),
        Some("z_ring"),
        "(z_sun2 = 38), found 35",
    );
}

#[test]
fn planets_that_cannot_be_assembled() {
    // 37 + 71 = 108 is not divisible by 5
    let src = GEARSETS.replacen("n_planets = 4", "n_planets = 5", 1);
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "n_planets = 5"),
        Some("pg"),
        Some("n_planets"),
        "z_sun + z_ring = 108 is not divisible by 5",
    );
    // Ravigneaux: 38 + 85 = 123 = 3 * 41, but 85 - 31 = 54 is not divisible by 41
    let src = GEARSETS.replacen("n_planets = 3", "n_planets = 41", 1);
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "n_planets = 41"),
        Some("rv"),
        Some("n_planets"),
        "z_ring - z_sun1 = 54 is not divisible by 41",
    );
}

#[test]
fn torque_split_outside_zero_one() {
    for bad in ["0.0", "1.0", "-0.2", "1.5"] {
        let to = format!("torque_split = {bad}");
        let src = GEARSETS.replacen("torque_split = 0.4", &to, 1);
        let e = load_or_run_error(&src);
        check_error(
            &e,
            line_of(&src, &to),
            Some("cd"),
            Some("torque_split"),
            "strictly between 0 and 1",
        );
    }
}

#[test]
fn differential_with_a_missing_side() {
    // the side flange is left out of the connections: a specific error, not "no inertia"
    for (conn, el, flange) in [
        (
            "  [\"diff.side_b\", \"wheel_b.flange_a\"],\n",
            "diff",
            "diff.side_b",
        ),
        (
            "  [\"diff.side_a\", \"wheel_a.flange_a\"],\n",
            "diff",
            "diff.side_a",
        ),
        ("  [\"cd.rear\", \"rear.flange_a\"],\n", "cd", "cd.rear"),
    ] {
        let src = GEARSETS.replacen(conn, "", 1);
        assert_ne!(src, GEARSETS);
        let e = load_or_run_error(&src);
        let header = if el == "diff" {
            "type = \"Differential\""
        } else {
            "type = \"CentreDifferential\""
        };
        check_error(
            &e,
            line_of(&src, header) - 1,
            Some(el),
            None,
            &format!("flange '{flange}' is not connected"),
        );
        assert!(!e.to_string().contains("no inertia"), "{e}");
    }
}

/// A half-shaft between two inertias (docs/shafts.md); the bad inputs below edit it.
const SHAFT: &str = r#"
[simulation]
stop_time = 0.1

[network]
connections = [["J1.flange_b", "s.flange_a"], ["s.flange_b", "J2.flange_a"]]

[[element]]
type = "Inertia"
name = "J1"
J = 1.0
w_start = 1.0

[[element]]
type = "Inertia"
name = "J2"
J = 1.0

[[element]]
type = "Shaft"
name = "s"

[element.joint_a]
model = "backlash"
c = 2.0e4
b = 0.01
J = 0.001

[element.tube]
model = "table"
table = [[0.0, 0.0], [0.01, 50.0], [0.02, 150.0]]
d = 1.0
J = 0.002
"#;

#[test]
fn the_shaft_model_is_valid() {
    let m = Model::from_str(SHAFT, "ok.toml").expect("valid");
    m.simulate().expect("runs");
}

#[test]
fn shaft_compliance_table_not_increasing() {
    let src = SHAFT.replace("[0.02, 150.0]", "[0.02, 40.0]");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "table = [["),
        Some("s"),
        Some("tube.table"),
        "torque is not strictly increasing: row 3 has 40 after 50",
    );
    let src = SHAFT.replace("[0.02, 150.0]", "[0.01, 150.0]");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "table = [["),
        Some("s"),
        Some("tube.table"),
        "not strictly increasing",
    );
}

#[test]
fn shaft_negative_yield_torque() {
    let src = SHAFT.replace(
        "model = \"table\"\ntable = [[0.0, 0.0], [0.01, 50.0], [0.02, 150.0]]",
        "model = \"plastic\"\nc = 5000.0\ntau_y = -10.0\nh = 500.0",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "tau_y = -10.0"),
        Some("s"),
        Some("tube.tau_y"),
        "yield torque must be >= 0, found -10",
    );
}

#[test]
fn shaft_geometry_and_stiffness_both_given() {
    let src = SHAFT.replace(
        "model = \"table\"\ntable = [[0.0, 0.0], [0.01, 50.0], [0.02, 150.0]]\nd = 1.0\nJ = 0.002",
        "model = \"linear\"\nc = 5000.0\nouter_diameter = 0.025\nlength = 0.6\nmaterial = \"steel\"",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "c = 5000.0"),
        Some("s"),
        Some("tube.c"),
        "give either the properties (c, J, m) or the geometry",
    );
}

#[test]
fn shaft_bad_part_keys() {
    // a misspelt key inside a part, an unknown law, an unknown material
    let src = SHAFT.replace("b = 0.01\n", "b = 0.01\nbb = 0.02\n");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "bb = 0.02"),
        Some("s"),
        Some("joint_a.bb"),
        "unknown key 'bb' for this joint_a",
    );
    let src = SHAFT.replace("model = \"backlash\"", "model = \"elastic\"");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "\"elastic\""),
        Some("s"),
        Some("joint_a.model"),
        "unknown compliance model 'elastic' (known: rigid, linear, backlash, table, plastic)",
    );
    let src = SHAFT.replace(
        "d = 1.0\nJ = 0.002",
        "outer_diameter = 0.03\nlength = 0.5\nmaterial = \"wood\"",
    );
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "\"wood\""),
        Some("s"),
        Some("tube.material"),
        "unknown material 'wood'",
    );
    // the misspelt table is named as a possible misspelling
    let src = SHAFT.replace("\n[element.tube]\n", "\n[element.tub]\n");
    let e = load_or_run_error(&src);
    let hint = format!(
        "missing required table 'tube' (e.g. tube = {{ model = \"linear\", c = 5000.0 }}) \
         (line {} has 'tub': a misspelling of 'tube'?)",
        line_of(&src, "[element.tub]")
    );
    check_error(
        &e,
        line_of(&src, "name = \"s\"") - 2,
        Some("s"),
        Some("tube"),
        &hint,
    );
}

#[test]
fn shaft_massless_node_between_compliant_parts() {
    let src = SHAFT.replace("J = 0.001\n", "").replace("J = 0.002\n", "");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "[element.tube]"),
        Some("s"),
        Some("tube"),
        "the node between the compliant parts joint_a and tube has no inertia",
    );
}

#[test]
fn shaft_part_that_is_not_a_table() {
    let src = SHAFT.replace("name = \"s\"\n", "name = \"s\"\njoint_b = 5.0\n");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "joint_b = 5.0"),
        Some("s"),
        Some("joint_b"),
        "expected a table { ... }, found float",
    );
}

#[test]
fn shaft_garbage_never_panics() {
    for cut in (0..SHAFT.len()).step_by(5) {
        let src = &SHAFT[..cut];
        let r = std::panic::catch_unwind(|| {
            if let Ok(m) = Model::from_str(src, "cut.toml") {
                let _ = m.simulate();
            }
        });
        assert!(r.is_ok(), "panic on prefix of length {cut}");
    }
}

const WET: &str = r#"
[simulation]
stop_time = 0.2

[network]
connections = [
  ["J.flange_b", "wet.flange_a"],
  ["wet.flange_b", "housing.flange"],
]

[[element]]
type = "Inertia"
name = "J"
J = 0.56
w_start = 100.0

[[element]]
type = "WetClutch"
name = "wet"
n_surfaces = 4
r_inner = 0.064
r_outer = 0.085
piston_area = 0.00983
pressure = 3e5
roughness = 8.41e-6
modulus = 2.7e7
oil_viscosity = [[40.0, 29.5], [100.0, 5.83]]
oil_density = 829.0
temperature = 80.0

[[element]]
type = "Fixed"
name = "housing"
"#;

#[test]
fn the_wet_clutch_base_model_is_valid() {
    let m = Model::from_str(WET, "ok.toml").expect("valid");
    m.simulate().expect("runs");
}

#[test]
fn wet_clutch_bad_geometry_roughness_modulus() {
    for (from, to, key, words) in [
        (
            "r_inner = 0.064",
            "r_inner = 0.085",
            "r_inner",
            "must be below r_outer",
        ),
        (
            "r_inner = 0.064",
            "r_inner = 0.09",
            "r_inner",
            "must be below r_outer",
        ),
        (
            "roughness = 8.41e-6",
            "roughness = 0.0",
            "roughness",
            "must be > 0",
        ),
        (
            "roughness = 8.41e-6",
            "roughness = -1e-6",
            "roughness",
            "must be > 0",
        ),
        ("modulus = 2.7e7", "modulus = 0.0", "modulus", "must be > 0"),
        (
            "modulus = 2.7e7",
            "modulus = -5e6",
            "modulus",
            "must be > 0",
        ),
    ] {
        let src = WET.replace(from, to);
        let e = load_or_run_error(&src);
        check_error(&e, line_of(&src, to), Some("wet"), Some(key), words);
    }
}

#[test]
fn wet_clutch_oil_viscosity_must_fall_with_temperature() {
    for bad in [
        "oil_viscosity = [[40.0, 5.83], [100.0, 29.5]]",
        "oil_viscosity = [[40.0, 29.5], [100.0, 29.5]]",
        "oil_viscosity = [[40.0, 29.5], [40.0, 5.83]]",
    ] {
        let src = WET.replace("oil_viscosity = [[40.0, 29.5], [100.0, 5.83]]", bad);
        let e = load_or_run_error(&src);
        check_error(
            &e,
            line_of(&src, bad),
            Some("wet"),
            Some("oil_viscosity"),
            "viscosity must decrease with temperature",
        );
    }
}

#[test]
fn wet_clutch_temperature_below_absolute_zero() {
    let src = WET.replace("temperature = 80.0", "temperature = -300.0");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "temperature = -300.0"),
        Some("wet"),
        Some("temperature"),
        "below absolute zero",
    );
    let src = WET.replace("[[40.0, 29.5]", "[[-280.0, 29.5]");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "oil_viscosity"),
        Some("wet"),
        Some("oil_viscosity"),
        "below absolute zero",
    );
}

#[test]
fn wet_clutch_unknown_model_and_missing_temperature() {
    let src = WET.replace("n_surfaces = 4", "model = \"viscous\"\nn_surfaces = 4");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "model = \"viscous\""),
        Some("wet"),
        Some("model"),
        "unknown model 'viscous'",
    );
    let src = WET.replace("temperature = 80.0\n", "");
    let e = load_or_run_error(&src);
    check_error(
        &e,
        line_of(&src, "type = \"WetClutch\"") - 1,
        Some("wet"),
        Some("temperature"),
        "missing required input 'temperature'",
    );
}

/// Without the cargo feature `diffsol` (the default, what users install) the reference solver
/// is not compiled in: asking for it is a model error that says how to get it.
#[cfg(not(feature = "diffsol"))]
#[test]
fn diffsol_bdf_without_the_feature() {
    let src = BASE.replace(
        "output_interval = 0.01",
        "output_interval = 0.01\nmethod = \"diffsol_bdf\"",
    );
    let e = load_or_run_error(&src);
    assert_eq!(e.kind, ErrorKind::Model);
    check_error(
        &e,
        line_of(&src, "method = "),
        None,
        Some("method"),
        "not in this build",
    );
    let msg = e.to_string();
    assert!(msg.contains("--features drivefeel-core/diffsol"), "{msg}");
}
