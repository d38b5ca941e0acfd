//! The right-hand side within a mode: the elements' forces `f`, `u' = A f`, the multipliers
//! `lam = P' f` of the active rows, the loss loop of the sliding lossy gears and the split of
//! a redundant stuck row (see the module documentation of `hybrid`).

use super::{Active, System, Workspace};
use crate::elements::Ctx;

impl System {
    /// The in-mode right-hand side. Fills `ws.sig`, `ws.lam` as by-products.
    /// Generalized forces `f` into `ws.f` and the derivatives of the element states into
    /// `dy[n_u..]` (unless `ws.derivs` is false, see `eval_forces_only`): everything of the rhs
    /// but the mode's projection `u' = A f`.
    pub(super) fn forces(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        let n = self.n_u;
        self.signals_at(t, y, ws);
        ws.f.iter_mut().for_each(|x| *x = 0.0);
        let u = &y[..n];
        let ctx = Ctx {
            t,
            u,
            ud: &[],
            sig: &ws.sig,
            derivs: ws.derivs,
        };
        for (e, el) in self.elements.iter().enumerate() {
            let r = self.elem_states(e);
            el.eval(&ctx, &y[r.clone()], &mut dy[r], &mut ws.f);
        }
        for fr in &self.frictions {
            let xs = fr.xs(y);
            if fr.mode.sliding() {
                let v = fr.g.dot(u);
                let tau = fr.sliding_torque(v, &ws.sig, xs);
                fr.g.add_force(-tau, &mut ws.f);
            }
            if !xs.is_empty() && ws.derivs {
                let o = fr.state_off;
                fr.state_derivs(&ws.sig, xs, &mut dy[o..o + xs.len()]);
            }
        }
        ws.rhs_count += 1;
    }

    /// `out += A x`, skipping the zero entries of `x` and of `A`.
    pub(super) fn add_a_times(&self, x: &[f64], out: &mut [f64]) {
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                self.a_sparse.add_column(j, xj, out);
            }
        }
    }

    pub(super) fn eval(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        let n = self.n_u;
        self.forces(t, y, dy, ws);
        if !self.moving.is_empty() {
            self.moving_reactions(y, ws);
        }
        // u' = A f
        dy[..n].iter_mut().for_each(|d| *d = 0.0);
        self.add_a_times(&ws.f, &mut dy[..n]);
        for (p, row) in self.probes.iter().enumerate() {
            dy[self.off_probe + p] = row.dot(&y[..n]);
        }
        // lam = P' f
        for k in 0..self.active.len() {
            ws.lam_act[k] = self
                .proj
                .column(k)
                .iter()
                .zip(&ws.f)
                .map(|(p, f)| p * f)
                .sum();
        }
        if !self.gears.is_empty() {
            self.gear_losses(y, dy, ws);
        }
        if self.redundant.is_some() {
            self.split_redundant(y, ws);
        }
        for (i, p) in self.fric_pos.iter().enumerate() {
            if let Some(k) = *p {
                ws.lam[i] = ws.lam_act[k];
            }
        }
        for j in 0..self.gears.len() {
            ws.tau_a[j] = ws.lam_act[self.mesh_pos[j]];
            if let Some(k) = self.lock_pos[j] {
                ws.loss[j] = ws.lam_act[k];
            }
        }
    }

    /// `eval` for readers of the forces only (the accelerations `u'` and the multipliers):
    /// `Ctx::derivs` is false, so the element states' derivatives in `dy[n_u..]` are not
    /// valid afterwards (an element may skip them, as the tyres' slip equations and the wet
    /// clutch's film do).
    pub(super) fn eval_forces_only(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        ws.derivs = false;
        self.eval(t, y, dy, ws);
        ws.derivs = true;
    }

    /// Split the torque of two elements that lock one motion. With the redundant row `r`
    /// carrying `s`, the multipliers are `lam_k(s) = mu_k - coef_k s` (same net force for every
    /// `s`). Each stuck element gives margins that are maxima of lines in `s` (a friction
    /// element `cap -+ lam`, a locked gear `max(Q1, Q2) - sa` and `sa - min(Q3, Q4)` with its
    /// `tau_a`); `s` maximizes the smallest margin, so the elements stay stuck while any
    /// feasible split exists (msl_cases.md §4.8) and break away when none does. The maximum
    /// of this piecewise-linear function lies at an intersection of two lines (or at 0).
    pub(super) fn split_redundant(&self, y: &[f64], ws: &mut Workspace) {
        let Some((r, coef)) = &self.redundant else {
            return;
        };
        let lam = |ws: &Workspace, k: usize| -> (f64, f64) {
            if k == *r {
                (1.0, 0.0)
            } else {
                (-coef[k], ws.lam_act[k])
            }
        };
        ws.lines.clear();
        ws.groups.clear();
        for (k, a) in self.active.iter().enumerate() {
            match *a {
                Active::Fric(i) => {
                    let (sl, b) = lam(ws, k);
                    if sl == 0.0 {
                        continue;
                    }
                    let fr = &self.frictions[i];
                    let cap = fr.capacity(&ws.sig, fr.xs(y));
                    push_group(ws, &[(-sl, cap - b)]);
                    if !fr.one_way() {
                        push_group(ws, &[(sl, cap + b)]);
                    }
                }
                Active::Lock(j) => {
                    let (ss, bs) = lam(ws, k);
                    let (sa_, ba) = lam(ws, self.mesh_pos[j]);
                    if ss == 0.0 && sa_ == 0.0 {
                        continue;
                    }
                    let c = self.gears[j].coeffs(0.0);
                    // Q(tau_a(s)) = alpha (sa_ s + ba) + beta
                    let q = |fw: bool, ad: bool| {
                        let (al, be) = c.affine(fw, ad);
                        (al * sa_, al * ba + be)
                    };
                    let (q1, q2, q3, q4) = (
                        q(true, true),
                        q(true, false),
                        q(false, true),
                        q(false, false),
                    );
                    push_group(ws, &[(q1.0 - ss, q1.1 - bs), (q2.0 - ss, q2.1 - bs)]);
                    push_group(ws, &[(ss - q3.0, bs - q3.1), (ss - q4.0, bs - q4.1)]);
                }
                Active::Mesh(_) => {}
            }
        }
        let m_at = |ws: &Workspace, s: f64| {
            ws.groups
                .iter()
                .map(|&(o, n)| {
                    ws.lines[o..o + n]
                        .iter()
                        .map(|(a, b)| a * s + b)
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .fold(f64::INFINITY, f64::min)
        };
        let (mut best_s, mut best) = (0.0, m_at(ws, 0.0));
        let nl = ws.lines.len();
        for p in 0..nl {
            for q in (p + 1)..nl {
                let (a1, b1) = ws.lines[p];
                let (a2, b2) = ws.lines[q];
                if a1 == a2 {
                    continue;
                }
                let s = (b2 - b1) / (a1 - a2);
                let m = m_at(ws, s);
                if m > best {
                    (best_s, best) = (s, m);
                }
            }
        }
        for (k, l) in ws.lam_act[..self.active.len()].iter_mut().enumerate() {
            if k == *r {
                *l = best_s;
            } else {
                *l -= coef[k] * best_s;
            }
        }
    }

    /// The loss loop of the sliding lossy gears, `tau_loss_j = alpha_j tau_a_j + beta_j` with
    /// `tau_a = lam_mesh`: the losses act as `-h_j' tau_loss_j`, so
    /// `lam = lam0 - sum_j (P' h_j) tau_loss_j` and `u' = A f - sum_j (A h_j) tau_loss_j`.
    /// On the mesh rows that is `(I + C diag(alpha)) tau_a = lam0_mesh - C beta` with
    /// `C_ij = P_mesh_i' h_j`, solved in place (no allocation).
    pub(super) fn gear_losses(&self, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        let n = self.n_u;
        let ng = self.gears.len();
        let mut any = false;
        for (j, g) in self.gears.iter().enumerate() {
            let (a, b) = g.affine(g.g.dot(&y[..n]));
            ws.alpha[j] = a;
            ws.beta[j] = b;
            any |= a != 0.0 || b != 0.0;
        }
        if any {
            for i in 0..ng {
                let mi = self.mesh_pos[i];
                let mut r = ws.lam_act[mi];
                for j in 0..ng {
                    let c = self.ph[(mi, j)];
                    ws.kmat[i * ng + j] = f64::from(u8::from(i == j)) + c * ws.alpha[j];
                    r -= c * ws.beta[j];
                }
                ws.krhs[i] = r;
            }
            solve_in_place(&mut ws.kmat, &mut ws.krhs, ng);
            for j in 0..ng {
                let l = ws.alpha[j] * ws.krhs[j] + ws.beta[j];
                ws.loss[j] = l;
                if l != 0.0 {
                    for (d, a) in dy[..n].iter_mut().zip(self.ah.column(j).iter()) {
                        *d -= a * l;
                    }
                    for (k, lk) in ws.lam_act[..self.active.len()].iter_mut().enumerate() {
                        *lk -= self.ph[(k, j)] * l;
                    }
                }
            }
        } else {
            ws.loss.iter_mut().for_each(|l| *l = 0.0);
        }
    }

    pub fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let ws = &mut *self.ws.borrow_mut();
        ws.has_base = false;
        self.eval(t, y, dy, ws);
    }
}

/// Solve `K x = r` in place by Gaussian elimination with partial pivoting (`K` row-major,
/// `m x m`, small); `r` becomes `x`.
pub(super) fn solve_in_place(k: &mut [f64], r: &mut [f64], m: usize) {
    for c in 0..m {
        let p = (c..m)
            .max_by(|&a, &b| k[a * m + c].abs().total_cmp(&k[b * m + c].abs()))
            .unwrap_or(c);
        if p != c {
            for j in 0..m {
                k.swap(c * m + j, p * m + j);
            }
            r.swap(c, p);
        }
        let d = k[c * m + c];
        for i in (c + 1)..m {
            let f = k[i * m + c] / d;
            if f != 0.0 {
                for j in c..m {
                    k[i * m + j] -= f * k[c * m + j];
                }
                r[i] -= f * r[c];
            }
        }
    }
    for c in (0..m).rev() {
        let mut x = r[c];
        for j in (c + 1)..m {
            x -= k[c * m + j] * r[j];
        }
        r[c] = x / k[c * m + c];
    }
}

/// Append a group of margin lines (no allocation within the reserved capacity).
pub(super) fn push_group(ws: &mut Workspace, lines: &[(f64, f64)]) {
    ws.groups.push((ws.lines.len(), lines.len()));
    ws.lines.extend_from_slice(lines);
}
