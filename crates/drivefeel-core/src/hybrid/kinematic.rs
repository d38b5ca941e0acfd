//! Moving kinematic rows (elements/cardan.rs): constraints `c_k u = 0` with
//! `c_k = output_k - r_k input_k` and a ratio `r_k` that moves with an element's states (a rigid
//! cardan joint at a bend). The network eliminates constant rows only, so these stay rows of
//! the system. After the forces `f` of an evaluation, with `A` the mode's projected inverse
//! mass (symmetric), the joint reactions `mu` solve
//!
//! ```text
//! (C A C') mu = C A f - b,     b_k = (dr_k/dt) (input_k . u)      (d/dt of c_k u = 0)
//! ```
//!
//! and `f -= C' mu`, so `u' = A f` keeps `C u' = b`; the stuck multipliers `P' f` then see the
//! joints' reactions. An ideal joint does no work (`mu . C u = 0`), so the energy audit needs
//! nothing of it.

use super::dynamics::solve_in_place;

/// The rate (1/s) at which a residual of `c u = 0` decays (Baumgarte's stabilisation of the
/// velocity constraint, J. Baumgarte, Comput. Methods Appl. Mech. Eng. 1, 1972): the
/// acceleration-level law alone lets the integrator's errors accumulate along the row.
const DRIFT_RATE: f64 = 1.0e3;
use super::{System, Workspace};
use crate::elements::cardan::MovingRow;
use crate::elements::Element;
use crate::error::{Error, Result};

/// The moving rows of the elements: (element, its row index, the row).
pub(super) fn collect(elements: &[Box<dyn Element>]) -> Vec<(usize, usize, MovingRow)> {
    let mut out = Vec::new();
    for (e, el) in elements.iter().enumerate() {
        out.extend(
            el.moving_rows()
                .into_iter()
                .enumerate()
                .map(|(k, r)| (e, k, r)),
        );
    }
    out
}

impl System {
    /// Whether the right-hand side is not linear in the forces (a lossy gear sliding, a moving
    /// row): the Jacobian then differences the whole rhs.
    pub(super) fn rhs_nonlinear(&self) -> bool {
        !self.moving.is_empty() || self.gears_sliding()
    }

    pub(super) fn gears_sliding(&self) -> bool {
        self.gears.iter().any(|g| g.mode.sliding())
    }

    /// A moving row with a lossy gear: its loss loop acts after the reactions (not supported).
    pub(super) fn check_moving(&self, t: f64) -> Result<()> {
        match (self.moving.first(), self.gears.first()) {
            (Some(&(e, _, _)), Some(g)) => Err(Error::solver(
                t,
                format!(
                    "a cardan joint at a bend with a lossy gear ('{}') is not supported yet",
                    g.name
                ),
            )
            .with_element(self.elements[e].name())),
            _ => Ok(()),
        }
    }

    /// Subtract the moving rows' reactions `C' mu` from `ws.f` (module documentation).
    pub(super) fn moving_reactions(&self, y: &[f64], ws: &mut Workspace) {
        let n = self.n_u;
        let m = self.moving.len();
        let u = &y[..n];
        let mut rows = Vec::with_capacity(m);
        let mut ac = vec![vec![0.0; n]; m];
        let mut rhs = vec![0.0; m];
        for (k, (e, j, mr)) in self.moving.iter().enumerate() {
            let (r, rdot) = self.elements[*e].moving_ratio(*j, u, &y[self.elem_states(*e)]);
            let c = mr.at(r);
            let dense = c.to_dense(n);
            self.add_a_times(dense.as_slice(), &mut ac[k]);
            let caf: f64 = ac[k].iter().zip(&ws.f).map(|(a, f)| a * f).sum();
            rhs[k] = caf - rdot * mr.input.dot(u) + DRIFT_RATE * c.dot(u);
            rows.push(c);
        }
        let mut s = vec![0.0; m * m];
        for (k, c) in rows.iter().enumerate() {
            for (l, a) in ac.iter().enumerate() {
                s[k * m + l] = c.dot(a);
            }
        }
        solve_in_place(&mut s, &mut rhs, m);
        for (c, mu) in rows.iter().zip(&rhs) {
            c.add_force(-mu, &mut ws.f);
        }
    }
}
