//! Linearization of the network about an operating point, for modal analysis
//! (`drivefeel modes`, `docs/modes.md`).
//!
//! Within one friction mode the dynamics are smooth, `y' = F(t, y)` with
//! `y = [u | x | angles]` (`hybrid/`): independent velocities `u`, element states `x` (spring
//! twists, backlash angles) and the angles asked for as outputs. Stuck friction elements hold
//! `G u = 0` and the mode's dynamics keep it (`G u' = 0`); sliding elements act with their
//! torque `sign(v) cgeo fn mu(|v|)`, whose slope `d mu/d v` enters the linear model; free ones
//! act with nothing. The friction modes are frozen: the linear model describes small motions
//! that do not change them.
//!
//! **Reduced coordinates.** Gauss-Jordan elimination of `G` (pivot: the largest `|g_ij|` in the
//! row, ties to the later column) writes the velocities as `u = N q`, where `q` are the
//! velocities of the DOFs that stay independent and `N` has a unit row for each of them. A stuck
//! clutch between two DOFs thus merges them into one coordinate, and a stuck brake removes its
//! DOF. The state of the linear model is `z = [q | x]`; the output angles and the energy
//! quadratures feed nothing back and are left out. With `J = dF/dy` at the operating point and
//! `S` the rows of the kept DOFs (`q = S u`):
//!
//! ```text
//! z' = A z,    A = [ S J_uu N   S J_ux ]
//!                  [ J_xu N     J_xx   ]
//! ```
//!
//! **Finite differences.** Column `c` of `A` is the central difference along the direction
//! `d_c` (`[N e_c; 0]` for a velocity, `[0; e_k]` for an element state):
//!
//! ```text
//! A e_c = (F(y + h d_c) - F(y - h d_c)) / (2 h),    h = delta (|z_c| + s_c)
//! ```
//!
//! with `delta = 6e-6` (about `eps^(1/3)`, which balances the `O(h^2)` truncation against the
//! `O(eps/h)` rounding), `s_c = 1` for velocities (rad/s, m/s) and `1e-3` for element states
//! (rad, m). Where `F` is linear in the state (inertias, springs, dampers, gears, constant
//! friction coefficients) the quotient is exact up to rounding, `~eps |F| / h`: 1e-10 relative
//! or better. Where it is not (a friction table, backlash), the truncation error is
//! `O(h^2)`; `fd_error = max|A(h) - A(2h)| / max|A|` estimates it (about 3x the error of
//! `A(h)`), and a kink within `h` of the operating point (a contact edge, a table node) shows as
//! a large `fd_error`.

use crate::error::{Error, Result};
use crate::hybrid::System;
use crate::model::Settings;
use crate::simulate;
use nalgebra::DMatrix;

/// Relative step of the central differences (about `eps^(1/3)`).
const DELTA: f64 = 6e-6;
/// Step floor of an element state (rad or m) relative to `DELTA`.
const STATE_SCALE: f64 = 1e-3;

/// The linear model `z' = A z` about an operating point.
#[derive(Debug, Clone)]
pub struct Linearization {
    /// Time of the operating point (s).
    pub time: f64,
    /// State matrix `A = dz'/dz` (`n_z x n_z`).
    pub a: DMatrix<f64>,
    /// A name per state: velocities by the bodies of their DOF (merged DOFs joined by ` & `),
    /// element states `<element>.x` (`<element>.x[k]` for elements with several).
    pub state_names: Vec<String>,
    /// Which states are velocities (the first `n_q`).
    pub is_velocity: Vec<bool>,
    /// `u = dof_map q`: the velocity of every DOF of the network from the velocity states
    /// (`n_u x n_q`).
    pub dof_map: DMatrix<f64>,
    /// Each DOF's node: its flanges (`System::dof_names`).
    pub dof_names: Vec<String>,
    /// Each DOF by the bodies on it (`J1`, `J2+J3`), else its node name.
    pub dof_labels: Vec<String>,
    /// The state `z` at the operating point.
    pub state: Vec<f64>,
    /// Each friction element's mode at the operating point (codes as the `mode` output:
    /// -1 / 1 sliding, 0 stuck, 2 free).
    pub friction_modes: Vec<(String, f64)>,
    /// Estimate of the relative finite-difference error of `A` (see the module doc).
    pub fd_error: f64,
}

/// The operating point: `at = None` is the initial state after the initial event iteration
/// (elements that start stuck are locked); `at = Some(t)` simulates from the start to `t`
/// with the model's settings and takes the state at `t` and the friction modes of the segment
/// that ends there (the left limit, if an event falls exactly at `t`).
pub fn operating_point(
    mut sys: System,
    u0: &[f64],
    s: &Settings,
    at: Option<f64>,
) -> Result<(System, Vec<f64>, f64)> {
    let t0 = s.start_time;
    match at {
        Some(t) if !(t.is_finite() && t >= t0) => Err(Error::model(format!(
            "the operating point must be a time >= start_time = {t0}, found {t}"
        ))
        .with_key("t")),
        Some(t) if t > t0 => {
            let mut s = s.clone();
            s.stop_time = t;
            s.output_interval = t - t0;
            s.energy_audit = false;
            let (sys, y) = simulate::run_to_end_state(sys, u0, &s)?;
            Ok((sys, y, t))
        }
        _ => {
            sys.set_energy_audit(false);
            let mut y = sys.initial_state(t0, u0);
            sys.start_event(t0, &mut y)?;
            Ok((sys, y, t0))
        }
    }
}

/// Linearize `sys` (with its current friction modes) about `(t, y)`.
pub fn linearize(sys: &System, t: f64, y: &[f64]) -> Linearization {
    let n = sys.n_u;
    let n_x: usize = sys.elements.iter().map(|e| e.n_states()).sum();
    let (basis, kept) = lock_basis(&stuck_rows(sys));
    let nq = kept.len();
    let nz = nq + n_x;
    // y index of each row of z
    let y_of = |r: usize| if r < nq { kept[r] } else { n + r - nq };

    let mut a = DMatrix::zeros(nz, nz);
    let mut a2 = DMatrix::zeros(nz, nz);
    let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
    let (mut dp, mut dm) = (vec![0.0; sys.n_y], vec![0.0; sys.n_y]);
    for c in 0..nz {
        let scale = if c < nq { 1.0 } else { STATE_SCALE };
        let h = DELTA * (y[y_of(c)].abs() + scale);
        for (m, hk) in [(&mut a, h), (&mut a2, 2.0 * h)] {
            yp.copy_from_slice(y);
            ym.copy_from_slice(y);
            if c < nq {
                for j in 0..n {
                    yp[j] += hk * basis[(j, c)];
                    ym[j] -= hk * basis[(j, c)];
                }
            } else {
                yp[y_of(c)] += hk;
                ym[y_of(c)] -= hk;
            }
            sys.rhs(t, &yp, &mut dp);
            sys.rhs(t, &ym, &mut dm);
            for r in 0..nz {
                m[(r, c)] = (dp[y_of(r)] - dm[y_of(r)]) / (2.0 * hk);
            }
        }
    }
    let amax = a.amax();
    let fd_error = if amax > 0.0 {
        (&a - &a2).amax() / amax
    } else {
        0.0
    };

    let dof_labels = dof_labels(sys);
    let mut state_names: Vec<String> = (0..nq)
        .map(|c| {
            (0..n)
                .filter(|&j| basis[(j, c)] != 0.0)
                .map(|j| dof_labels[j].as_str())
                .collect::<Vec<_>>()
                .join(" & ")
        })
        .collect();
    for el in &sys.elements {
        let k = el.n_states();
        for i in 0..k {
            state_names.push(if k == 1 {
                format!("{}.x", el.name())
            } else {
                format!("{}.x[{i}]", el.name())
            });
        }
    }
    Linearization {
        time: t,
        a,
        state_names,
        is_velocity: (0..nz).map(|r| r < nq).collect(),
        dof_map: basis,
        dof_names: sys.dof_names.clone(),
        dof_labels,
        state: (0..nz).map(|r| y[y_of(r)]).collect(),
        friction_modes: sys
            .frictions
            .iter()
            .map(|f| (f.name.clone(), f.mode.code()))
            .collect(),
        fd_error,
    }
}

/// The constraint rows of the current mode (`k x n_u`): stuck friction elements, and the meshes
/// and locks of lossy gears.
fn stuck_rows(sys: &System) -> DMatrix<f64> {
    let rows = sys.constraint_rows();
    let mut g = DMatrix::zeros(rows.len(), sys.n_u);
    for (r, row) in rows.iter().enumerate() {
        for (&j, &v) in row.idx.iter().zip(&row.val) {
            g[(r, j)] += v;
        }
    }
    g
}

/// Basis `N` of the velocities that satisfy `G u = 0`, by Gauss-Jordan elimination of `G`:
/// `u = N q`, `q` the velocities of the kept (non-pivot) DOFs. Returns `N` and the kept DOFs.
/// A row without an admissible pivot (dependent on earlier ones) is skipped.
fn lock_basis(g: &DMatrix<f64>) -> (DMatrix<f64>, Vec<usize>) {
    let (k, n) = g.shape();
    let mut r = g.clone();
    let mut pivot_col = vec![None; k];
    let mut is_pivot = vec![false; n];
    for i in 0..k {
        let scale = r.row(i).amax();
        let mut best: Option<usize> = None;
        for j in (0..n).filter(|&j| !is_pivot[j] && r[(i, j)].abs() > 1e-12 * scale) {
            if best.is_none_or(|b| r[(i, j)].abs() >= r[(i, b)].abs()) {
                best = Some(j);
            }
        }
        let Some(p) = best else { continue };
        let piv = r[(i, p)];
        for j in 0..n {
            r[(i, j)] /= piv;
        }
        for i2 in (0..k).filter(|&i2| i2 != i) {
            let f = r[(i2, p)];
            if f != 0.0 {
                for j in 0..n {
                    r[(i2, j)] -= f * r[(i, j)];
                }
            }
        }
        pivot_col[i] = Some(p);
        is_pivot[p] = true;
    }
    let kept: Vec<usize> = (0..n).filter(|&j| !is_pivot[j]).collect();
    let mut basis = DMatrix::zeros(n, kept.len());
    for (c, &j) in kept.iter().enumerate() {
        basis[(j, c)] = 1.0;
        for (i, p) in pivot_col.iter().enumerate() {
            if let Some(p) = *p {
                let v = -r[(i, j)];
                if v.abs() > 1e-15 {
                    basis[(p, c)] = v;
                }
            }
        }
    }
    (basis, kept)
}

/// A short label per DOF: the bodies (inertias, masses) that move with exactly that velocity,
/// joined by `+`; the node's flange list where no body does.
fn dof_labels(sys: &System) -> Vec<String> {
    (0..sys.n_u)
        .map(|j| {
            let bodies: Vec<&str> = sys
                .elements
                .iter()
                .filter(|e| {
                    e.initial_speed()
                        .is_some_and(|(row, _, _)| row.idx == [j] && row.val == [1.0])
                })
                .map(|e| e.name())
                .collect();
            if bodies.is_empty() {
                sys.dof_names[j].clone()
            } else {
                bodies.join("+")
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clutch_row_keeps_the_earlier_dof() {
        // slip w2 - w1 = 0 on three DOFs: DOF 1 is eliminated (tie goes to the later column)
        let g = DMatrix::from_row_slice(1, 3, &[-1.0, 1.0, 0.0]);
        let (n, kept) = lock_basis(&g);
        assert_eq!(kept, vec![0, 2]);
        assert_eq!(
            n,
            DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
        );
        assert!((&g * &n).amax() == 0.0);
    }

    #[test]
    fn dependent_rows_are_skipped() {
        let g = DMatrix::from_row_slice(3, 3, &[1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 1.0, 0.0, -1.0]);
        let (n, kept) = lock_basis(&g);
        assert_eq!(kept.len(), 1);
        assert!((&g * &n).amax() < 1e-15);
        assert!(n.iter().all(|v| (*v - 1.0).abs() < 1e-15));
    }
}
