//! The Hooke (cardan) joint's kinematics at a bend angle `beta` (docs/shafts.md, "Joint
//! kinematics"), with the input yoke angle `phi` measured from the position where the input
//! yoke lies in the plane of the bend:
//!
//! ```text
//! tan(phi_out) = tan(phi) / cos(beta)
//! r = w_out / w_in = cos(beta) / (1 - sin^2(beta) cos^2(phi))
//! ```
//!
//! A rigid joint at a bend is a constraint `w_out - r(phi) w_in = 0` whose coefficient moves
//! with the angle, a [`MovingRow`] of the hybrid system (`hybrid/kinematic.rs`): the element
//! gives the rows and, at a state, `r` and `dr/dt = dr/dphi w_in`.

use crate::network::Row;
use std::f64::consts::PI;

/// The speed ratio `w_out / w_in` at input yoke angle `phi`.
pub fn ratio(phi: f64, beta: f64) -> f64 {
    let (s, c) = (beta.sin(), phi.cos());
    beta.cos() / (1.0 - s * s * c * c)
}

/// `dr/dphi` of [`ratio`]: `-cos(beta) sin^2(beta) sin(2 phi) / (1 - sin^2(beta) cos^2(phi))^2`.
pub fn ratio_slope(phi: f64, beta: f64) -> f64 {
    let (s, c) = (beta.sin(), phi.cos());
    let d = 1.0 - s * s * c * c;
    -beta.cos() * s * s * (2.0 * phi).sin() / (d * d)
}

/// The output angle, continuous in `phi` (the branch of `atan` that follows `phi`): the
/// position-level law, so no second angle is integrated.
pub fn output_angle(phi: f64, beta: f64) -> f64 {
    let a = phi.sin().atan2(phi.cos() * beta.cos());
    a + 2.0 * PI * ((phi - a) / (2.0 * PI)).round()
}

/// A kinematic constraint `w_out - r w_in = 0` with a moving ratio `r`: the velocity rows of
/// its input and output over `u` (`hybrid/kinematic.rs` keeps it as a row of the system).
#[derive(Debug, Clone, Default)]
pub struct MovingRow {
    pub input: Row,
    pub output: Row,
}

impl MovingRow {
    /// The row `output - r input` over `u`.
    pub fn at(&self, r: f64) -> Row {
        let scaled = Row {
            idx: self.input.idx.clone(),
            val: self.input.val.iter().map(|v| v * r).collect(),
        };
        self.output.minus(&scaled)
    }
}

/// The cardan joints of a `Shaft` at a bend: their angles (0: not bent), the yoke phase, the
/// state of the input yoke's angle and the moving rows. Both bends lie in one plane (a Z or W
/// arrangement; a bend in another plane is a yoke phase): joint_b's input yoke angle is the
/// tube's angle plus `pi/2 + phase`, since with in-phase yokes it is perpendicular to the
/// bend plane when joint_a's input yoke lies in it (docs/shafts.md).
#[derive(Debug, Clone, Default)]
pub struct ShaftBends {
    pub beta: [f64; 2],
    /// Yoke phase offset of joint_b's input yoke against joint_a's output yoke (rad).
    pub phase: f64,
    /// Start angle of flange_a's yoke from the bend plane (rad).
    pub start: f64,
    /// The angle's index among the shaft's states.
    pub state: usize,
    /// The rows of the bent joints: (joint 0 = joint_a or 1 = joint_b, its row).
    pub rows: Vec<(usize, MovingRow)>,
}

impl ShaftBends {
    /// The input yoke angle of joint `j` from the angle `phi_a` of flange_a's yoke and the
    /// twists of joint_a and the tube: position level, nothing integrated but `phi_a`. With
    /// joint_b the only bent joint, `phi_a` is measured from joint_b's bend plane.
    pub fn input_angle(&self, j: usize, phi_a: f64, twist_a: f64, twist_tube: f64) -> f64 {
        if j == 0 {
            return phi_a;
        }
        if self.beta[0] == 0.0 {
            // joint_b alone: phi_a is its input yoke's angle (less the twists)
            return phi_a + twist_a + twist_tube;
        }
        output_angle(phi_a, self.beta[0]) + twist_tube + PI / 2.0 + self.phase
    }

    /// Row `k`'s ratio and `dr/dt` at the velocities `u` (`twists` of joint_a and the tube;
    /// `u` empty: the ratio only, `dr/dt` 0).
    pub fn ratio(&self, k: usize, u: &[f64], phi_a: f64, twists: [f64; 2]) -> (f64, f64) {
        let (j, row) = &self.rows[k];
        let psi = self.input_angle(*j, phi_a, twists[0], twists[1]);
        let b = self.beta[*j];
        let w_in = if u.is_empty() { 0.0 } else { row.input.dot(u) };
        (ratio(psi, b), ratio_slope(psi, b) * w_in)
    }
}
