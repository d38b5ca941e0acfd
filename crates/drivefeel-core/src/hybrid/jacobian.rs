//! The Jacobian `d y'/d y` of the in-mode right-hand side and its products with a vector, by
//! finite differences of the forces over the column groups of `structure.rs`.

use super::structure::{column_rows, fd_step, Block};
use super::{System, Workspace};

impl System {
    /// Jacobian-vector product by finite differences of the forces:
    /// `J v = [A df; dx'] / e` with `df = f(y + e v) - f(y)`. The base `f(y)` is cached across
    /// the column sweep of one Jacobian, and `A df` skips the zeros of `df` (a unit column
    /// touches only the elements on one DOF or state), so a dense Jacobian costs O(n^2), not
    /// O(n^3).
    pub fn jac_mul(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64]) {
        let n = self.n_u;
        let ws = &mut *self.ws.borrow_mut();
        if self.rhs_nonlinear() {
            return self.jac_mul_full(t, y, v, out, ws);
        }
        let same = ws.has_base && !ws.base_full && ws.base_t == t && ws.base[..] == y[..];
        if !same {
            // f0 = [forces | element state derivatives] at the base point
            let mut f0 = std::mem::take(&mut ws.f0);
            self.forces(t, y, &mut f0, ws);
            f0[..n].copy_from_slice(&ws.f);
            ws.f0 = f0;
            ws.base.copy_from_slice(y);
            ws.base_t = t;
            ws.has_base = true;
            ws.base_full = false;
        }
        out.iter_mut().for_each(|x| *x = 0.0);
        let Some(eps) = perturb(y, v, &mut ws.yp) else {
            return;
        };
        let yp = std::mem::take(&mut ws.yp);
        let mut f1 = std::mem::take(&mut ws.f1);
        self.forces(t, &yp, &mut f1, ws);
        for ((d, fj), f0j) in f1[..n].iter_mut().zip(&ws.f).zip(&ws.f0[..n]) {
            *d = (fj - f0j) / eps;
        }
        for i in n..out.len() {
            out[i] = (f1[i] - ws.f0[i]) / eps;
        }
        self.add_a_times(&f1[..n], &mut out[..n]);
        // integrated outputs: d(row . u)/dy v = row . v_u
        for (p, row) in self.probes.iter().enumerate() {
            out[self.off_probe + p] = row.dot(&v[..n]);
        }
        ws.yp = yp;
        ws.f1 = f1;
    }

    /// The rows of `[f; x']` each column of `y` reaches (see `structure.rs`): per element,
    /// then per friction element, its velocities `deps` and its states; a block that reads a
    /// driven signal is reached also by the columns of the controller that writes it.
    pub(super) fn structure(&self, deps: &[Vec<usize>], reads: &[Vec<usize>]) -> Vec<Vec<usize>> {
        let ne = self.elements.len();
        let states = |b: usize| match b < ne {
            true => self.elem_states(b),
            false => {
                let o = self.frictions[b - ne].state_off;
                o..o + self.frictions[b - ne].n_states()
            }
        };
        let members =
            |b: usize| -> Vec<usize> { deps[b].iter().copied().chain(states(b)).collect() };
        let writer = |s: usize| (0..ne).find(|&e| self.elements[e].driven().contains(&s));
        let blocks: Vec<Block> = (0..ne + self.frictions.len())
            .map(|b| Block {
                deps: &deps[b],
                states: states(b),
                extra: reads
                    .get(b)
                    .into_iter()
                    .flatten()
                    .filter_map(|&s| writer(s))
                    .filter(|&w| w != b)
                    .flat_map(members)
                    .collect(),
            })
            .collect();
        column_rows(&blocks, self.n_y)
    }

    /// The Jacobian `d y'/d y` at `(t, y)` into `jac` (row-major `n_y x n_y`), by grouped
    /// finite differences of the forces: `J[:, j] = [A df/dy_j; dx'/dy_j]`, the integrated
    /// outputs' rows exactly. With a lossy gear sliding (its loss loop is not linear in the
    /// forces) by plain finite differences of the whole rhs, column by column.
    pub fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        let (n, ny) = (self.n_u, self.n_y);
        let ws = &mut *self.ws.borrow_mut();
        ws.has_base = false;
        jac.fill(0.0);
        if self.rhs_nonlinear() {
            return self.jacobian_dense(t, y, jac, ws);
        }
        let mut f0 = std::mem::take(&mut ws.f0);
        let mut f1 = std::mem::take(&mut ws.f1);
        let mut yp = std::mem::take(&mut ws.yp);
        self.forces(t, y, &mut f0, ws);
        f0[..n].copy_from_slice(&ws.f);
        for group in &self.colors {
            yp.copy_from_slice(y);
            for &j in group {
                yp[j] += fd_step(y[j]);
            }
            self.forces(t, &yp, &mut f1, ws);
            f1[..n].copy_from_slice(&ws.f);
            for &j in group {
                let eps = yp[j] - y[j];
                for &i in &self.col_rows[j] {
                    let d = (f1[i] - f0[i]) / eps;
                    if d == 0.0 {
                        continue;
                    }
                    if i < n {
                        for (r, a) in self.a_sparse.column(i) {
                            jac[r * ny + j] += a * d;
                        }
                    } else {
                        jac[i * ny + j] = d;
                    }
                }
            }
        }
        for (p, row) in self.probes.iter().enumerate() {
            for (&j, &c) in row.idx.iter().zip(&row.val) {
                jac[(self.off_probe + p) * ny + j] = c;
            }
        }
        ws.f0 = f0;
        ws.f1 = f1;
        ws.yp = yp;
    }

    pub(super) fn jacobian_dense(&self, t: f64, y: &[f64], jac: &mut [f64], ws: &mut Workspace) {
        let ny = self.n_y;
        let mut f0 = std::mem::take(&mut ws.f0);
        let mut f1 = std::mem::take(&mut ws.f1);
        let mut yp = std::mem::take(&mut ws.yp);
        self.eval(t, y, &mut f0, ws);
        yp.copy_from_slice(y);
        for j in 0..ny {
            let eps = fd_step(y[j]);
            yp[j] = y[j] + eps;
            self.eval(t, &yp, &mut f1, ws);
            yp[j] = y[j];
            let eps = (y[j] + eps) - y[j];
            for i in 0..ny {
                jac[i * ny + j] = (f1[i] - f0[i]) / eps;
            }
        }
        ws.f0 = f0;
        ws.f1 = f1;
        ws.yp = yp;
    }

    /// The column groups of `structure.rs`: force evaluations per Jacobian besides the base one.
    pub fn jacobian_groups(&self) -> usize {
        self.colors.len()
    }

    /// The structural pattern of [`System::jacobian`] in the current mode (row-major).
    pub fn jacobian_pattern(&self, pat: &mut [bool]) {
        let ny = self.n_y;
        if self.rhs_nonlinear() {
            pat.fill(true);
            return;
        }
        pat.fill(false);
        for (j, rows) in self.col_rows.iter().enumerate() {
            for &i in rows {
                if i < self.n_u {
                    for (r, _) in self.a_sparse.column(i) {
                        pat[r * ny + j] = true;
                    }
                } else {
                    pat[i * ny + j] = true;
                }
            }
        }
        for (p, row) in self.probes.iter().enumerate() {
            for &j in &row.idx {
                pat[(self.off_probe + p) * ny + j] = true;
            }
        }
    }

    /// Finite differences of the whole rhs (the gear-loss loop is not linear in the forces).
    pub(super) fn jac_mul_full(
        &self,
        t: f64,
        y: &[f64],
        v: &[f64],
        out: &mut [f64],
        ws: &mut Workspace,
    ) {
        let same = ws.has_base && ws.base_full && ws.base_t == t && ws.base[..] == y[..];
        if !same {
            let mut f0 = std::mem::take(&mut ws.f0);
            self.eval(t, y, &mut f0, ws);
            ws.f0 = f0;
            ws.base.copy_from_slice(y);
            ws.base_t = t;
            ws.has_base = true;
            ws.base_full = true;
        }
        let Some(eps) = perturb(y, v, &mut ws.yp) else {
            out.iter_mut().for_each(|x| *x = 0.0);
            return;
        };
        let yp = std::mem::take(&mut ws.yp);
        let mut f1 = std::mem::take(&mut ws.f1);
        self.eval(t, &yp, &mut f1, ws);
        for ((o, a), b) in out.iter_mut().zip(&f1).zip(&ws.f0) {
            *o = (a - b) / eps;
        }
        ws.yp = yp;
        ws.f1 = f1;
    }
}

/// `yp = y + eps v` with the finite-difference step `eps = 1.5e-8 (1 + |y|max) / |v|max`
/// (about sqrt of the machine epsilon, relative); `None` for `v = 0`.
pub(super) fn perturb(y: &[f64], v: &[f64], yp: &mut [f64]) -> Option<f64> {
    let vn = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if vn == 0.0 {
        return None;
    }
    let yn = y.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let eps = 1.5e-8 * (1.0 + yn) / vn;
    for ((p, yi), vi) in yp.iter_mut().zip(y).zip(v) {
        *p = yi + eps * vi;
    }
    Some(eps)
}
