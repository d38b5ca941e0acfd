//! The BDF's iteration matrix `I - c J`, with the states that do not drive one another
//! eliminated first.
//!
//! A twist, a suspension travel or an integrated output has a derivative that reads velocities
//! only; a pressure lag `p' = (p_cmd(t) - p) / T` reads only itself. With `K` a set of states
//! whose block `J_KK` is diagonal, `J_KK = diag(d)` with every `d_k <= 0`, and `R` the rest, the
//! Newton system splits exactly (a Schur complement of the diagonal block
//! `D = I - c diag(d)`):
//!
//! ```text
//! [ I - c J_RR   -c J_RK ] [y_R]   [b_R]      y_K = D^-1 (b_K + c J_KR y_R)
//! [   -c J_KR       D    ] [y_K] = [b_K]  =>  (I - c J_RR - c^2 J_RK D^-1 J_KR) y_R
//!                                                 = b_R + c J_RK D^-1 b_K
//! ```
//!
//! so only the reduced matrix of size `|R|` is factored: the vehicle launch's 41 states become
//! 22-24 (a factorization a seventh to a fifth of the full one's cost, a solve about a third). `d_k <= 0`
//! keeps every pivot `1 - c d_k >= 1`, so the elimination needs no pivoting; a state that feeds
//! itself back positively stays in `R`. `K` is chosen from the Jacobian's values at every new
//! Jacobian (greedily: first the states with a zero diagonal, then those with a negative one,
//! each joining when it has no entry to or from the members so far) and kept while it stays
//! valid; the reduced matrix's structural pattern, `P_RR | P_RK P_KR`, is what [`Lu`] orders
//! and bands. The elimination is exact for the Jacobian it was built from: it changes the cost
//! of a Newton iteration, not its result (up to rounding).

use super::linalg::Lu;

#[derive(Debug, Clone)]
pub struct NewtonMatrix {
    n: usize,
    /// Structural pattern of `J` (row-major), set at every restart.
    pattern: Vec<bool>,
    /// The analysis of the reduced pattern must be redone (new pattern or new `K`).
    stale: bool,
    /// `K` and `R`, in increasing order.
    kin: Vec<usize>,
    ret: Vec<usize>,
    /// Nonzeros of `J_RK` as `(r, k, J)` and of `J_KR` by `k` (CSR: `kr_start[k]..[k + 1]`),
    /// positions within `ret` and `kin`.
    rk: Vec<(usize, usize, f64)>,
    kr: Vec<(usize, f64)>,
    kr_start: Vec<usize>,
    /// Per member of `K`: its diagonal `d_k` of `J` and, for the last factorization,
    /// `1 / (1 - c d_k)`.
    diag: Vec<f64>,
    dinv: Vec<f64>,
    /// `J_RR` and the part of `J_RK J_KR` through the members with `d_k = 0` (`|R| x |R|`
    /// row-major); the products through the others as `(entry, k, J_rk J_kr)`, scaled by
    /// `1 / (1 - c d_k)` at each factorization.
    jrr: Vec<f64>,
    p: Vec<f64>,
    pd: Vec<(usize, usize, f64)>,
    a: Vec<f64>,
    lu: Lu,
    c: f64,
    xr: Vec<f64>,
    xk: Vec<f64>,
}

impl NewtonMatrix {
    pub fn new(n: usize) -> NewtonMatrix {
        NewtonMatrix {
            n,
            pattern: vec![true; n * n],
            stale: true,
            kin: Vec::with_capacity(n),
            ret: (0..n).collect(),
            rk: Vec::new(),
            kr: Vec::new(),
            kr_start: Vec::with_capacity(n + 1),
            diag: Vec::with_capacity(n),
            dinv: Vec::with_capacity(n),
            jrr: vec![0.0; n * n],
            p: vec![0.0; n * n],
            pd: Vec::new(),
            a: vec![0.0; n * n],
            lu: Lu::new(n),
            c: 0.0,
            xr: vec![0.0; n],
            xk: Vec::with_capacity(n),
        }
    }

    /// The structural pattern of `J` of the current mode (row-major `n x n`), written by
    /// `fill`; the diagonal (of `I - c J`) always counts as present.
    pub fn set_pattern(&mut self, fill: impl FnOnce(&mut [bool])) {
        fill(&mut self.pattern);
        for i in 0..self.n {
            self.pattern[i * self.n + i] = true;
        }
        self.stale = true;
    }

    /// Take a new Jacobian (row-major): choose `K` again if `J_KK` is no longer diagonal with
    /// `d_k <= 0`, and form `J_RK J_KR`.
    pub fn set_jacobian(&mut self, jm: &[f64]) {
        let n = self.n;
        let valid = !self.stale
            && self.kin.iter().all(|&i| {
                self.kin.iter().all(|&k| {
                    if i == k {
                        jm[i * n + i] <= 0.0
                    } else {
                        jm[i * n + k] == 0.0
                    }
                })
            });
        if !valid {
            self.partition(jm);
        }
        self.couplings(jm);
    }

    /// `K` chosen greedily from the values of `J` (first the states with a zero diagonal, then
    /// those with a negative one; each joins when it has no entry to or from the members so
    /// far), `R` the rest, and the LU's analysis of the reduced pattern.
    fn partition(&mut self, jm: &[f64]) {
        let n = self.n;
        self.kin.clear();
        self.ret.clear();
        let mut member = vec![false; n];
        // the negative diagonals by fewest couplings first (the minimum-degree heuristic for a
        // large independent set): a lag that loads two velocities before a velocity that
        // blocks everything coupled to it
        let degree = |i: usize| {
            (0..n)
                .filter(|&k| k != i && (jm[i * n + k] != 0.0 || jm[k * n + i] != 0.0))
                .count()
        };
        let mut negative: Vec<usize> = (0..n).filter(|&i| jm[i * n + i] < 0.0).collect();
        negative.sort_by_cached_key(|&i| (degree(i), i));
        let zero = (0..n).filter(|&i| jm[i * n + i] == 0.0);
        for i in zero.chain(negative) {
            let joins = self
                .kin
                .iter()
                .all(|&k| jm[i * n + k] == 0.0 && jm[k * n + i] == 0.0);
            if joins {
                member[i] = true;
                self.kin.push(i);
            }
        }
        self.kin.sort_unstable();
        self.ret.extend((0..n).filter(|&i| !member[i]));
        let nr = self.ret.len();
        let mut pat = vec![false; nr * nr];
        for (a, &ra) in self.ret.iter().enumerate() {
            for (b, &rb) in self.ret.iter().enumerate() {
                let pr = &self.pattern;
                pat[a * nr + b] =
                    pr[ra * n + rb] || self.kin.iter().any(|&k| pr[ra * n + k] && pr[k * n + rb]);
            }
        }
        self.lu = Lu::new(nr);
        self.lu.analyse(&pat);
        self.a.resize(nr * nr, 0.0);
        self.jrr.resize(nr * nr, 0.0);
        self.p.resize(nr * nr, 0.0);
        self.xr.resize(nr, 0.0);
        self.xk.resize(self.kin.len(), 0.0);
        self.dinv.resize(self.kin.len(), 1.0);
        self.stale = false;
    }

    /// `J_RR`, the nonzeros of `J_RK` and `J_KR`, the diagonal `d` of `J_KK`, and
    /// `J_RK J_KR` (summed in `p` through the members with `d_k = 0`, listed in `pd` through
    /// the others).
    fn couplings(&mut self, jm: &[f64]) {
        let n = self.n;
        let nr = self.ret.len();
        for (a, &ra) in self.ret.iter().enumerate() {
            for (b, &rb) in self.ret.iter().enumerate() {
                self.jrr[a * nr + b] = jm[ra * n + rb];
            }
        }
        self.rk.clear();
        self.kr.clear();
        self.kr_start.clear();
        self.diag.clear();
        self.pd.clear();
        for (kp, &k) in self.kin.iter().enumerate() {
            self.diag.push(jm[k * n + k]);
            self.kr_start.push(self.kr.len());
            for (b, &rb) in self.ret.iter().enumerate() {
                let v = jm[k * n + rb];
                if v != 0.0 {
                    self.kr.push((b, v));
                }
            }
            for (a, &ra) in self.ret.iter().enumerate() {
                let v = jm[ra * n + k];
                if v != 0.0 {
                    self.rk.push((a, kp, v));
                }
            }
        }
        self.kr_start.push(self.kr.len());
        self.p.fill(0.0);
        for &(a, kp, v) in &self.rk {
            let zero_diag = self.diag[kp] == 0.0;
            for &(b, w) in &self.kr[self.kr_start[kp]..self.kr_start[kp + 1]] {
                if zero_diag {
                    self.p[a * nr + b] += v * w;
                } else {
                    self.pd.push((a * nr + b, kp, v * w));
                }
            }
        }
    }

    /// Factor `I - c J_RR - c^2 J_RK D^-1 J_KR` for the Jacobian last given. Err: singular.
    pub fn factor(&mut self, c: f64) -> Result<(), usize> {
        let nr = self.ret.len();
        let c2 = c * c;
        for ((a, j), p) in self.a.iter_mut().zip(&self.jrr).zip(&self.p) {
            *a = -c * j - c2 * p;
        }
        for (di, d) in self.dinv.iter_mut().zip(&self.diag) {
            *di = 1.0 / (1.0 - c * d);
        }
        for &(e, kp, vw) in &self.pd {
            self.a[e] -= c2 * self.dinv[kp] * vw;
        }
        for i in 0..nr {
            self.a[i * nr + i] += 1.0;
        }
        self.c = c;
        self.lu.factor(&self.a)
    }

    /// `b := (I - c J)^-1 b` with the last factorization.
    pub fn solve(&mut self, b: &mut [f64]) {
        let c = self.c;
        for (x, &r) in self.xr.iter_mut().zip(&self.ret) {
            *x = b[r];
        }
        for ((x, &k), di) in self.xk.iter_mut().zip(&self.kin).zip(&self.dinv) {
            *x = b[k] * di;
        }
        for &(a, kp, v) in &self.rk {
            self.xr[a] += c * v * self.xk[kp];
        }
        self.lu.solve(&mut self.xr);
        for (kp, x) in self.xk.iter_mut().enumerate() {
            let mut s = 0.0;
            for &(b, w) in &self.kr[self.kr_start[kp]..self.kr_start[kp + 1]] {
                s += w * self.xr[b];
            }
            *x += c * s * self.dinv[kp];
        }
        for (x, &r) in self.xr.iter().zip(&self.ret) {
            b[r] = *x;
        }
        for (x, &k) in self.xk.iter().zip(&self.kin) {
            b[k] = *x;
        }
    }

    /// The size of the factored matrix and the number of eliminated states.
    pub fn sizes(&self) -> (usize, usize) {
        (self.ret.len(), self.kin.len())
    }

    /// The factorization of the reduced matrix (its banded or dense path).
    pub fn lu(&self) -> &Lu {
        &self.lu
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random number in [-1, 1) (SplitMix64).
    fn rng(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Velocities `0..nu` coupled densely, twists `nu..` that read two velocities each and load
    /// two: the structure of a driveline. The velocities' diagonal is positive, so only the
    /// twists can be eliminated.
    fn driveline(nu: usize, nk: usize, seed: u64) -> Vec<f64> {
        let n = nu + nk;
        let mut s = seed;
        let mut j = vec![0.0; n * n];
        for i in 0..nu {
            for k in 0..nu {
                j[i * n + k] = rng(&mut s);
            }
            j[i * n + i] = 0.1 + j[i * n + i].abs();
        }
        for t in 0..nk {
            let (a, b) = (t % nu, (t + 1) % nu);
            let r = nu + t;
            j[r * n + a] = 1.0;
            j[r * n + b] = -1.0;
            j[a * n + r] = -50.0 * (1.0 + rng(&mut s).abs());
            j[b * n + r] = 50.0;
        }
        j
    }

    /// `(I - c J) x` directly.
    fn apply(j: &[f64], c: f64, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        (0..n)
            .map(|i| x[i] - c * (0..n).map(|k| j[i * n + k] * x[k]).sum::<f64>())
            .collect()
    }

    fn check(m: &mut NewtonMatrix, j: &[f64], c: f64, seed: u64) {
        // the matrix is the one last given to set_jacobian; `j` builds the right-hand side
        let n = m.n;
        m.factor(c).unwrap();
        let mut s = seed;
        let x: Vec<f64> = (0..n).map(|_| rng(&mut s)).collect();
        let mut b = apply(j, c, &x);
        m.solve(&mut b);
        let err = x
            .iter()
            .zip(&b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-10, "solve error {err:e}");
    }

    #[test]
    fn eliminates_the_twists_and_solves_exactly() {
        let (nu, nk) = (6, 5);
        let j = driveline(nu, nk, 7);
        let mut m = NewtonMatrix::new(nu + nk);
        m.set_pattern(|p| p.iter_mut().zip(&j).for_each(|(p, &v)| *p = v != 0.0));
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (nu, nk));
        for (c, seed) in [(1e-3, 1), (0.02, 2), (0.5, 3)] {
            check(&mut m, &j, c, seed);
        }
    }

    #[test]
    fn chooses_again_when_the_block_fills() {
        let (nu, nk) = (4, 3);
        let n = nu + nk;
        let mut j = driveline(nu, nk, 11);
        let mut m = NewtonMatrix::new(n);
        m.set_pattern(|p| p.fill(true));
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (nu, nk));
        // the first twist now feeds back on itself positively: its pivot 1 - c d could vanish
        j[nu * n + nu] = 3.0;
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (nu + 1, nk - 1));
        check(&mut m, &j, 0.1, 5);
        // two twists coupled both ways: only one of them can stay in K
        j[nu * n + nu] = 0.0;
        j[(nu + 1) * n + nu + 2] = 0.7;
        j[(nu + 2) * n + nu + 1] = -0.4;
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (nu + 1, nk - 1));
        check(&mut m, &j, 0.1, 6);
    }

    #[test]
    fn eliminates_decaying_states_exactly() {
        // the twists damped on themselves (d < 0), and two lags p' = (u - p) / T that read
        // only themselves but load the velocities, as a brake's line pressure does
        let (nu, nk) = (5, 4);
        let n = nu + nk + 2;
        let jt = driveline(nu, nk, 13);
        let mut j = vec![0.0; n * n];
        for r in 0..nu + nk {
            j[r * n..r * n + nu + nk].copy_from_slice(&jt[r * (nu + nk)..(r + 1) * (nu + nk)]);
        }
        for t in 0..nk {
            j[(nu + t) * n + nu + t] = -2.0 - t as f64;
        }
        for (l, tau) in [(nu + nk, 0.05), (nu + nk + 1, 0.02)] {
            j[l * n + l] = -1.0 / tau;
            j[(l - nu - nk) * n + l] = 30.0;
            j[(l - nu - nk + 1) * n + l] = -30.0;
        }
        let mut m = NewtonMatrix::new(n);
        m.set_pattern(|p| p.iter_mut().zip(&j).for_each(|(p, &v)| *p = v != 0.0));
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (nu, nk + 2));
        for (c, seed) in [(1e-3, 1), (0.02, 2), (0.5, 3), (40.0, 4)] {
            check(&mut m, &j, c, seed);
        }
        // the block stays valid as long as it stays diagonal and non-positive
        j[(nu + 1) * n + nu + 1] = 0.0;
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (nu, nk + 2));
        check(&mut m, &j, 0.1, 7);
    }

    #[test]
    fn nothing_to_eliminate_is_the_plain_lu() {
        let n = 5;
        let mut s = 3;
        let mut j: Vec<f64> = (0..n * n).map(|_| rng(&mut s)).collect();
        for i in 0..n {
            j[i * n + i] = 0.1 + j[i * n + i].abs();
        }
        let mut m = NewtonMatrix::new(n);
        m.set_pattern(|p| p.fill(true));
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (n, 0));
        check(&mut m, &j, 0.3, 9);
    }

    #[test]
    fn singular_reduced_matrix_is_an_error() {
        // J = [[0, 1], [1, 0]] (state 0 eliminated) at c = 1: I - J is singular
        let j = [0.0, 1.0, 1.0, 0.0];
        let mut m = NewtonMatrix::new(2);
        m.set_pattern(|p| p.fill(true));
        m.set_jacobian(&j);
        assert_eq!(m.sizes(), (1, 1));
        assert!(m.factor(1.0).is_err());
        assert!(m.factor(0.5).is_ok());
    }
}
