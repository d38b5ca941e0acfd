//! The `ATController`'s keys (docs/automatic.md): the train (tooth counts, engagement table,
//! optional ratios checked against them), the element and lock-up torque maps, the shift
//! schedule, kickdown and lock-up schedule, and the phase calibration. Every error names the
//! file, the line, the element and the key.

use super::train::{gear_train, Teeth, ELEMENTS, TABLE_6HP26, TEETH_6HP26};
use crate::error::Result;
use crate::signals::{driven_named, Signals};
use crate::spec::{Item, V};
use crate::table::Table1D;

pub use crate::elements::RPM;
pub const KMH: f64 = 1.0 / 3.6;

/// One gear: its label, ratio (input over output speed), its two elements and their static
/// torque factors (element torque per unit input torque, `train.rs`).
#[derive(Debug, Clone)]
pub struct Gear {
    pub label: String,
    pub ratio: f64,
    pub els: [usize; 2],
    pub factor: [f64; 2],
}

impl Gear {
    /// The torque factor of element `k` in this gear (0 if it is not one of the gear's).
    pub fn factor_of(&self, k: usize) -> f64 {
        match self.els.iter().position(|&e| e == k) {
            Some(j) => self.factor[j],
            None => 0.0,
        }
    }
}

/// An element's (or the lock-up clutch's) pressure signal and the controller's torque map
/// `T = g (p - p_kiss)`, with its fill pulse.
#[derive(Debug, Clone, Copy)]
pub struct ElemMap {
    pub slot: usize,
    pub p_kiss: f64,
    pub gain: f64,
    pub p_max: f64,
    pub p_fill: f64,
    pub t_fill: f64,
}

impl ElemMap {
    /// The pressure for torque `t` (N m at the element), within `[0, p_max]`.
    pub fn pressure(&self, t: f64) -> f64 {
        (self.p_kiss + t.max(0.0) / self.gain).clamp(0.0, self.p_max)
    }
}

/// The calibration (docs/automatic.md, "Keys").
#[derive(Debug, Clone)]
pub struct Calibration {
    pub up: Vec<Table1D>,
    pub down: Vec<Table1D>,
    pub t_torque: f64,
    pub t_inertia: f64,
    pub t_close: f64,
    pub landing: f64,
    pub slip_gain: f64,
    pub k_red: f64,
    pub t_recover: f64,
    pub safety: f64,
    /// The engine's torque model (the ECU's): full load and motoring over the crank speed.
    pub full_load: Table1D,
    pub motoring: Table1D,
    /// The converter's curves for the turbine torque estimate, if given: capacity `C(SR)`
    /// (N m s^2/rad^2) and torque ratio `TR(SR)`, both run to `C = 0`, `TR = 1` at `SR = 1`.
    pub converter: Option<(Table1D, Table1D)>,
    pub coast_torque: f64,
    pub power_on_pedal: f64,
    pub w_sync: f64,
    pub j_turbine: f64,
    pub j_engine: f64,
    pub kd_pedal: f64,
    pub kd_rate_pedal: f64,
    pub kd_rate: f64,
    pub kd_release: f64,
    pub t_filter: f64,
    pub lu_slip_gear: usize,
    pub lu_close_gear: usize,
    pub lu_on: Table1D,
    pub lu_off: Table1D,
    pub lu_slip: f64,
    pub lu_gain: f64,
    pub lu_close_time: f64,
    pub brake_open: f64,
}

/// The default packs: D's Lepelletier6 defaults (docs/vehicle-templates.md), `p_kiss = F_0 /
/// A_p`, `gain = mu(0) n R_m A_p` at `mu(0) = 0.11`, `p_max` 12 bar.
const PACKS: [(f64, f64); 5] = [
    // (spring preload N, mu(0) n R_m A_p)
    (500.0, 0.13 * 10.0 * 0.0854 * 0.0100),
    (550.0, 0.13 * 8.0 * 0.0954 * 0.0110),
    (400.0, 0.13 * 6.0 * 0.0954 * 0.0080),
    (800.0, 0.13 * 12.0 * 0.1130 * 0.0160),
    (500.0, 0.13 * 8.0 * 0.0854 * 0.0100),
];
const AREAS: [f64; 5] = [0.0100, 0.0110, 0.0080, 0.0160, 0.0100];

/// `pg1 = { z_sun, z_ring }`, `ravigneaux = { z_sun1, z_sun2, z_ring }` (the 6HP26's by
/// default), whole numbers >= 1, rings larger than their suns. The gear sets' other keys
/// (`n_planets`, the pinion counts) are accepted and not used, so that the Lepelletier6 slot's
/// tables pass through unchanged (the slot checks them).
pub fn teeth(item: &Item) -> Result<Teeth> {
    let mut z = TEETH_6HP26;
    let count = |t: &Item, key: &str, d: f64| -> Result<f64> {
        let x = t.f64_or(key, d)?;
        if x < 1.0 || x.fract() != 0.0 {
            return Err(t.err(Some(key), format!("must be a whole number >= 1, found {x}")));
        }
        Ok(x)
    };
    if let Some(t) = item.sub("pg1")? {
        z.pg1 = [count(&t, "z_sun", 37.0)?, count(&t, "z_ring", 71.0)?];
        if z.pg1[1] <= z.pg1[0] {
            return Err(t.err(Some("z_ring"), "the ring must have more teeth than the sun"));
        }
        t.finish(&["n_planets"])?;
    }
    if let Some(t) = item.sub("ravigneaux")? {
        z.rv = [
            count(&t, "z_sun1", 31.0)?,
            count(&t, "z_sun2", 38.0)?,
            count(&t, "z_ring", 85.0)?,
        ];
        if z.rv[2] <= z.rv[0].max(z.rv[1]) {
            return Err(t.err(
                Some("z_ring"),
                "the ring must have more teeth than both suns",
            ));
        }
        t.finish(&["n_planets", "z_pinion_short", "z_pinion_long"])?;
    }
    Ok(z)
}

/// The gears of `engagement = { 1 = ["A", "D"], ..., R = ["B", "D"] }` (default the 6HP26's)
/// with their kinematics; forward gears "1", "2", ... in order, then "R" if present; each
/// pair of neighbouring forward gears must share exactly one element (a single swap).
pub fn gears(item: &Item, z: &Teeth) -> Result<Vec<Gear>> {
    let mut rows: Vec<(String, [usize; 2], Option<String>)> = Vec::new();
    match item.sub("engagement")? {
        None => {
            for (l, e) in TABLE_6HP26 {
                rows.push((l.to_string(), e, None));
            }
        }
        Some(t) => {
            for (key, _, v) in t.entries() {
                t.raw(key);
                rows.push((key.clone(), element_pair(&t, key, &v.v)?, Some(key.clone())));
            }
            t.finish(&[])?;
        }
    }
    let sub = item.sub("engagement")?;
    let err_at = |key: &Option<String>, m: String| match (&sub, key) {
        (Some(t), Some(k)) => t.err(Some(k), m),
        _ => item.err(Some("engagement"), m),
    };
    // forward gears 1..n in order, then R
    let fwd: Vec<&str> = rows
        .iter()
        .map(|r| r.0.as_str())
        .filter(|l| *l != "R")
        .collect();
    if fwd
        .iter()
        .enumerate()
        .any(|(k, l)| *l != (k + 1).to_string())
        || rows
            .iter()
            .position(|r| r.0 == "R")
            .is_some_and(|p| p + 1 != rows.len())
        || fwd.len() < 2
    {
        return Err(item.err(
            Some("engagement"),
            "the gears must be \"1\", \"2\", ... in order (at least two), then \"R\" if any",
        ));
    }
    let mut out = Vec::new();
    for (label, els, key) in &rows {
        let g = gear_train(z, *els).map_err(|m| err_at(key, format!("gear {label}: {m}")))?;
        if (label == "R") != (g.ratio < 0.0) {
            return Err(err_at(
                key,
                format!(
                    "gear {label}: ratio {:.4} has the wrong sign for its label",
                    g.ratio
                ),
            ));
        }
        out.push(Gear {
            label: label.clone(),
            ratio: g.ratio,
            els: *els,
            factor: g.factor,
        });
    }
    for k in 1..fwd.len() {
        let (a, b) = (&out[k - 1], &out[k]);
        if common(a, b).is_none() {
            return Err(err_at(
                &rows[k].2,
                format!(
                    "gears {} ({}) and {} ({}) share no element: neighbouring gears must be one swap apart (one element off, one on)",
                    a.label, names(a), b.label, names(b)
                ),
            ));
        }
    }
    check_ratios(item, &out)?;
    Ok(out)
}

fn names(g: &Gear) -> String {
    format!("{} + {}", ELEMENTS[g.els[0]], ELEMENTS[g.els[1]])
}

/// The element that gears `a` and `b` share, when they share exactly one.
pub fn common(a: &Gear, b: &Gear) -> Option<usize> {
    let shared: Vec<usize> = a
        .els
        .iter()
        .copied()
        .filter(|e| b.els.contains(e))
        .collect();
    (shared.len() == 1).then(|| shared[0])
}

fn element_pair(t: &Item, key: &str, v: &V) -> Result<[usize; 2]> {
    let V::Arr(cells) = v else {
        return Err(t.err(
            Some(key),
            format!("gear {key}: expected two shift elements, e.g. [\"A\", \"D\"]"),
        ));
    };
    let mut els = Vec::new();
    for c in cells {
        match &c.v {
            V::Str(s) if ELEMENTS.contains(&s.as_str()) => {
                els.push(ELEMENTS.iter().position(|x| x == s).expect("known"))
            }
            V::Str(s) => {
                return Err(t.err(
                    Some(key),
                    format!(
                        "gear {key}: unknown shift element '{s}' (the elements: A, B, C, D, E)"
                    ),
                ))
            }
            _ => return Err(t.err(Some(key), format!("gear {key}: element names are strings"))),
        }
    }
    match els.as_slice() {
        [a, b] => Ok([*a, *b]),
        _ => Err(t.err(
            Some(key),
            format!(
                "gear {key} closes {} element(s): a gear of this train closes exactly two",
                els.len()
            ),
        )),
    }
}

/// `ratios` (optional, one per gear of the table): each within 1e-3 relative of the ratio the
/// tooth counts give for the gear's elements.
fn check_ratios(item: &Item, gears: &[Gear]) -> Result<()> {
    let Some(r) = item.opt_f64_list("ratios")? else {
        return Ok(());
    };
    if r.len() != gears.len() {
        return Err(item.err(
            Some("ratios"),
            format!(
                "{} ratios for {} gears of the engagement table",
                r.len(),
                gears.len()
            ),
        ));
    }
    for (g, x) in gears.iter().zip(&r) {
        if (x - g.ratio).abs() > 1e-3 * g.ratio.abs() {
            return Err(item.err(
                Some("ratios"),
                format!(
                    "gear {}: ratio {x} does not match {:.6}, the ratio of its elements {} by the tooth counts (engagement table and ratios disagree)",
                    g.label, g.ratio, names(g)
                ),
            ));
        }
    }
    Ok(())
}

/// A torque map `{ p_kiss, gain, p_max, fill_time, fill_pressure }` under `key`.
fn elem_map(item: &Item, key: &str, dflt: [f64; 3], slot: usize) -> Result<ElemMap> {
    let sub = item.sub(key)?;
    let get = |k: &str, d: f64| -> Result<f64> {
        match &sub {
            Some(t) => t.f64_or(k, d),
            None => Ok(d),
        }
    };
    let m = ElemMap {
        slot,
        p_kiss: get("p_kiss", dflt[0])?,
        gain: get("gain", dflt[1])?,
        p_max: get("p_max", dflt[2])?,
        p_fill: 0.0,
        t_fill: get("fill_time", 0.0)?,
    };
    let p_fill = get("fill_pressure", m.p_kiss)?;
    let bad = |k: &str, m: &str| -> crate::error::Error {
        match &sub {
            Some(t) => t.err(Some(k), m.to_string()),
            None => item.err(Some(key), m.to_string()),
        }
    };
    if m.p_kiss < 0.0 {
        return Err(bad("p_kiss", "must be >= 0"));
    }
    if m.gain <= 0.0 {
        return Err(bad("gain", "must be > 0 (N m/Pa)"));
    }
    if m.p_max <= m.p_kiss {
        return Err(bad("p_max", "must lie above p_kiss"));
    }
    if m.t_fill < 0.0 {
        return Err(bad("fill_time", "must be >= 0"));
    }
    if !(0.0..=m.p_max).contains(&p_fill) {
        return Err(bad("fill_pressure", "must be in [0, p_max]"));
    }
    if let Some(t) = &sub {
        t.finish(&[])?;
    }
    Ok(ElemMap { p_fill, ..m })
}

/// The five element maps (keys `A` ... `E`) with their pressure signals
/// (`pressure_signals`, default `tcu_p_A` ... `tcu_p_E`).
pub fn element_maps(item: &Item, sigs: &Signals) -> Result<[ElemMap; 5]> {
    let names = match item.opt_str_list("pressure_signals")? {
        Some(n) if n.len() == 5 => n,
        Some(n) => {
            return Err(item.err(
                Some("pressure_signals"),
                format!("expected five signal names (A ... E), found {}", n.len()),
            ))
        }
        None => ELEMENTS.iter().map(|e| format!("tcu_p_{e}")).collect(),
    };
    let mut out = Vec::new();
    for k in 0..5 {
        let key = if item.has("pressure_signals") {
            "pressure_signals"
        } else {
            ELEMENTS[k]
        };
        let slot = driven_named(item, key, &names[k], sigs)?;
        let (f0, g) = PACKS[k];
        out.push(elem_map(
            item,
            ELEMENTS[k],
            [f0 / AREAS[k], g, 12.0e5],
            slot,
        )?);
    }
    Ok(out.try_into().expect("five"))
}

/// The lock-up clutch's map (`lockup`, default the LockupClutch of
/// examples/converter/LockupEngagement.toml: p_release 0.5 bar, `mu(0) n R_m A_piston` =
/// 0.13 x 2 x 0.11565 m x 0.03 m^2, 5 bar) and its signal `lockup_signal`.
pub fn lockup_map(item: &Item, sigs: &Signals) -> Result<ElemMap> {
    let name = item
        .opt_str("lockup_signal")?
        .unwrap_or_else(|| "tcu_p_lockup".into());
    let key = if item.has("lockup_signal") {
        "lockup_signal"
    } else {
        "lockup"
    };
    let slot = driven_named(item, key, &name, sigs)?;
    elem_map(
        item,
        "lockup",
        [0.5e5, 0.13 * 2.0 * 0.11565 * 0.03, 5.0e5],
        slot,
    )
}

/// The shift lines `key = [[pedal, v_1, ..., v_n-1], ...]` (km/h), one table per gear step.
fn shift_lines(item: &Item, key: &str, n_fwd: usize, dflt: &[[f64; 6]]) -> Result<Vec<Table1D>> {
    let rows = match item.opt_rows(key, n_fwd)? {
        Some(r) => r,
        None if n_fwd == 6 => dflt.iter().map(|r| r.to_vec()).collect(),
        None => {
            return Err(item.missing(
                key,
                &format!("key '{key}' (the default lines are for six gears)"),
            ))
        }
    };
    (1..n_fwd)
        .map(|c| {
            let col: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0], r[c] * KMH]).collect();
            Table1D::new(&col).map_err(|m| item.err(Some(key), m))
        })
        .collect()
}

/// A table over the pedal of one speed (km/h): `[[pedal, km/h], ...]` or a number.
fn speed_line(item: &Item, key: &str, dflt: &[[f64; 2]]) -> Result<Table1D> {
    if let Ok(Some(x)) = item.opt_f64(key) {
        return Ok(Table1D::constant(x * KMH));
    }
    let rows = match item.opt_rows(key, 2)? {
        Some(r) => r,
        None => dflt.iter().map(|r| r.to_vec()).collect(),
    };
    let rows: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0], r[1] * KMH]).collect();
    Table1D::new(&rows).map_err(|m| item.err(Some(key), m))
}

/// `hi` above `lo` at every pedal (exact for piecewise-linear lines: checked at the union of
/// their breakpoints and the ends).
fn above(hi: &Table1D, lo: &Table1D) -> Option<(f64, f64, f64)> {
    let mut ps: Vec<f64> = hi
        .breakpoints()
        .iter()
        .chain(lo.breakpoints())
        .copied()
        .collect();
    ps.extend([0.0, 1.0]);
    ps.into_iter()
        .filter(|p| (0.0..=1.0).contains(p))
        .map(|p| (p, hi.eval(p), lo.eval(p)))
        .find(|(_, h, l)| h <= l)
}

/// The default schedule (km/h over the pedal; docs/automatic.md, "Calibration").
const UP: [[f64; 6]; 3] = [
    [0.0, 16.0, 30.0, 45.0, 60.0, 76.0],
    [0.3, 18.0, 33.0, 50.0, 66.0, 84.0],
    [1.0, 43.0, 77.0, 118.0, 157.0, 205.0],
];
const DOWN: [[f64; 6]; 3] = [
    [0.0, 9.0, 18.0, 29.0, 41.0, 55.0],
    [0.3, 11.0, 22.0, 35.0, 48.0, 63.0],
    [1.0, 30.0, 60.0, 95.0, 130.0, 170.0],
];

/// `converter = { SR = [...], TR = [...], K = [...] }` (K in rpm/sqrt(N m), as the steady
/// `TorqueConverter`'s default notation): the curves the turbine torque estimate reads.
fn converter(item: &Item) -> Result<Option<(Table1D, Table1D)>> {
    let Some(t) = item.sub("converter")? else {
        return Ok(None);
    };
    let list = |k: &str| -> Result<Vec<f64>> {
        t.opt_f64_list(k)?
            .ok_or_else(|| t.missing(k, &format!("key '{k}' (a list)")))
    };
    let (sr, tr, k) = (list("SR")?, list("TR")?, list("K")?);
    t.finish(&[])?;
    if sr.len() != tr.len() || sr.len() != k.len() || sr.is_empty() {
        return Err(t.err(Some("SR"), "SR, TR and K need one value each per point"));
    }
    if sr.iter().any(|x| !(0.0..1.0).contains(x)) || k.iter().any(|x| *x <= 0.0) {
        return Err(t.err(Some("SR"), "SR points in [0, 1), K > 0"));
    }
    let mut c: Vec<Vec<f64>> = sr
        .iter()
        .zip(&k)
        .map(|(x, k)| vec![*x, 1.0 / (k * RPM).powi(2)])
        .collect();
    let mut r: Vec<Vec<f64>> = sr.iter().zip(&tr).map(|(x, y)| vec![*x, *y]).collect();
    c.push(vec![1.0, 0.0]);
    r.push(vec![1.0, 1.0]);
    let cap = Table1D::new(&c).map_err(|m| t.err(Some("SR"), m))?;
    let ratio = Table1D::new(&r).map_err(|m| t.err(Some("SR"), m))?;
    Ok(Some((held(cap, &c), held(ratio, &r))))
}

/// An engine torque table `[[rpm, N m], ...]` (a number: constant), held outside its range.
fn engine_table(item: &Item, key: &str, dflt: f64) -> Result<Table1D> {
    if let Ok(Some(x)) = item.opt_f64(key) {
        return Ok(Table1D::constant(x));
    }
    match item.opt_rows(key, 2)? {
        None => Ok(Table1D::constant(dflt)),
        Some(rows) => {
            let rows: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0] * RPM, r[1]]).collect();
            let t = Table1D::new(&rows).map_err(|m| item.err(Some(key), m))?;
            Ok(held(t, &rows))
        }
    }
}

/// A table held constant outside its first and last rows (as the engine's tables).
fn held(t: Table1D, rows: &[Vec<f64>]) -> Table1D {
    let mut r = rows.to_vec();
    if r.len() >= 2 {
        let (first, last) = (r[0].clone(), r[r.len() - 1].clone());
        r.insert(0, vec![first[0] - 1e6, first[1]]);
        r.push(vec![last[0] + 1e6, last[1]]);
        return Table1D::new(&r).unwrap_or(t);
    }
    t
}

fn gear_number(item: &Item, key: &str, dflt: f64, n_fwd: usize) -> Result<usize> {
    let g = item.f64_or(key, dflt)?;
    if g < 1.0 || g.fract() != 0.0 || g as usize > n_fwd + 1 {
        return Err(item.err(
            Some(key),
            format!(
                "must be a forward gear 1..{n_fwd} (or {} for never), found {g}",
                n_fwd + 1
            ),
        ));
    }
    Ok(g as usize - 1)
}

pub fn calibration(item: &Item, n_fwd: usize) -> Result<Calibration> {
    let up = shift_lines(item, "upshift", n_fwd, &UP)?;
    let down = shift_lines(item, "downshift", n_fwd, &DOWN)?;
    for (n, (u, d)) in up.iter().zip(&down).enumerate() {
        if let Some((p, vu, vd)) = above(u, d) {
            return Err(item.err(
                Some("downshift"),
                format!(
                    "gear {}: at pedal {p} the {}-{} up-shift line ({:.1} km/h) lies at or below the {}-{} down-shift line ({:.1} km/h)",
                    n + 2, n + 1, n + 2, vu / KMH, n + 2, n + 1, vd / KMH
                ),
            ));
        }
    }
    let lu_on = speed_line(item, "lockup_on", &[[0.0, 25.0], [1.0, 60.0]])?;
    let lu_off = speed_line(item, "lockup_off", &[[0.0, 18.0], [1.0, 50.0]])?;
    if let Some((p, a, b)) = above(&lu_on, &lu_off) {
        return Err(item.err(
            Some("lockup_off"),
            format!("at pedal {p} the lock-up on line ({:.1} km/h) lies at or below its off line ({:.1} km/h)", a / KMH, b / KMH),
        ));
    }
    let cal = Calibration {
        up,
        down,
        t_torque: item.positive_or("torque_phase_time", 0.15)?,
        t_inertia: item.positive_or("inertia_phase_time", 0.3)?,
        t_close: item.positive_or("close_time", 0.1)?,
        landing: item.positive_or("landing", 0.01)?,
        slip_gain: item.positive_or("slip_gain", 10.0)?,
        k_red: item.f64_or("torque_reduction", 0.6)?,
        t_recover: item.positive_or("recover_time", 0.2)?,
        safety: item.positive_or("capacity_margin", 1.3)?,
        full_load: engine_table(
            item,
            "engine_full_load",
            item.positive_or("torque_estimate", 250.0)?,
        )?,
        motoring: engine_table(item, "engine_motoring", 0.0)?,
        converter: converter(item)?,
        coast_torque: item.non_negative_or("coast_torque", 20.0)?,
        power_on_pedal: item.positive_or("power_on_pedal", 0.05)?,
        w_sync: item.positive_or("sync_slip_rpm", 150.0)? * RPM,
        j_turbine: item.positive_or("J_turbine", 0.1)?,
        j_engine: item.positive_or("J_engine", 0.3)?,
        kd_pedal: item.positive_or("kickdown_pedal", 0.95)?,
        kd_rate_pedal: item.positive_or("kickdown_rate_pedal", 0.6)?,
        kd_rate: item.positive_or("kickdown_rate", 3.0)?,
        kd_release: item.positive_or("kickdown_release", 0.5)?,
        t_filter: item.positive_or("pedal_filter_time", 0.05)?,
        lu_slip_gear: gear_number(item, "lockup_slip_gear", 2.0, n_fwd)?,
        lu_close_gear: gear_number(item, "lockup_close_gear", 3.0, n_fwd)?,
        lu_on,
        lu_off,
        lu_slip: item.positive_or("lockup_slip_rpm", 40.0)? * RPM,
        lu_gain: item.positive_or("lockup_slip_gain", 5.0)?,
        lu_close_time: item.positive_or("lockup_close_time", 0.5)?,
        brake_open: item.positive_or("brake_open", 0.05)?,
    };
    if !(0.0..=1.0).contains(&cal.k_red) {
        return Err(item.err(
            Some("torque_reduction"),
            format!("must be in [0, 1], found {}", cal.k_red),
        ));
    }
    if cal.kd_release >= cal.kd_pedal.min(cal.kd_rate_pedal) {
        return Err(item.err(
            Some("kickdown_release"),
            "must lie below kickdown_pedal and kickdown_rate_pedal",
        ));
    }
    Ok(cal)
}
