//! The mechanical network: flanges joined by connections into nodes, permanent linear
//! constraints between node velocities eliminated once at build time.
//!
//! Node velocities `v` (N of them) satisfy the permanent constraints `C v = 0` (ground,
//! ideal gears, …). Gaussian elimination of `C` expresses each pivot velocity through the
//! free ones: `v = T u`, with `u` the independent velocities. Pivots are chosen among nodes
//! without inertia first, so that `u` are, where possible, velocities of bodies. The reduced
//! mass matrix is `M = T' M_n T`, with `M_n` the symmetric node mass matrix: the diagonal
//! masses plus the off-diagonal coupling terms of [`NetBuilder::add_coupled_mass`] (a dynamic
//! torque converter's fluid couples each element speed with the torus flow). `M` must be
//! positive definite, otherwise part of the network moves without inertia, which is a model
//! error.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use std::collections::HashMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    Rotational,
    Translational,
}

impl Domain {
    pub fn describe(&self) -> &'static str {
        match self {
            Domain::Rotational => "rotational",
            Domain::Translational => "translational",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FlangeId(pub usize);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlangeKind {
    Normal,
    /// A housing flange: fixed to ground when left unconnected (MSL `useSupport = false`).
    Support,
}

#[derive(Debug, Clone)]
struct FlangeDecl {
    element: String,
    name: String,
    domain: Domain,
    kind: FlangeKind,
    connected: bool,
    /// An element's internal coordinate (a converter's torus flow): not connectable by name.
    internal: bool,
}

/// A permanent linear constraint `sum coeff_i v(flange_i) = 0`.
#[derive(Debug, Clone)]
struct Constraint {
    terms: Vec<(FlangeId, f64)>,
}

/// A velocity as a sparse linear combination of the independent velocities `u`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Row {
    pub idx: Vec<usize>,
    pub val: Vec<f64>,
}

impl Row {
    #[inline]
    pub fn dot(&self, u: &[f64]) -> f64 {
        self.idx
            .iter()
            .zip(&self.val)
            .map(|(&i, &c)| c * u[i])
            .sum()
    }
    /// `f += s * row'`: a force `s` on this coordinate, as generalized forces on `u`.
    #[inline]
    pub fn add_force(&self, s: f64, f: &mut [f64]) {
        for (&i, &c) in self.idx.iter().zip(&self.val) {
            f[i] += c * s;
        }
    }
    /// `self - other`, e.g. the relative speed `w_b - w_a`.
    pub fn minus(&self, other: &Row) -> Row {
        let mut dense: Vec<(usize, f64)> = self
            .idx
            .iter()
            .copied()
            .zip(self.val.iter().copied())
            .collect();
        for (&i, &c) in other.idx.iter().zip(&other.val) {
            match dense.iter_mut().find(|(j, _)| *j == i) {
                Some(e) => e.1 -= c,
                None => dense.push((i, -c)),
            }
        }
        dense.retain(|(_, c)| *c != 0.0);
        dense.sort_by_key(|e| e.0);
        Row {
            idx: dense.iter().map(|e| e.0).collect(),
            val: dense.iter().map(|e| e.1).collect(),
        }
    }
    pub fn to_dense(&self, n: usize) -> DVector<f64> {
        let mut v = DVector::zeros(n);
        for (&i, &c) in self.idx.iter().zip(&self.val) {
            v[i] = c;
        }
        v
    }
}

pub struct NetBuilder {
    file: String,
    flanges: Vec<FlangeDecl>,
    by_name: HashMap<(String, String), FlangeId>,
    parent: Vec<usize>,
    masses: Vec<(FlangeId, f64, String)>,
    /// Off-diagonal node masses `(a, b, m_ab)`: `M_n[a][b] = M_n[b][a] += m_ab`.
    coupled: Vec<(FlangeId, FlangeId, f64)>,
    constraints: Vec<Constraint>,
    /// Flanges that must appear in a connection, with the reason (checked first by `finish`).
    required: Vec<(FlangeId, String)>,
}

pub const GROUND: FlangeId = FlangeId(0);

/// The result of elimination.
pub struct Network {
    /// Node of each flange (`None`: ground).
    node_of: Vec<Option<usize>>,
    /// `v = T u` (N x n). Private: elements see velocities only through [`Network::row`],
    /// which records what they touch (the Jacobian's structure).
    t: DMatrix<f64>,
    /// Reduced mass matrix `M = T' diag(m) T` (n x n) and its inverse.
    pub mass: DMatrix<f64>,
    pub mass_inv: DMatrix<f64>,
    /// For each independent velocity, a readable name (the flanges of its node).
    pub dof_names: Vec<String>,
    /// The independent velocities that rows were taken over since the last
    /// [`Network::take_touched`]: what an element reads and loads (the structure of the
    /// Jacobian, recorded while the element binds).
    touched: std::cell::RefCell<Vec<usize>>,
    /// The nonzeros of each node's row of `T` (what [`Network::row`] hands out).
    trows: Vec<Vec<(usize, f64)>>,
}

impl NetBuilder {
    pub fn new(file: &str) -> Self {
        let ground = FlangeDecl {
            element: "ground".into(),
            name: "ground".into(),
            domain: Domain::Rotational,
            kind: FlangeKind::Normal,
            connected: true,
            internal: true,
        };
        NetBuilder {
            file: file.to_string(),
            flanges: vec![ground],
            by_name: HashMap::new(),
            parent: vec![0],
            masses: vec![],
            coupled: vec![],
            constraints: vec![],
            required: vec![],
        }
    }

    pub fn flange(
        &mut self,
        element: &str,
        name: &str,
        domain: Domain,
        kind: FlangeKind,
    ) -> FlangeId {
        let id = FlangeId(self.flanges.len());
        self.flanges.push(FlangeDecl {
            element: element.to_string(),
            name: name.to_string(),
            domain,
            kind,
            connected: false,
            internal: false,
        });
        self.parent.push(id.0);
        self.by_name
            .insert((element.to_string(), name.to_string()), id);
        id
    }

    /// A node of an element's own that connections cannot name (a converter's torus flow,
    /// whose "velocity" is a volume flow). It is a separate node with the masses given to it.
    pub fn internal_flange(&mut self, element: &str, name: &str) -> FlangeId {
        let id = FlangeId(self.flanges.len());
        self.flanges.push(FlangeDecl {
            element: element.to_string(),
            name: name.to_string(),
            domain: Domain::Rotational,
            kind: FlangeKind::Normal,
            connected: true,
            internal: true,
        });
        self.parent.push(id.0);
        id
    }

    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    fn union(&mut self, a: FlangeId, b: FlangeId) {
        let (ra, rb) = (self.find(a.0), self.find(b.0));
        if ra != rb {
            // keep ground (0) as the root of its class
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[hi] = lo;
        }
    }

    /// Two flanges of one rigid body (an inertia's flange_a and flange_b).
    pub fn rigid(&mut self, a: FlangeId, b: FlangeId) {
        self.union(a, b);
    }

    pub fn ground(&mut self, a: FlangeId) {
        self.union(a, GROUND);
    }

    pub fn add_mass(&mut self, a: FlangeId, m: f64, element: &str) {
        self.masses.push((a, m, element.to_string()));
    }

    /// A symmetric off-diagonal mass term between the nodes of `a` and `b` (kinetic energy
    /// `m_ab v_a v_b`). The element adding it must keep its own mass block positive definite.
    pub fn add_coupled_mass(&mut self, a: FlangeId, b: FlangeId, m_ab: f64) {
        self.coupled.push((a, b, m_ab));
    }

    pub fn constrain(&mut self, terms: Vec<(FlangeId, f64)>) {
        self.constraints.push(Constraint { terms });
    }

    /// Require `f` to appear in a connection: `finish` fails with `why`, naming the element and
    /// the flange, if it does not (a differential's output sides).
    pub fn require_connection(&mut self, f: FlangeId, why: &str) {
        self.required.push((f, why.to_string()));
    }

    /// Connect flanges named `"element.flange"`; `line` locates the connection in the file.
    pub fn connect(&mut self, names: &[String], line: usize) -> Result<()> {
        let err = |m: String| {
            Error::model(m)
                .with_file(&self.file)
                .with_line(line)
                .with_key("connections")
        };
        if names.len() < 2 {
            return Err(err("a connection needs at least two flanges".into()));
        }
        let mut ids = Vec::new();
        for n in names {
            let Some((el, fl)) = n.rsplit_once('.') else {
                return Err(err(format!("'{n}' is not of the form \"element.flange\"")));
            };
            let id = match self.by_name.get(&(el.to_string(), fl.to_string())) {
                Some(id) => *id,
                None => {
                    let known: Vec<&str> = self
                        .flanges
                        .iter()
                        .filter(|f| f.element == el && !f.internal)
                        .map(|f| f.name.as_str())
                        .collect();
                    return Err(if known.is_empty() {
                        err(format!("connection refers to undefined element '{el}'"))
                            .with_element(el)
                    } else {
                        err(format!(
                            "element '{el}' has no flange '{fl}' (its flanges: {})",
                            known.join(", ")
                        ))
                        .with_element(el)
                    });
                }
            };
            ids.push(id);
        }
        let d0 = self.flanges[ids[0].0].domain;
        for (id, n) in ids.iter().zip(names) {
            let f = &self.flanges[id.0];
            if f.domain != d0 {
                return Err(err(format!(
                    "cannot connect the {} flange '{n}' to the {} flange '{}'",
                    f.domain.describe(),
                    d0.describe(),
                    names[0]
                )));
            }
        }
        for id in &ids {
            self.flanges[id.0].connected = true;
        }
        for w in ids.windows(2) {
            self.union(w[0], w[1]);
        }
        Ok(())
    }

    pub fn is_connected(&self, f: FlangeId) -> bool {
        self.flanges[f.0].connected
    }

    /// Ground unconnected supports, number the nodes, eliminate the constraints.
    pub fn finish(mut self) -> Result<Network> {
        if let Some((f, why)) = self.required.iter().find(|(f, _)| !self.is_connected(*f)) {
            let d = &self.flanges[f.0];
            return Err(Error::model(format!(
                "flange '{}.{}' is not connected: {why}",
                d.element, d.name
            ))
            .with_file(&self.file)
            .with_element(&d.element));
        }
        for i in 1..self.flanges.len() {
            if self.flanges[i].kind == FlangeKind::Support && !self.flanges[i].connected {
                self.union(FlangeId(i), GROUND);
            }
        }
        let ground_root = self.find(0);
        let mut node_of = vec![None; self.flanges.len()];
        // node numbers in the order of each node's first flange
        let mut node_of_root = vec![usize::MAX; self.flanges.len()];
        let mut nn = 0;
        for (i, slot) in node_of.iter_mut().enumerate() {
            let r = self.find(i);
            if r == ground_root {
                continue;
            }
            if node_of_root[r] == usize::MAX {
                node_of_root[r] = nn;
                nn += 1;
            }
            *slot = Some(node_of_root[r]);
        }
        let mut m = vec![0.0; nn];
        for (f, mass, _) in &self.masses {
            if let Some(k) = node_of[f.0] {
                m[k] += mass;
            }
        }
        let mut node_flanges: Vec<Vec<String>> = vec![Vec::new(); nn];
        for (f, k) in self.flanges.iter().zip(&node_of) {
            if let Some(k) = k {
                node_flanges[*k].push(format!("{}.{}", f.element, f.name));
            }
        }
        let node_names: Vec<String> = node_flanges.iter().map(|v| v.join(" = ")).collect();
        // finite inertias can sum to infinity on one body (two of 1e308)
        if let Some(k) = m.iter().position(|x| !x.is_finite()) {
            let el = self.masses.iter().find(|(f, _, _)| node_of[f.0] == Some(k));
            let mut e = Error::model(format!(
                "the inertias on one body ({}) add up to {}: not a finite number",
                node_names[k], m[k]
            ))
            .with_file(&self.file);
            if let Some((_, _, name)) = el {
                e = e.with_element(name);
            }
            return Err(e);
        }
        let mut c = DMatrix::<f64>::zeros(self.constraints.len(), nn);
        for (r, con) in self.constraints.iter().enumerate() {
            for (f, coeff) in &con.terms {
                if let Some(k) = node_of[f.0] {
                    c[(r, k)] += coeff;
                }
            }
        }
        let t = eliminate(c, &m);
        let n = t.ncols();
        if n == 0 {
            return Err(Error::model(
                "the network has no degree of freedom: every flange is fixed",
            )
            .with_file(&self.file));
        }
        // T is sparse (a node's velocity is one DOF, or a few through a constraint): its rows'
        // nonzeros give M = T' diag(m) T (+ the coupled masses) in O(nonzeros), and M's
        // independent blocks are factorized one by one
        let trows: Vec<Vec<(usize, f64)>> = (0..nn)
            .map(|k| {
                (0..n)
                    .filter(|&j| t[(k, j)] != 0.0)
                    .map(|j| (j, t[(k, j)]))
                    .collect()
            })
            .collect();
        let mut pairs: Vec<(usize, usize, f64)> = (0..nn).map(|k| (k, k, m[k])).collect();
        for (a, b, mab) in &self.coupled {
            if let (Some(ka), Some(kb)) = (node_of[a.0], node_of[b.0]) {
                pairs.push((ka, kb, *mab));
                pairs.push((kb, ka, *mab));
            }
        }
        let mass = reduced_mass(&trows, &pairs, n);
        let dof_names = dof_names(&trows, &node_names, n);
        let Some(mass_inv) = block_inverse(&mass, &trows, &pairs) else {
            return Err(self.massless_error(&t, &m, &node_of, &mass));
        };
        Ok(Network {
            node_of,
            t,
            mass,
            mass_inv,
            dof_names,
            touched: std::cell::RefCell::new(Vec::new()),
            trows,
        })
    }

    /// Name the flanges and elements of the part of the network that has no inertia.
    fn massless_error(
        &self,
        t: &DMatrix<f64>,
        _m: &[f64],
        node_of: &[Option<usize>],
        mass: &DMatrix<f64>,
    ) -> Error {
        let eig = mass.clone().symmetric_eigen();
        let (jmin, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((0, &0.0));
        let z = eig.eigenvectors.column(jmin);
        let vz = t * z;
        let scale = vz.amax().max(1e-300);
        let mut flanges = Vec::new();
        let mut elements: Vec<String> = Vec::new();
        for (i, f) in self.flanges.iter().enumerate() {
            if let Some(k) = node_of[i] {
                if vz[k].abs() > 1e-9 * scale {
                    flanges.push(format!("{}.{}", f.element, f.name));
                    if !elements.contains(&f.element) {
                        elements.push(f.element.clone());
                    }
                }
            }
        }
        let mut e = Error::model(format!(
            "part of the network has no inertia: flanges {} can move without moving any inertia or mass (elements: {}). \
             Connect them to a body, fix them, or remove the element",
            flanges.join(", "),
            elements.join(", ")
        ))
        .with_file(&self.file);
        if let Some(el) = elements.first() {
            e = e.with_element(el);
        }
        e
    }
}

/// Gaussian elimination of `C v = 0`; returns `T` with `v = T u`. Pivots prefer massless nodes
/// and, among those, the largest coefficient.
fn eliminate(mut c: DMatrix<f64>, m: &[f64]) -> DMatrix<f64> {
    let (rows, nn) = c.shape();
    let mut pivot_of_row: Vec<(usize, usize)> = Vec::new(); // (row, col)
    let mut is_pivot = vec![false; nn];
    // A redundant constraint leaves rounding residue after elimination: judge a row by its
    // size before elimination, not after.
    let orig_max: Vec<f64> = (0..rows).map(|r| c.row(r).amax()).collect();
    for r in 0..rows {
        let rmax = c.row(r).amax();
        if rmax <= 1e-12 * orig_max[r] {
            continue;
        }
        let tol = 1e-12 * rmax;
        let mut best: Option<(usize, bool, f64)> = None;
        for j in 0..nn {
            let a = c[(r, j)].abs();
            if is_pivot[j] || a <= tol {
                continue;
            }
            let massless = m[j] == 0.0;
            let better = match best {
                None => true,
                Some((_, bm, ba)) => (massless && !bm) || (massless == bm && a > ba),
            };
            if better {
                best = Some((j, massless, a));
            }
        }
        let Some((p, _, _)) = best else { continue };
        let piv = c[(r, p)];
        for j in 0..nn {
            c[(r, j)] /= piv;
        }
        for r2 in 0..rows {
            if r2 != r {
                let f = c[(r2, p)];
                if f != 0.0 {
                    for j in 0..nn {
                        c[(r2, j)] -= f * c[(r, j)];
                    }
                    c[(r2, p)] = 0.0;
                }
            }
        }
        is_pivot[p] = true;
        pivot_of_row.push((r, p));
    }
    let free: Vec<usize> = (0..nn).filter(|j| !is_pivot[*j]).collect();
    let mut t = DMatrix::<f64>::zeros(nn, free.len());
    for (u, &j) in free.iter().enumerate() {
        t[(j, u)] = 1.0;
    }
    for &(r, p) in &pivot_of_row {
        for (u, &j) in free.iter().enumerate() {
            let x = -c[(r, j)];
            if x.abs() > 1e-15 {
                t[(p, u)] = x;
            }
        }
    }
    t
}

impl Network {
    pub fn n(&self) -> usize {
        self.t.ncols()
    }

    /// Relative velocity `v_b - v_a` of two flanges as a row over `u`.
    pub fn relative_row(&self, a: FlangeId, b: FlangeId) -> Row {
        self.row(b).minus(&self.row(a))
    }

    /// Velocity of a flange as a row over `u` (empty for ground).
    pub fn row(&self, f: FlangeId) -> Row {
        let Some(k) = self.node_of[f.0] else {
            return Row::default();
        };
        let mut row = Row::default();
        for &(j, x) in &self.trows[k] {
            row.idx.push(j);
            row.val.push(x);
        }
        self.touched.borrow_mut().extend(&row.idx);
        row
    }

    /// The independent velocities touched by rows since the last call, in increasing order.
    pub fn take_touched(&self) -> Vec<usize> {
        let mut idx = std::mem::take(&mut *self.touched.borrow_mut());
        idx.sort_unstable();
        idx.dedup();
        idx
    }
}

/// `M = T' mn T` from the nonzeros of T's rows and the entries `(k, l, mn_kl)` of the node
/// mass matrix, summed for `i <= j` and mirrored (exactly symmetric).
fn reduced_mass(
    trows: &[Vec<(usize, f64)>],
    pairs: &[(usize, usize, f64)],
    n: usize,
) -> DMatrix<f64> {
    let mut mass = DMatrix::<f64>::zeros(n, n);
    for &(k, l, mkl) in pairs {
        if mkl == 0.0 {
            continue;
        }
        for &(i, a) in &trows[k] {
            for &(j, b) in &trows[l] {
                if i <= j {
                    mass[(i, j)] += a * mkl * b;
                }
            }
        }
    }
    for j in 0..n {
        for i in 0..j {
            mass[(j, i)] = mass[(i, j)];
        }
    }
    mass
}

/// A readable name per DOF: the flanges of the first node that is that DOF alone.
fn dof_names(trows: &[Vec<(usize, f64)>], node_names: &[String], n: usize) -> Vec<String> {
    let mut names: Vec<Option<&String>> = vec![None; n];
    for (row, name) in trows.iter().zip(node_names) {
        if let [(j, c)] = row.as_slice() {
            if *c == 1.0 && names[*j].is_none() {
                names[*j] = Some(name);
            }
        }
    }
    (0..n)
        .map(|j| names[j].cloned().unwrap_or_else(|| format!("dof{j}")))
        .collect()
}

/// `M^-1` block by block: the DOFs that a node or a coupled mass links form one block, and M
/// has no entry between blocks. Each block's Cholesky factor is the full matrix's (the other
/// blocks add only zeros). None when a factor's diagonal falls below 1e-9 of the largest:
/// part of the network moves without inertia.
fn block_inverse(
    mass: &DMatrix<f64>,
    trows: &[Vec<(usize, f64)>],
    pairs: &[(usize, usize, f64)],
) -> Option<DMatrix<f64>> {
    let n = mass.nrows();
    let sets = pairs
        .iter()
        .map(|&(k, l, _)| trows[k].iter().chain(&trows[l]).map(|x| x.0));
    let groups = connected_groups(n, sets);
    if groups.iter().map(Vec::len).sum::<usize>() != n {
        return None;
    }
    let mut inv = DMatrix::<f64>::zeros(n, n);
    let mut diag = Vec::with_capacity(n);
    let mut blocks = Vec::with_capacity(groups.len());
    for cols in &groups {
        let b = DMatrix::from_fn(cols.len(), cols.len(), |r, c| mass[(cols[r], cols[c])]);
        let chol = b.cholesky()?;
        diag.extend(chol.l().diagonal().iter().copied());
        blocks.push(chol);
    }
    let dmax = diag.iter().fold(0.0f64, |m, x| m.max(*x));
    if !diag.iter().all(|x| *x > 1e-9 * dmax) {
        return None;
    }
    for (cols, chol) in groups.iter().zip(blocks) {
        let bi = chol.inverse();
        for (r, &i) in cols.iter().enumerate() {
            for (c, &j) in cols.iter().enumerate() {
                inv[(i, j)] = bi[(r, c)];
            }
        }
    }
    Some(inv)
}

/// The groups of indices `0..n` that the given sets link (two indices in one set are in one
/// group, transitively), each sorted, in the order of their smallest index; indices that no
/// set names are left out.
pub fn connected_groups<I, S>(n: usize, sets: I) -> Vec<Vec<usize>>
where
    I: IntoIterator<Item = S>,
    S: IntoIterator<Item = usize>,
{
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut named = vec![false; n];
    for set in sets {
        let mut first = None;
        for j in set {
            named[j] = true;
            let rj = root(&mut parent, j);
            match first {
                None => first = Some(rj),
                Some(r0) => {
                    let (a, b) = (r0.min(rj), r0.max(rj));
                    parent[b] = a;
                    first = Some(a);
                }
            }
        }
    }
    let mut slot = vec![usize::MAX; n];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (j, _) in named.iter().enumerate().filter(|(_, n)| **n) {
        let r = root(&mut parent, j);
        if slot[r] == usize::MAX {
            slot[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[slot[r]].push(j);
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gear_on_a_compliant_housing_keeps_the_housing_as_a_dof() {
        // shaft (J=1) -> gear ratio 3 with support = housing (J=5) -> massless output flange
        let mut b = NetBuilder::new("t");
        let s = b.flange("shaft", "flange", Domain::Rotational, FlangeKind::Normal);
        let h = b.flange("housing", "flange", Domain::Rotational, FlangeKind::Normal);
        let out = b.flange("gear", "flange_b", Domain::Rotational, FlangeKind::Normal);
        b.add_mass(s, 1.0, "shaft");
        b.add_mass(h, 5.0, "housing");
        // (v_s - v_h) - 3 (v_out - v_h) = 0
        b.constrain(vec![(s, 1.0), (h, 2.0), (out, -3.0)]);
        let net = b.finish().unwrap();
        assert_eq!(net.n(), 2);
        let r = net.row(out);
        let u = [3.0, 0.3]; // shaft, housing
        let expect = 0.3 + (3.0 - 0.3) / 3.0;
        assert!((r.dot(&u) - expect).abs() < 1e-15);
    }

    #[test]
    fn redundant_consistent_constraint_removes_no_dof() {
        // two gears of ratio 3 between the same shafts: one constraint is redundant
        let mut b = NetBuilder::new("t");
        let a = b.flange("A", "flange", Domain::Rotational, FlangeKind::Normal);
        let c = b.flange("B", "flange", Domain::Rotational, FlangeKind::Normal);
        b.add_mass(a, 1.0, "A");
        b.add_mass(c, 2.0, "B");
        b.constrain(vec![(a, 1.0), (c, -3.0)]);
        b.constrain(vec![(a, 0.1), (c, -0.3)]);
        let net = b.finish().unwrap();
        assert_eq!(net.n(), 1);
        let (ra, rb) = (net.row(a), net.row(c));
        assert!((ra.dot(&[1.0]) - 3.0 * rb.dot(&[1.0])).abs() < 1e-15);
    }

    #[test]
    fn coupled_mass_enters_both_off_diagonal_entries() {
        // two free nodes with masses 2 and 3 and a coupling 0.5: M = [[2, 0.5], [0.5, 3]];
        // the internal node cannot be named by a connection
        let mut b = NetBuilder::new("t");
        let a = b.flange("A", "flange", Domain::Rotational, FlangeKind::Normal);
        let q = b.internal_flange("A", "torus");
        b.add_mass(a, 2.0, "A");
        b.add_mass(q, 3.0, "A");
        b.add_coupled_mass(a, q, 0.5);
        assert!(b
            .connect(&["A.torus".into(), "A.flange".into()], 1)
            .is_err());
        let net = b.finish().unwrap();
        let (ia, iq) = (net.row(a).idx[0], net.row(q).idx[0]);
        assert_eq!(net.mass[(ia, ia)], 2.0);
        assert_eq!(net.mass[(iq, iq)], 3.0);
        assert_eq!(net.mass[(ia, iq)], 0.5);
        assert_eq!(net.mass[(iq, ia)], 0.5);
    }

    #[test]
    fn massless_part_is_named() {
        let mut b = NetBuilder::new("t.toml");
        let a = b.flange("J1", "flange_a", Domain::Rotational, FlangeKind::Normal);
        let _x = b.flange("spring", "flange_b", Domain::Rotational, FlangeKind::Normal);
        b.add_mass(a, 1.0, "J1");
        let e = b.finish().err().expect("must fail");
        assert!(e.message.contains("spring.flange_b"), "{e}");
    }

    #[test]
    fn connected_groups_link_transitively_and_leave_unnamed_indices_out() {
        let sets = vec![vec![5, 3], vec![6, 1], vec![3, 0], vec![4]];
        let groups = connected_groups(8, sets);
        assert_eq!(groups, vec![vec![0, 3, 5], vec![1, 6], vec![4]]);
    }

    /// A pseudo-random sequence (a 64-bit LCG) for test cases that need no statistics.
    struct Lcg(u64);

    impl Lcg {
        fn below(&mut self, n: usize) -> usize {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((self.0 >> 33) % n as u64) as usize
        }
    }

    /// The groups by a flood fill over the graph whose edges join neighbours within a set.
    fn groups_by_flood_fill(n: usize, sets: &[Vec<usize>]) -> Vec<Vec<usize>> {
        let mut edges = vec![Vec::new(); n];
        let mut named = vec![false; n];
        for set in sets {
            for &j in set {
                named[j] = true;
            }
            for w in set.windows(2) {
                edges[w[0]].push(w[1]);
                edges[w[1]].push(w[0]);
            }
        }
        let mut seen = vec![false; n];
        let mut groups = Vec::new();
        for start in (0..n).filter(|&j| named[j]) {
            if seen[start] {
                continue;
            }
            seen[start] = true;
            let (mut group, mut stack) = (Vec::new(), vec![start]);
            while let Some(j) = stack.pop() {
                group.push(j);
                for &k in &edges[j] {
                    if !seen[k] {
                        seen[k] = true;
                        stack.push(k);
                    }
                }
            }
            group.sort_unstable();
            groups.push(group);
        }
        groups
    }

    #[test]
    fn connected_groups_match_a_flood_fill() {
        let mut rng = Lcg(19);
        for _ in 0..200 {
            let n = 1 + rng.below(30);
            let sets: Vec<Vec<usize>> = (0..rng.below(12))
                .map(|_| (0..1 + rng.below(3)).map(|_| rng.below(n)).collect())
                .collect();
            assert_eq!(
                connected_groups(n, sets.clone()),
                groups_by_flood_fill(n, &sets),
                "n = {n}, sets {sets:?}"
            );
        }
    }

    /// The nonzeros `(DOF, coefficient)` of each node's row of `T`.
    type TRows = Vec<Vec<(usize, f64)>>;
    /// The entries `(node, node, mass)` of the node mass matrix.
    type NodeMasses = Vec<(usize, usize, f64)>;

    /// Five nodes over four DOFs in two blocks: a node on a differential's cage joins DOFs 0
    /// and 1, and a converter's fluid couples the nodes of DOFs 2 and 3.
    fn two_block_network() -> (TRows, NodeMasses) {
        let trows = vec![
            vec![(0, 1.0)],
            vec![(1, 1.0)],
            vec![(0, 0.5), (1, -0.25)],
            vec![(2, 1.0)],
            vec![(3, 1.0)],
        ];
        let mut pairs: NodeMasses = [2.0, 3.0, 1.5, 4.0, 0.7]
            .iter()
            .enumerate()
            .map(|(k, &m)| (k, k, m))
            .collect();
        pairs.extend([(3, 4, 0.9), (4, 3, 0.9)]);
        (trows, pairs)
    }

    /// `T` (node x DOF) and the node mass matrix as dense matrices.
    fn dense(
        trows: &[Vec<(usize, f64)>],
        pairs: &[(usize, usize, f64)],
        n: usize,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let nn = trows.len();
        let mut t = DMatrix::zeros(nn, n);
        for (k, row) in trows.iter().enumerate() {
            for &(j, c) in row {
                t[(k, j)] = c;
            }
        }
        let mut mn = DMatrix::zeros(nn, nn);
        for &(k, l, m) in pairs {
            mn[(k, l)] += m;
        }
        (t, mn)
    }

    #[test]
    fn reduced_mass_is_the_dense_product_and_exactly_symmetric() {
        let (trows, pairs) = two_block_network();
        let mass = reduced_mass(&trows, &pairs, 4);
        let (t, mn) = dense(&trows, &pairs, 4);
        let expect = t.transpose() * mn * t;
        assert!((&mass - &expect).amax() < 1e-14, "{mass} vs {expect}");
        assert_eq!(mass, mass.transpose());
        // an ideal gear of ratio 3: J1 + J2 / 3^2
        let gear = vec![vec![(0, 1.0)], vec![(0, 1.0 / 3.0)]];
        let m = reduced_mass(&gear, &[(0, 0, 2.0), (1, 1, 9.0)], 1);
        assert!((m[(0, 0)] - 3.0).abs() < 1e-15, "{m}");
    }

    #[test]
    fn block_inverse_is_the_dense_inverse() {
        let (trows, pairs) = two_block_network();
        let mass = reduced_mass(&trows, &pairs, 4);
        let inv = block_inverse(&mass, &trows, &pairs).expect("positive definite");
        let dense_inv = mass.clone().try_inverse().expect("regular");
        assert!((&inv - &dense_inv).amax() < 1e-14, "{inv} vs {dense_inv}");
        assert!((&inv * &mass - DMatrix::identity(4, 4)).amax() < 1e-14);
        // no entry between the blocks {0, 1} and {2, 3}
        for (i, j) in [(0, 2), (0, 3), (1, 2), (1, 3)] {
            assert_eq!((inv[(i, j)], inv[(j, i)]), (0.0, 0.0));
        }
    }

    #[test]
    fn block_inverse_refuses_a_dof_without_inertia() {
        let free = vec![vec![(0, 1.0)], vec![(1, 1.0)]];
        let inverse = |m1: f64| {
            let pairs = [(0, 0, 1.0), (1, 1, m1)];
            block_inverse(&reduced_mass(&free, &pairs, 2), &free, &pairs)
        };
        assert!(inverse(0.0).is_none());
        // Cholesky diagonals sqrt(m): the limit 1e-9 of the largest is a mass ratio of 1e-18
        assert!(inverse(1e-17).is_some());
        assert!(inverse(1e-19).is_none());
        // a DOF that no mass term names
        let pairs = [(0, 0, 1.0)];
        let mass = reduced_mass(&free, &pairs, 2);
        assert!(block_inverse(&mass, &free, &pairs).is_none());
    }

    #[test]
    fn elimination_satisfies_the_constraints_and_keeps_bodies_as_dofs() {
        // nodes: 0 and 3 are massless gear flanges, 1, 2 and 4 bodies; a gear 0 = 2.5 * 1, a
        // planetary-like 3 = 0.4 * 2 + 0.6 * 4, and a redundant multiple of the gear
        let m = [0.0, 1.0, 2.0, 0.0, 3.0];
        let c = DMatrix::from_row_slice(
            3,
            5,
            &[
                1.0, -2.5, 0.0, 0.0, 0.0, //
                0.0, 0.0, -0.4, 1.0, -0.6, //
                2.0, -5.0, 0.0, 0.0, 0.0,
            ],
        );
        let t = eliminate(c.clone(), &m);
        assert_eq!(t.ncols(), 5 - c.rank(1e-12));
        assert!((&c * &t).amax() < 1e-14, "{}", &c * &t);
        assert_eq!(t.rank(1e-12), t.ncols());
        // the bodies' velocities are the DOFs themselves
        for k in [1, 2, 4] {
            let row: Vec<f64> = t.row(k).iter().copied().collect();
            assert_eq!(row.iter().filter(|x| **x != 0.0).count(), 1, "{row:?}");
            assert!(row.contains(&1.0), "{row:?}");
        }
    }
}
