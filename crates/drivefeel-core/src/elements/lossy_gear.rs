//! Gears with losses: MSL `LossyGear` (msl_cases.md §3.4, after Pelchen, Schweiger and Otter
//! 2002, "Modeling and simulating the efficiency of gearboxes and of planetary gearboxes") and
//! `Gearbox`, the same law with one ratio and one loss table per gear, the current gear chosen
//! by a parameter (the source paper lumps transmission losses per gear).
//!
//! Kinematics are ideal, `w_a - w_s = i (w_b - w_s)`. With `tau_a`, `tau_b` the cut torques
//! into the gear,
//!
//! ```text
//! tau_b = -i (tau_a - tau_loss),     P_loss = tau_loss (w_a - w_s) >= 0.
//! ```
//!
//! The loss table rows `[w, eta_mf1, eta_mf2, tau_bf1, tau_bf2]` are interpolated at `|w_a|`
//! (`eta_mf1`: mesh efficiency when flange_a drives, `eta_mf2`: when flange_b drives;
//! `tau_bf1,2`: bearing friction referred to flange_a). The quadrant losses are
//!
//! ```text
//! Q1 = (1 - eta1) tau_a + tbf1   (w > 0, a drives)    Q2 = (1 - 1/eta2) tau_a + tbf2   (w > 0, b drives)
//! Q3 = (1 - eta1) tau_a - tbf1   (w < 0, a drives)    Q4 = (1 - 1/eta2) tau_a - tbf2   (w < 0, b drives)
//! ```
//!
//! and the driving side follows from `tau_eta = tau_a -+ tau_bf_a` with
//! `tau_bf_a = (tbf1 - tbf2) / (eta1 - 1/eta2)` (`tbf1 / 2` if both efficiencies are 1): in
//! forward sliding `tau_loss = Q1` if `tau_eta >= 0` else `Q2`; backward `Q4` if
//! `tau_eta >= 0` else `Q3`. The two branches meet at `tau_eta = 0`, so the loss is
//! continuous; with `0 < eta <= 1` and `tbf >= 0` (checked) it always opposes the motion.
//! Stuck (`w_a = 0`): `tau_loss` is the multiplier of the lock constraint and holds while
//! `Q4_0 or Q3_0 <= tau_loss <= Q1_0 or Q2_0` (the values at `w = 0`, branch by
//! `tau_a -+ tau_bf_a_0`).
//!
//! `tau_a` depends on the accelerations and `tau_loss` on `tau_a`: the mesh is therefore kept
//! as a constraint row of the hybrid system (its multiplier is `tau_a`) instead of being
//! eliminated, and `hybrid/dynamics.rs` solves the loop `tau_loss = alpha tau_a + beta` exactly. An
//! ideal table (`[[0, 1, 1, 0, 0]]`) has no loop and is eliminated like `IdealGear`.
//!
//! Losses that follow the current gear (an automatic's lumped losses during shifts): a
//! `LossyGear` with `lossMap` rows `[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2]` (gear a
//! number >= 1 or "R", read as -1) and `gear = "<signal>"` holds one table per gear and uses
//! the one of the signal's value, chosen in `start_event`: at every event, so never between
//! two (the right-hand side stays smooth), and at a run's first event from the signal at its
//! start (a system reused for the next run starts from its own signal, not from the table the
//! last run ended in). A value with no rows (0, neutral; a value between gears) uses the
//! ideal table. The ratio does not depend on the gear: the kinematics never change at events.

use crate::elements::switching::{EventStart, Mode, Multipliers, SwitchCtx, Switching};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::signals::Signals;
use crate::spec::{Item, SVal, V};
use crate::table::Table1D;

#[derive(Clone)]
pub struct LossyGear {
    pub name: String,
    flanges: [FlangeId; 3],
    pub ratio: f64,
    /// eta_mf1, eta_mf2, tau_bf1, tau_bf2 against |w_a|.
    cols: [Table1D; 4],
    /// Mesh row `c = (a - s) - i (b - s)`: multiplier `tau_a` (force `-c' tau_a`).
    pub mesh: Row,
    /// Loss row `h = i (b - s)`: the loss (or the lock multiplier) acts as `-h' tau_loss`.
    pub h: Row,
    /// Slip row `g = a - s` (`w_a` relative to the support).
    pub g: Row,
    pub mode: Mode,
    /// Forward or backward sliding: does flange_a drive (`tau_eta >= 0`)?
    pub a_drives: bool,
    /// Slip hysteresis of the slip root and of the quadrant root (rounding level).
    pub v_hyst: f64,
    pub tau_hyst: f64,
    phi_start: f64,
    /// With `lossMap` and a gear signal: the tables per gear, `cols` the one in use.
    by_gear: Option<GearTables>,
}

/// A gear number (reverse is -1) and its loss table.
type GearTable = (f64, [Table1D; 4]);

/// The loss tables of a `LossyGear` per gear and the signal that chooses among them.
#[derive(Clone)]
struct GearTables {
    /// The signal that gives the gear number.
    signal: usize,
    tables: Vec<GearTable>,
    /// The index in `tables` of the table in use; None: the ideal table.
    current: Option<usize>,
}

impl GearTables {
    /// The table of the gear the signals `sig` give, if it is not the one in use (always at the
    /// first event of a run, `initial`).
    fn select(&mut self, sig: &[f64], initial: bool) -> Option<[Table1D; 4]> {
        let g = sig[self.signal];
        let k = self.tables.iter().position(|(n, _)| *n == g);
        if !initial && k == self.current {
            return None;
        }
        self.current = k;
        Some(k.map_or_else(ideal_table, |k| self.tables[k].1.clone()))
    }
}

/// Loss coefficients at one speed.
#[derive(Debug, Clone, Copy)]
pub struct Coeffs {
    pub eta1: f64,
    pub eta2: f64,
    pub tbf1: f64,
    pub tbf2: f64,
}

impl Coeffs {
    /// Bearing part referred to flange_a, `tau_bf_a`.
    pub fn tbf_a(&self) -> f64 {
        if self.eta1 == 1.0 && self.eta2 == 1.0 {
            0.5 * self.tbf1
        } else {
            (self.tbf1 - self.tbf2) / (self.eta1 - 1.0 / self.eta2)
        }
    }
    /// `(alpha, beta)` of `tau_loss = alpha tau_a + beta` in one quadrant.
    pub fn affine(&self, forward: bool, a_drives: bool) -> (f64, f64) {
        match (forward, a_drives) {
            (true, true) => (1.0 - self.eta1, self.tbf1),
            (true, false) => (1.0 - 1.0 / self.eta2, self.tbf2),
            (false, true) => (1.0 - 1.0 / self.eta2, -self.tbf2),
            (false, false) => (1.0 - self.eta1, -self.tbf1),
        }
    }
    /// The holding range `[lo, hi]` of a stuck gear carrying `tau_a` (values at `w = 0`).
    pub fn hold_range(&self, tau_a: f64) -> (f64, f64) {
        let tb = self.tbf_a();
        let q = |fw: bool, ad: bool| {
            let (a, b) = self.affine(fw, ad);
            a * tau_a + b
        };
        let hi = q(true, tau_a - tb > 0.0);
        let lo = q(false, tau_a + tb > 0.0);
        (lo, hi)
    }
}

/// The validated loss table `lossTable` (5 columns) of `item` under `key`, or the ideal one
/// (also the check of a vehicle slot's per-gear loss rows, model/lepelletier.rs).
pub fn loss_table(item: &Item, key: &str, rows: Option<Vec<Vec<f64>>>) -> Result<[Table1D; 4]> {
    let rows = rows.unwrap_or_else(|| vec![vec![0.0, 1.0, 1.0, 0.0, 0.0]]);
    if rows[0][0] < 0.0 {
        return Err(item.err(Some(key), "the speeds (first column) must be >= 0"));
    }
    for (k, r) in rows.iter().enumerate() {
        if !(r[1] > 0.0 && r[1] <= 1.0 && r[2] > 0.0 && r[2] <= 1.0) {
            return Err(item.err(
                Some(key),
                format!(
                    "row {}: the efficiencies eta_mf1, eta_mf2 must be in (0, 1], found {}, {}",
                    k + 1,
                    r[1],
                    r[2]
                ),
            ));
        }
        if r[3] < 0.0 || r[4] < 0.0 {
            return Err(item.err(
                Some(key),
                format!(
                    "row {}: the bearing friction torques tau_bf1, tau_bf2 must be >= 0 (a loss must never drive), found {}, {}",
                    k + 1,
                    r[3],
                    r[4]
                ),
            ));
        }
    }
    let col = |c: usize| {
        let r: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0], r[c]]).collect();
        Table1D::new(&r).map_err(|m| item.err(Some(key), m))
    };
    Ok([col(1)?, col(2)?, col(3)?, col(4)?])
}

/// The ideal table `[[0, 1, 1, 0, 0]]`: no loss.
fn ideal_table() -> [Table1D; 4] {
    [1.0, 1.0, 0.0, 0.0].map(Table1D::constant)
}

fn is_ideal(cols: &[Table1D; 4]) -> bool {
    let probe = |t: &Table1D, v: f64| t.breakpoints().len() == 1 && t.eval(0.0) == v;
    probe(&cols[0], 1.0) && probe(&cols[1], 1.0) && probe(&cols[2], 0.0) && probe(&cols[3], 0.0)
}

/// `Gearbox`: ratio and loss rows of the selected gear from `ratios` and `lossMap` rows
/// `[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2]`.
fn gearbox_choice(item: &Item) -> Result<(f64, Option<Vec<Vec<f64>>>)> {
    let ratios = item
        .opt_f64_list("ratios")?
        .ok_or_else(|| item.missing("ratios", "parameter 'ratios' (an array of numbers)"))?;
    if ratios.is_empty() || ratios.contains(&0.0) {
        return Err(item.err(
            Some("ratios"),
            "must be a non-empty array of non-zero ratios",
        ));
    }
    if let Some((_, _, SVal { v: V::Str(_), .. })) = item.raw("gear") {
        return Err(item.err(
            Some("gear"),
            "a Gearbox's gear is a number, fixed for a run (its ratio sets the kinematics); for losses that follow a gear signal use a LossyGear with lossMap and gear = \"<signal>\"",
        ));
    }
    let gear = item.req_f64("gear")?;
    if gear.fract() != 0.0 || gear < 1.0 || gear as usize > ratios.len() {
        return Err(item.err(
            Some("gear"),
            format!(
                "must be an integer from 1 to {}, found {gear}",
                ratios.len()
            ),
        ));
    }
    let Some(map) = item.opt_raw_rows("lossMap", 6)? else {
        return Ok((ratios[gear as usize - 1], None));
    };
    let rows: Vec<Vec<f64>> = map
        .iter()
        .filter(|r| r[0] == gear)
        .map(|r| r[1..].to_vec())
        .collect();
    if rows.is_empty() {
        return Err(item.err(Some("lossMap"), format!("has no rows for gear {gear}")));
    }
    crate::table::validate_rows(&rows, 5)
        .map_err(|m| item.err(Some("lossMap"), format!("gear {gear}: {m}")))?;
    Ok((ratios[gear as usize - 1], Some(rows)))
}

/// A `LossyGear`'s tables: `lossTable` (one, `None` for the per-gear part) or `lossMap` with
/// `gear = "<signal>"` (one per gear; the ideal table until the first event chooses).
fn lossy_tables(item: &Item, sigs: &Signals) -> Result<([Table1D; 4], Option<GearTables>)> {
    let table = item.opt_rows("lossTable", 5)?;
    let Some(tables) = gear_map(item)? else {
        if item.has("gear") {
            return Err(item.err(
                Some("gear"),
                "selects the rows of lossMap: give lossMap = [[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2], ...] with it (or lossTable without gear)",
            ));
        }
        return Ok((loss_table(item, "lossTable", table)?, None));
    };
    if table.is_some() {
        return Err(item.err(
            Some("lossMap"),
            "give either lossTable (one table) or lossMap with gear (a table per gear), not both",
        ));
    }
    let signal = gear_signal(item, sigs)?;
    let by_gear = GearTables {
        signal,
        tables,
        current: None,
    };
    Ok((ideal_table(), Some(by_gear)))
}

/// `gear = "<signal>"`: the index of the signal that gives the gear number.
fn gear_signal(item: &Item, sigs: &Signals) -> Result<usize> {
    match item.raw("gear") {
        None => Err(item.missing(
            "gear",
            "key 'gear' with lossMap (the name of the signal that gives the gear number)",
        )),
        Some((_, _, SVal { v: V::Str(s), .. })) => sigs
            .index(s)
            .ok_or_else(|| item.err(Some("gear"), format!("refers to undefined signal '{s}'"))),
        Some((_, _, v)) => Err(item.err(
            Some("gear"),
            format!(
                "expected the name of the signal that gives the gear number, found {} (for a fixed gear give its rows as lossTable, or use a Gearbox)",
                v.shown()
            ),
        )),
    }
}

/// `lossMap = [[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2], ...]` of a `LossyGear`: each
/// gear's rows (in the order given) as a validated table; an error names the row's line.
fn gear_map(item: &Item) -> Result<Option<Vec<GearTable>>> {
    let Some((_, line, v)) = item.raw("lossMap") else {
        return Ok(None);
    };
    let at = |l: usize, m: String| {
        let mut e = item.err(Some("lossMap"), m);
        e.line = Some(l);
        e
    };
    let rows = match &v.v {
        V::Arr(rows) if !rows.is_empty() => rows,
        _ => {
            return Err(at(
                *line,
                format!("expected rows {MAP_ROW}, found {}", v.shown()),
            ))
        }
    };
    // (gear, line of its first row, its rows)
    let mut gears: Vec<(f64, usize, Vec<Vec<f64>>)> = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        let (g, nums) = map_row(r).map_err(|m| at(r.line, format!("row {}: {m}", k + 1)))?;
        match gears.iter_mut().find(|x| x.0 == g) {
            Some(x) => x.2.push(nums),
            None => gears.push((g, r.line, vec![nums])),
        }
    }
    let table = |(g, l, rows): (f64, usize, Vec<Vec<f64>>)| {
        let name = gear_name(g);
        crate::table::validate_rows(&rows, 5).map_err(|m| at(l, format!("gear {name}: {m}")))?;
        let cols = loss_table(item, "lossMap", Some(rows))
            .map_err(|e| at(l, format!("gear {name}: {}", e.message)))?;
        Ok((g, cols))
    };
    gears
        .into_iter()
        .map(table)
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

const MAP_ROW: &str = "[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2]";

/// One row of `lossMap`: its gear and its five numbers.
fn map_row(r: &SVal) -> std::result::Result<(f64, Vec<f64>), String> {
    let cells = match &r.v {
        V::Arr(c) if c.len() == 6 => c,
        V::Arr(c) => return Err(format!("has {} entries, expected 6: {MAP_ROW}", c.len())),
        _ => return Err(format!("expected {MAP_ROW}, found {}", r.shown())),
    };
    let g = gear_number(&cells[0])?;
    let nums: Option<Vec<f64>> = cells[1..]
        .iter()
        .map(|c| c.as_f64().filter(|x| x.is_finite()))
        .collect();
    let nums = nums
        .ok_or_else(|| format!("the entries after the gear must be finite numbers: {MAP_ROW}"))?;
    Ok((g, nums))
}

/// The first column of a `lossMap` row: a gear number >= 1, or "R" (-1).
fn gear_number(c: &SVal) -> std::result::Result<f64, String> {
    const WANT: &str = "a gear is a whole number 1, 2, ... or \"R\" for reverse";
    match &c.v {
        V::Str(s) if s == "R" => Ok(-1.0),
        V::Int(n) if *n >= 1 => Ok(*n as f64),
        V::Num(x) if x.fract() == 0.0 && *x >= 1.0 => Ok(*x),
        V::Str(s) => Err(format!("unknown gear label '{s}' ({WANT})")),
        V::Int(_) | V::Num(_) => Err(format!(
            "the gear {} is not a gear number ({WANT}; a gear with no rows, e.g. 0 for neutral, has the ideal table)",
            c.shown()
        )),
        _ => Err(format!(
            "the gear (first column) must be a number or \"R\", found {} ({WANT})",
            c.shown()
        )),
    }
}

/// A gear number as the docs write it (-1 is "R").
fn gear_name(g: f64) -> String {
    if g == -1.0 {
        "R".into()
    } else {
        format!("{g}")
    }
}

/// Parse `LossyGear` or `Gearbox` (`kind` without its domain prefix: the registry holds the
/// prefix to the rotational domain). An ideal one is eliminated (`Ok(Some(None))`); so is one
/// whose tables per gear are all ideal.
pub fn parse(
    kind: &str,
    item: &Item,
    net: &mut NetBuilder,
    sigs: &Signals,
) -> Result<Option<Option<LossyGear>>> {
    let (ratio, cols, by_gear) = match kind {
        "LossyGear" => {
            let ratio = item.req_f64("ratio")?;
            if ratio == 0.0 {
                return Err(item.err(Some("ratio"), "must not be 0"));
            }
            let (cols, by_gear) = lossy_tables(item, sigs)?;
            (ratio, cols, by_gear)
        }
        "Gearbox" => {
            let (r, rows) = gearbox_choice(item)?;
            (r, loss_table(item, "lossMap", rows)?, None)
        }
        _ => return Ok(None),
    };
    let phi_start = item.f64_or("phi_start", 0.0)?;
    item.finish(&["type", "name"])?;
    let d = Domain::Rotational;
    let a = net.flange(&item.name, "flange_a", d, FlangeKind::Normal);
    let b = net.flange(&item.name, "flange_b", d, FlangeKind::Normal);
    let s = net.flange(&item.name, "support", d, FlangeKind::Support);
    let ideal = match &by_gear {
        Some(m) => m.tables.iter().all(|(_, c)| is_ideal(c)),
        None => is_ideal(&cols),
    };
    if ideal {
        net.constrain(vec![(a, 1.0), (b, -ratio), (s, ratio - 1.0)]);
        return Ok(Some(None));
    }
    Ok(Some(Some(LossyGear {
        name: item.name.clone(),
        flanges: [a, b, s],
        ratio,
        cols,
        mesh: Row::default(),
        h: Row::default(),
        g: Row::default(),
        mode: Mode::Stuck,
        a_drives: true,
        v_hyst: 0.0,
        tau_hyst: 0.0,
        phi_start,
        by_gear,
    })))
}

crate::quantities! {
    pub enum Q {
        WA = "w_a" in "rad/s",
        TauA = "tau_a" in "N m",
        TauB = "tau_b" in "N m",
        TauLoss = "tau_loss" in "N m",
        Mode = "mode" in "",
        PLoss = "P_loss" in "W",
    }
}

impl LossyGear {
    pub fn bind(&mut self, net: &Network) {
        let [a, b, s] = self.flanges;
        self.g = net.relative_row(s, a);
        let hb = net.relative_row(s, b);
        self.h = scale(&hb, self.ratio);
        self.mesh = self.g.minus(&self.h);
    }

    /// Loss coefficients at slip speed `w` (of flange_a relative to the support).
    #[inline]
    pub fn coeffs(&self, w: f64) -> Coeffs {
        let x = w.abs();
        Coeffs {
            eta1: self.cols[0].eval(x).clamp(f64::MIN_POSITIVE, 1.0),
            eta2: self.cols[1].eval(x).clamp(f64::MIN_POSITIVE, 1.0),
            tbf1: self.cols[2].eval(x).max(0.0),
            tbf2: self.cols[3].eval(x).max(0.0),
        }
    }

    /// `(alpha, beta)` of the sliding loss at slip `w` in the current quadrant; zeros when
    /// stuck (the lock multiplier carries the loss then).
    #[inline]
    pub fn affine(&self, w: f64) -> (f64, f64) {
        match self.mode {
            Mode::Forward => self.coeffs(w).affine(true, self.a_drives),
            Mode::Backward => self.coeffs(w).affine(false, self.a_drives),
            _ => (0.0, 0.0),
        }
    }

    /// Driving-side indicator `tau_eta` while sliding.
    pub fn tau_eta(&self, w: f64, tau_a: f64) -> f64 {
        let tb = self.coeffs(w).tbf_a();
        if self.mode == Mode::Backward {
            tau_a + tb
        } else {
            tau_a - tb
        }
    }

    /// Stuck: excess of the lock torque over the holding range (> 0 breaks away) and the
    /// direction it slides in.
    fn lock_excess(&self, tau_a: f64, sa: f64) -> (f64, Mode) {
        let (lo, hi) = self.coeffs(0.0).hold_range(tau_a);
        if sa - hi >= lo - sa {
            (sa - hi, Mode::Forward)
        } else {
            (lo - sa, Mode::Backward)
        }
    }

    /// Three roots, positive while the mode holds: sliding [slip, driving side, 1];
    /// stuck [upper hold margin, lower hold margin, 1].
    fn gear_roots(&self, w: f64, tau_a: f64, loss: f64, r: &mut [f64]) {
        let valid = |x: f64| if x == 0.0 { f64::MIN_POSITIVE } else { x };
        match self.mode {
            Mode::Forward | Mode::Backward => {
                r[0] = valid(self.mode.dir() * w + self.v_hyst);
                let te = self.tau_eta(w, tau_a);
                r[1] = valid(if self.a_drives { te } else { -te } + self.tau_hyst);
            }
            _ => {
                let (lo, hi) = self.coeffs(0.0).hold_range(tau_a);
                r[0] = valid(hi - loss);
                r[1] = valid(loss - lo);
            }
        }
        r[2] = 1.0;
    }

    pub fn quantities(&self) -> &'static [&'static str] {
        Q::NAMES
    }

    /// The units of [`LossyGear::quantities`], in the same order.
    pub fn units(&self) -> &'static [&'static str] {
        Q::UNITS
    }

    /// Output `q` from slip speed `w`, `tau_a` and `tau_loss`.
    pub fn output(&self, q: usize, w: f64, tau_a: f64, loss: f64) -> f64 {
        match Q::ALL[q] {
            Q::WA => w,
            Q::TauA => tau_a,
            Q::TauB => -self.ratio * (tau_a - loss),
            Q::TauLoss => loss,
            Q::Mode => self.mode.code(),
            // stuck: no motion, no loss (the lock torque times a rounding-level speed)
            Q::PLoss if self.mode == Mode::Stuck => 0.0,
            Q::PLoss => loss * w,
        }
    }

    /// `phi` (angle of flange_a relative to the support) on request: its row, start value and
    /// unit.
    pub fn integrated(&self, q: &str) -> Option<(Row, f64, &'static str)> {
        (q == "phi").then(|| (self.g.clone(), self.phi_start, "rad"))
    }
}

impl Switching for LossyGear {
    fn name(&self) -> &str {
        &self.name
    }
    fn mode(&self) -> Mode {
        self.mode
    }
    fn slip_row(&self) -> &Row {
        &self.g
    }
    fn states<'a>(&self, _y: &'a [f64]) -> &'a [f64] {
        &[]
    }
    fn mode_code(&self, _sig: &[f64], _xs: &[f64]) -> f64 {
        self.mode.code()
    }

    /// A candidate for the lock when `w_a` is at 0 (within `1e-10 scale`): at the first event
    /// any `w_a` at 0; sliding, when it has reached 0 from its direction; stuck, always.
    /// With tables per gear, first the table of the gear signal's value at the event.
    fn start_event(&mut self, ev: &EventStart) -> Result<bool> {
        if let Some(cols) = self
            .by_gear
            .as_mut()
            .and_then(|m| m.select(ev.sig, ev.initial))
        {
            self.cols = cols;
        }
        let w = self.g.dot(ev.u);
        let vtol = 1e-10 * ev.scale;
        self.v_hyst = 1e-12 * ev.scale;
        let at_zero = if ev.initial {
            w.abs() <= vtol
        } else {
            match self.mode {
                Mode::Forward | Mode::Backward => self.mode.dir() * w <= vtol,
                _ => true,
            }
        };
        if !at_zero && (ev.initial || self.mode == Mode::Stuck) {
            self.mode = Mode::sliding_with(w);
        }
        Ok(at_zero)
    }
    fn stick(&mut self) {
        self.mode = Mode::Stuck;
    }
    fn excess(&self, lam: Multipliers, _sig: &[f64], _xs: &[f64]) -> (f64, Mode) {
        self.lock_excess(lam[0], lam[1])
    }
    fn excess_nudge(&self, lam: Multipliers, _sig: &[f64], _xs: &[f64]) -> f64 {
        1e-9 * (lam[0].abs() + lam[1].abs())
    }
    /// Sliding starts with flange_a driving; the quadrant settles after (hybrid/events.rs).
    fn release(&mut self, dir: Mode) {
        self.mode = dir;
        self.a_drives = true;
    }
    fn settled(&mut self, lam: Multipliers) {
        self.tau_hyst = 1e-9 * (1.0 + lam[0].abs() + lam[1].abs());
    }
    fn roots(&self, c: &SwitchCtx, lam: Multipliers, r: &mut [f64]) {
        self.gear_roots(self.g.dot(c.u), lam[0], lam[1], r);
    }
}

fn scale(r: &Row, s: f64) -> Row {
    Row {
        idx: r.idx.clone(),
        val: r.val.iter().map(|v| v * s).collect(),
    }
}
