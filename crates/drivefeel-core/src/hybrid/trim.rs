//! The start trim (`Element::start_trim`): after the initial event, an element's start value
//! is set so that the acceleration along its row is zero, `a(v) = row . u'(v) = 0` for `v` in
//! `[lo, hi]`, with the switching devices in their settled modes. An engine's idle governor
//! started this way holds idle against the load it meets at the start (a converter at stall,
//! an open pack's drag) as if it had idled there for a long time.
//!
//! `a` is affine in an idle integral while the idle term is not clamped, so the secant is
//! exact after one step; a few Illinois steps cover the clamped ends. When `a` has the same
//! sign at both ends the load is out of the range (the engine cannot hold it, or the idle term
//! would have to be negative): the end with the smaller `|a|` is taken. When `a` does not
//! depend on `v` (the engine locked to a held body) nothing changes.

use super::{EventOutcome, System};
use crate::error::Result;

/// Secant steps at most; `a` is affine inside the range, so two or three suffice.
const MAX_STEPS: usize = 30;

impl System {
    /// The start of a run at `t0`: the initial event settles the switching devices, then the
    /// start trims run and, if there were any, the devices settle again (a trimmed torque may
    /// move a settlement). The mode changes and the trims, for the event log.
    pub fn start_event(&mut self, t0: f64, y: &mut [f64]) -> Result<EventOutcome> {
        let mut init = self.handle_event(t0, y, true, None)?;
        let mut trims = self.start_speeds(y);
        trims.extend(self.trim_start(t0, y));
        if !trims.is_empty() {
            let again = self.handle_event(t0, y, false, None)?;
            init.changes.extend(trims);
            init.changes.extend(again.changes);
            init.ke_loss += again.ke_loss;
        }
        Ok(init)
    }

    /// Sets the start velocities the elements derive from the others (`Element::start_speed`,
    /// a row on one independent velocity); one line each for the event log.
    fn start_speeds(&self, y: &mut [f64]) -> Vec<String> {
        let n_u = self.n_u;
        let mut lines = Vec::new();
        for el in &self.elements {
            let Some((row, v)) = el.start_speed(&y[..n_u]) else {
                continue;
            };
            if let ([k], [c]) = (row.idx.as_slice(), row.val.as_slice()) {
                y[*k] = v / c;
                lines.push(format!("{}: start speed set to {v:.6e}", el.name()));
            }
        }
        lines
    }

    /// Trims every element that asks for it; one line per trimmed element for the event log.
    fn trim_start(&self, t0: f64, y: &mut [f64]) -> Vec<String> {
        let n_u = self.n_u;
        let mut lines = Vec::new();
        for (e, el) in self.elements.iter().enumerate() {
            let u0 = y[..n_u].to_vec();
            let Some(trim) = el.start_trim(&u0) else {
                continue;
            };
            let range = self.elem_states(e);
            let mut dy = vec![0.0; y.len()];
            let mut accel = |v: f64, y: &mut [f64]| {
                el.set_trim(v, &u0, &mut y[range.clone()]);
                self.rhs(t0, y, &mut dy);
                trim.row.dot(&dy[..n_u])
            };
            let v = root(&mut accel, y, trim.lo, trim.hi);
            let a = accel(v, y);
            lines.push(format!(
                "{}: start trimmed to {v:.6e} (acceleration {a:.3e})",
                el.name()
            ));
        }
        lines
    }
}

/// The zero of `a` on `[lo, hi]` by Illinois steps, or the end with the smaller `|a|`.
fn root(a: &mut impl FnMut(f64, &mut [f64]) -> f64, y: &mut [f64], lo: f64, hi: f64) -> f64 {
    let (mut x0, mut x1) = (lo, hi);
    let (mut a0, mut a1) = (a(x0, y), a(x1, y));
    if a0 == a1 {
        return x0; // the acceleration does not depend on the trimmed value
    }
    if a0.signum() == a1.signum() {
        return if a0.abs() <= a1.abs() { x0 } else { x1 };
    }
    let tol = 1e-13 * (a0.abs() + a1.abs());
    let mut side = 0;
    for _ in 0..MAX_STEPS {
        let x = x1 - a1 * (x1 - x0) / (a1 - a0);
        let ax = a(x, y);
        if ax.abs() <= tol || x == x0 || x == x1 {
            return x;
        }
        if ax.signum() == a1.signum() {
            (x1, a1) = (x, ax);
            if side == 1 {
                a0 *= 0.5;
            }
            side = 1;
        } else {
            (x0, a0) = (x, ax);
            if side == -1 {
                a1 *= 0.5;
            }
            side = -1;
        }
    }
    if a0.abs() <= a1.abs() {
        x0
    } else {
        x1
    }
}
