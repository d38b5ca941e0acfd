//! The hybrid system: network dynamics within a mode, root functions, and the event iteration
//! that settles the friction modes (DESIGN.md, "Hybrid integration").
//!
//! State `y = [u | element states | angles asked for as outputs]`. The energy audit's
//! integrals are quadratures kept outside the integrator's state (see `simulate.rs`).
//! Within a mode with stuck rows `G` (the slip rows of stuck friction elements) and
//! `W = M^-1`:
//!
//! ```text
//! S   = G W G'              lam = S^-1 G W f          (torques carried by stuck elements)
//! u'  = W (f - G' lam) = A f,   A = W - W G' S^-1 G W
//! ```
//!
//! `A` and `P = W G' S^-1` are formed once per mode change, so the right-hand side is two
//! matrix-vector products and no allocation. A multistep integrator keeps `G u = 0` exactly
//! (it is linear in `u`), so no drift correction is needed.

use crate::elements::{Ctx, Element};
use crate::error::{Error, Result};
use crate::elements::friction::{Friction, Kind, Mode};
use crate::jacobian::{color_columns, column_rows, fd_step, Block, SparseCols};
use crate::elements::lossy_gear::LossyGear;
use crate::network::Row;
use crate::signals::Signals;
use nalgebra::DMatrix;
use std::cell::RefCell;

/// Where an output column comes from.
#[derive(Debug, Clone)]
pub enum OutputSrc {
    Element(usize, usize),
    Friction(usize, usize),
    /// An integrated angle or position (an extra state, `d/dt = row . u`).
    Quad(usize),
    Signal(usize),
    Gear(usize, usize),
}

/// A constraint row of the current mode: the mesh of a lossy gear (always active), the lock
/// of a stuck lossy gear, or a stuck friction element.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Active {
    Mesh(usize),
    Lock(usize),
    Fric(usize),
}

#[derive(Clone)]
struct Workspace {
    f: Vec<f64>,
    sig: Vec<f64>,
    lam: Vec<f64>,
    /// Multipliers of the active rows, in the order of `System::active`.
    lam_act: Vec<f64>,
    /// Per lossy gear: `tau_a` (mesh multiplier), `tau_loss`, and the loop's `alpha`, `beta`.
    tau_a: Vec<f64>,
    loss: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    /// The loss loop's matrix and right-hand side (ng x ng, ng).
    kmat: Vec<f64>,
    krhs: Vec<f64>,
    /// Margin lines `(slope, intercept)` in the split parameter of a redundant stuck row, and
    /// their groups `(start, len)` (capacity reserved: no allocation in the rhs).
    lines: Vec<(f64, f64)>,
    groups: Vec<(usize, usize)>,
    dy: Vec<f64>,
    // finite-difference Jacobian
    yp: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    base: Vec<f64>,
    base_t: f64,
    has_base: bool,
    /// Passed to the elements as `Ctx::derivs` by `forces` (see `eval_forces_only`).
    derivs: bool,
    /// The cached base is the full rhs (lossy gears sliding), not the forces.
    base_full: bool,
    rhs_count: usize,
    /// (t, segment start) of the signal values in `sig`: the Jacobian sweep, the root
    /// functions and the outputs evaluate many times at one instant.
    sig_at: (f64, f64),
}

impl Workspace {
    fn signals(&mut self, signals: &Signals, t: f64, t_seg: f64) {
        if self.sig_at != (t, t_seg) {
            signals.eval(t, t_seg, &mut self.sig);
            self.sig_at = (t, t_seg);
        }
    }
}

pub struct System {
    pub n_u: usize,
    pub n_y: usize,
    pub elements: Vec<Box<dyn Element>>,
    pub frictions: Vec<Friction>,
    pub gears: Vec<LossyGear>,
    pub signals: Signals,
    elem_off: Vec<usize>,
    elem_root_off: Vec<usize>,
    /// The elements that declare root functions.
    root_elems: Vec<usize>,
    fric_root_off: usize,
    gear_root_off: usize,
    n_roots_real: usize,
    probes: Vec<Row>,
    probe_starts: Vec<f64>,
    off_probe: usize,
    energy_audit: bool,
    mass: DMatrix<f64>,
    minv: DMatrix<f64>,
    active: Vec<Active>,
    g_stuck: DMatrix<f64>,
    a_mat: DMatrix<f64>,
    /// `A` by columns without its zeros (`u' = A f` costs its nonzeros, not `n^2`).
    a_sparse: SparseCols,
    /// Per column `j` of `y`, the rows of the forces and state derivatives that `y_j` can
    /// change (structure from the elements' rows), and the columns grouped so that no two in a
    /// group share a row: one force evaluation per group gives all their Jacobian columns
    /// (Curtis, Powell and Reid, J. Inst. Maths Applics 13, 1974).
    col_rows: Vec<Vec<usize>>,
    colors: Vec<Vec<usize>>,
    proj: DMatrix<f64>,
    /// `A h_j` and `P' h_j` per lossy gear (the loss rows through the mode's projection).
    ah: DMatrix<f64>,
    ph: DMatrix<f64>,
    /// Active-row index of each gear's mesh and lock, and of each friction element.
    mesh_pos: Vec<usize>,
    lock_pos: Vec<Option<usize>>,
    fric_pos: Vec<Option<usize>>,
    /// A stuck row implied by the others (two elements locking one motion): its position in
    /// `active` and its coefficients over the basis rows, `g_r = sum_k coef_k g_k`.
    redundant: Option<(usize, Vec<f64>)>,
    pub t_seg: f64,
    pub outputs: Vec<(String, OutputSrc)>,
    /// Whether some output needs the rhs (accelerations, stuck torques): else an output row
    /// costs one interpolation and the outputs themselves.
    outputs_need_rhs: bool,
    ws: RefCell<Workspace>,
    /// A readable name per independent velocity (the flanges of its node), for messages.
    pub dof_names: Vec<String>,
}

/// What an event changed.
pub struct EventOutcome {
    pub changes: Vec<String>,
    /// Kinetic energy removed by the projection onto new stuck constraints (J).
    pub ke_loss: f64,
}

pub struct SystemParts {
    pub elements: Vec<Box<dyn Element>>,
    pub frictions: Vec<Friction>,
    pub gears: Vec<LossyGear>,
    pub signals: Signals,
    pub mass: DMatrix<f64>,
    pub minv: DMatrix<f64>,
    pub probes: Vec<(Row, f64)>,
    pub energy_audit: bool,
    pub dof_names: Vec<String>,
    /// Per element, then per friction element: the independent velocities it reads and loads.
    pub deps: Vec<Vec<usize>>,
}

impl Clone for System {
    fn clone(&self) -> Self {
        System {
            n_u: self.n_u,
            n_y: self.n_y,
            elements: self.elements.iter().map(|e| e.clone_box()).collect(),
            frictions: self.frictions.clone(),
            gears: self.gears.clone(),
            signals: self.signals.clone(),
            elem_off: self.elem_off.clone(),
            elem_root_off: self.elem_root_off.clone(),
            root_elems: self.root_elems.clone(),
            fric_root_off: self.fric_root_off,
            gear_root_off: self.gear_root_off,
            n_roots_real: self.n_roots_real,
            probes: self.probes.clone(),
            probe_starts: self.probe_starts.clone(),
            off_probe: self.off_probe,
            energy_audit: self.energy_audit,
            mass: self.mass.clone(),
            minv: self.minv.clone(),
            active: self.active.clone(),
            g_stuck: self.g_stuck.clone(),
            a_mat: self.a_mat.clone(),
            a_sparse: self.a_sparse.clone(),
            col_rows: self.col_rows.clone(),
            colors: self.colors.clone(),
            proj: self.proj.clone(),
            ah: self.ah.clone(),
            ph: self.ph.clone(),
            mesh_pos: self.mesh_pos.clone(),
            lock_pos: self.lock_pos.clone(),
            fric_pos: self.fric_pos.clone(),
            redundant: self.redundant.clone(),
            t_seg: self.t_seg,
            outputs: self.outputs.clone(),
            outputs_need_rhs: self.outputs_need_rhs,
            ws: RefCell::new(self.ws.borrow().clone()),
            dof_names: self.dof_names.clone(),
        }
    }
}

impl System {
    pub fn new(p: SystemParts) -> System {
        let n_u = p.mass.nrows();
        let mut off = n_u;
        let mut elem_off = Vec::new();
        let mut elem_root_off = Vec::new();
        let mut roff = 0;
        for e in &p.elements {
            elem_off.push(off);
            off += e.n_states();
            elem_root_off.push(roff);
            roff += e.n_roots();
        }
        // one past the last element: element e's states are elem_off[e]..[e + 1] (no virtual
        // call per element and evaluation), its roots elem_root_off[e]..[e + 1]
        elem_off.push(off);
        elem_root_off.push(roff);
        let root_elems = (0..p.elements.len())
            .filter(|&e| p.elements[e].n_roots() > 0)
            .collect();
        let fric_root_off = roff;
        // states owned by friction elements (the wet clutch's pressure and film)
        let mut frictions = p.frictions;
        for fr in frictions.iter_mut() {
            fr.state_off = off;
            off += fr.n_states();
        }
        // integrated outputs (angles, positions) are states too: one interpolation per output
        // row then gives them, and they cost the Newton system little
        let off_probe = off;
        off += p.probes.len();
        roff += 3 * frictions.len();
        let gear_root_off = roff;
        roff += 3 * p.gears.len();
        let nf = frictions.len();
        let ng = p.gears.len();
        let ns = p.signals.len();
        let mut sys = System {
            n_u,
            n_y: off,
            elements: p.elements,
            frictions,
            gears: p.gears,
            signals: p.signals,
            elem_off,
            elem_root_off,
            root_elems,
            fric_root_off,
            gear_root_off,
            n_roots_real: roff,
            probes: p.probes.iter().map(|(r, _)| r.clone()).collect(),
            probe_starts: p.probes.iter().map(|(_, s)| *s).collect(),
            off_probe,
            energy_audit: p.energy_audit,
            a_mat: p.minv.clone(),
            a_sparse: SparseCols::default(),
            col_rows: Vec::new(),
            colors: Vec::new(),
            proj: DMatrix::zeros(n_u, 0),
            g_stuck: DMatrix::zeros(0, n_u),
            mass: p.mass,
            minv: p.minv,
            active: Vec::new(),
            ah: DMatrix::zeros(n_u, ng),
            ph: DMatrix::zeros(0, ng),
            mesh_pos: Vec::new(),
            lock_pos: vec![None; ng],
            fric_pos: vec![None; nf],
            redundant: None,
            t_seg: f64::NEG_INFINITY,
            outputs: Vec::new(),
            outputs_need_rhs: false,
            ws: RefCell::new(Workspace {
                f: vec![0.0; n_u],
                sig: vec![0.0; ns],
                lam: vec![0.0; nf],
                lam_act: vec![0.0; nf + 2 * ng],
                tau_a: vec![0.0; ng],
                loss: vec![0.0; ng],
                alpha: vec![0.0; ng],
                beta: vec![0.0; ng],
                kmat: vec![0.0; ng * ng],
                krhs: vec![0.0; ng],
                lines: Vec::with_capacity(4 * nf + 8 * ng),
                groups: Vec::with_capacity(2 * nf + 4 * ng),
                dy: vec![0.0; off],
                yp: vec![0.0; off],
                f0: vec![0.0; off],
                f1: vec![0.0; off],
                base: vec![0.0; off],
                base_t: 0.0,
                has_base: false,
                derivs: true,
                base_full: false,
                rhs_count: 0,
                sig_at: (f64::NAN, f64::NAN),
            }),
            dof_names: p.dof_names,
        };
        sys.col_rows = sys.structure(&p.deps);
        sys.colors = color_columns(&sys.col_rows, sys.n_y);
        // the meshes of lossy gears are active rows in every mode; a gear starts stuck
        let locked: Vec<usize> = (0..ng).collect();
        if sys.set_stuck(Vec::new(), locked, 0.0).is_err() {
            // dependent rows at build time are reported by the first event
            sys.active.clear();
        }
        sys.a_sparse = SparseCols::of(&sys.a_mat);
        sys
    }

    /// Mesh rows of the lossy gears over `u` (constraints on the initial speeds).
    pub fn mesh_rows(&self) -> Vec<(String, Row)> {
        self.gears
            .iter()
            .map(|g| (g.name.clone(), g.mesh.clone()))
            .collect()
    }

    fn gears_sliding(&self) -> bool {
        self.gears
            .iter()
            .any(|g| matches!(g.mode, Mode::Forward | Mode::Backward))
    }

    /// Number of root functions handed to the integrator (at least one).
    pub fn n_roots(&self) -> usize {
        self.n_roots_real.max(1)
    }

    pub fn rhs_count(&self) -> usize {
        self.ws.borrow().rhs_count
    }

    /// Initial state at `t0`: velocities `u0` and the element states' start values (an
    /// actuator that starts steady needs its command, i.e. the signals at `t0`).
    pub fn initial_state(&self, t0: f64, u0: &[f64]) -> Vec<f64> {
        let mut sig = vec![0.0; self.signals.len()];
        self.signals.eval(t0, t0, &mut sig);
        let mut y = vec![0.0; self.n_y];
        y[..self.n_u].copy_from_slice(u0);
        for (e, el) in self.elements.iter().enumerate() {
            el.init_states_at(u0, &mut y[self.elem_states(e)]);
        }
        for fr in &self.frictions {
            let o = fr.state_off;
            fr.init_states(&sig, &mut y[o..o + fr.n_states()]);
        }
        y[self.off_probe..self.off_probe + self.probes.len()].copy_from_slice(&self.probe_starts);
        y
    }

    /// Number of quadratures: (dissipated, source work, sum of |source work|).
    pub fn n_quad(&self) -> usize {
        3
    }

    pub fn initial_quads(&self) -> Vec<f64> {
        vec![0.0; 3]
    }

    /// Integrands of the energy quadratures at `(t, y)`. They feed nothing back into the
    /// dynamics, so they are integrated outside the BDF state, by Gauss-Legendre on its dense
    /// output.
    pub fn quad_rates(&self, t: f64, y: &[f64], q: &mut [f64]) {
        let u = &y[..self.n_u];
        let np = 0;

        let ws = &mut *self.ws.borrow_mut();
        ws.signals(&self.signals, t, self.t_seg);
        let (mut diss, mut src, mut src_abs) = (0.0, 0.0, 0.0);
        if self.energy_audit && self.gears_sliding() {
            ws.has_base = false;
            let mut dy = std::mem::take(&mut ws.dy);
            self.eval_forces_only(t, y, &mut dy, ws);
            ws.dy = dy;
            for (j, g) in self.gears.iter().enumerate() {
                if matches!(g.mode, Mode::Forward | Mode::Backward) {
                    diss += ws.loss[j] * g.h.dot(u);
                }
            }
        }
        if self.energy_audit {
            let ctx = Ctx {
                t,
                u,
                ud: &[],
                sig: &ws.sig,
                derivs: true,
            };
            for (e, el) in self.elements.iter().enumerate() {
                let p = el.power(&ctx, &y[self.elem_states(e)]);
                diss += p.dissipated;
                src += p.source;
                src_abs += p.source.abs();
            }
            for fr in &self.frictions {
                if matches!(fr.mode, Mode::Forward | Mode::Backward) {
                    let v = fr.g.dot(u);
                    diss += fr.sliding_torque(v, &ws.sig, fr.xs(y)) * v;
                }
            }
        }
        q[np] = diss;
        q[np + 1] = src;
        q[np + 2] = src_abs;
    }

    pub fn kinetic_energy(&self, u: &[f64]) -> f64 {
        let n = self.n_u;
        let mut e = 0.0;
        for j in 0..n {
            for i in 0..n {
                e += u[i] * self.mass[(i, j)] * u[j];
            }
        }
        0.5 * e
    }

    pub fn stored_energy(&self, y: &[f64]) -> f64 {
        self.elements
            .iter()
            .enumerate()
            .map(|(e, el)| el.stored_energy(&y[self.elem_states(e)]))
            .sum()
    }

    /// (dissipated, source work, |source| work) so far, from the quadratures.
    pub fn energy_states(&self, q: &[f64]) -> Option<[f64; 3]> {
        let o = 0;
        self.energy_audit.then(|| [q[o], q[o + 1], q[o + 2]])
    }

    pub fn set_energy_audit(&mut self, on: bool) {
        self.energy_audit = on;
    }

    /// The in-mode right-hand side. Fills `ws.sig`, `ws.lam` as by-products.
    /// Generalized forces `f` into `ws.f` and the derivatives of the element states into
    /// `dy[n_u..]` (unless `ws.derivs` is false, see `eval_forces_only`): everything of the rhs
    /// but the mode's projection `u' = A f`.
    fn forces(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        let n = self.n_u;
        ws.signals(&self.signals, t, self.t_seg);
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
            if matches!(fr.mode, Mode::Forward | Mode::Backward) {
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
    fn add_a_times(&self, x: &[f64], out: &mut [f64]) {
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                self.a_sparse.add_column(j, xj, out);
            }
        }
    }

    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        let n = self.n_u;
        self.forces(t, y, dy, ws);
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
    fn eval_forces_only(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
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
    fn split_redundant(&self, y: &[f64], ws: &mut Workspace) {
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
                    if fr.kind != Kind::OneWayClutch {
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
    fn gear_losses(&self, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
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

    /// Jacobian-vector product by finite differences of the forces:
    /// `J v = [A df; dx'] / e` with `df = f(y + e v) - f(y)`. The base `f(y)` is cached across
    /// the column sweep of one Jacobian, and `A df` skips the zeros of `df` (a unit column
    /// touches only the elements on one DOF or state), so a dense Jacobian costs O(n^2), not
    /// O(n^3).
    pub fn jac_mul(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64]) {
        let n = self.n_u;
        let ws = &mut *self.ws.borrow_mut();
        if self.gears_sliding() {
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

    /// The rows of `[f; x']` each column of `y` reaches (see `jacobian.rs`).
    fn structure(&self, deps: &[Vec<usize>]) -> Vec<Vec<usize>> {
        let ne = self.elements.len();
        let mut blocks: Vec<Block> = Vec::with_capacity(ne + self.frictions.len());
        for (e, deps) in deps.iter().enumerate().take(ne) {
            blocks.push(Block {
                deps,
                states: self.elem_states(e),
            });
        }
        for (i, fr) in self.frictions.iter().enumerate() {
            let o = fr.state_off;
            blocks.push(Block {
                deps: &deps[ne + i],
                states: o..o + fr.n_states(),
            });
        }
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
        if self.gears_sliding() {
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

    fn jacobian_dense(&self, t: f64, y: &[f64], jac: &mut [f64], ws: &mut Workspace) {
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

    /// The column groups of `jacobian.rs`: force evaluations per Jacobian besides the base one.
    pub fn jacobian_groups(&self) -> usize {
        self.colors.len()
    }

    /// The structural pattern of [`System::jacobian`] in the current mode (row-major).
    pub fn jacobian_pattern(&self, pat: &mut [bool]) {
        let ny = self.n_y;
        if self.gears_sliding() {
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
    fn jac_mul_full(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64], ws: &mut Workspace) {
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

    pub fn roots(&self, t: f64, y: &[f64], r: &mut [f64]) {
        let ws = &mut *self.ws.borrow_mut();
        ws.has_base = false;
        if self.n_roots_real == 0 {
            r[0] = 1.0;
            return;
        }
        // the multipliers (stuck torques, gear mesh torques) need all the forces; otherwise
        // the roots need the velocities, states and signals only
        if !self.active.is_empty() {
            let mut dy = std::mem::take(&mut ws.dy);
            self.eval_forces_only(t, y, &mut dy, ws);
            ws.dy = dy;
        } else {
            ws.signals(&self.signals, t, self.t_seg);
        }
        let u = &y[..self.n_u];
        let ctx = Ctx {
            t,
            u,
            ud: &[],
            sig: &ws.sig,
            derivs: true,
        };
        for &e in &self.root_elems {
            let el = &self.elements[e];
            let (ro, ro1) = (self.elem_root_off[e], self.elem_root_off[e + 1]);
            el.roots(&ctx, &y[self.elem_states(e)], &mut r[ro..ro1]);
        }
        for (i, fr) in self.frictions.iter().enumerate() {
            let ro = self.fric_root_off + 3 * i;
            fr.roots(
                fr.g.dot(u),
                ws.lam[i],
                &ws.sig,
                fr.xs(y),
                &mut r[ro..ro + 3],
            );
        }
        for (j, g) in self.gears.iter().enumerate() {
            let ro = self.gear_root_off + 3 * j;
            g.roots(g.g.dot(u), ws.tau_a[j], ws.loss[j], &mut r[ro..ro + 3]);
        }
    }

    /// The states of element `e` in `y`.
    #[inline]
    fn elem_states(&self, e: usize) -> std::ops::Range<usize> {
        self.elem_off[e]..self.elem_off[e + 1]
    }

    /// Which element owns root `idx` (for messages).
    pub fn root_owner(&self, idx: usize) -> String {
        if idx >= self.gear_root_off {
            if let Some(g) = self.gears.get((idx - self.gear_root_off) / 3) {
                return g.name.clone();
            }
        }
        if idx >= self.fric_root_off {
            let i = (idx - self.fric_root_off) / 3;
            if let Some(f) = self.frictions.get(i) {
                return f.name.clone();
            }
        }
        for (e, el) in self.elements.iter().enumerate() {
            let ro = self.elem_root_off[e];
            if idx >= ro && idx < ro + el.n_roots() {
                return el.name().to_string();
            }
        }
        String::from("?")
    }

    /// Form `A`, `P` and the loss projections for the active rows: every gear mesh, the locks of
    /// the gears in `locked`, the stuck friction elements in `stuck`.
    fn set_stuck(&mut self, stuck: Vec<usize>, locked: Vec<usize>, t: f64) -> Result<()> {
        let n = self.n_u;
        let ng = self.gears.len();
        let mut active: Vec<Active> = (0..ng).map(Active::Mesh).collect();
        active.extend(locked.iter().map(|&j| Active::Lock(j)));
        active.extend(stuck.iter().map(|&i| Active::Fric(i)));
        self.mesh_pos = (0..ng).collect();
        self.lock_pos = vec![None; ng];
        self.fric_pos = vec![None; self.frictions.len()];
        for (k, a) in active.iter().enumerate() {
            match *a {
                Active::Lock(j) => self.lock_pos[j] = Some(k),
                Active::Fric(i) => self.fric_pos[i] = Some(k),
                Active::Mesh(_) => {}
            }
        }
        let k = active.len();
        let mut hmat = DMatrix::zeros(n, ng);
        for (j, g) in self.gears.iter().enumerate() {
            for (&c, &v) in g.h.idx.iter().zip(&g.h.val) {
                hmat[(c, j)] = v;
            }
        }
        self.redundant = None;
        if k == 0 {
            self.a_mat.copy_from(&self.minv);
            self.proj = DMatrix::zeros(n, 0);
            self.g_stuck = DMatrix::zeros(0, n);
            self.active = active;
            self.a_sparse = SparseCols::of(&self.a_mat);
            self.ah = &self.a_mat * &hmat;
            self.ph = DMatrix::zeros(0, ng);
            return Ok(());
        }
        let mut g = DMatrix::zeros(k, n);
        for (r, a) in active.iter().enumerate() {
            let row = self.active_row(*a);
            for (&j, &c) in row.idx.iter().zip(&row.val) {
                g[(r, j)] = c;
            }
        }
        let wgt = &self.minv * g.transpose();
        let s = &g * &wgt;
        // A basis of the active rows; a row the others imply is redundant (its multiplier is
        // the split parameter of `split_redundant`). Two or more such rows are not supported.
        let mut basis: Vec<usize> = Vec::new();
        let mut red: Vec<usize> = Vec::new();
        for r in 0..k {
            basis.push(r);
            if chol_of(&s, &basis).is_none() {
                basis.pop();
                red.push(r);
            }
        }
        if red.len() > 1 || basis.is_empty() {
            let names = active
                .iter()
                .map(|a| self.active_name(*a).to_string())
                .collect::<Vec<_>>()
                .join(", ");
            let first = self.active_name(active[red[0]]).to_string();
            return Err(Error::solver(
                t,
                format!(
                    "stuck elements {names} lock the same motion more than twice (their constraints \
                     are dependent more than once), so the torque split between them is undetermined"
                ),
            )
            .with_element(&first));
        }
        let chol = chol_of(&s, &basis).ok_or_else(|| {
            Error::solver(t, "the stuck constraints cannot be factorized".to_string())
                .with_element(self.active_name(active[0]))
        })?;
        let gb = DMatrix::from_fn(basis.len(), n, |i, j| g[(basis[i], j)]);
        let gw = &gb * &self.minv; // G_B W (W is symmetric)
                                   // P_B = W G_B' S_B^-1  (n x |B|), expanded to all active rows (zero columns for `red`)
        let pb = chol.solve(&gw).transpose();
        let mut proj = DMatrix::zeros(n, k);
        for (c, &r) in basis.iter().enumerate() {
            proj.set_column(r, &pb.column(c));
        }
        self.redundant = red.first().map(|&r| {
            // g_r = sum_b coef_b g_b: coef_B = S_B^-1 S[B, r]
            let sbr = nalgebra::DVector::from_fn(basis.len(), |i, _| s[(basis[i], r)]);
            let cb = chol.solve(&sbr);
            let mut coef = vec![0.0; k];
            for (c, &b) in basis.iter().enumerate() {
                coef[b] = cb[c];
            }
            (r, coef)
        });
        // A = W - W G' S^-1 G W = W - P (G W)
        self.a_mat = &self.minv - &pb * &gw;
        self.ah = &self.a_mat * &hmat;
        self.ph = proj.transpose() * &hmat;
        self.proj = proj;
        self.g_stuck = g;
        self.active = active;
        self.a_sparse = SparseCols::of(&self.a_mat);
        Ok(())
    }

    /// The constraint rows of the current mode over `u`: the lossy gears' meshes and locks and
    /// the stuck friction elements' slip rows.
    pub fn constraint_rows(&self) -> Vec<&Row> {
        self.active.iter().map(|a| self.active_row(*a)).collect()
    }

    fn active_row(&self, a: Active) -> &Row {
        match a {
            Active::Mesh(j) => &self.gears[j].mesh,
            Active::Lock(j) => &self.gears[j].h,
            Active::Fric(i) => &self.frictions[i].g,
        }
    }

    fn active_name(&self, a: Active) -> &str {
        match a {
            Active::Mesh(j) | Active::Lock(j) => &self.gears[j].name,
            Active::Fric(i) => &self.frictions[i].name,
        }
    }

    /// Evaluate the rhs at `(t, y)`: the constraint torques per friction element, the rhs, and
    /// per lossy gear `(tau_a, tau_loss)`.
    fn lambdas(&self, t: f64, y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<(f64, f64)>) {
        let ws = &mut *self.ws.borrow_mut();
        ws.has_base = false;
        let mut dy = vec![0.0; self.n_y];
        self.eval(t, y, &mut dy, ws);
        let gl = ws
            .tau_a
            .iter()
            .zip(&ws.loss)
            .map(|(a, l)| (*a, *l))
            .collect();
        (ws.lam.clone(), dy, gl)
    }

    /// Pick the driving side of every sliding lossy gear so that it agrees with the `tau_a` it
    /// produces (msl_cases.md §3.4: solve for both assumptions, keep the consistent one).
    fn settle_quadrants(&mut self, t: f64, y: &[f64]) -> Result<()> {
        let n = self.n_u;
        let ng = self.gears.len();
        for _ in 0..(2 * ng + 2) {
            let (_, _, gl) = self.lambdas(t, y);
            let mut flipped = false;
            for (j, g) in self.gears.iter_mut().enumerate() {
                if !matches!(g.mode, Mode::Forward | Mode::Backward) {
                    continue;
                }
                let te = g.tau_eta(g.g.dot(&y[..n]), gl[j].0);
                let tol = 1e-9 * (1.0 + gl[j].0.abs() + gl[j].1.abs());
                let ok = if g.a_drives { te >= -tol } else { te <= tol };
                if !ok {
                    g.a_drives = !g.a_drives;
                    flipped = true;
                }
            }
            if !flipped {
                return Ok(());
            }
        }
        let names: Vec<&str> = self.gears.iter().map(|g| g.name.as_str()).collect();
        Err(Error::solver(
            t,
            format!(
                "the driving side of the lossy gears {} cannot be decided (no consistent choice of the loss quadrants)",
                names.join(", ")
            ),
        )
        .with_element(names.first().copied().unwrap_or("?")))
    }

    /// Settle the friction modes at an event at `t` and make `y` consistent with them.
    /// `initial`: the first call, where no previous mode exists (MSL mode = unknown).
    /// `fired`: the root that stopped the integrator, if any. A stuck element whose capacity
    /// root fired breaks away even when, at the located instant, its torque sits a rounding
    /// error inside the capacity (else the root would fire again and again at the same time).
    pub fn handle_event(
        &mut self,
        t: f64,
        y: &mut [f64],
        initial: bool,
        fired: Option<usize>,
    ) -> Result<EventOutcome> {
        let fired_fric = fired
            .filter(|&i| {
                i >= self.fric_root_off && i < self.fric_root_off + 3 * self.frictions.len()
            })
            .map(|i| ((i - self.fric_root_off) / 3, (i - self.fric_root_off) % 3));
        let fired_gear = fired
            .filter(|&i| i >= self.gear_root_off && i < self.gear_root_off + 3 * self.gears.len())
            .map(|i| ((i - self.gear_root_off) / 3, (i - self.gear_root_off) % 3));
        let n = self.n_u;
        // mode codes before the event use the signals' left limits
        let mut sig = vec![0.0; self.signals.len()];
        self.signals
            .eval(t, if initial { t } else { self.t_seg }, &mut sig);
        let old: Vec<Mode> = self.frictions.iter().map(|f| f.mode).collect();
        let old_codes: Vec<f64> = self
            .frictions
            .iter()
            .map(|f| f.mode_code(&sig, f.xs(y)))
            .collect();
        let old_gear: Vec<Mode> = self.gears.iter().map(|g| g.mode).collect();
        self.t_seg = t;
        self.signals.eval(t, t, &mut sig);
        // A normal force exactly 0 at the event engages or not by its right limit (a ramp
        // that starts here engages now, not one root later at the same instant).
        let mut sig_right = vec![0.0; sig.len()];
        self.signals
            .eval(t + 1e-12 * t.abs().max(1.0), t, &mut sig_right);
        let scale = 1.0 + y[..n].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let vtol = 1e-10 * scale;
        let nf = self.frictions.len();
        let ng = self.gears.len();
        let mut cand = vec![false; nf];
        for (i, fr) in self.frictions.iter_mut().enumerate() {
            let v = fr.g.dot(&y[..n]);
            let xs = &y[fr.state_off..fr.state_off + fr.n_states()];
            let engaged = if fr.f_norm(&sig, xs) == 0.0 {
                fr.engaged(&sig_right, xs)
            } else {
                fr.engaged(&sig, xs)
            };
            fr.engaged_flag = engaged;
            fr.v_hyst = 1e-12 * scale;
            let at_zero = if initial {
                v.abs() <= vtol
            } else {
                match fr.mode {
                    Mode::Forward | Mode::Backward => fr.mode.dir() * v <= vtol,
                    Mode::Stuck => true,
                    Mode::Free => v.abs() <= vtol,
                }
            };
            if fr.kind == Kind::OneWayClutch {
                if initial && v < -vtol {
                    return Err(Error::solver(
                        t,
                        format!("one-way clutch starts with negative relative speed w_rel = {v} (it must be >= 0)"),
                    )
                    .with_element(&fr.name));
                }
                if at_zero || v <= vtol {
                    cand[i] = true;
                } else {
                    fr.mode = Mode::Forward;
                }
            } else if !engaged {
                fr.mode = Mode::Free;
            } else if at_zero {
                cand[i] = true;
            } else {
                fr.mode = if v > 0.0 {
                    Mode::Forward
                } else {
                    Mode::Backward
                };
            }
        }
        // lossy gears: stuck candidates where w_a is at 0, else sliding on
        let mut gcand = vec![false; ng];
        for (j, g) in self.gears.iter_mut().enumerate() {
            let w = g.g.dot(&y[..n]);
            g.v_hyst = 1e-12 * scale;
            let at_zero = if initial {
                w.abs() <= vtol
            } else {
                match g.mode {
                    Mode::Forward | Mode::Backward => g.mode.dir() * w <= vtol,
                    _ => true,
                }
            };
            if at_zero {
                gcand[j] = true;
            } else if initial || g.mode == Mode::Stuck {
                g.mode = if w > 0.0 {
                    Mode::Forward
                } else {
                    Mode::Backward
                };
            }
        }
        let mut started = vec![false; nf];
        let mut gstarted = vec![false; ng];
        let mut iterations = 0;
        let mut ke_loss = 0.0;
        loop {
            let stuck: Vec<usize> = (0..nf).filter(|&i| cand[i]).collect();
            let locked: Vec<usize> = (0..ng).filter(|&j| gcand[j]).collect();
            for &i in &stuck {
                self.frictions[i].mode = Mode::Stuck;
            }
            for &j in &locked {
                self.gears[j].mode = Mode::Stuck;
            }
            self.set_stuck(stuck.clone(), locked.clone(), t)?;
            // Project the velocities onto the candidate constraints before judging them: the
            // torques are then those of the state the integrator restarts from, and an element
            // released below starts from a slip of exactly 0 (to rounding). The projection is
            // momentum-consistent; the kinetic energy it removes is dissipated.
            ke_loss += self.project(y);
            self.settle_quadrants(t, y)?;
            let (lam, _, gl) = self.lambdas(t, y);
            // the worst violation: (friction or gear, index, excess, direction)
            let mut worst: Option<(bool, usize, f64, Mode)> = None;
            for &i in &stuck {
                let fr = &self.frictions[i];
                let (mut ex, dir) = fr.excess(lam[i], &sig, fr.xs(y));
                if old[i] == Mode::Stuck && matches!(fired_fric, Some((k, 0 | 1)) if k == i) {
                    ex += 1e-9 * (lam[i].abs() + fr.capacity(&sig, fr.xs(y)));
                }
                if ex > 0.0 && worst.is_none_or(|w| ex > w.2) {
                    worst = Some((false, i, ex, dir));
                }
            }
            for &j in &locked {
                let (ta, sa) = gl[j];
                let (mut ex, dir) = self.gears[j].excess(ta, sa);
                if old_gear[j] == Mode::Stuck && matches!(fired_gear, Some((k, 0 | 1)) if k == j) {
                    ex += 1e-9 * (ta.abs() + sa.abs());
                }
                if ex > 0.0 && worst.is_none_or(|w| ex > w.2) {
                    worst = Some((true, j, ex, dir));
                }
            }
            let Some((is_gear, i, _, dir)) = worst else {
                break;
            };
            if is_gear {
                gcand[i] = false;
                gstarted[i] = true;
                self.gears[i].mode = dir;
                self.gears[i].a_drives = true;
            } else {
                cand[i] = false;
                started[i] = true;
                self.frictions[i].mode = dir;
            }
            iterations += 1;
            if iterations > nf + ng + 1 {
                return Err(self.unsettled(t, &started, &gstarted));
            }
        }
        // Elements that start to slide must accelerate in their sliding direction.
        let (_, dy, gl) = self.lambdas(t, y);
        let amax = dy[..n].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for i in (0..nf).filter(|&i| started[i]) {
            let fr = &self.frictions[i];
            let a = fr.g.dot(&dy[..n]);
            if fr.mode.dir() * a < -1e-9 * (1.0 + amax) {
                return Err(self.unsettled(t, &started, &gstarted));
            }
        }
        for j in (0..ng).filter(|&j| gstarted[j]) {
            let g = &self.gears[j];
            let a = g.g.dot(&dy[..n]);
            if g.mode.dir() * a < -1e-9 * (1.0 + amax) {
                return Err(self.unsettled(t, &started, &gstarted));
            }
        }
        for (j, g) in self.gears.iter_mut().enumerate() {
            g.tau_hyst = 1e-9 * (1.0 + gl[j].0.abs() + gl[j].1.abs());
        }
        // modes of the elements' own (plastic compliances), on the settled velocities
        let mut el_changes = Vec::new();
        let ctx = Ctx {
            t,
            u: &y[..n],
            ud: &[],
            sig: &sig,
            derivs: true,
        };
        for (e, el) in self.elements.iter_mut().enumerate() {
            // the field, not `elem_states`: the elements are borrowed mutably
            el.event(
                &ctx,
                &y[self.elem_off[e]..self.elem_off[e + 1]],
                &mut el_changes,
            );
        }
        let mut changes = Vec::new();
        for (i, fr) in self.frictions.iter().enumerate() {
            let code = fr.mode_code(&sig, fr.xs(y));
            if initial || fr.mode != old[i] || code != old_codes[i] {
                changes.push(format!("{}: {} -> {}", fr.name, old_codes[i], code));
            }
        }
        for (j, g) in self.gears.iter().enumerate() {
            if initial || g.mode != old_gear[j] {
                let before = if initial { 2.0 } else { old_gear[j].code() };
                changes.push(format!("{}: {} -> {}", g.name, before, g.mode.code()));
            }
        }
        changes.extend(el_changes);
        Ok(EventOutcome { changes, ke_loss })
    }

    /// `u <- u - P G u`: the nearest velocities (in the kinetic-energy metric) that satisfy the
    /// stuck constraints. Returns the kinetic energy removed.
    fn project(&self, y: &mut [f64]) -> f64 {
        let n = self.n_u;
        if self.active.is_empty() {
            return 0.0;
        }
        let ke0 = self.kinetic_energy(&y[..n]);
        let gu = &self.g_stuck * nalgebra::DVector::from_column_slice(&y[..n]);
        let du = &self.proj * gu;
        for (yj, d) in y[..n].iter_mut().zip(du.iter()) {
            *yj -= d;
        }
        ke0 - self.kinetic_energy(&y[..n])
    }

    fn unsettled(&self, t: f64, started: &[bool], gstarted: &[bool]) -> Error {
        let mut names: Vec<&str> = self
            .frictions
            .iter()
            .zip(started)
            .filter(|(_, s)| **s)
            .map(|(f, _)| f.name.as_str())
            .collect();
        names.extend(
            self.gears
                .iter()
                .zip(gstarted)
                .filter(|(_, s)| **s)
                .map(|(g, _)| g.name.as_str()),
        );
        Error::solver(
            t,
            format!(
                "the friction event iteration cannot settle: elements {} keep switching between stuck and sliding",
                names.join(", ")
            ),
        )
        .with_element(names.first().copied().unwrap_or("?"))
    }

    /// Set the output columns.
    pub fn set_outputs(&mut self, outputs: Vec<(String, OutputSrc)>) {
        self.outputs_need_rhs = outputs.iter().any(|(_, src)| match *src {
            OutputSrc::Element(e, q) => self.elements[e].output_needs_rhs(q),
            OutputSrc::Friction(i, q) => self.frictions[i].output_needs_rhs(q),
            OutputSrc::Gear(..) => true,
            OutputSrc::Quad(_) | OutputSrc::Signal(_) => false,
        });
        self.outputs = outputs;
    }

    /// Output values at `(t, y)`, appended to `out` in the order of `self.outputs`.
    pub fn outputs_at(&self, t: f64, y: &[f64], out: &mut Vec<f64>) {
        let ws = &mut *self.ws.borrow_mut();
        ws.has_base = false;
        let mut dy = std::mem::take(&mut ws.dy);
        if self.outputs_need_rhs {
            self.eval_forces_only(t, y, &mut dy, ws);
        } else {
            // accelerations are not asked for: zeros keep a stale value out of any output
            ws.signals(&self.signals, t, self.t_seg);
            dy.fill(0.0);
        }
        let n = self.n_u;
        let ctx = Ctx {
            t,
            u: &y[..n],
            ud: &dy[..n],
            sig: &ws.sig,
            derivs: true,
        };
        for (_, src) in &self.outputs {
            let v = match *src {
                OutputSrc::Element(e, q) => {
                    self.elements[e].output(q, &ctx, &y[self.elem_states(e)])
                }
                OutputSrc::Friction(i, q) => {
                    let fr = &self.frictions[i];
                    let v = fr.g.dot(&y[..n]);
                    let a = fr.g.dot(&dy[..n]);
                    let tau = if !fr.output_needs_rhs(q) {
                        f64::NAN // not used by this quantity
                    } else if fr.mode == Mode::Stuck {
                        ws.lam[i]
                    } else {
                        fr.sliding_torque(v, &ws.sig, fr.xs(y))
                    };
                    fr.output(q, v, a, tau, &ws.sig, fr.xs(y))
                }
                OutputSrc::Quad(k) => y[self.off_probe + k],
                OutputSrc::Signal(s) => ws.sig[s],
                OutputSrc::Gear(j, q) => {
                    let g = &self.gears[j];
                    g.output(q, g.g.dot(&y[..n]), ws.tau_a[j], ws.loss[j])
                }
            };
            out.push(v);
        }
        ws.dy = dy;
    }

    /// The element that owns state `i` of `y` and the state's name, for solver errors: a
    /// velocity is named by its node's flanges (its element is the first flange's), an
    /// element's own state by its index there, an integrated angle by its output column.
    pub fn state_owner(&self, i: usize) -> (Option<String>, String) {
        if i < self.n_u {
            let node = self.dof_names.get(i).map_or("?", String::as_str);
            let el = node.split(['.', '=', ',', ' ']).next().unwrap_or(node);
            return (Some(el.to_string()), format!("the velocity of {node}"));
        }
        let local = |name: &str, off: usize, n: usize| {
            let what = match n {
                1 => format!("the state of {name}"),
                _ => format!("state {} of {name}", i - off),
            };
            (Some(name.to_string()), what)
        };
        for (e, el) in self.elements.iter().enumerate() {
            let (a, b) = (self.elem_off[e], self.elem_off[e + 1]);
            if (a..b).contains(&i) {
                return local(el.name(), a, b - a);
            }
        }
        for fr in &self.frictions {
            if (fr.state_off..fr.state_off + fr.n_states()).contains(&i) {
                return local(&fr.name, fr.state_off, fr.n_states());
            }
        }
        let k = i - self.off_probe;
        let col = self
            .outputs
            .iter()
            .find(|(_, src)| matches!(src, OutputSrc::Quad(q) if *q == k));
        match col {
            // the angle of `J1.phi` is J1's
            Some((name, _)) => (
                name.rsplit_once('.').map(|(el, _)| el.to_string()),
                format!("the integrated output {name}"),
            ),
            None => (None, format!("integrated output state {k}")),
        }
    }

    /// A readable picture of the state for solver error messages.
    pub fn describe_state(&self, y: &[f64]) -> String {
        let mut parts = Vec::new();
        for (j, name) in self.dof_names.iter().enumerate() {
            parts.push(format!("v[{name}] = {:.6e}", y[j]));
        }
        for fr in &self.frictions {
            parts.push(format!("{} mode {}", fr.name, fr.mode.code()));
        }
        for g in &self.gears {
            parts.push(format!("{} mode {}", g.name, g.mode.code()));
        }
        parts.join(", ")
    }
}

/// Solve `K x = r` in place by Gaussian elimination with partial pivoting (`K` row-major,
/// `m x m`, small); `r` becomes `x`.
fn solve_in_place(k: &mut [f64], r: &mut [f64], m: usize) {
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
fn push_group(ws: &mut Workspace, lines: &[(f64, f64)]) {
    ws.groups.push((ws.lines.len(), lines.len()));
    ws.lines.extend_from_slice(lines);
}

/// Cholesky factor of `S[rows, rows]`, if it is positive definite to a relative 1e-7 on its
/// diagonal (dependent rows fail).
fn chol_of(s: &DMatrix<f64>, rows: &[usize]) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    let sub = DMatrix::from_fn(rows.len(), rows.len(), |i, j| s[(rows[i], rows[j])]);
    sub.cholesky().filter(|c| {
        let d = c.l().diagonal();
        let dmax = d.iter().fold(0.0f64, |m, x| m.max(*x));
        d.iter().all(|x| *x > 1e-7 * dmax)
    })
}

/// `yp = y + eps v` with the finite-difference step `eps = 1.5e-8 (1 + |y|max) / |v|max`
/// (about sqrt of the machine epsilon, relative); `None` for `v = 0`.
fn perturb(y: &[f64], v: &[f64], yp: &mut [f64]) -> Option<f64> {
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
