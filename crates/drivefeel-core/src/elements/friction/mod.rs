//! Coulomb friction elements with a reliable stuck phase (MSL `Clutch`, `Brake`,
//! `OneWayClutch`, `Translational.Brake`; msl_cases.md §3.2–3.3, after Otter, Elmqvist and
//! Mattsson 1999).
//!
//! Slip `v`: clutch and one-way clutch `w_rel = w_b - w_a`; brake: speed of the braked flange
//! relative to the support. Normal force `fn = fn_max f_normalized`; clutch and brake are free
//! when `fn <= 0`. `tau0 = mu(0) cgeo fn`, breakaway capacity `tau0_max = peak tau0`.
//!
//! - sliding (`mode = +-1`): `tau = sign(v) cgeo fn mu(|v|)`, the direction held until `v`
//!   crosses 0 (a state event);
//! - stuck (`mode = 0`): `v = 0` is an active constraint of the network and `tau` is its
//!   multiplier `lambda`; breakaway when `|lambda| > tau0_max` (a state event), sliding on in
//!   the direction of `lambda` with `tau = sign(lambda) tau0` (not `tau0_max`);
//! - free (`mode = 2`): `tau = 0`.
//!
//! The one-way clutch is a freewheel in parallel with a clutch: it overruns (`v > 0`) with the
//! clutch torque `mu(v) cgeo fn` (0 when disengaged), locks when `v` reaches 0, and holds every
//! `lambda <= tau0_max` with `tau0_max = max(peak, 1 + 1e-4) tau0` when engaged and the tiny
//! `1e-4 mu(0) cgeo fn_max` when disengaged.
//!
//! `mu(|v|)` interpolates `mu_pos` linearly and extrapolates from the last two rows (MSL); it is
//! clamped at 0, because a negative friction coefficient would drive the motion.
//!
//! The torque acts `+tau` on flange_a (or the support) and `-tau` on flange_b (the braked
//! flange), so the generalized force is `-g' tau` with `g` the slip row.
//!
//! `WetClutch` (wet_clutch.rs, docs/wet-clutch.md) is a clutch of this family whose normal
//! load, capacity and sliding torque come from states it owns (actuator pressure, film
//! thickness): `state_off` places them in `y`, and every law below takes their slice `xs`.
//!
//! `LockupClutch` and `WheelBrake` (docs/friction.md "Pressure-actuated elements") are a clutch
//! and a brake whose normal force comes from a piston behind a first-order pressure actuator
//! (actuator.rs): `fn = max(A_piston (p - p_release), 0)`, free while `A (p - p_release) <= 0`;
//! lock-up clutch `cgeo = n_surfaces R_mean`, wheel brake `cgeo = n_faces r_eff`. The lock-up
//! clutch's optional torsional damper is a separate element (elements/torsional_damper.rs)
//! between an internal hub node and flange_b, which `model.rs` takes from `damper`.

pub mod actuator;
pub mod wet_clutch;

use crate::elements::friction::actuator::{Actuator, Piston};
use crate::elements::friction::wet_clutch::{WetClutch, WetModel};
pub use crate::elements::switching::Mode;
use crate::elements::switching::{EventStart, Multipliers, SwitchCtx, Switching};
use crate::elements::torsional_damper::TorsionalDamper;
use crate::elements::two_flanges;
use crate::error::{Error, Result};
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::signals::{input, Input, Signals};
use crate::spec::{speed_table, Item};
use crate::table::Table1D;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Clutch,
    Brake,
    OneWayClutch,
    /// MSL `BearingFriction`: a brake that is never free, friction torque `tau_pos(|w|)`.
    Bearing,
    /// `WetClutch` (wet_clutch.rs): normal load and torques from its own states.
    WetClutch,
    /// `LockupClutch`: a clutch with a piston actuator (and an optional torsional damper).
    LockupClutch,
    /// `WheelBrake`: a brake with a pedal-commanded piston actuator.
    WheelBrake,
}

#[derive(Clone)]
pub struct Friction {
    pub name: String,
    pub kind: Kind,
    pub domain: Domain,
    /// [a, b] for a clutch; [support, braked flange] for a brake.
    flanges: [FlangeId; 2],
    /// Slip velocity row over `u`.
    pub g: Row,
    mu: Table1D,
    mu0: f64,
    peak: f64,
    cgeo: f64,
    fn_max: f64,
    fn_in: Input,
    pub mode: Mode,
    /// Engagement as decided at the last event (`fn > 0`); the engagement root watches it.
    pub engaged_flag: bool,
    /// Slip hysteresis of the slip root (rounding level, set at each event): an element that
    /// starts to slide from a slip of -1e-16 must not see that as a crossing.
    pub v_hyst: f64,
    rel_start: f64,
    /// The wet clutch's physics and states (None for the Coulomb family).
    pub wet: Option<Box<WetClutch>>,
    /// The piston actuator of a lock-up clutch or wheel brake (its state: the pressure).
    pub piston: Option<Piston>,
    /// A lock-up clutch's torsional damper, moved into the elements by `model.rs`.
    pub damper: Option<TorsionalDamper>,
    /// Offset of the element's states in `y` (set by `System::new`).
    pub state_off: usize,
}

pub fn parse(
    kind_name: &str,
    item: &Item,
    net: &mut NetBuilder,
    sigs: &Signals,
) -> Result<Option<Friction>> {
    let (dom, base) = crate::elements::split_type(kind_name);
    let (kind, domain) = match (dom, base) {
        (None | Some(Domain::Rotational), "Clutch") => (Kind::Clutch, Domain::Rotational),
        (None | Some(Domain::Rotational), "OneWayClutch") => {
            (Kind::OneWayClutch, Domain::Rotational)
        }
        (None | Some(Domain::Rotational), "Brake") => (Kind::Brake, Domain::Rotational),
        (Some(Domain::Translational), "Brake") => (Kind::Brake, Domain::Translational),
        (None | Some(Domain::Rotational), "BearingFriction") => (Kind::Bearing, Domain::Rotational),
        (None | Some(Domain::Rotational), "WetClutch") => (Kind::WetClutch, Domain::Rotational),
        (None | Some(Domain::Rotational), "LockupClutch") => {
            return parse_lockup(item, net, sigs).map(Some)
        }
        (None | Some(Domain::Rotational), "WheelBrake") => {
            return parse_wheel_brake(item, net, sigs).map(Some)
        }
        _ => return Ok(None),
    };
    if dom.is_none_or(|d| d == Domain::Rotational) && base == "WetClutch" {
        return parse_wet(item, net, sigs).map(Some);
    }
    if kind == Kind::Bearing {
        return parse_bearing(item, net).map(Some);
    }
    let mu = speed_table(item, "mu_pos", "friction coefficients", 0.5)?;
    let peak = item.f64_or("peak", 1.0)?;
    if peak < 1.0 {
        return Err(item.err(Some("peak"), format!("must be >= 1, found {peak}")));
    }
    let cgeo = item.positive_or("cgeo", 1.0)?;
    let fn_max = item.positive("fn_max")?;
    let v = item.req_num_or_signal("f_normalized")?;
    let fn_in = input(item, "f_normalized", v, sigs)?;
    let rel_key = match (kind, domain) {
        (Kind::Brake, Domain::Rotational) => "phi_start",
        (Kind::Brake, Domain::Translational) => "s_start",
        _ => "phi_rel_start",
    };
    let rel_start = item.f64_or(rel_key, 0.0)?;
    item.finish(&["type", "name"])?;
    let flanges = match kind {
        Kind::Brake => {
            let [a, b] = two_flanges(net, &item.name, domain);
            net.rigid(a, b);
            let s = net.flange(&item.name, "support", domain, FlangeKind::Support);
            [s, a]
        }
        _ => two_flanges(net, &item.name, domain),
    };
    let mu0 = mu.eval(0.0).max(0.0);
    Ok(Some(Friction {
        name: item.name.clone(),
        kind,
        domain,
        flanges,
        g: Row::default(),
        mu,
        mu0,
        peak,
        cgeo,
        fn_max,
        fn_in,
        mode: Mode::Free,
        engaged_flag: false,
        v_hyst: 0.0,
        rel_start,
        wet: None,
        piston: None,
        damper: None,
        state_off: 0,
    }))
}

/// `BearingFriction`: `tau_pos` rows `[w, tau]` (default `[[0, 1]]`, MSL), `peak`. It is a
/// brake with `cgeo fn mu(|w|) = tau_pos(|w|)` that is always engaged.
fn parse_bearing(item: &Item, net: &mut NetBuilder) -> Result<Friction> {
    let tau = speed_table(item, "tau_pos", "friction torques", 1.0)?;
    let peak = item.f64_or("peak", 1.0)?;
    if peak < 1.0 {
        return Err(item.err(Some("peak"), format!("must be >= 1, found {peak}")));
    }
    let rel_start = item.f64_or("phi_start", 0.0)?;
    item.finish(&["type", "name"])?;
    let d = Domain::Rotational;
    let [a, b] = two_flanges(net, &item.name, d);
    net.rigid(a, b);
    let s = net.flange(&item.name, "support", d, FlangeKind::Support);
    let mu0 = tau.eval(0.0).max(0.0);
    Ok(Friction {
        name: item.name.clone(),
        kind: Kind::Bearing,
        domain: d,
        flanges: [s, a],
        g: Row::default(),
        mu: tau,
        mu0,
        peak,
        cgeo: 1.0,
        fn_max: 1.0,
        fn_in: Input::Const(1.0),
        mode: Mode::Free,
        engaged_flag: false,
        v_hyst: 0.0,
        rel_start,
        wet: None,
        piston: None,
        damper: None,
        state_off: 0,
    })
}

/// `WetClutch`: the physics is parsed by wet_clutch.rs; as a friction element it is a clutch
/// with `cgeo = n R_m` (Coulomb model: `fn = max(F_app, 0)`).
fn parse_wet(item: &Item, net: &mut NetBuilder, sigs: &Signals) -> Result<Friction> {
    let w = crate::elements::friction::wet_clutch::parse(item, sigs)?;
    let rel_start = item.f64_or("phi_rel_start", 0.0)?;
    item.finish(&["type", "name"])?;
    let d = Domain::Rotational;
    let flanges = two_flanges(net, &item.name, d);
    Ok(Friction {
        name: item.name.clone(),
        kind: Kind::WetClutch,
        domain: d,
        flanges,
        g: Row::default(),
        mu: w.mu.clone(),
        mu0: w.mu0,
        peak: w.peak,
        cgeo: w.n * w.r_mean,
        fn_max: 1.0,
        fn_in: Input::Const(1.0),
        mode: Mode::Free,
        engaged_flag: false,
        v_hyst: 0.0,
        rel_start,
        wet: Some(Box::new(w)),
        piston: None,
        damper: None,
        state_off: 0,
    })
}

/// `peak` (>= 1, default 1).
fn peak_key(item: &Item) -> Result<f64> {
    let peak = item.f64_or("peak", 1.0)?;
    if peak < 1.0 {
        return Err(item.err(Some("peak"), format!("must be >= 1, found {peak}")));
    }
    Ok(peak)
}

/// A Coulomb friction element with normal force from a piston (`fn_max = 1`, `f_norm = F_n`).
fn piston_friction(
    item: &Item,
    kind: Kind,
    flanges: [FlangeId; 2],
    (mu, peak, cgeo): (Table1D, f64, f64),
    piston: Piston,
    rel_start: f64,
) -> Friction {
    let mu0 = mu.eval(0.0).max(0.0);
    Friction {
        name: item.name.clone(),
        kind,
        domain: Domain::Rotational,
        flanges,
        g: Row::default(),
        mu,
        mu0,
        peak,
        cgeo,
        fn_max: 1.0,
        fn_in: Input::Const(1.0),
        mode: Mode::Free,
        engaged_flag: false,
        v_hyst: 0.0,
        rel_start,
        wet: None,
        piston: Some(piston),
        damper: None,
        state_off: 0,
    }
}

/// Mean friction radius: `R_mean`, or `(2/3)(Ro^3 - Ri^3)/(Ro^2 - Ri^2)` (uniform pressure)
/// from `R_inner`, `R_outer`.
fn mean_radius(item: &Item) -> Result<f64> {
    let annulus = item.has("R_inner") || item.has("R_outer");
    if item.has("R_mean") {
        if annulus {
            return Err(item.err(
                Some("R_mean"),
                "give either R_mean or R_inner and R_outer, not both",
            ));
        }
        return item.positive("R_mean");
    }
    if !annulus {
        return Err(item.missing(
            "R_mean",
            "parameter 'R_mean' (or 'R_inner' and 'R_outer'), m",
        ));
    }
    let ri = item.non_negative_or("R_inner", f64::NAN)?;
    let ro = item.positive("R_outer")?;
    if ri.is_nan() {
        return Err(item.missing("R_inner", "parameter 'R_inner' (a number, m)"));
    }
    if ri >= ro {
        return Err(item.err(
            Some("R_inner"),
            format!("R_inner = {ri} m must be below R_outer = {ro} m"),
        ));
    }
    Ok(2.0 / 3.0 * (ro.powi(3) - ri.powi(3)) / (ro * ro - ri * ri))
}

/// `LockupClutch`: flanges `flange_a`, `flange_b`; the optional `damper = { c, d, J }` puts a
/// hub of inertia `J` between the clutch and flange_b, joined to flange_b by the
/// spring-damper (elements/torsional_damper.rs).
fn parse_lockup(item: &Item, net: &mut NetBuilder, sigs: &Signals) -> Result<Friction> {
    let act = Actuator::pressure(item, "pressure", sigs)?;
    let area = item.positive("A_piston")?;
    let p_release = item.non_negative_or("p_release", 0.0)?;
    let n = item.positive("n_surfaces")?;
    let r_m = mean_radius(item)?;
    let mu = speed_table(item, "mu_pos", "friction coefficients", 0.12)?;
    let peak = peak_key(item)?;
    let rel_start = item.f64_or("phi_rel_start", 0.0)?;
    let damper = match item.sub("damper")? {
        Some(d) => {
            let c = d.req_f64("c")?;
            if c < 0.0 {
                return Err(d.err(Some("c"), format!("must be >= 0, found {c}")));
            }
            let dd = d.non_negative_or("d", 0.0)?;
            let j = d.opt_f64("J")?;
            if !j.is_some_and(|j| j > 0.0) {
                let found = j.map_or("it is missing".to_string(), |j| format!("found {j}"));
                return Err(d
                    .err(
                        Some("J"),
                        format!(
                            "the damper hub needs an inertia J > 0 (kg m^2), {found}: a massless \
                             node between the clutch and the damper spring is an index problem \
                             (nothing to accelerate while the clutch slides)"
                        ),
                    )
                    .with_key("damper.J"));
            }
            let phi0 = d.f64_or("phi_rel_start", 0.0)?;
            d.finish(&[])?;
            Some((c, dd, j.unwrap_or(0.0), phi0))
        }
        None => None,
    };
    item.finish(&["type", "name"])?;
    let d = Domain::Rotational;
    let [a, b] = two_flanges(net, &item.name, d);
    let piston = Piston {
        act,
        area,
        p_release,
    };
    let Some((c, dd, j, phi0)) = damper else {
        let law = (mu, peak, n * r_m);
        return Ok(piston_friction(
            item,
            Kind::LockupClutch,
            [a, b],
            law,
            piston,
            rel_start,
        ));
    };
    let hub = net.internal_flange(&item.name, "hub");
    net.add_mass(hub, j, &item.name);
    let law = (mu, peak, n * r_m);
    let mut f = piston_friction(item, Kind::LockupClutch, [a, hub], law, piston, rel_start);
    f.damper = Some(TorsionalDamper::new(&item.name, hub, b, c, dd, phi0));
    Ok(f)
}

/// `WheelBrake`: flanges `flange` (the wheel) and `support` (grounded when unconnected);
/// `cgeo = n_faces r_eff`, friction coefficient `mu` (a number) or `mu_pos` (a table).
fn parse_wheel_brake(item: &Item, net: &mut NetBuilder, sigs: &Signals) -> Result<Friction> {
    let act = Actuator::pedal(item, "pedal", sigs)?;
    let area = item.positive("A_piston")?;
    let r_eff = item.positive("r_eff")?;
    let n_faces = item.positive_or("n_faces", 2.0)?;
    let mu = match item.opt_f64("mu")? {
        Some(_) if item.has("mu_pos") => {
            return Err(item.err(Some("mu"), "give either mu or mu_pos, not both"))
        }
        Some(m) if m < 0.0 => return Err(item.err(Some("mu"), format!("must be >= 0, found {m}"))),
        Some(m) => Table1D::constant(m),
        None => speed_table(item, "mu_pos", "friction coefficients", 0.4)?,
    };
    let peak = peak_key(item)?;
    let rel_start = item.f64_or("phi_start", 0.0)?;
    // the pads leave the disc below this line pressure (seal rollback, return springs)
    let p_release = item.non_negative_or("p_release", 0.0)?;
    item.finish(&["type", "name"])?;
    let d = Domain::Rotational;
    let wheel = net.flange(&item.name, "flange", d, FlangeKind::Normal);
    let s = net.flange(&item.name, "support", d, FlangeKind::Support);
    let piston = Piston {
        act,
        area,
        p_release,
    };
    let law = (mu, peak, n_faces * r_eff);
    Ok(piston_friction(
        item,
        Kind::WheelBrake,
        [s, wheel],
        law,
        piston,
        rel_start,
    ))
}

impl Friction {
    pub fn bind(&mut self, net: &Network) {
        self.g = net.relative_row(self.flanges[0], self.flanges[1]);
    }

    /// Number of states the element owns (the wet clutch's pressure and film).
    pub fn n_states(&self) -> usize {
        match (&self.wet, &self.piston) {
            (Some(w), _) => w.n_states(),
            (None, Some(p)) => p.act.n_states(),
            (None, None) => 0,
        }
    }

    /// The element's states within `y`.
    #[inline]
    pub fn xs<'a>(&self, y: &'a [f64]) -> &'a [f64] {
        &y[self.state_off..self.state_off + self.n_states()]
    }

    /// Start values, with the signals `sig` at the start time.
    pub fn init_states(&self, sig: &[f64], xs: &mut [f64]) {
        if let Some(w) = &self.wet {
            w.init_states(sig, xs);
        }
        if let Some(p) = &self.piston {
            p.act.init_states(sig, xs);
        }
    }

    /// Derivatives of the element's states.
    #[inline]
    pub fn state_derivs(&self, sig: &[f64], xs: &[f64], dx: &mut [f64]) {
        if let Some(w) = &self.wet {
            w.derivs(sig, xs, dx);
        }
        if let Some(p) = &self.piston {
            p.act.derivs(sig, xs, dx);
        }
    }

    /// The hydrodynamic wet clutch, if this is one.
    #[inline]
    fn hydro(&self) -> Option<&WetClutch> {
        self.wet
            .as_deref()
            .filter(|w| w.model == WetModel::Hydrodynamic)
    }

    /// Normalized normal-force input (the wet clutch: its applied force in N; the
    /// hydrodynamic one with `open_drag` is never free, 1).
    #[inline]
    pub fn f_norm(&self, sig: &[f64], xs: &[f64]) -> f64 {
        if let Some(p) = &self.piston {
            return p.force(sig, xs);
        }
        match self.wet.as_deref() {
            None => self.fn_in.get(sig),
            Some(w) if w.model == WetModel::Hydrodynamic && w.open_drag => 1.0,
            Some(w) => w.applied_force(xs),
        }
    }

    #[inline]
    pub fn engaged(&self, sig: &[f64], xs: &[f64]) -> bool {
        self.f_norm(sig, xs) > 0.0
    }

    #[inline]
    fn normal_force(&self, sig: &[f64], xs: &[f64]) -> f64 {
        if let Some(p) = &self.piston {
            return p.force(sig, xs).max(0.0);
        }
        match self.wet.as_deref() {
            None => self.fn_max * self.f_norm(sig, xs).max(0.0),
            Some(w) => w.applied_force(xs),
        }
    }

    /// The largest |torque| a stuck element holds before it breaks away (for the one-way
    /// clutch: the largest positive torque; it holds every negative one). The hydrodynamic
    /// wet clutch holds by its asperities only: `peak mu(0) F_c R_m n`.
    pub fn capacity(&self, sig: &[f64], xs: &[f64]) -> f64 {
        if let Some(w) = self.hydro() {
            return self.peak * self.mu0 * w.contact_lever(xs);
        }
        let tau0 = self.mu0 * self.cgeo * self.normal_force(sig, xs).max(0.0);
        match self.kind {
            Kind::OneWayClutch if !self.engaged(sig, xs) => {
                1e-4 * self.mu0 * self.cgeo * self.fn_max
            }
            Kind::OneWayClutch => self.peak.max(1.0 + 1e-4) * tau0,
            _ => self.peak * tau0,
        }
    }

    /// Friction torque while sliding or free (0 when stuck: the constraint carries it).
    /// Hydrodynamic wet clutch: `dir (T_v(h, |v|) + mu(|v|) F_c R_m n)`.
    #[inline]
    pub fn sliding_torque(&self, v: f64, sig: &[f64], xs: &[f64]) -> f64 {
        let dir = self.mode.dir();
        if dir == 0.0 {
            return 0.0;
        }
        let mu = self.mu.eval(v.abs()).max(0.0);
        if let Some(w) = self.hydro() {
            return dir * (w.viscous_torque(v, sig, xs) + mu * w.contact_lever(xs));
        }
        dir * self.cgeo * self.normal_force(sig, xs).max(0.0) * mu
    }

    /// Does a stuck element with constraint torque `lambda` hold? Returns the excess over
    /// capacity (> 0: it breaks away) and the direction it would slide in.
    pub fn excess(&self, lambda: f64, sig: &[f64], xs: &[f64]) -> (f64, Mode) {
        let cap = self.capacity(sig, xs);
        match self.kind {
            Kind::OneWayClutch => (lambda - cap, Mode::Forward),
            _ => {
                let dir = if lambda >= 0.0 {
                    Mode::Forward
                } else {
                    Mode::Backward
                };
                (lambda.abs() - cap, dir)
            }
        }
    }

    /// Three root functions, each positive while the current mode stays valid:
    /// [slip or upper hold margin, lower hold margin, engagement].
    fn contact_roots(&self, v: f64, lambda: f64, sig: &[f64], xs: &[f64], r: &mut [f64]) {
        // An exact zero would be reported as a root at every step: nudge it to the valid side.
        let valid = |x: f64| if x == 0.0 { f64::MIN_POSITIVE } else { x };
        let fnn = self.f_norm(sig, xs);
        match self.mode {
            Mode::Forward | Mode::Backward => {
                r[0] = valid(self.mode.dir() * v + self.v_hyst);
                r[1] = 1.0;
            }
            Mode::Stuck => {
                let cap = self.capacity(sig, xs);
                r[0] = valid(cap - lambda);
                r[1] = if self.kind == Kind::OneWayClutch {
                    1.0
                } else {
                    valid(cap + lambda)
                };
            }
            Mode::Free => {
                r[0] = 1.0;
                r[1] = 1.0;
            }
        }
        // Engagement: free while fn <= 0, engaged while fn > 0.
        // (An engaged element whose force is exactly 0 engaged by its right limit at the last
        // event: only a negative force releases it.)
        r[2] = if self.engaged_flag {
            valid(fnn)
        } else {
            valid(-fnn)
        };
    }

    /// Mode code for output (one-way clutch overrunning while disengaged: 2).
    pub fn mode_code(&self, sig: &[f64], xs: &[f64]) -> f64 {
        if self.kind == Kind::OneWayClutch && self.mode == Mode::Forward && !self.engaged(sig, xs) {
            2.0
        } else {
            self.mode.code()
        }
    }

    pub fn quantities(&self) -> &'static [&'static str] {
        match (self.kind, self.domain) {
            (Kind::Brake, Domain::Rotational) => &["w", "tau", "mode", "fn"],
            (Kind::Bearing, _) => &["w", "tau", "mode"],
            (Kind::WetClutch, _) => &[
                "w_rel",
                "tau",
                "mode",
                "fn",
                "a_rel",
                "h",
                "p",
                "F_contact",
                "A_contact",
                "tau_viscous",
                "tau_contact",
            ],
            (Kind::Brake, Domain::Translational) => &["v", "f", "mode", "fn"],
            (Kind::LockupClutch, _) => &["w_rel", "tau", "mode", "fn", "a_rel", "p"],
            (Kind::WheelBrake, _) => &["w", "tau", "mode", "fn", "p"],
            _ => &["w_rel", "tau", "mode", "fn", "a_rel"],
        }
    }

    /// Whether output `q` needs the rhs: the torque (a stuck element's is its multiplier) and
    /// the relative acceleration.
    pub fn output_needs_rhs(&self, q: usize) -> bool {
        match q {
            1 => true,
            4 => self.kind != Kind::WheelBrake,
            q => q >= 10 && self.wet.is_some(),
        }
    }

    /// Output `q` given slip `v`, slip acceleration `a` and element torque `tau`.
    pub fn output(&self, q: usize, v: f64, a: f64, tau: f64, sig: &[f64], xs: &[f64]) -> f64 {
        match q {
            0 => v,
            1 => tau,
            2 => self.mode_code(sig, xs),
            3 => self.normal_force(sig, xs),
            4 if self.kind == Kind::WheelBrake => self.pressure(sig, xs),
            4 => a,
            5 if self.kind == Kind::LockupClutch => self.pressure(sig, xs),
            _ => self.wet_output(q, v, tau, sig, xs),
        }
    }

    /// Actuator pressure of a piston-actuated element (Pa; NaN for the others).
    pub fn pressure(&self, sig: &[f64], xs: &[f64]) -> f64 {
        self.piston.as_ref().map_or(f64::NAN, |p| p.act.p(sig, xs))
    }

    /// Wet-clutch film quantities (`quantities()[5..]`).
    fn wet_output(&self, q: usize, v: f64, tau: f64, sig: &[f64], xs: &[f64]) -> f64 {
        let Some(w) = self.wet.as_deref() else {
            return f64::NAN;
        };
        let h = w.film_h(xs);
        let tv = match self.mode {
            Mode::Forward | Mode::Backward if self.hydro().is_some() => {
                self.mode.dir() * w.viscous_torque(v, sig, xs)
            }
            _ => 0.0,
        };
        match q {
            5 => h,
            6 => w.pressure(xs),
            7 => w.contact(h).0,
            8 => w.contact(h).1,
            9 => tv,
            _ => tau - tv,
        }
    }

    pub fn integrated(&self, q: &str) -> Option<(Row, f64)> {
        let want = match (self.kind, self.domain) {
            (Kind::Brake | Kind::Bearing | Kind::WheelBrake, Domain::Rotational) => "phi",
            (Kind::Brake, Domain::Translational) => "s",
            _ => "phi_rel",
        };
        (q == want).then(|| (self.g.clone(), self.rel_start))
    }
}

impl Switching for Friction {
    fn name(&self) -> &str {
        &self.name
    }
    fn mode(&self) -> Mode {
        self.mode
    }
    fn slip_row(&self) -> &Row {
        &self.g
    }
    fn states<'a>(&self, y: &'a [f64]) -> &'a [f64] {
        self.xs(y)
    }
    fn mode_code(&self, sig: &[f64], xs: &[f64]) -> f64 {
        Friction::mode_code(self, sig, xs)
    }

    /// A candidate for sticking when its slip is at 0 (within `1e-10 scale`): at the first
    /// event any slip at 0; sliding, when the slip has reached 0 from its direction; stuck,
    /// always; free, at 0. A one-way clutch overruns (`w_rel > 0`) and may not start backwards.
    fn start_event(&mut self, ev: &EventStart) -> Result<bool> {
        let v = self.g.dot(ev.u);
        let xs = ev.xs;
        let engaged = if self.f_norm(ev.sig, xs) == 0.0 {
            self.engaged(ev.sig_right, xs)
        } else {
            self.engaged(ev.sig, xs)
        };
        self.engaged_flag = engaged;
        self.v_hyst = 1e-12 * ev.scale;
        let vtol = 1e-10 * ev.scale;
        let at_zero = if ev.initial {
            v.abs() <= vtol
        } else {
            match self.mode {
                Mode::Forward | Mode::Backward => self.mode.dir() * v <= vtol,
                Mode::Stuck => true,
                Mode::Free => v.abs() <= vtol,
            }
        };
        if self.kind == Kind::OneWayClutch {
            if ev.initial && v < -vtol {
                return Err(Error::solver(
                    ev.t,
                    format!("one-way clutch starts with negative relative speed w_rel = {v} (it must be >= 0)"),
                )
                .with_element(&self.name));
            }
            if !(at_zero || v <= vtol) {
                self.mode = Mode::Forward;
            }
            return Ok(at_zero || v <= vtol);
        }
        if !engaged {
            self.mode = Mode::Free;
            return Ok(false);
        }
        if !at_zero {
            self.mode = if v > 0.0 {
                Mode::Forward
            } else {
                Mode::Backward
            };
        }
        Ok(at_zero)
    }
    fn stick(&mut self) {
        self.mode = Mode::Stuck;
    }
    fn excess(&self, lam: Multipliers, sig: &[f64], xs: &[f64]) -> (f64, Mode) {
        Friction::excess(self, lam[0], sig, xs)
    }
    fn excess_nudge(&self, lam: Multipliers, sig: &[f64], xs: &[f64]) -> f64 {
        1e-9 * (lam[0].abs() + self.capacity(sig, xs))
    }
    fn release(&mut self, dir: Mode) {
        self.mode = dir;
    }
    fn roots(&self, c: &SwitchCtx, lam: Multipliers, r: &mut [f64]) {
        self.contact_roots(self.g.dot(c.u), lam[0], c.sig, c.xs, r);
    }
}
