//! The hybrid system: network dynamics within a mode, root functions, and the event iteration
//! that settles the modes of the switching devices (docs/architecture.md, "Hybrid
//! integration").
//!
//! State `y = [u | element states | angles asked for as outputs]`. The energy audit's
//! integrals are quadratures kept outside the integrator's state (see `simulate.rs`).
//! Within a mode with active rows `G` (the slip rows of stuck friction elements, the meshes of
//! the lossy gears and the locks of the stuck ones) and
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

mod constraints;
mod dynamics;
mod energy;
mod events;
mod jacobian;
mod kinematic;
mod outputs;
pub mod structure;
#[cfg(test)]
mod tests;
mod trim;

pub use outputs::OutputSrc;

use crate::elements::cardan::MovingRow;
use crate::elements::friction::Friction;
use crate::elements::lossy_gear::LossyGear;
use crate::elements::switching::{Switching, N_ROOTS};
use crate::elements::Element;
use crate::network::Row;
use crate::signals::Signals;
use nalgebra::DMatrix;
use std::cell::RefCell;
use structure::{color_columns, SparseCols};

/// A constraint row of the current mode: the mesh of a lossy gear (always active), the lock
/// of a stuck lossy gear, or a stuck friction element.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Active {
    Mesh(usize),
    Lock(usize),
    Fric(usize),
}

/// Scratch of the right-hand side and its by-products (multipliers, losses). A clone is a
/// fresh workspace: nothing in it outlives an evaluation but caches keyed by their inputs.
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
    fn new(n_u: usize, ns: usize, nf: usize, ng: usize, off: usize) -> Workspace {
        Workspace {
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
        }
    }

    fn signals(&mut self, signals: &Signals, t: f64, t_seg: f64) {
        if self.sig_at != (t, t_seg) {
            signals.eval(t, t_seg, &mut self.sig);
            self.sig_at = (t, t_seg);
        }
    }
}

#[derive(Clone)]
pub struct System {
    pub n_u: usize,
    pub n_y: usize,
    pub elements: Vec<Box<dyn Element>>,
    pub frictions: Vec<Friction>,
    pub gears: Vec<LossyGear>,
    pub signals: Signals,
    /// Moving kinematic rows (kinematic.rs): element, its row index, the row.
    moving: Vec<(usize, usize, MovingRow)>,
    elem_off: Vec<usize>,
    elem_root_off: Vec<usize>,
    /// The elements that declare root functions.
    root_elems: Vec<usize>,
    /// The controllers: elements that write driven signals (`Element::control`).
    controllers: Vec<usize>,
    /// The first root of the switching devices ([`System::device`]), `N_ROOTS` each.
    switch_root_off: usize,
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
    outputs: Vec<(String, OutputSrc)>,
    /// The unit of each output column.
    output_units: Vec<&'static str>,
    /// Whether some output needs the rhs (accelerations, stuck torques): else an output row
    /// costs one interpolation and the outputs themselves.
    outputs_need_rhs: bool,
    /// Per output: a friction element's quantity that needs its torque.
    outputs_tau: Vec<bool>,
    ws: RefCell<Workspace>,
    /// A readable name per independent velocity (the flanges of its node), for messages.
    pub dof_names: Vec<String>,
}

impl Clone for Workspace {
    fn clone(&self) -> Self {
        let ng = self.tau_a.len();
        Workspace::new(
            self.f.len(),
            self.sig.len(),
            self.lam.len(),
            ng,
            self.dy.len(),
        )
    }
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
    /// In the same order: the signals it reads (a driven one couples it to its controller).
    pub reads: Vec<Vec<usize>>,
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
        let controllers = (0..p.elements.len())
            .filter(|&e| !p.elements[e].driven().is_empty())
            .collect();
        let switch_root_off = roff;
        // states owned by friction elements (actuator pressures, the wet clutch's film)
        let mut frictions = p.frictions;
        for fr in frictions.iter_mut() {
            fr.state_off = off;
            off += fr.n_states();
        }
        // integrated outputs (angles, positions) are states too: one interpolation per output
        // row then gives them, and they cost the Newton system little
        let off_probe = off;
        off += p.probes.len();
        roff += N_ROOTS * (frictions.len() + p.gears.len());
        let nf = frictions.len();
        let ng = p.gears.len();
        let ns = p.signals.len();
        let mut sys = System {
            n_u,
            n_y: off,
            moving: kinematic::collect(&p.elements),
            elements: p.elements,
            frictions,
            gears: p.gears,
            signals: p.signals,
            elem_off,
            elem_root_off,
            root_elems,
            controllers,
            switch_root_off,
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
            output_units: Vec::new(),
            outputs_need_rhs: false,
            outputs_tau: Vec::new(),
            ws: RefCell::new(Workspace::new(n_u, ns, nf, ng, off)),
            dof_names: p.dof_names,
        };
        sys.col_rows = sys.structure(&p.deps, &p.reads);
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

    /// The switching devices, friction elements first, then lossy gears: device `k` is
    /// friction element `k` for `k < frictions.len()`, else lossy gear `k - frictions.len()`.
    pub fn n_devices(&self) -> usize {
        self.frictions.len() + self.gears.len()
    }

    pub fn device(&self, k: usize) -> &dyn Switching {
        match self.frictions.get(k) {
            Some(f) => f,
            None => &self.gears[k - self.frictions.len()],
        }
    }

    pub fn device_mut(&mut self, k: usize) -> &mut dyn Switching {
        let nf = self.frictions.len();
        match self.frictions.get_mut(k) {
            Some(f) => f,
            None => &mut self.gears[k - nf],
        }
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
        let mut y = vec![0.0; self.n_y];
        y[..self.n_u].copy_from_slice(u0);
        for (e, el) in self.elements.iter().enumerate() {
            el.init_states_at(u0, &mut y[self.elem_states(e)]);
        }
        let mut sig = vec![0.0; self.signals.len()];
        self.signals.eval(t0, t0, &mut sig);
        self.control(t0, &y, &mut sig);
        for fr in &self.frictions {
            let o = fr.state_off;
            fr.init_states(&sig, &mut y[o..o + fr.n_states()]);
        }
        y[self.off_probe..self.off_probe + self.probes.len()].copy_from_slice(&self.probe_starts);
        y
    }

    /// The states of element `e` in `y`.
    #[inline]
    fn elem_states(&self, e: usize) -> std::ops::Range<usize> {
        self.elem_off[e]..self.elem_off[e + 1]
    }

    /// The signals at `t` on the current segment's branch into `ws.sig` (cached per instant),
    /// then the controllers' driven signals at `y` (not cached: they depend on the state).
    #[inline]
    fn signals_at(&self, t: f64, y: &[f64], ws: &mut Workspace) {
        ws.signals(&self.signals, t, self.t_seg);
        self.control(t, y, &mut ws.sig);
    }

    /// The controllers write their driven signals into `sig` (`Element::control`).
    #[inline]
    fn control(&self, t: f64, y: &[f64], sig: &mut [f64]) {
        for &e in &self.controllers {
            self.elements[e].control(t, &y[..self.n_u], &y[self.elem_states(e)], sig);
        }
    }
}
