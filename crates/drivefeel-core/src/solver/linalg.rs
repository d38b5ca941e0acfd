//! Structured LU factorization for the BDF Newton matrix `I - c J`.
//!
//! The Jacobian pattern is fixed between events while its values change at every step-size
//! change, so the expensive structural work (ordering, storage layout, choice of algorithm) is
//! done once in [`Lu::analyse`] and [`Lu::factor`] / [`Lu::solve`] only do arithmetic.

/// LU factorization of a square matrix with a known structural pattern: a symmetric permutation
/// by reverse Cuthill-McKee, then a banded LU with partial pivoting (LAPACK dgbtrf storage and
/// pivoting scheme) when the permuted band is narrow, else a dense LU with partial pivoting.
///
/// The diagonal is always treated as part of the pattern, for the ordering and for the values,
/// so the pattern of `J` can be passed for the matrix `I - c J`.
#[derive(Debug, Clone)]
pub struct Lu {
    n: usize,
    /// `perm[k]` is the original index of row and column `k` of the permuted matrix.
    perm: Vec<usize>,
    /// `(index in the caller's row-major matrix, index in store)` of every pattern entry;
    /// precomputed so that `factor` is a plain scatter.
    gather: Vec<(usize, usize)>,
    banded: bool,
    kl: usize,
    ku: usize,
    /// Banded: dgbtrf layout, column-major with leading dimension `2 kl + ku + 1`, where the
    /// first `kl` rows of each column hold the fill-in created by row interchanges.
    /// Dense: column-major `n x n` (dgetrf), so that the pivot search, the elimination and both
    /// substitutions run down contiguous columns (`axpy`, independent lanes). Overwritten by
    /// the L and U factors, with the reciprocals of U's diagonal in place of the diagonal (both
    /// paths).
    store: Vec<f64>,
    /// At elimination step `k`, row `k` was interchanged with row `ipiv[k] >= k`.
    ipiv: Vec<usize>,
    /// Right-hand side in permuted order during `solve`.
    work: Vec<f64>,
    /// Set by a successful `factor`; `solve` refuses to use a failed factorization.
    factored: bool,
}

impl Lu {
    /// Workspace for n x n (all allocation happens here and in `analyse`).
    ///
    /// Until `analyse` is called the matrix is treated as dense with the identity ordering.
    pub fn new(n: usize) -> Lu {
        // row-major entry k = (k / n, k % n) to its column-major slot
        let full = (0..n * n).map(|k| (k, (k % n) * n + k / n)).collect();
        let width = n.saturating_sub(1);
        Lu {
            n,
            perm: (0..n).collect(),
            gather: full,
            banded: false,
            kl: width,
            ku: width,
            store: vec![0.0; n * n],
            ipiv: vec![0; n],
            work: vec![0.0; n],
            factored: false,
        }
    }

    /// pattern[i * n + j] = entry (i, j) may be nonzero. Chooses the ordering (RCM on the
    /// symmetrised pattern, the diagonal always counts as present) and banded vs dense.
    ///
    /// # Panics
    /// If `pattern.len() != n * n`.
    pub fn analyse(&mut self, pattern: &[bool]) {
        let n = self.n;
        assert_eq!(pattern.len(), n * n, "pattern must be n x n");
        self.perm = rcm_order(n, pattern);
        let inv = inverse(&self.perm);
        let (kl, ku) = permuted_bandwidths(n, pattern, &inv);
        self.kl = kl;
        self.ku = ku;
        self.banded = band_is_cheaper(n, kl, ku);
        let len = if self.banded {
            band_ld(kl, ku) * n
        } else {
            n * n
        };
        self.store = vec![0.0; len];
        self.gather.clear();
        for (src, _) in pattern
            .iter()
            .enumerate()
            .filter(|&(k, &p)| p || k % (n + 1) == 0)
        {
            let dst = self.slot(inv[src / n], inv[src % n]);
            self.gather.push((src, dst));
        }
        self.factored = false;
    }

    /// Factor the matrix given dense, row-major (a[i * n + j]); entries outside the pattern are
    /// ignored (treated as zero). Err(k): exactly singular pivot at (permuted) column k. No allocation.
    ///
    /// # Panics
    /// If `a.len() != n * n`.
    pub fn factor(&mut self, a: &[f64]) -> Result<(), usize> {
        assert_eq!(a.len(), self.n * self.n, "matrix must be n x n");
        self.factored = false;
        self.store.fill(0.0);
        for &(src, dst) in &self.gather {
            self.store[dst] = a[src];
        }
        let n = self.n;
        let result = if self.banded {
            band_factor(n, self.kl, self.ku, &mut self.store, &mut self.ipiv)
        } else {
            dense_factor(n, &mut self.store, &mut self.ipiv)
        };
        self.factored = result.is_ok();
        result
    }

    /// b := A^-1 b (original ordering in and out). No allocation (keep a scratch vector inside; interior mutability is not needed if you take &mut self).
    ///
    /// # Panics
    /// If `b.len() != n`, or if the last call to `factor` failed or there was none.
    pub fn solve(&mut self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n, "right-hand side must have length n");
        assert!(self.factored, "solve needs a successful factor");
        for (w, &p) in self.work.iter_mut().zip(&self.perm) {
            *w = b[p];
        }
        if self.banded {
            band_solve(
                self.n,
                self.kl,
                self.ku,
                &self.store,
                &self.ipiv,
                &mut self.work,
            );
        } else {
            dense_solve(self.n, &self.store, &self.ipiv, &mut self.work);
        }
        for (&w, &p) in self.work.iter().zip(&self.perm) {
            b[p] = w;
        }
    }

    /// true when the banded path was chosen; lower and upper bandwidth after the ordering.
    pub fn is_banded(&self) -> bool {
        self.banded
    }

    /// Structural (lower, upper) bandwidth of the permuted pattern; `(n - 1, n - 1)` before
    /// `analyse`. The band path stores an upper band of `kl + ku` to make room for pivoting.
    pub fn bandwidths(&self) -> (usize, usize) {
        (self.kl, self.ku)
    }

    /// Index in `store` of entry (r, c) of the permuted matrix.
    fn slot(&self, r: usize, c: usize) -> usize {
        if self.banded {
            band_index(band_ld(self.kl, self.ku), self.kl + self.ku, r, c)
        } else {
            c * self.n + r
        }
    }
}

/// Band path is taken when its multiply-add count, about `n kl (kl + ku + 1)` (kl multipliers
/// per column, each updating a row that pivoting can widen to kl + ku), is below a third of
/// the dense `n^3 / 3`. The margin pays for the band's index arithmetic and short loops.
fn band_is_cheaper(n: usize, kl: usize, ku: usize) -> bool {
    // 3 * n kl (kl + ku + 1) < n^3 / 3, divided by n.
    9 * kl * (kl + ku + 1) < n * n
}

fn inverse(perm: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; perm.len()];
    for (k, &p) in perm.iter().enumerate() {
        inv[p] = k;
    }
    inv
}

/// Lower and upper bandwidth of the (unsymmetric) pattern after the permutation `inv`
/// (`inv[original] = new`). The diagonal adds nothing, so it need not be special-cased.
fn permuted_bandwidths(n: usize, pattern: &[bool], inv: &[usize]) -> (usize, usize) {
    let (mut kl, mut ku) = (0, 0);
    for (k, _) in pattern.iter().enumerate().filter(|&(_, &p)| p) {
        let (r, c) = (inv[k / n], inv[k % n]);
        kl = kl.max(r.saturating_sub(c));
        ku = ku.max(c.saturating_sub(r));
    }
    (kl, ku)
}

// ---------------------------------------------------------------------------------------------
// Reverse Cuthill-McKee ordering.
// Source: A. George and J. W. H. Liu, Computer Solution of Large Sparse Positive Definite
// Systems, Prentice-Hall 1981, chapter 4 (subroutines GENRCM, FNROOT, ROOTLS, RCM).
// ---------------------------------------------------------------------------------------------

/// Symmetrised adjacency structure without self loops, in compressed form.
struct Graph {
    start: Vec<usize>,
    adj: Vec<usize>,
}

impl Graph {
    /// Edge i-j when (i, j) or (j, i) may be nonzero: RCM bounds the band of a symmetric
    /// pattern, and the permuted unsymmetric pattern lies inside it.
    fn from_pattern(n: usize, pattern: &[bool]) -> Graph {
        let mut start = Vec::with_capacity(n + 1);
        let mut adj = Vec::new();
        start.push(0);
        for i in 0..n {
            let linked = |&j: &usize| j != i && (pattern[i * n + j] || pattern[j * n + i]);
            adj.extend((0..n).filter(linked));
            start.push(adj.len());
        }
        let mut graph = Graph { start, adj };
        graph.sort_by_degree();
        graph
    }

    /// Sorting each neighbour list once by increasing degree (ties by index, for a
    /// deterministic result) makes a plain breadth-first search the Cuthill-McKee numbering.
    fn sort_by_degree(&mut self) {
        let degree: Vec<usize> = self.start.windows(2).map(|w| w[1] - w[0]).collect();
        for w in self.start.windows(2) {
            self.adj[w[0]..w[1]].sort_by_key(|&v| (degree[v], v));
        }
    }

    fn neighbours(&self, v: usize) -> &[usize] {
        &self.adj[self.start[v]..self.start[v + 1]]
    }

    fn degree(&self, v: usize) -> usize {
        self.start[v + 1] - self.start[v]
    }
}

/// Breadth-first search from `root` over nodes not yet `seen`, appending them to `order`
/// level by level and marking them. Returns (number of levels, position in `order` where the
/// last level starts).
fn bfs(g: &Graph, root: usize, seen: &mut [bool], order: &mut Vec<usize>) -> (usize, usize) {
    seen[root] = true;
    order.push(root);
    let (mut levels, mut level_start) = (0, order.len() - 1);
    loop {
        let level_end = order.len();
        levels += 1;
        for k in level_start..level_end {
            for &w in g.neighbours(order[k]) {
                if !seen[w] {
                    seen[w] = true;
                    order.push(w);
                }
            }
        }
        if order.len() == level_end {
            return (levels, level_start);
        }
        level_start = level_end;
    }
}

/// Level structure of `root` into `scratch`, leaving `seen` as it was.
fn probe(g: &Graph, root: usize, seen: &mut [bool], scratch: &mut Vec<usize>) -> (usize, usize) {
    scratch.clear();
    let shape = bfs(g, root, seen, scratch);
    for &v in scratch.iter() {
        seen[v] = false;
    }
    shape
}

/// George-Liu FNROOT: a root whose level structure is deep gives long, thin levels and hence
/// a narrow band. Move to a minimum-degree node of the last level while that deepens it.
fn pseudo_peripheral(
    g: &Graph,
    start: usize,
    seen: &mut [bool],
    scratch: &mut Vec<usize>,
) -> usize {
    let mut root = start;
    let (mut depth, mut last) = probe(g, root, seen, scratch);
    loop {
        let candidate = scratch[last..]
            .iter()
            .copied()
            .min_by_key(|&v| (g.degree(v), v))
            .expect("a level structure has a non-empty last level");
        let (d, l) = probe(g, candidate, seen, scratch);
        if d <= depth {
            return root;
        }
        (root, depth, last) = (candidate, d, l);
    }
}

/// `perm[new] = original`. Each connected component is numbered by Cuthill-McKee from its own
/// pseudo-peripheral root, which keeps components in separate diagonal blocks; reversing the
/// whole numbering (George's RCM) never widens the band and reduces the fill of the profile.
fn rcm_order(n: usize, pattern: &[bool]) -> Vec<usize> {
    let g = Graph::from_pattern(n, pattern);
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut scratch = Vec::with_capacity(n);
    for start in 0..n {
        if !seen[start] {
            let root = pseudo_peripheral(&g, start, &mut seen, &mut scratch);
            bfs(&g, root, &mut seen, &mut order);
        }
    }
    order.reverse();
    order
}

// ---------------------------------------------------------------------------------------------
// Kernels shared by both paths.
// ---------------------------------------------------------------------------------------------

/// y += alpha x.
fn axpy(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Offset of the first entry of largest magnitude (LAPACK idamax picks the first, too).
fn argmax_abs<I: Iterator<Item = f64>>(values: I) -> usize {
    let mut best = (0, -1.0);
    for (k, v) in values.enumerate() {
        if v.abs() > best.1 {
            best = (k, v.abs());
        }
    }
    best.0
}

// ---------------------------------------------------------------------------------------------
// Band LU with partial pivoting.
// Source: LAPACK dgbtf2 / dgbtrs (unblocked dgbtrf); Golub & Van Loan, Matrix Computations,
// section 4.3 (band Gaussian elimination; with pivoting U gets upper bandwidth kl + ku).
// ---------------------------------------------------------------------------------------------

/// Leading dimension of dgbtrf storage: kl fill-in rows, ku + 1 rows of the band, kl rows of L.
fn band_ld(kl: usize, ku: usize) -> usize {
    2 * kl + ku + 1
}

/// Entry (r, c) sits in row `kv + r - c` of column c, `kv = kl + ku` (dgbtrf AB(KV+1+i-j, j)).
fn band_index(ld: usize, kv: usize, r: usize, c: usize) -> usize {
    c * ld + kv + r - c
}

/// dgbtf2: column j chooses its pivot among the kl entries below the diagonal, and only
/// columns j..=ju are swapped, where ju tracks how far the pivot rows reach to the right.
fn band_factor(
    n: usize,
    kl: usize,
    ku: usize,
    ab: &mut [f64],
    ipiv: &mut [usize],
) -> Result<(), usize> {
    let (kv, ld) = (kl + ku, band_ld(kl, ku));
    let mut ju = 0;
    for (j, row) in ipiv.iter_mut().enumerate() {
        let km = kl.min(n - 1 - j);
        let diag = band_index(ld, kv, j, j);
        let jp = argmax_abs(ab[diag..=diag + km].iter().copied());
        *row = j + jp;
        if ab[diag + jp] == 0.0 {
            return Err(j);
        }
        // The pivot row has entries up to column j + jp + ku.
        ju = ju.max((j + jp + ku).min(n - 1));
        if jp != 0 {
            for c in j..=ju {
                ab.swap(band_index(ld, kv, j, c), band_index(ld, kv, j + jp, c));
            }
        }
        if km > 0 {
            band_eliminate(ld, kv, j, km, ju, ab);
        }
        // the solves multiply by the reciprocal: a division is on their critical path
        ab[diag] = 1.0 / ab[diag];
    }
    Ok(())
}

/// Rank-one update of the km x (ju - j) block right of and below the pivot (j, j).
fn band_eliminate(ld: usize, kv: usize, j: usize, km: usize, ju: usize, ab: &mut [f64]) {
    let diag = band_index(ld, kv, j, j);
    let recip = 1.0 / ab[diag];
    for l in &mut ab[diag + 1..=diag + km] {
        *l *= recip;
    }
    // Columns right of j start at (j + 1) * ld, so the multipliers can be borrowed apart.
    let (left, right) = ab.split_at_mut((j + 1) * ld);
    let multipliers = &left[diag + 1..=diag + km];
    for c in j + 1..=ju {
        let top = band_index(ld, kv, j, c) - (j + 1) * ld;
        let u = right[top];
        if u != 0.0 {
            axpy(&mut right[top + 1..=top + km], -u, multipliers);
        }
    }
}

/// dgbtrs (no transpose): L was built with interchanges applied only to later columns, so
/// they are replayed interleaved with the forward substitution; then U has bandwidth kl + ku.
fn band_solve(n: usize, kl: usize, ku: usize, ab: &[f64], ipiv: &[usize], b: &mut [f64]) {
    let (kv, ld) = (kl + ku, band_ld(kl, ku));
    for j in 0..n {
        b.swap(j, ipiv[j]);
        let km = kl.min(n - 1 - j);
        let diag = band_index(ld, kv, j, j);
        let bj = b[j];
        axpy(&mut b[j + 1..=j + km], -bj, &ab[diag + 1..=diag + km]);
    }
    for j in (0..n).rev() {
        let diag = band_index(ld, kv, j, j);
        b[j] *= ab[diag]; // the reciprocal of U's diagonal
        let top = j.saturating_sub(kv);
        let bj = b[j];
        axpy(&mut b[top..j], -bj, &ab[diag - (j - top)..diag]);
    }
}

// ---------------------------------------------------------------------------------------------
// Dense LU with partial pivoting, right-looking, column-major (LAPACK dgetf2's order: at step
// k the pivot column scaled to the multipliers, then the rank-one update column by column).
// Source: Golub & Van Loan, Matrix Computations, section 3.4 (Gaussian elimination with
// partial pivoting); interchanges of whole rows as in LAPACK dgetf2 / dgetrs.
// Column-major because the solves want the factors by columns: the row-major version had to
// transpose them after every factorization, a sixth of its time. Every entry sees the same
// operations in the same order as in the row-major version, `a_ij - l_ik u_kj` for k = 0, 1,
// ..., so the factors are the same to the bit, but for the sign of a zero (a column with
// `u_kj = 0` is skipped where the row-major version skipped a row with `l_ik = 0`).
// The substitutions take four columns per pass over the right-hand side (register blocking:
// the Newton matrices here are small, 20-40, and a pass per column costs about as much as its
// arithmetic; 12 % less time per solve at n = 23). Every entry still sees the same operations
// in the same order as column by column, so the results are the same to the bit, but for the
// sign of a zero: a zero `b_k` is not skipped, and adds -0 c. (Factors hold no inf or
// NaN after a successful `factor` of a finite matrix, so 0 c is a zero.)
// ---------------------------------------------------------------------------------------------

fn dense_factor(n: usize, a: &mut [f64], ipiv: &mut [usize]) -> Result<(), usize> {
    for k in 0..n {
        let p = k + argmax_abs(a[k * n + k..(k + 1) * n].iter().copied());
        ipiv[k] = p;
        if a[k * n + p] == 0.0 {
            return Err(k);
        }
        if p != k {
            for col in a.chunks_exact_mut(n) {
                col.swap(k, p);
            }
        }
        let (left, right) = a.split_at_mut((k + 1) * n);
        let pivot_col = &mut left[k * n..];
        let recip = 1.0 / pivot_col[k];
        for l in &mut pivot_col[k + 1..] {
            *l *= recip;
        }
        // the solves multiply by the reciprocal: a division is on their critical path
        pivot_col[k] = recip;
        let multipliers = &pivot_col[k + 1..];
        for col in right.chunks_exact_mut(n) {
            let u = col[k];
            if u != 0.0 {
                axpy(&mut col[k + 1..], -u, multipliers);
            }
        }
    }
    Ok(())
}

/// dgetrs with the factors by columns (`cols[k n + i]` = entry (i, k), as `dense_factor` leaves
/// them): the interchanges, then `L` (unit diagonal) and `U` column by column, four columns per
/// pass below (above) the block of four.
fn dense_solve(n: usize, cols: &[f64], ipiv: &[usize], b: &mut [f64]) {
    for (k, &p) in ipiv.iter().enumerate() {
        b.swap(k, p);
    }
    let col = |k: usize| &cols[k * n..(k + 1) * n];
    let mut k = 0;
    while k + 4 <= n {
        // the unit lower triangle of the block, then its four columns below it at once; the
        // block's values are kept as they become final (read back from `b`, two 8-byte stores
        // would be loaded as one 16-byte pair: a store-forwarding stall)
        let mut x = [0.0; 4];
        for kk in k..k + 3 {
            let bk = b[kk];
            x[kk - k] = bk;
            axpy(&mut b[kk + 1..k + 4], -bk, &col(kk)[kk + 1..k + 4]);
        }
        x[3] = b[k + 3];
        let c = [col(k), col(k + 1), col(k + 2), col(k + 3)].map(|c| &c[k + 4..]);
        sub4(&mut b[k + 4..], x, c);
        k += 4;
    }
    for k in k..n {
        let bk = b[k];
        axpy(&mut b[k + 1..], -bk, &col(k)[k + 1..]);
    }
    let mut k = n;
    while k >= 4 {
        // columns k-1 down to k-4: the block's upper triangle, then the four above it at once
        // (the block's values kept as above)
        let top = k - 4;
        let mut x = [0.0; 4];
        for (m, kk) in (top..k).rev().enumerate() {
            b[kk] *= col(kk)[kk]; // the reciprocal of U's diagonal
            let bk = b[kk];
            x[m] = bk;
            axpy(&mut b[top..kk], -bk, &col(kk)[top..kk]);
        }
        let c = [col(k - 1), col(k - 2), col(k - 3), col(k - 4)].map(|c| &c[..top]);
        sub4(&mut b[..top], x, c);
        k -= 4;
    }
    for kk in (0..k).rev() {
        b[kk] *= col(kk)[kk];
        let bk = b[kk];
        axpy(&mut b[..kk], -bk, &col(kk)[..kk]);
    }
}

/// `y -= x_0 c_0`, then `- x_1 c_1`, ... (four axpys in one pass over `y`, in that order).
fn sub4(y: &mut [f64], x: [f64; 4], c: [&[f64]; 4]) {
    let m = y.len();
    let (c0, c1, c2, c3) = (&c[0][..m], &c[1][..m], &c[2][..m], &c[3][..m]);
    for i in 0..m {
        y[i] = (((y[i] + -x[0] * c0[i]) + -x[1] * c1[i]) + -x[2] * c2[i]) + -x[3] * c3[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64 (Steele, Lea, Flood 2014): tiny, deterministic, good enough for test data.
    struct Rng(u64);

    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in [0, 1).
        fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }

        /// Uniform in [-1, 1).
        fn sym(&mut self) -> f64 {
            2.0 * self.unit() - 1.0
        }

        fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n as u64) as usize
        }

        fn vector(&mut self, n: usize) -> Vec<f64> {
            (0..n).map(|_| self.sym()).collect()
        }

        /// Random permutation (Fisher-Yates), `p[old] = new`.
        fn permutation(&mut self, n: usize) -> Vec<usize> {
            let mut p: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                p.swap(i, self.below(i + 1));
            }
            p
        }
    }

    /// Reference: textbook Gaussian elimination with partial pivoting on an augmented copy.
    fn reference_solve(n: usize, a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut m: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let mut row = a[i * n..(i + 1) * n].to_vec();
                row.push(b[i]);
                row
            })
            .collect();
        for k in 0..n {
            let p = (k..n)
                .max_by(|&x, &y| m[x][k].abs().total_cmp(&m[y][k].abs()))
                .unwrap();
            m.swap(k, p);
            let pivot = m[k].clone();
            for row in &mut m[k + 1..] {
                let f = row[k] / pivot[k];
                for (r, q) in row.iter_mut().zip(&pivot).skip(k) {
                    *r -= f * q;
                }
            }
        }
        let mut x = vec![0.0; n];
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|j| m[i][j] * x[j]).sum();
            x[i] = (m[i][n] - s) / m[i][i];
        }
        x
    }

    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    fn dot(x: &[f64], y: &[f64]) -> f64 {
        x.iter().zip(y).map(|(a, b)| a * b).sum()
    }

    /// ||A x - b|| / ||b||.
    fn residual(n: usize, a: &[f64], x: &[f64], b: &[f64]) -> f64 {
        let r: Vec<f64> = (0..n)
            .map(|i| dot(&a[i * n..(i + 1) * n], x) - b[i])
            .collect();
        norm(&r) / norm(b)
    }

    /// Factors `given`, solves a random system, and checks it against `exact` (`given` with
    /// whatever the pattern should discard removed) by residual and against the reference.
    fn check_solves(lu: &mut Lu, n: usize, given: &[f64], exact: &[f64], rng: &mut Rng) {
        lu.factor(given).expect("nonsingular");
        let b = rng.vector(n);
        let mut x = b.clone();
        lu.solve(&mut x);
        let res = residual(n, exact, &x, &b);
        assert!(res < 1e-12, "residual {res:e}");
        let xr = reference_solve(n, exact, &b);
        let diff: Vec<f64> = x.iter().zip(&xr).map(|(p, q)| p - q).collect();
        let err = norm(&diff) / norm(&xr);
        assert!(err < 1e-9, "differs from reference by {err:e}");
    }

    fn random_dense(n: usize, rng: &mut Rng) -> Vec<f64> {
        (0..n * n).map(|_| rng.sym()).collect()
    }

    /// Pattern of a matrix, entry is structurally present when nonzero.
    fn pattern_of(a: &[f64]) -> Vec<bool> {
        a.iter().map(|&v| v != 0.0).collect()
    }

    /// `S(p[i], p[j]) = A(i, j)`: the same matrix with its unknowns renumbered.
    fn scramble(n: usize, a: &[f64], p: &[usize]) -> Vec<f64> {
        let mut s = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                s[p[i] * n + p[j]] = a[i * n + j];
            }
        }
        s
    }

    /// Bandwidths of a pattern in its given order.
    fn natural_bandwidths(n: usize, pattern: &[bool]) -> (usize, usize) {
        let identity: Vec<usize> = (0..n).collect();
        permuted_bandwidths(n, pattern, &identity)
    }

    /// `I - c J` of a drive line: inertias (speeds) interleaved with the shafts (torques)
    /// between them, w0, t01, w1, t12, ..., so the coupling is tridiagonal in chain order.
    /// Stiff shafts make the torque rows far from diagonally dominant.
    fn chain(n: usize, rng: &mut Rng) -> Vec<f64> {
        let c = 1e-3;
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            let speed = i % 2 == 0;
            let (own, coupling) = if speed {
                (1.0 + c * (0.1 + rng.unit()), c / (0.05 + rng.unit()))
            } else {
                (1.0, c * 1e4 * (0.5 + rng.unit()))
            };
            a[i * n + i] = own;
            // Speed rows: +torque of the left shaft, -torque of the right; torque rows:
            // +speed on the left, -speed on the right.
            if i > 0 {
                a[i * n + i - 1] = coupling;
            }
            if i + 1 < n {
                a[i * n + i + 1] = -coupling;
            }
        }
        a
    }

    #[test]
    fn dense_random_matches_reference() {
        let mut rng = Rng(1);
        for &n in &[1, 2, 3, 5, 8, 13, 30, 60] {
            for _ in 0..3 {
                let a = random_dense(n, &mut rng);
                let mut lu = Lu::new(n);
                check_solves(&mut lu, n, &a, &a, &mut rng);
                lu.analyse(&vec![true; n * n]);
                assert!(
                    !lu.is_banded() || n == 1,
                    "full pattern n = {n} must be dense"
                );
                check_solves(&mut lu, n, &a, &a, &mut rng);
            }
        }
    }

    /// The substitutions column by column, as `dense_solve` did before its blocking (with its
    /// skip of a zero `b_k`).
    fn solve_by_columns(n: usize, cols: &[f64], ipiv: &[usize], b: &mut [f64]) {
        for (k, &p) in ipiv.iter().enumerate() {
            b.swap(k, p);
        }
        for k in 0..n {
            let bk = b[k];
            if bk != 0.0 {
                axpy(&mut b[k + 1..], -bk, &cols[k * n + k + 1..(k + 1) * n]);
            }
        }
        for k in (0..n).rev() {
            b[k] *= cols[k * n + k];
            let bk = b[k];
            if bk != 0.0 {
                axpy(&mut b[..k], -bk, &cols[k * n..k * n + k]);
            }
        }
    }

    /// The elimination by rows, as `dense_factor` did before it went column-major (row-major
    /// `a`, the same interchanges and the skip of a row with a zero multiplier).
    fn factor_by_rows(n: usize, a: &mut [f64], ipiv: &mut [usize]) {
        for k in 0..n {
            let p = k + argmax_abs((k..n).map(|i| a[i * n + k]));
            ipiv[k] = p;
            if p != k {
                let (upper, lower) = a.split_at_mut(p * n);
                upper[k * n..(k + 1) * n].swap_with_slice(&mut lower[..n]);
            }
            let (upper, lower) = a.split_at_mut((k + 1) * n);
            let pivot_row = &upper[k * n..];
            let recip = 1.0 / pivot_row[k];
            for row in lower.chunks_exact_mut(n) {
                let l = row[k] * recip;
                row[k] = l;
                if l != 0.0 {
                    axpy(&mut row[k + 1..], -l, &pivot_row[k + 1..]);
                }
            }
            upper[k * n + k] = recip;
        }
    }

    #[test]
    fn column_major_factors_are_the_row_major_ones_to_the_bit() {
        // dense and sparse (zero multipliers and zero u_kj, skipped differently), with pivoting
        let mut rng = Rng(11);
        for n in [1, 2, 5, 13, 23, 40] {
            for sparse in [false, true] {
                let mut a = random_dense(n, &mut rng);
                if sparse {
                    for (k, x) in a.iter_mut().enumerate() {
                        if k % (n + 1) != 0 && rng.below(3) != 0 {
                            *x = 0.0;
                        }
                    }
                }
                let (mut rows, mut ipiv_r) = (a.clone(), vec![0; n]);
                factor_by_rows(n, &mut rows, &mut ipiv_r);
                let mut cols = vec![0.0; n * n];
                for (k, x) in cols.iter_mut().enumerate() {
                    *x = a[(k % n) * n + k / n];
                }
                let mut ipiv_c = vec![0; n];
                dense_factor(n, &mut cols, &mut ipiv_c).unwrap();
                assert_eq!(ipiv_r, ipiv_c, "n = {n}");
                for i in 0..n {
                    for j in 0..n {
                        let (x, y) = (rows[i * n + j], cols[j * n + i]);
                        let same = x.to_bits() == y.to_bits() || (x == 0.0 && y == 0.0);
                        assert!(same, "n = {n}, ({i}, {j}): {x:e} vs {y:e}");
                    }
                }
            }
        }
    }

    #[test]
    fn blocked_substitution_is_column_by_column_to_the_bit() {
        // every remainder of the blocks of four, above and below
        let mut rng = Rng(5);
        for n in 0..=13 {
            let a = random_dense(n, &mut rng);
            let mut lu = Lu::new(n);
            lu.analyse(&vec![true; n * n]);
            lu.factor(&a).unwrap();
            if lu.is_banded() {
                continue; // n = 1: a band is as cheap
            }
            // zeros in b: a column-by-column loop skips them, the blocked one adds +-0 (which
            // can only change the sign of a zero)
            let mut b0 = rng.vector(n);
            for (i, x) in b0.iter_mut().enumerate() {
                if i % 3 == 1 {
                    *x = 0.0;
                }
            }
            let mut blocked = b0.clone();
            dense_solve(n, &lu.store, &lu.ipiv, &mut blocked);
            let mut plain = b0;
            solve_by_columns(n, &lu.store, &lu.ipiv, &mut plain);
            for (x, y) in blocked.iter().zip(&plain) {
                let same = x.to_bits() == y.to_bits() || (*x == 0.0 && *y == 0.0);
                assert!(same, "n = {n}: {x:e} vs {y:e}");
            }
        }
    }

    #[test]
    fn before_analyse_is_dense_with_identity_order() {
        let n = 7;
        let mut rng = Rng(2);
        let mut a = random_dense(n, &mut rng);
        let mut lu = Lu::new(n);
        assert!(!lu.is_banded());
        assert_eq!(lu.bandwidths(), (6, 6));
        // A zero column is exactly singular at its own index only with the identity order.
        for i in 0..n {
            a[i * n + 4] = 0.0;
        }
        assert_eq!(lu.factor(&a), Err(4));
    }

    #[test]
    fn rcm_order_by_hand() {
        // Path 0-1-2-3-4 with a leaf 7 and a tail 5-6 on node 1, an isolated node 8 and a pair
        // 9-10. Each edge is given in one direction only, so the symmetrisation matters.
        let n = 11;
        let mut pattern = vec![false; n * n];
        for (i, j) in [
            (0, 1),
            (2, 1),
            (2, 3),
            (4, 3),
            (1, 7),
            (5, 1),
            (6, 5),
            (10, 9),
        ] {
            pattern[i * n + j] = true;
        }
        // FNROOT from 0: depth 5, last level {4}; from 4: depth 6, last level {6}; from 6:
        // depth 6, no gain, so the root is 4. Cuthill-McKee from 4 visits 1's unnumbered
        // neighbours by degree: 0 and 7 (degree 1) before 5 (degree 2):
        // 4 3 2 1 0 7 5 6 | 8 | 9 10, then reversed.
        assert_eq!(rcm_order(n, &pattern), [10, 9, 8, 6, 5, 7, 0, 1, 2, 3, 4]);
    }

    #[test]
    fn scrambled_chain_is_found_and_banded() {
        let n = 79;
        let mut rng = Rng(3);
        let p = rng.permutation(n);
        let a = scramble(n, &chain(n, &mut rng), &p);
        let pattern = pattern_of(&a);
        let (skl, sku) = natural_bandwidths(n, &pattern);
        assert!(skl > 20 && sku > 20, "scrambling left the band narrow");
        let mut lu = Lu::new(n);
        lu.analyse(&pattern);
        assert!(lu.is_banded());
        // A chain is a path graph; RCM from a pseudo-peripheral (end) node numbers it in order.
        assert_eq!(lu.bandwidths(), (1, 1));
        check_solves(&mut lu, n, &a, &a, &mut rng);
    }

    #[test]
    fn band_path_pivots_on_zero_diagonal() {
        let n = 40;
        let mut rng = Rng(4);
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            // Zero diagonal on every other row, small elsewhere: most pivots must come from
            // below the diagonal, which widens U's band to kl + ku.
            a[i * n + i] = if i % 2 == 0 { 0.0 } else { 0.1 * rng.sym() };
            for d in 1..=2 {
                if i >= d {
                    a[i * n + i - d] = 1.0 + rng.unit();
                }
                if i + d < n {
                    a[i * n + i + d] = -(1.0 + rng.unit());
                }
            }
        }
        let mut pattern = pattern_of(&a);
        for i in 0..n {
            pattern[i * n + i] = true;
        }
        let mut lu = Lu::new(n);
        lu.analyse(&pattern);
        assert!(lu.is_banded());
        assert_eq!(lu.bandwidths(), (2, 2));
        check_solves(&mut lu, n, &a, &a, &mut rng);
        let swaps = lu.ipiv.iter().enumerate().filter(|&(j, &p)| p != j).count();
        assert!(swaps > n / 4, "only {swaps} interchanges");
    }

    #[test]
    fn unsymmetric_band() {
        // Entries at (i, i - 3) and (i, i + 1) only: kl and ku differ (RCM may mirror them).
        let n = 50;
        let mut rng = Rng(5);
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = 0.5 * rng.sym();
            if i >= 3 {
                a[i * n + i - 3] = 1.0 + rng.unit();
            }
            if i + 1 < n {
                a[i * n + i + 1] = 1.0 + rng.unit();
            }
        }
        let mut lu = Lu::new(n);
        lu.analyse(&pattern_of(&a));
        assert!(lu.is_banded());
        let (kl, ku) = lu.bandwidths();
        assert!(kl.max(ku) <= 3, "bandwidths {kl}, {ku}");
        check_solves(&mut lu, n, &a, &a, &mut rng);
    }

    #[test]
    fn chain_with_dense_block() {
        let n = 79;
        let mut rng = Rng(6);
        let mut a = chain(n, &mut rng);
        // Chain nodes 30..36 form a dense 6 x 6 block (e.g. a planetary gear set).
        for i in 30..36 {
            for j in 30..36 {
                a[i * n + j] = rng.sym() + if i == j { 3.0 } else { 0.0 };
            }
        }
        let p = rng.permutation(n);
        let a = scramble(n, &a, &p);
        let mut lu = Lu::new(n);
        lu.analyse(&pattern_of(&a));
        assert!(lu.is_banded());
        // The block's first node is numbered next to a neighbour of its last: width 5.
        let (kl, ku) = lu.bandwidths();
        assert!(kl <= 5 && ku <= 5, "bandwidths {kl}, {ku}");
        check_solves(&mut lu, n, &a, &a, &mut rng);
    }

    #[test]
    fn singular_band_returns_err() {
        let n = 79;
        let mut rng = Rng(7);
        let mut a = chain(n, &mut rng);
        let mut lu = Lu::new(n);
        lu.analyse(&pattern_of(&a));
        assert!(lu.is_banded());
        for i in 0..n {
            a[i * n + 20] = 0.0;
        }
        let at = lu.perm.iter().position(|&p| p == 20).unwrap();
        assert_eq!(lu.factor(&a), Err(at));
    }

    #[test]
    fn singular_dense_returns_err() {
        let n = 12;
        let mut rng = Rng(8);
        let mut a = random_dense(n, &mut rng);
        let mut lu = Lu::new(n);
        lu.analyse(&vec![true; n * n]);
        assert!(!lu.is_banded());
        // A zero column stays exactly zero through elimination (a rank-deficient matrix would
        // only give a tiny pivot), so the error must name its permuted index.
        for i in 0..n {
            a[i * n + 3] = 0.0;
        }
        let at = lu.perm.iter().position(|&p| p == 3).unwrap();
        assert_eq!(lu.factor(&a), Err(at));
    }

    #[test]
    #[should_panic(expected = "successful factor")]
    fn solve_after_failed_factor_panics() {
        let mut lu = Lu::new(2);
        assert_eq!(lu.factor(&[0.0, 0.0, 0.0, 0.0]), Err(0));
        lu.solve(&mut [1.0, 1.0]);
    }

    #[test]
    fn entries_outside_pattern_are_ignored() {
        let mut rng = Rng(9);
        // Band path: chain pattern, garbage (including NaN) everywhere else.
        let n = 79;
        let exact = chain(n, &mut rng);
        let pattern = pattern_of(&exact);
        let garbage: Vec<f64> = exact
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                if v != 0.0 {
                    v
                } else if k % 3 == 0 {
                    f64::NAN
                } else {
                    1e30
                }
            })
            .collect();
        let mut lu = Lu::new(n);
        lu.analyse(&pattern);
        assert!(lu.is_banded());
        check_solves(&mut lu, n, &garbage, &exact, &mut rng);
        // Dense path: a random half-full pattern on a small matrix.
        let n = 9;
        let pattern: Vec<bool> = (0..n * n)
            .map(|k| k % (n + 1) == 0 || rng.unit() < 0.5)
            .collect();
        let given = random_dense(n, &mut rng);
        let exact: Vec<f64> = given
            .iter()
            .zip(&pattern)
            .map(|(&v, &p)| if p { v } else { 0.0 })
            .collect();
        let mut lu = Lu::new(n);
        lu.analyse(&pattern);
        assert!(!lu.is_banded());
        check_solves(&mut lu, n, &given, &exact, &mut rng);
    }

    #[test]
    fn diagonal_always_counts_as_present() {
        // Pattern of J without its diagonal; the values of I - c J still use the diagonal.
        let n = 30;
        let mut rng = Rng(10);
        let a = chain(n, &mut rng);
        let mut pattern = pattern_of(&a);
        for i in 0..n {
            pattern[i * n + i] = false;
        }
        let mut lu = Lu::new(n);
        lu.analyse(&pattern);
        assert!(lu.is_banded());
        check_solves(&mut lu, n, &a, &a, &mut rng);
    }

    #[test]
    fn tiny_sizes() {
        let mut lu = Lu::new(1);
        lu.factor(&[4.0]).unwrap();
        let mut b = [2.0];
        lu.solve(&mut b);
        assert_eq!(b, [0.5]);
        lu.analyse(&[false]);
        assert!(lu.is_banded());
        assert_eq!(lu.bandwidths(), (0, 0));
        lu.factor(&[-8.0]).unwrap();
        lu.solve(&mut b);
        assert_eq!(b, [-0.0625]);
        assert_eq!(lu.factor(&[0.0]), Err(0));
        let mut empty = Lu::new(0);
        empty.analyse(&[]);
        empty.factor(&[]).unwrap();
        empty.solve(&mut []);
    }

    #[test]
    fn disconnected_patterns() {
        let mut rng = Rng(11);
        // Two chains of 20 and 25 nodes and 5 isolated nodes, scrambled together.
        let n = 50;
        let mut a = vec![0.0; n * n];
        let first = chain(20, &mut rng);
        let second = chain(25, &mut rng);
        for i in 0..20 {
            a[i * n..i * n + 20].copy_from_slice(&first[i * 20..(i + 1) * 20]);
        }
        for i in 0..25 {
            a[(20 + i) * n + 20..(20 + i) * n + 45].copy_from_slice(&second[i * 25..(i + 1) * 25]);
        }
        for i in 45..n {
            a[i * n + i] = 1.0 + rng.unit();
        }
        let a = scramble(n, &a, &rng.permutation(n));
        let mut lu = Lu::new(n);
        lu.analyse(&pattern_of(&a));
        assert!(lu.is_banded());
        assert_eq!(lu.bandwidths(), (1, 1));
        check_solves(&mut lu, n, &a, &a, &mut rng);
        // Diagonal only: every node is its own component.
        let d: Vec<f64> = (0..n * n)
            .map(|k| {
                if k % (n + 1) == 0 {
                    2.0 + rng.sym()
                } else {
                    0.0
                }
            })
            .collect();
        lu.analyse(&pattern_of(&d));
        assert_eq!(lu.bandwidths(), (0, 0));
        check_solves(&mut lu, n, &d, &d, &mut rng);
    }

    #[test]
    fn refactor_with_new_values() {
        let mut rng = Rng(12);
        for &(n, banded) in &[(79, true), (10, false)] {
            let a1 = if banded {
                chain(n, &mut rng)
            } else {
                random_dense(n, &mut rng)
            };
            let mut lu = Lu::new(n);
            lu.analyse(&pattern_of(&a1));
            assert_eq!(lu.is_banded(), banded);
            check_solves(&mut lu, n, &a1, &a1, &mut rng);
            // Same pattern, new values (a step-size change): nothing from a1 may survive.
            let a2: Vec<f64> = a1
                .iter()
                .map(|&v| {
                    if v != 0.0 {
                        v * (0.5 + rng.unit())
                    } else {
                        0.0
                    }
                })
                .collect();
            check_solves(&mut lu, n, &a2, &a2, &mut rng);
        }
    }

    /// `cargo test --release -- --ignored --nocapture timing`
    #[test]
    #[ignore]
    fn timing() {
        use std::time::Instant;
        let n = 79;
        let mut rng = Rng(13);
        let chain_matrix = scramble(n, &chain(n, &mut rng), &rng.permutation(n));
        let dense_matrix = random_dense(n, &mut rng);
        for (name, a, reps) in [
            ("chain", &chain_matrix, 20000),
            ("dense", &dense_matrix, 500),
        ] {
            let mut lu = Lu::new(n);
            lu.analyse(&pattern_of(a));
            let b0 = rng.vector(n);
            let mut b = b0.clone();
            let start = Instant::now();
            for _ in 0..reps {
                lu.factor(a).unwrap();
            }
            let factor = start.elapsed().as_secs_f64() / reps as f64;
            let start = Instant::now();
            for _ in 0..reps {
                b.copy_from_slice(&b0);
                lu.solve(&mut b);
            }
            let solve = start.elapsed().as_secs_f64() / reps as f64;
            println!(
                "{name}: n = {n}, banded = {}, bandwidths = {:?}, factor {:.2} us, solve {:.2} us",
                lu.is_banded(),
                lu.bandwidths(),
                factor * 1e6,
                solve * 1e6
            );
        }
    }
}
