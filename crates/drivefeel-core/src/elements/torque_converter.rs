//! Torque converter, steady-state (capacity-factor) model: the standard launch model
//! (physics.md §1.3; e.g. ADVISOR `TX_AUTO4_4L60E`, Chrono `ChShaftsTorqueConverter`).
//!
//! Flanges `impeller`, `turbine` and `housing` (grounded when unconnected); speeds relative to
//! the housing, `wp = w_impeller - w_h`, `wt = w_turbine - w_h`.
//!
//! Drive (`|wp| >= |wt|`): speed ratio `SR = wt / wp` in [-1, 1],
//!
//! ```text
//! Tp = C(SR) wp |wp|        (absorbed by the impeller; C = 1 / K^2 the capacity factor)
//! Tt = TR(SR) Tp            (delivered to the turbine)
//! ```
//!
//! Coast (`|wt| > |wp|`, the turbine overruns): the converter works as a fluid coupling driven
//! by the turbine, `SR' = wp / wt`, `Tc = C(SR') wt |wt|` absorbed by the turbine and delivered
//! to the impeller (torque ratio 1, the stator freewheels).
//!
//! The curves are given at `SR` points in [0, 1); below the first point they are held, and from
//! the last point they run linearly to `C = 0`, `TR = 1` at `SR = 1` (no torque without slip), so
//! the torques are continuous through `SR = 1` and, being quadratic in the speeds with bounded
//! ratios, through zero speed; both speeds reversed reverse every torque. The housing carries
//! the reaction `Tp - Tt` (the stator's). Dissipated power `Tp wp - Tt wt >= 0` (drive, checked
//! at load through `SR TR <= 1`) and `Tc (wt - wp) >= 0` (coast).
//!
//! Capacity notations (one of): `K` with `K_unit` = "rpm/sqrt(Nm)" (default), "rpm/sqrt(lbf ft)"
//! or "rad/s/sqrt(Nm)" (`C = 1 / K^2` after conversion); `capacity` = `C` in N m s^2/rad^2;
//! `MP2000` = impeller torque at 2000 rpm in N m (`C = MP2000 / (2000 rpm)^2`).

use super::RPM;
use super::{Ctx, Element, Power};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::spec::Item;
use crate::table::Table1D;

/// N m per lbf ft (exact: 0.3048 m x 4.4482216152605 N).
const LBF_FT: f64 = 0.3048 * 4.448_221_615_260_5;

#[derive(Clone)]
pub struct TorqueConverter {
    name: String,
    /// impeller, turbine, housing, stator.
    flanges: [FlangeId; 4],
    /// Speed ratio points, the capacity factor C and the torque ratio at them, closed at
    /// (1, 0) and (1, 1).
    sr0: f64,
    cap: Table1D,
    tr: Table1D,
    rp: Row,
    rt: Row,
    rs: Row,
}

/// Keys of the steady model (accepted and ignored by the dynamic one).
const STEADY_KEYS: &[&str] = &["SR", "TR", "K", "K_unit", "capacity", "MP2000"];

crate::quantities! {
    pub enum Q {
        WImpeller = "w_impeller" in "rad/s",
        WTurbine = "w_turbine" in "rad/s",
        Sr = "SR" in "1",
        TauImpeller = "tau_impeller" in "N m",
        TauTurbine = "tau_turbine" in "N m",
        Tr = "TR" in "1",
        PLoss = "P_loss" in "W",
        WStator = "w_stator" in "rad/s",
        TauStator = "tau_stator" in "N m",
    }
}

pub fn parse(
    dom: Option<crate::network::Domain>,
    base: &str,
    item: &Item,
    net: &mut NetBuilder,
) -> Result<Option<Box<dyn Element>>> {
    if base != "TorqueConverter" || dom == Some(Domain::Translational) {
        return Ok(None);
    }
    match item.opt_str("model")?.as_deref() {
        None | Some("steady") => {}
        Some("dynamic") => {
            // the steady keys are accepted so that `model` alone switches: check them anyway
            if STEADY_KEYS.iter().any(|k| item.has(k)) {
                curves(item)?;
            }
            return super::torque_converter_dynamic::parse(item, net, STEADY_KEYS).map(Some);
        }
        Some(m) => {
            return Err(item.err(
                Some("model"),
                format!("unknown converter model '{m}' (known: steady, dynamic)"),
            ))
        }
    }
    let (sr, tr, cap) = curves(item)?;
    super::torque_converter_dynamic::check_given_keys(item)?;
    let mut j = [
        item.non_negative_or("J_impeller", 0.0)?,
        item.non_negative_or("J_turbine", 0.0)?,
        item.non_negative_or("J_stator", 0.0)?,
    ];
    // with a stated torus the J_* are the metal parts: the fluid is added, as the dynamic
    // model does
    if let Some(fluid) = super::torque_converter_dynamic::fluid_inertias(item)? {
        j.iter_mut().zip(fluid).for_each(|(j, f)| *j += f);
    }
    let [jp, jt, js] = j;
    let mut allowed = vec!["type", "name"];
    allowed.extend(
        super::torque_converter_dynamic::KEYS
            .iter()
            .filter(|k| **k != "J_stator"),
    );
    item.finish(&allowed)?;
    let d = Domain::Rotational;
    let p = net.flange(&item.name, "impeller", d, FlangeKind::Normal);
    let t = net.flange(&item.name, "turbine", d, FlangeKind::Normal);
    // an open impeller or turbine without an inertia of its own is a massless body that the
    // curves alone would have to move
    let open = "has no inertia of its own and must be connected";
    for (f, j, side) in [
        (p, jp, "impeller (J_impeller = 0)"),
        (t, jt, "turbine (J_turbine = 0)"),
    ] {
        if j == 0.0 {
            net.require_connection(f, &format!("the converter's {side} {open}"));
        }
    }
    let h = net.flange(&item.name, "housing", d, FlangeKind::Support);
    // the dynamic model's stator flange, so that `model` alone switches: grounded when left
    // unconnected; no torque acts on it here (the reaction is the housing's)
    let st = net.flange(&item.name, "stator", d, FlangeKind::Support);
    if js > 0.0 {
        net.add_mass(st, js, &item.name);
    }
    if jp > 0.0 {
        net.add_mass(p, jp, &item.name);
    }
    if jt > 0.0 {
        net.add_mass(t, jt, &item.name);
    }
    Ok(Some(Box::new(TorqueConverter {
        name: item.name.clone(),
        flanges: [p, t, h, st],
        sr0: sr[0],
        cap: curve(item, "SR", &sr, &cap, 0.0)?,
        tr: curve(item, "TR", &sr, &tr, 1.0)?,
        rp: Row::default(),
        rt: Row::default(),
        rs: Row::default(),
    })))
}

/// The steady curves a converter table gives (speed ratios, torque ratios, capacity factors
/// `C` in N m s^2/rad^2), checked; none when it gives no `SR` (a dynamic model from its
/// geometry alone). What a transmission controller's turbine torque estimate reads.
#[allow(clippy::type_complexity)]
pub fn steady_curves(item: &Item) -> Result<Option<(Vec<f64>, Vec<f64>, Vec<f64>)>> {
    match item.has("SR") {
        true => curves(item).map(Some),
        false => Ok(None),
    }
}

/// The steady model's curves, checked: speed ratios, torque ratios, capacity factors.
#[allow(clippy::type_complexity)]
fn curves(item: &Item) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let sr = item
        .opt_f64_list("SR")?
        .ok_or_else(|| item.missing("SR", "parameter 'SR' (speed ratios)"))?;
    check_sr(item, &sr)?;
    let tr = item
        .opt_f64_list("TR")?
        .ok_or_else(|| item.missing("TR", "parameter 'TR' (torque ratios)"))?;
    same_len(item, "TR", &tr, &sr)?;
    if let Some(k) = tr.iter().position(|x| x.is_nan() || *x <= 0.0) {
        return Err(item.err(
            Some("TR"),
            format!("entry {} must be > 0, found {}", k + 1, tr[k]),
        ));
    }
    let cap = capacity(item, &sr)?;
    check_efficiency(item, &sr, &tr)?;
    Ok((sr, tr, cap))
}

fn check_sr(item: &Item, sr: &[f64]) -> Result<()> {
    if sr.is_empty() {
        return Err(item.err(Some("SR"), "needs at least one speed ratio"));
    }
    if sr[0] < 0.0 {
        return Err(item.err(
            Some("SR"),
            format!("speed ratios must be >= 0, found {}", sr[0]),
        ));
    }
    if let Some(k) = sr.windows(2).position(|w| w[1] <= w[0]) {
        return Err(item.err(
            Some("SR"),
            format!(
                "speed ratios must be strictly increasing: entry {} is {} after {}",
                k + 2,
                sr[k + 1],
                sr[k]
            ),
        ));
    }
    let last = sr[sr.len() - 1];
    if last >= 1.0 {
        return Err(item.err(
            Some("SR"),
            format!(
                "the curves must end below speed ratio 1 (found {last}): at SR = 1 a converter \
                 transmits no torque, and drivefeel closes the curves there (C = 0, TR = 1)"
            ),
        ));
    }
    Ok(())
}

fn same_len(item: &Item, key: &str, v: &[f64], sr: &[f64]) -> Result<()> {
    if v.len() != sr.len() {
        return Err(item.err(
            Some(key),
            format!("has {} entries but SR has {}", v.len(), sr.len()),
        ));
    }
    Ok(())
}

/// The capacity factor `C` (N m s^2/rad^2) at the SR points from whichever notation is given.
fn capacity(item: &Item, sr: &[f64]) -> Result<Vec<f64>> {
    let given: Vec<&str> = ["K", "capacity", "MP2000"]
        .into_iter()
        .filter(|k| item.has(k))
        .collect();
    let key = match given.as_slice() {
        [k] => *k,
        [] => {
            return Err(item
                .err(
                    None,
                    "missing the capacity: give one of K, capacity, MP2000",
                )
                .with_key("K"))
        }
        _ => {
            return Err(item.err(
                Some(given[1]),
                format!(
                    "give only one capacity notation, found {}",
                    given.join(" and ")
                ),
            ))
        }
    };
    let v = item.opt_f64_list(key)?.unwrap_or_default();
    same_len(item, key, &v, sr)?;
    if let Some(k) = v.iter().position(|x| !x.is_finite() || *x <= 0.0) {
        return Err(item.err(
            Some(key),
            format!("entry {} must be a positive number, found {}", k + 1, v[k]),
        ));
    }
    let unit = item.opt_str("K_unit")?;
    if key != "K" && unit.is_some() {
        return Err(item.err(Some("K_unit"), "applies only to K"));
    }
    Ok(match key {
        "K" => {
            let f = match unit.as_deref().unwrap_or("rpm/sqrt(Nm)") {
                "rpm/sqrt(Nm)" => RPM,
                "rpm/sqrt(lbf ft)" => RPM / LBF_FT.sqrt(),
                "rad/s/sqrt(Nm)" => 1.0,
                u => {
                    return Err(item.err(
                        Some("K_unit"),
                        format!("unknown unit '{u}' (known: rpm/sqrt(Nm), rpm/sqrt(lbf ft), rad/s/sqrt(Nm))"),
                    ))
                }
            };
            v.iter().map(|k| 1.0 / (k * f).powi(2)).collect()
        }
        "capacity" => v,
        _ => v.iter().map(|t| t / (2000.0 * RPM).powi(2)).collect(),
    })
}

/// `eta = SR TR <= 1` on every segment (TR linear between points, to 1 at SR = 1): a converter
/// must not deliver more power than it takes.
fn check_efficiency(item: &Item, sr: &[f64], tr: &[f64]) -> Result<()> {
    let mut s: Vec<f64> = sr.to_vec();
    let mut t: Vec<f64> = tr.to_vec();
    s.push(1.0);
    t.push(1.0);
    for k in 0..s.len() - 1 {
        let (s0, s1, t0, t1) = (s[k], s[k + 1], t[k], t[k + 1]);
        // eta(x) = x (t0 + b (x - s0)) on [s0, s1]: check the ends and the vertex
        let b = (t1 - t0) / (s1 - s0);
        let eta = |x: f64| x * (t0 + b * (x - s0));
        let mut cands = vec![s0, s1];
        if b != 0.0 {
            let v = (b * s0 - t0) / (2.0 * b);
            if v > s0 && v < s1 {
                cands.push(v);
            }
        }
        if let Some(x) = cands.into_iter().find(|&x| eta(x) > 1.0 + 1e-12) {
            return Err(item.err(
                Some("TR"),
                format!(
                    "efficiency SR TR = {:.6} > 1 at SR = {x:.6}: the converter would deliver more power than it takes",
                    eta(x)
                ),
            ));
        }
    }
    Ok(())
}

/// The curve `(sr, y)` closed at `(1, end)`: no torque without slip, torque ratio 1 there.
fn curve(item: &Item, key: &str, sr: &[f64], y: &[f64], end: f64) -> Result<Table1D> {
    let mut rows: Vec<Vec<f64>> = sr.iter().zip(y).map(|(x, y)| vec![*x, *y]).collect();
    rows.push(vec![1.0, end]);
    Table1D::new(&rows).map_err(|m| item.err(Some(key), m))
}

impl TorqueConverter {
    /// A curve at speed ratio `s` (<= 1), held below the first point.
    fn at(&self, t: &Table1D, s: f64) -> f64 {
        t.eval(s.max(self.sr0))
    }

    /// Torques on the (impeller, turbine) flanges at relative speeds (wp, wt).
    fn torques(&self, wp: f64, wt: f64) -> (f64, f64) {
        if wp.abs() >= wt.abs() {
            if wp == 0.0 {
                return (0.0, 0.0);
            }
            let s = wt / wp;
            let tp = self.at(&self.cap, s) * wp * wp.abs();
            (-tp, self.at(&self.tr, s) * tp)
        } else {
            let s = wp / wt;
            let tc = self.at(&self.cap, s) * wt * wt.abs();
            (tc, -tc)
        }
    }

    fn speeds(&self, u: &[f64]) -> (f64, f64) {
        (self.rp.dot(u), self.rt.dot(u))
    }
}

impl Element for TorqueConverter {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        let [p, t, h, s] = self.flanges;
        self.rp = net.relative_row(h, p);
        self.rt = net.relative_row(h, t);
        self.rs = net.relative_row(h, s);
    }
    fn eval(&self, c: &Ctx, _x: &[f64], _dx: &mut [f64], f: &mut [f64]) {
        let (wp, wt) = self.speeds(c.u);
        let (tau_p, tau_t) = self.torques(wp, wt);
        // torque on impeller and turbine; the housing takes -(tau_p + tau_t) through the rows
        self.rp.add_force(tau_p, f);
        self.rt.add_force(tau_t, f);
    }
    fn power(&self, c: &Ctx, _x: &[f64]) -> Power {
        let (wp, wt) = self.speeds(c.u);
        let (tau_p, tau_t) = self.torques(wp, wt);
        Power {
            dissipated: -(tau_p * wp + tau_t * wt),
            source: 0.0,
        }
    }
    fn quantities(&self) -> &'static [&'static str] {
        Q::NAMES
    }
    fn units(&self) -> &'static [&'static str] {
        Q::UNITS
    }
    fn output(&self, q: usize, c: &Ctx, _x: &[f64]) -> f64 {
        let (wp, wt) = self.speeds(c.u);
        let (tau_p, tau_t) = self.torques(wp, wt);
        match Q::ALL[q] {
            Q::WImpeller => wp,
            Q::WTurbine => wt,
            Q::Sr => {
                if wp == 0.0 {
                    f64::NAN
                } else {
                    wt / wp
                }
            }
            // torque absorbed by the impeller and delivered to the turbine
            Q::TauImpeller => -tau_p,
            Q::TauTurbine => tau_t,
            Q::Tr => {
                if tau_p == 0.0 {
                    f64::NAN
                } else {
                    -tau_t / tau_p
                }
            }
            Q::PLoss => -(tau_p * wp + tau_t * wt),
            Q::WStator => self.rs.dot(c.u),
            // the reaction Tt - Tp the housing (the stator's support) takes
            Q::TauStator => tau_t + tau_p,
        }
    }
}
