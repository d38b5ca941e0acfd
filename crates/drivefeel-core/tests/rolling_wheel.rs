//! IdealRollingWheel against its closed form: an inertia J on the wheel, a mass m on the road
//! flange and a constant force F on the mass accelerate together with
//! `a = F / (m + J / r^2)` (the wheel's inertia reflected through `v = r w`), so from rest
//! `v(t) = a t` and `w(t) = v(t) / r`; the constraint is ideal, so the energy audit closes.

use drivefeel_core::Model;

const MODEL: &str = r#"
[simulation]
stop_time = 2.0
output_interval = 0.5
outputs = ["J.w", "m.v"]

[[element]]
name = "J"
type = "Inertia"
J = 0.8

[[element]]
name = "wheel"
type = "IdealRollingWheel"
radius = 0.3

[[element]]
name = "m"
type = "Mass"
m = 1200.0

[[element]]
name = "F"
type = "ConstantForce"
f_constant = 600.0

[network]
connections = [
    ["J.flange_b", "wheel.flangeR"],
    ["wheel.flangeT", "m.flange_a"],
    ["F.flange", "m.flange_b"],
]
"#;

#[test]
fn rolling_wheel_accelerates_inertia_and_mass_as_the_closed_form() {
    let model = Model::from_str(MODEL, "rolling_wheel.toml").expect("model compiles");
    let res = model.simulate().expect("simulates");
    let (j, r, m, f) = (0.8, 0.3, 1200.0, 600.0);
    let a = f / (m + j / (r * r));
    let col = |n: &str| &res.columns[res.names.iter().position(|x| x == n).unwrap()];
    let (t, w, v) = (col("time"), col("J.w"), col("m.v"));
    for k in 0..t.len() {
        let v_exact = a * t[k];
        assert!(
            (v[k] - v_exact).abs() < 1e-9 * (1.0 + v_exact),
            "v at t = {}",
            t[k]
        );
        assert!(
            (w[k] - v_exact / r).abs() < 1e-9 * (1.0 + v_exact / r),
            "w at t = {}",
            t[k]
        );
    }
    assert!(res.energy.relative_residual < 1e-9, "{:?}", res.energy);
}
