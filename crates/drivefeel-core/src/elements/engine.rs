//! Mean-value engine (`Engine`): full-load and motoring torque curves against speed, a pedal
//! map, a first-order torque build-up lag, an idle speed controller, a speed limiter and the
//! crank inertia. Equations, parameters and presets: `docs/engine.md`.
//!
//! Flanges `flange` (the crankshaft output; the crank inertia `J` sits on it) and `support`
//! (the engine block; ground when unconnected). With `w = w_flange - w_support` (the crank
//! speed in the block):
//!
//! ```text
//! d      = demand_map(p)                        p = clamp(pedal, 0, 1), map linear by default
//! e      = w_idle - w                           idle speed error
//! v      = kp e + I                             PI output
//! f_idle = clamp(v, 0, 1 - d)                   the idle term only adds, never above full load
//! L(w)   = clamp(1 - (w - w_max)/band, 0, 1)    limiter: 1 up to w_max, 0 from w_max + band
//! f      = (d + f_idle) L(w) k_tq                k_tq: torque_factor (1; a transmission
//!                                                controller's torque reduction, 0..1)
//! tau_d  = T_mot(w) + f (T_full(w) - T_mot(w))
//! tau'   = (tau_d - tau) / T_lag                (tau = tau_d when T_lag = 0)
//! I'     = ki e + (f_idle - v) / T_aw           (back-calculation anti-windup; I' = 0, I = 0
//!                                                when ki = 0)
//! ```
//!
//! `tau` acts `+tau` on `flange` and `-tau` on `support`, so a block on mounts sees the real
//! reaction. Delivered power `tau w` is booked as source work. The tables `T_full`, `T_mot`
//! are interpolated linearly and held constant outside their speed range. Above idle the PI
//! output is negative (`v -> (kp + ki T_aw) e` while `f_idle = 0`), so the idle term is exactly
//! zero there; at idle with a load the integral holds the torque with zero steady error.
//!
//! Start: the lagged torque at the demand; the integral at the value that makes the unloaded
//! engine's torque zero at idle, or with `idle_settled = true` at the value that makes the
//! crank's acceleration zero against the load it meets at the start (the hybrid layer's start
//! trim: a car that has stood at idle in gear, its converter at stall or its open pack
//! dragging, long enough for the governor to settle).

use super::RPM;
use super::{Ctx, Element, Power, StartTrim};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::signals::input;
use crate::signals::{Input, Signals};
use crate::spec::{Item, NumOrSignal};
use crate::table::Table1D;

crate::quantities! {
    pub enum Q {
        W = "w" in "rad/s",
        Rpm = "rpm" in "rpm",
        Tau = "tau" in "N m",
        TauDemand = "tau_demand" in "N m",
        Pedal = "pedal" in "1",
        Power = "power" in "W",
    }
}

/// The names of the built-in engines.
pub const PRESETS: &[&str] = &["I4_2.0T", "V6_3.0"];

/// Engine data in SI units (tables as rows `[w in rad/s, torque in N m]`).
#[derive(Debug, Clone, PartialEq)]
pub struct EngineData {
    pub j: f64,
    pub full_load: Vec<Vec<f64>>,
    pub motoring: Vec<Vec<f64>>,
    pub t_lag: f64,
    pub idle_speed: f64,
    pub idle_kp: f64,
    pub idle_ki: f64,
    pub idle_t_aw: f64,
    pub max_speed: Option<f64>,
    pub limiter_band: f64,
}

/// ADVISOR's closed-throttle torque correlation (JDMA, `FC_SI102_emis.m`):
/// `T_ct = -(4.448/3.281) V_d (61.02/24) (9 r^2 + 14 r)`, `r = w/w_max`, `V_d` in litres.
/// 4.448/3.281 turns lbf ft into N m, 61.02 litres into cubic inches.
pub fn advisor_closed_throttle(v_d_litre: f64, w: f64, w_max: f64) -> f64 {
    let r = w / w_max;
    -(4.448 / 3.281) * v_d_litre * (61.02 / 24.0) * (9.0 * r * r + 14.0 * r)
}

/// Built-in engine data (physics.md §5.3); `None` for an unknown name.
pub fn preset(name: &str) -> Option<EngineData> {
    match name {
        "I4_2.0T" => Some(i4_2l_turbo()),
        "V6_3.0" => Some(v6_3l()),
        _ => None,
    }
}

/// 2.0 l turbo I4: IPG CarMaker Demo_Compact (physics.md §5.3) [S]; J 0.15 kg m^2 (inside the
/// 0.12-0.2 range physics.md gives as typical [M]); idle 750 rpm (CarSim E-class [S]); lag,
/// idle gains and limiter are assumptions of this project.
fn i4_2l_turbo() -> EngineData {
    let rpm = [
        500.0, 750.0, 1000.0, 1250.0, 1500.0, 1750.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0,
        4500.0, 5000.0, 5500.0, 6000.0, 6500.0,
    ];
    let full = [
        72.4, 108.6, 144.9, 175.9, 206.9, 234.9, 251.9, 265.0, 265.0, 265.0, 263.0, 255.0, 240.0,
        223.0, 204.0, 187.0,
    ];
    let mot = [
        0.0, -5.0, -12.0, -20.0, -28.0, -36.5, -44.5, -56.8, -64.0, -65.0, -65.0, -65.0, -65.0,
        -65.0, -65.0, -65.0,
    ];
    let rows = |t: &[f64]| -> Vec<Vec<f64>> {
        rpm.iter()
            .zip(t)
            .map(|(n, tq)| vec![n * RPM, *tq])
            .collect()
    };
    EngineData {
        j: 0.15,
        full_load: rows(&full),
        motoring: rows(&mot),
        t_lag: 0.2,
        idle_speed: 750.0 * RPM,
        idle_kp: 0.006,
        idle_ki: 0.0045,
        idle_t_aw: 0.1,
        max_speed: Some(6500.0 * RPM),
        limiter_band: 20.0,
    }
}

/// 3.0 l V6 NA (1991 Dodge Caravan), ADVISOR `FC_SI102_emis.m` (physics.md §5.3) [S]: full
/// load on ADVISOR's speed grid; motoring from the closed-throttle correlation with
/// `V_d = 3.0 l`, `w_max = 510.5 rad/s`, evaluated at 0 and on the same grid. J 0.2 kg m^2 is
/// an assumption (ADVISOR 0.1 "unknown", CarSim 0.38 for a big-SUV V6/V8); idle 700 rpm.
fn v6_3l() -> EngineData {
    let w = [
        128.8, 190.7, 249.0, 310.5, 338.7, 366.9, 433.9, 471.8, 510.5,
    ];
    let full = [67.8, 122.0, 187.1, 214.2, 214.2, 214.2, 216.9, 199.3, 199.3];
    let w_max = 510.5;
    let motoring = std::iter::once(0.0)
        .chain(w)
        .map(|wi| vec![wi, advisor_closed_throttle(3.0, wi, w_max)])
        .collect();
    EngineData {
        j: 0.2,
        full_load: w.iter().zip(full).map(|(a, b)| vec![*a, b]).collect(),
        motoring,
        t_lag: 0.1,
        idle_speed: 700.0 * RPM,
        idle_kp: 0.017,
        idle_ki: 0.029,
        idle_t_aw: 0.1,
        max_speed: Some(w_max),
        limiter_band: 20.0,
    }
}

/// A speed table held constant outside its range.
#[derive(Clone)]
struct Held {
    t: Table1D,
    lo: f64,
    hi: f64,
}

impl Held {
    fn new(rows: &[Vec<f64>]) -> std::result::Result<Self, String> {
        let t = Table1D::new(rows)?;
        let (lo, hi) = (rows[0][0], rows[rows.len() - 1][0]);
        Ok(Held { t, lo, hi })
    }
    #[inline]
    fn eval(&self, x: f64) -> f64 {
        self.t.eval(x.clamp(self.lo, self.hi))
    }
}

#[derive(Clone)]
pub struct Engine {
    name: String,
    flanges: [FlangeId; 2],
    rel: Row,
    full: Held,
    mot: Held,
    /// Pedal -> fraction; `None` is the identity.
    map: Option<Held>,
    pedal: Input,
    /// Torque reduction factor `k_tq` in 0..1 (a transmission controller's request).
    torque_factor: Input,
    t_lag: f64,
    /// Lag of the idle term's torque (the fast spark-advance path); `None`: the idle term goes
    /// through `t_lag` with the rest.
    t_idle: Option<f64>,
    w_idle: f64,
    kp: f64,
    ki: f64,
    t_aw: f64,
    /// `(w_max, band)`; `None`: no limiter.
    limiter: Option<(f64, f64)>,
    w_start: f64,
    w_given: bool,
    /// The lagged torque's start value if given (else the demand at the start speed).
    tau_start: Option<f64>,
    /// Start the idle integral settled on the start load (`Element::start_trim`), not on the
    /// unloaded engine.
    idle_settled: bool,
}

/// What one evaluation of the demand law gives.
struct Demand {
    tau_d: f64,
    /// The idle term's part of `tau_d`: `f_idle L k_tq (T_full - T_mot)`.
    tau_idle: f64,
    /// PI output `v` and the clamped idle term `f_idle` (for the integrator).
    v: f64,
    f_idle: f64,
    e: f64,
}

/// The idle governor: `(w_idle, kp, ki, T_aw)`.
fn idle_governor(item: &Item, d: Option<&EngineData>) -> Result<(f64, f64, f64, f64)> {
    let w_idle = either_speed(item, "idle_speed", "idle_rpm", d.map(|d| d.idle_speed))?
        .ok_or_else(|| {
            item.missing(
                "idle_speed",
                "parameter 'idle_speed' (rad/s) or 'idle_rpm' (no preset given)",
            )
        })?;
    if w_idle <= 0.0 {
        let k = if item.has("idle_rpm") {
            "idle_rpm"
        } else {
            "idle_speed"
        };
        return Err(item.err(Some(k), format!("must be > 0, found {w_idle} rad/s")));
    }
    let kp = item.non_negative_or("idle_kp", d.map_or(0.0, |d| d.idle_kp))?;
    let ki = item.non_negative_or("idle_ki", d.map_or(0.0, |d| d.idle_ki))?;
    let t_aw = item.positive_or("idle_Taw", d.map_or(0.1, |d| d.idle_t_aw))?;
    Ok((w_idle, kp, ki, t_aw))
}

/// The speed limiter, if any: `(w_max, band)`.
fn limiter(item: &Item, d: Option<&EngineData>) -> Result<Option<(f64, f64)>> {
    let w_max = either_speed(item, "max_speed", "max_rpm", d.and_then(|d| d.max_speed))?;
    if let Some(w) = w_max.filter(|w| *w <= 0.0) {
        let k = if item.has("max_rpm") {
            "max_rpm"
        } else {
            "max_speed"
        };
        return Err(item.err(Some(k), format!("must be > 0, found {w} rad/s")));
    }
    let band = item.positive_or("limiter_band", d.map_or(20.0, |d| d.limiter_band))?;
    Ok(w_max.map(|w| (w, band)))
}

pub fn parse(
    dom: Option<Domain>,
    base: &str,
    item: &Item,
    net: &mut NetBuilder,
    sigs: &Signals,
) -> Result<Option<Box<dyn Element>>> {
    if base != "Engine" || dom == Some(Domain::Translational) {
        return Ok(None);
    }
    let data = preset_of(item)?;
    let d = data.as_ref();
    let TorqueTables {
        j,
        full_load: full_rows,
        motoring: mot_rows,
    } = torque_tables(item)?;
    let full = Held::new(&full_rows).map_err(|m| item.err(Some("full_load"), m))?;
    let mot = Held::new(&mot_rows).map_err(|m| item.err(Some("motoring"), m))?;
    check_full_above_motoring(item, &full_rows, &mot_rows, &full, &mot)?;
    let map = demand_map(item)?;
    let pedal = match item.opt_num_or_signal("pedal")? {
        None => Input::Const(0.0),
        Some(NumOrSignal::Num(p)) if !(0.0..=1.0).contains(&p) => {
            return Err(item.err(Some("pedal"), format!("must be in [0, 1], found {p}")));
        }
        Some(v) => input(item, "pedal", v, sigs)?,
    };
    let torque_factor = match item.opt_num_or_signal("torque_factor")? {
        None => Input::Const(1.0),
        Some(NumOrSignal::Num(k)) if !(0.0..=1.0).contains(&k) => {
            return Err(item.err(
                Some("torque_factor"),
                format!("must be in [0, 1], found {k}"),
            ));
        }
        Some(v) => input(item, "torque_factor", v, sigs)?,
    };
    let t_lag = item.non_negative_or("T_lag", d.map_or(0.0, |d| d.t_lag))?;
    let t_idle = item.opt_f64("idle_T_lag")?;
    if let Some(t) = t_idle.filter(|t| t.is_nan() || *t <= 0.0) {
        return Err(item.err(Some("idle_T_lag"), format!("must be > 0, found {t}")));
    }
    let (w_idle, kp, ki, t_aw) = idle_governor(item, d)?;
    let limiter = limiter(item, d)?;
    let w_start_given = item.opt_f64("w_start")?;
    let tau_start = item.opt_f64("tau_start")?;
    let idle_settled = item.opt_bool("idle_settled")?.unwrap_or(false);
    item.finish(&["type", "name"])?;

    let f = net.flange(&item.name, "flange", Domain::Rotational, FlangeKind::Normal);
    let s = net.flange(
        &item.name,
        "support",
        Domain::Rotational,
        FlangeKind::Support,
    );
    net.add_mass(f, j, &item.name);
    Ok(Some(Box::new(Engine {
        name: item.name.clone(),
        flanges: [f, s],
        rel: Row::default(),
        full,
        mot,
        map,
        pedal,
        torque_factor,
        t_lag,
        t_idle,
        w_idle,
        kp,
        ki,
        t_aw,
        limiter,
        w_start: w_start_given.unwrap_or(w_idle),
        w_given: w_start_given.is_some(),
        tau_start,
        idle_settled,
    })))
}

/// Factor from the tables' speed unit to rad/s.
fn speed_scale(item: &Item) -> Result<f64> {
    match item.opt_str("speed_unit")?.as_deref() {
        None | Some("rpm") => Ok(RPM),
        Some("rad/s") => Ok(1.0),
        Some(u) => Err(item.err(
            Some("speed_unit"),
            format!("unknown speed unit '{u}' (expected \"rpm\" or \"rad/s\")"),
        )),
    }
}

/// The preset an `Engine` table names, if any.
fn preset_of(item: &Item) -> Result<Option<EngineData>> {
    match item.opt_str("preset")? {
        Some(n) => Ok(Some(preset(&n).ok_or_else(|| {
            item.err(
                Some("preset"),
                format!("unknown preset '{n}' (known: {})", PRESETS.join(", ")),
            )
        })?)),
        None => Ok(None),
    }
}

/// An engine's crank inertia (kg m^2) and its full-load and motoring tables (rows `[rad/s,
/// N m]`): the preset's unless the table gives its own.
pub struct TorqueTables {
    pub j: f64,
    pub full_load: Vec<Vec<f64>>,
    pub motoring: Vec<Vec<f64>>,
}

/// The [`TorqueTables`] of an `Engine` table (also what a transmission controller's torque
/// model reads, model/lepelletier.rs).
pub fn torque_tables(item: &Item) -> Result<TorqueTables> {
    let data = preset_of(item)?;
    let d = data.as_ref();
    let j = match d {
        Some(d) => item.positive_or("J", d.j)?,
        None => item.positive("J")?,
    };
    let scale = speed_scale(item)?;
    Ok(TorqueTables {
        j,
        full_load: table(item, "full_load", scale, d.map(|d| &d.full_load))?,
        motoring: table(item, "motoring", scale, d.map(|d| &d.motoring))?,
    })
}

/// A `[speed, torque]` table in SI (speeds converted once), or the preset's.
fn table(
    item: &Item,
    key: &str,
    scale: f64,
    dflt: Option<&Vec<Vec<f64>>>,
) -> Result<Vec<Vec<f64>>> {
    match item.opt_rows(key, 2)? {
        Some(rows) => Ok(rows.into_iter().map(|r| vec![r[0] * scale, r[1]]).collect()),
        None => dflt.cloned().ok_or_else(|| {
            item.missing(
                key,
                &format!("parameter '{key}' (rows [speed, torque]; no preset given)"),
            )
        }),
    }
}

/// Both curves are piecewise linear and held outside their ranges, so their difference is
/// linear between the union of their breakpoints: checking every breakpoint checks all speeds.
/// The table the user gave is checked first (its rows are named), the full load first when
/// both are given.
fn check_full_above_motoring(
    item: &Item,
    full_rows: &[Vec<f64>],
    mot_rows: &[Vec<f64>],
    full: &Held,
    mot: &Held,
) -> Result<()> {
    let check_full = || -> Result<()> {
        for (i, r) in full_rows.iter().enumerate() {
            let m = mot.eval(r[0]);
            if r[1] < m {
                return Err(item.err(
                    Some("full_load"),
                    format!(
                        "row {}: full load {} N m at {:.6} rad/s is below the motoring torque {m} N m",
                        i + 1,
                        r[1],
                        r[0]
                    ),
                ));
            }
        }
        Ok(())
    };
    let check_mot = || -> Result<()> {
        for (i, r) in mot_rows.iter().enumerate() {
            let fl = full.eval(r[0]);
            if r[1] > fl {
                return Err(item.err(
                    Some("motoring"),
                    format!(
                        "row {}: motoring torque {} N m at {:.6} rad/s is above the full load {fl} N m",
                        i + 1,
                        r[1],
                        r[0]
                    ),
                ));
            }
        }
        Ok(())
    };
    if item.has("motoring") && !item.has("full_load") {
        check_mot()?;
        check_full()
    } else {
        check_full()?;
        check_mot()
    }
}

/// The pedal map: pedal from 0 to 1, fraction from 0 to 1, never decreasing.
fn demand_map(item: &Item) -> Result<Option<Held>> {
    let Some(rows) = item.opt_rows("demand_map", 2)? else {
        return Ok(None);
    };
    let bad = |m: String| Err(item.err(Some("demand_map"), m));
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    if first[0] != 0.0 || last[0] != 1.0 {
        return bad(format!(
            "pedal column must run from 0 to 1, found {} to {}",
            first[0], last[0]
        ));
    }
    if first[1] != 0.0 || last[1] != 1.0 {
        return bad(format!(
            "fraction column must run from 0 to 1, found {} to {}",
            first[1], last[1]
        ));
    }
    for (i, w) in rows.windows(2).enumerate() {
        if w[1][1] < w[0][1] {
            return bad(format!(
                "fraction must be increasing: row {} has {} after {}",
                i + 2,
                w[1][1],
                w[0][1]
            ));
        }
    }
    Held::new(&rows)
        .map(Some)
        .map_err(|m| item.err(Some("demand_map"), m))
}

/// A speed given in rad/s (`key`) or in rpm (`rpm_key`), not both; else the default.
fn either_speed(item: &Item, key: &str, rpm_key: &str, dflt: Option<f64>) -> Result<Option<f64>> {
    let a = item.opt_f64(key)?;
    let b = item.opt_f64(rpm_key)?;
    match (a, b) {
        (Some(_), Some(_)) => Err(item.err(
            Some(rpm_key),
            format!("give either '{key}' (rad/s) or '{rpm_key}', not both"),
        )),
        (Some(w), None) => Ok(Some(w)),
        (None, Some(n)) => Ok(Some(n * RPM)),
        (None, None) => Ok(dflt),
    }
}

impl Engine {
    #[inline]
    fn limiter_factor(&self, w: f64) -> f64 {
        match self.limiter {
            Some((w_max, band)) => (1.0 - (w - w_max) / band).clamp(0.0, 1.0),
            None => 1.0,
        }
    }

    #[inline]
    fn demand(&self, w: f64, (p, k_tq): (f64, f64), i: f64) -> Demand {
        let d = self.map.as_ref().map_or(p, |m| m.eval(p));
        let e = self.w_idle - w;
        let v = self.kp * e + i;
        let f_idle = v.clamp(0.0, 1.0 - d);
        let f = (d + f_idle) * self.limiter_factor(w) * k_tq;
        let (tf, tm) = (self.full.eval(w), self.mot.eval(w));
        Demand {
            tau_d: tm + f * (tf - tm),
            tau_idle: f_idle * self.limiter_factor(w) * k_tq * (tf - tm),
            v,
            f_idle,
            e,
        }
    }

    /// The pedal and the torque factor, each clamped to 0..1.
    #[inline]
    fn pedal(&self, c: &Ctx) -> (f64, f64) {
        (
            self.pedal.get(c.sig).clamp(0.0, 1.0),
            self.torque_factor.get(c.sig).clamp(0.0, 1.0),
        )
    }

    /// The torque: the lagged demand, or with `idle_T_lag` the lagged rest plus the idle
    /// term's own lagged torque `x[2]`.
    #[inline]
    fn torque(&self, x: &[f64], dem: &Demand) -> f64 {
        let fast = self.t_idle.is_some();
        let rest = match (self.t_lag > 0.0, fast) {
            (true, _) => x[0],
            (false, false) => dem.tau_d,
            (false, true) => dem.tau_d - dem.tau_idle,
        };
        if fast {
            rest + x[2]
        } else {
            rest
        }
    }

    /// Start values of the lagged torque and the integral at the start speed `w`. The
    /// integral starts at the idle fraction that makes the unloaded engine's torque zero at idle
    /// (so an engine started at idle stays there) when the controller integrates and the start
    /// is at or below idle; else at 0. The torque starts at the demand (`tau_start` overrides
    /// it). The pedal and the torque factor are taken at their values when numbers, else at 0
    /// and 1 (a signal's start value is not known when the states are set).
    fn start_states(&self, w: f64, integral: Option<f64>) -> (f64, f64, f64) {
        let (p, k_tq, d) = self.start_inputs();
        let mut i0 = 0.0;
        if self.ki > 0.0 && w <= self.w_idle {
            let (tf, tm) = (self.full.eval(self.w_idle), self.mot.eval(self.w_idle));
            let f0 = if tf > tm { -tm / (tf - tm) } else { 0.0 };
            i0 = (f0 - d).clamp(0.0, 1.0 - d);
        }
        let i0 = integral.unwrap_or(i0);
        let dem = self.demand(w, (p, k_tq), i0);
        let tau0 = self.tau_start.unwrap_or(dem.tau_d);
        match self.t_idle {
            Some(_) => (tau0 - dem.tau_idle, i0, dem.tau_idle),
            None => (tau0, i0, 0.0),
        }
    }
}

impl Engine {
    /// Pedal, torque factor and demand fraction at the start: numbers as given, clamped as
    /// `pedal()` clamps them at run time (a Constant signal is not range-checked); a signal's
    /// start value is not known when the states are set: 0 and 1.
    fn start_inputs(&self) -> (f64, f64, f64) {
        let start = |i: Input, signal: f64| match i {
            Input::Const(x) => x.clamp(0.0, 1.0),
            Input::Sig(_) => signal,
        };
        let (p, k_tq) = (start(self.pedal, 0.0), start(self.torque_factor, 1.0));
        (p, k_tq, self.map.as_ref().map_or(p, |m| m.eval(p)))
    }

    fn write_start(&self, w: f64, integral: Option<f64>, x: &mut [f64]) {
        let (tau, i, tau_idle) = self.start_states(w, integral);
        (x[0], x[1]) = (tau, i);
        if self.t_idle.is_some() {
            x[2] = tau_idle;
        }
    }
}

impl Element for Engine {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        self.rel = net.relative_row(self.flanges[1], self.flanges[0]);
    }
    fn n_states(&self) -> usize {
        2 + usize::from(self.t_idle.is_some())
    }
    fn init_states(&self, x: &mut [f64]) {
        self.write_start(self.w_start, None, x);
    }
    fn init_states_at(&self, u0: &[f64], x: &mut [f64]) {
        self.write_start(self.rel.dot(u0), None, x);
    }
    fn start_trim(&self, u0: &[f64]) -> Option<StartTrim> {
        // `idle_settled`: the integral that holds the start load at the start speed
        let d = self.start_inputs().2;
        (self.idle_settled && self.ki > 0.0 && self.rel.dot(u0) <= self.w_idle).then(|| StartTrim {
            row: self.rel.clone(),
            lo: 0.0,
            hi: 1.0 - d,
        })
    }
    fn set_trim(&self, v: f64, u0: &[f64], x: &mut [f64]) {
        self.write_start(self.rel.dot(u0), Some(v), x);
    }
    fn eval(&self, c: &Ctx, x: &[f64], dx: &mut [f64], f: &mut [f64]) {
        let w = self.rel.dot(c.u);
        let dem = self.demand(w, self.pedal(c), x[1]);
        let slow = match self.t_idle {
            Some(t) => {
                dx[2] = (dem.tau_idle - x[2]) / t;
                dem.tau_d - dem.tau_idle
            }
            None => dem.tau_d,
        };
        dx[0] = if self.t_lag > 0.0 {
            (slow - x[0]) / self.t_lag
        } else {
            0.0
        };
        dx[1] = if self.ki > 0.0 {
            self.ki * dem.e + (dem.f_idle - dem.v) / self.t_aw
        } else {
            0.0
        };
        self.rel.add_force(self.torque(x, &dem), f);
    }
    fn power(&self, c: &Ctx, x: &[f64]) -> Power {
        let w = self.rel.dot(c.u);
        let dem = self.demand(w, self.pedal(c), x[1]);
        Power {
            dissipated: 0.0,
            source: self.torque(x, &dem) * w,
        }
    }
    fn quantities(&self) -> &'static [&'static str] {
        Q::NAMES
    }
    fn units(&self) -> &'static [&'static str] {
        Q::UNITS
    }
    fn output(&self, q: usize, c: &Ctx, x: &[f64]) -> f64 {
        let w = self.rel.dot(c.u);
        let p = self.pedal(c);
        let dem = self.demand(w, p, x[1]);
        let tau = self.torque(x, &dem);
        match Q::ALL[q] {
            Q::W => w,
            Q::Rpm => w / RPM,
            Q::Tau => tau,
            Q::TauDemand => dem.tau_d,
            Q::Pedal => p.0,
            Q::Power => tau * w,
        }
    }
    fn initial_speed(&self) -> Option<(Row, f64, bool)> {
        Some((self.rel.clone(), self.w_start, self.w_given))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The V6 motoring curve as the correlation gives it: 0 at rest, -237.8 N m at w_max.
    #[test]
    fn advisor_correlation_numbers() {
        assert_eq!(advisor_closed_throttle(3.0, 0.0, 510.5), 0.0);
        let t = advisor_closed_throttle(3.0, 510.5, 510.5);
        let want = -(4.448 / 3.281) * 3.0 * 61.02 / 24.0 * 23.0;
        assert!((t - want).abs() < 1e-12 * want.abs());
        assert!((t + 237.8).abs() < 0.05, "{t}");
    }

    #[test]
    fn presets_have_full_load_above_motoring() {
        for n in PRESETS {
            let d = preset(n).unwrap();
            let (f, m) = (
                Held::new(&d.full_load).unwrap(),
                Held::new(&d.motoring).unwrap(),
            );
            for r in d.full_load.iter().chain(&d.motoring) {
                assert!(f.eval(r[0]) >= m.eval(r[0]), "{n} at {}", r[0]);
            }
        }
    }
}
