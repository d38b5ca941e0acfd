//! Dual-clutch transmission controller (`DCTController`): launch control, shift schedule,
//! pre-selection and clutch-to-clutch shifts (docs/dct.md). A controller element: it adds no
//! force; it reads speeds through its four sensor flanges and the driver's signals, and writes
//! driven signals (`Element::control`): the two clutch pressure commands, one sleeve force
//! per gear and the engine's torque factor. Its decisions are discrete states that change at
//! its own root functions (state events); between events every command is a smooth function
//! of time, speeds and signals.
//!
//! Sensors: `engine` (crank speed `w_e`), `shaft_1`, `shaft_2` (the input shafts of clutch 1
//! and 2), `output` (the gearset output `w_o`), each relative to `housing` (the gear case;
//! ground when unconnected): a gear's ratio holds between speeds in its case. Vehicle speed estimate `v = w_o r_w / i_fd`.
//! Clutch `k` (an `engagement_K<k>` wet clutch) is commanded by pressure; its torque model in
//! the controller (the calibration's torque-to-pressure map) is `T = g_k (p - p_kiss,k)`,
//! `p = p_kiss,k + T / g_k`, clamped to `[0, p_max,k]`.
//!
//! Phases (output `phase`: 0 launch, 1 in gear, 2 torque phase (with the on-coming fill),
//! 3 inertia phase):
//!
//! ```text
//! standby   launch clutch at p_standby (pre-filled below the kiss point), other clutch 0
//! launch    from the pedal crossing pedal_launch at t_L; tau = t - t_L:
//!           T* = r(tau) ((w_e - w_0) / K)^2 for w_e > w_0   (a converter-like K factor)
//!           r(tau) = s (g + (1 - g) s), s = min(tau / T_on, 1), g = onset_gain(T_oil),
//!           T_on = onset_time(T_oil): cold oil gets a reduced and reshaped onset
//! closing   from slip w_e - w_s = w_close: T* plus the soft-landing torque of the inertia
//!           phase's slip plan (below) over t_close, then p_max
//! drive     engaged clutch at p_max, the other at 0; the next gear pre-selected
//! fill      (shift) the on-coming clutch at p_kiss, the off-going one lowered to the
//!           pressure of s_f T_est (its capacity just above the torque it carries), t_fill
//! torque    x = (t - t_0) / t_torque: on-coming T_est x, off-going s_f T_est (1 - x)
//! inertia   off-going 0; on-coming T_c = k T_est + J_e (2 |dw_0| (1 - x) / t_inertia + w_c e)
//!           along the slip plan s* = dw_0 ((1 - x)^2 - eps) (a soft landing; e the slip
//!           behind plan), k and the engine's torque factor k_red in a power-on up-shift,
//!           else 1; ends when the on-coming slip is 0
//! ```
//!
//! `T_est = pedal T_max` is the controller's engine torque estimate. After a shift the torque
//! factor returns to 1 linearly over `t_recover`. Schedule: up-shift from gear n when
//! `v >= v_up,n(pedal)`, down-shift when `v <= v_down,n(pedal)` (tables over the pedal, the
//! up-shift line above the down-shift line at every pedal); a shift starts once the target
//! gear is pre-selected and synchronised (its input shaft turning at `i w_o`). With
//! `gear_demand` (a signal, manual mode) the demanded gear replaces the schedule.
//! Pre-selection: in gear n the idle shaft carries n + 1 (or n - 1 when a down-shift is asked
//! for); changing it releases the old sleeve and applies the new one `sleeve_delay` later.

use super::RPM;
use super::{Ctx, Element};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::signals::{driven_named, driven_slot, input_or, Input, Signals};
use crate::spec::Item;
use crate::table::Table1D;

const KMH: f64 = 1.0 / 3.6;
/// Number of root functions (see [`DctController::roots`]).
const N_ROOTS: usize = 4;
/// Below this speed (m/s) the car counts as standing at the start.
const V_STANDING: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Standby,
    Prefill,
    Launch,
    Closing,
    Drive,
    Fill,
    Torque,
    Inertia,
}

impl Phase {
    fn code(self) -> f64 {
        match self {
            Phase::Standby | Phase::Prefill | Phase::Launch | Phase::Closing => 0.0,
            Phase::Drive => 1.0,
            Phase::Fill | Phase::Torque => 2.0,
            Phase::Inertia => 3.0,
        }
    }
}

/// One gear: its label, ratio from its input shaft to the output (signed), input shaft (0, 1)
/// and its sleeve force signal.
#[derive(Debug, Clone)]
struct Gear {
    label: String,
    ratio: f64,
    shaft: usize,
    slot: usize,
}

/// A clutch's pressure signal and the controller's torque map `T = g (p - p_kiss)`.
#[derive(Debug, Clone, Copy)]
struct ClutchMap {
    slot: usize,
    p_kiss: f64,
    gain: f64,
    p_max: f64,
}

impl ClutchMap {
    /// The pressure for torque `t` (N m), within `[0, p_max]`.
    fn pressure(&self, t: f64) -> f64 {
        (self.p_kiss + t.max(0.0) / self.gain).clamp(0.0, self.p_max)
    }
}

/// The calibration (model-file keys; docs/dct.md).
#[derive(Debug, Clone)]
struct Calibration {
    pedal_launch: f64,
    /// Oil temperature (degC) below which the start gear is out at a standstill.
    neutral_below: f64,
    w_guard: f64,
    k_antistall: f64,
    p_standby: f64,
    w0: f64,
    k_launch: f64,
    onset_time: Table1D,
    onset_gain: Table1D,
    w_close: f64,
    t_close: f64,
    up: Vec<Table1D>,
    down: Vec<Table1D>,
    /// Per clutch: the fill pulse's duration over the oil temperature.
    t_fill: [Table1D; 2],
    p_fill: f64,
    t_torque: f64,
    t_inertia: f64,
    landing: f64,
    slip_gain: f64,
    k_red: f64,
    t_recover: f64,
    safety: f64,
    torque_max: f64,
    j_engine: f64,
    sleeve_force: f64,
    sleeve_delay: f64,
}

/// The discrete state.
#[derive(Debug, Clone)]
struct State {
    /// None until the first event decides between standing and driving.
    phase: Option<Phase>,
    gear: usize,
    target: usize,
    pre: Option<usize>,
    /// The pre-selected sleeve is applied from this time (and has been, once `pre_applied`).
    pre_from: f64,
    pre_applied: bool,
    t_phase: f64,
    t_launch: f64,
    /// On-coming slip at the start of the inertia phase.
    dw0: f64,
    t_shift_end: f64,
}

#[derive(Clone)]
pub struct DctController {
    name: String,
    /// engine, shaft_1, shaft_2, output, housing
    flanges: [FlangeId; 5],
    /// The four speeds relative to the housing.
    rows: [Row; 4],
    gears: Vec<Gear>,
    clutches: [ClutchMap; 2],
    slot_torque: usize,
    driven: Vec<usize>,
    /// The units of the driven signals, in the order of `driven`.
    driven_units: Vec<&'static str>,
    pedal: Input,
    temperature: Input,
    gear_demand: Option<Input>,
    v_per_w: f64,
    cal: Calibration,
    st: State,
}

crate::quantities! {
    pub enum Q {
        Gear = "gear" in "",
        Target = "target" in "",
        Phase = "phase" in "",
        Preselected = "preselected" in "",
        DemandK1 = "demand_K1" in "1",
        DemandK2 = "demand_K2" in "1",
        TorqueFactor = "torque_factor" in "1",
        V = "v" in "m/s",
    }
}

/// Sensor values at an instant.
#[derive(Debug, Clone, Copy)]
struct Sense {
    t: f64,
    w_e: f64,
    w_s: [f64; 2],
    w_o: f64,
    v: f64,
    pedal: f64,
    temp: f64,
}

/// Commands at an instant.
struct Commands {
    p: [f64; 2],
    k_tq: f64,
}

pub fn parse(
    base: &str,
    item: &Item,
    net: &mut NetBuilder,
    sigs: &Signals,
) -> Result<Option<Box<dyn Element>>> {
    if base != "DCTController" {
        return Ok(None);
    }
    let gears = parse_gears(item, sigs)?;
    let clutches = parse_clutches(item, sigs)?;
    let slot_torque = driven_slot(item, "torque_factor_signal", "tcu_torque_factor", sigs)?;
    // the sleeve forces (N), the clutch pressures (Pa), the engine's torque factor (1)
    let mut driven: Vec<usize> = gears.iter().map(|g| g.slot).collect();
    driven.extend([clutches[0].slot, clutches[1].slot, slot_torque]);
    let mut driven_units = vec!["N"; gears.len()];
    driven_units.extend(["Pa", "Pa", "1"]);
    let signal = |key: &str, dflt: Option<&str>| input_or(item, key, dflt, sigs);
    let pedal = signal("pedal", Some("pedal"))?.expect("a default");
    let temperature = signal("temperature", None)?.unwrap_or(Input::Const(80.0));
    let gear_demand = signal("gear_demand", None)?;
    let r_wheel = item.positive("r_wheel")?;
    let i_fd = item.req_f64("final_drive")?;
    if i_fd == 0.0 {
        return Err(item.err(Some("final_drive"), "must not be 0"));
    }
    let n_fwd = gears.iter().filter(|g| g.label != "R").count();
    let cal = parse_calibration(item, n_fwd)?;
    let start = start_gear(item, &gears)?;
    item.finish(&["type", "name"])?;
    let housing = net.flange(
        &item.name,
        "housing",
        Domain::Rotational,
        FlangeKind::Support,
    );
    let mut fl = |n: &str| net.flange(&item.name, n, Domain::Rotational, FlangeKind::Normal);
    let flanges = [
        fl("engine"),
        fl("shaft_1"),
        fl("shaft_2"),
        fl("output"),
        housing,
    ];
    Ok(Some(Box::new(DctController {
        name: item.name.clone(),
        flanges,
        rows: Default::default(),
        gears,
        clutches,
        slot_torque,
        driven,
        driven_units,
        pedal,
        temperature,
        gear_demand,
        v_per_w: r_wheel / i_fd,
        cal,
        st: State {
            phase: None,
            gear: start,
            target: start,
            pre: None,
            pre_from: f64::NEG_INFINITY,
            pre_applied: false,
            t_phase: 0.0,
            t_launch: 0.0,
            dw0: 0.0,
            t_shift_end: f64::NEG_INFINITY,
        },
    })))
}

/// `gears = ["1", ..., "R"]`, `ratios`, `shafts` (1 or 2): a gear's sleeve force is the
/// driven signal `tcu_F_<label>`.
fn parse_gears(item: &Item, sigs: &Signals) -> Result<Vec<Gear>> {
    let labels = item
        .opt_str_list("gears")?
        .ok_or_else(|| item.missing("gears", "key 'gears' (labels, e.g. [\"1\", \"2\", \"R\"])"))?;
    let ratios = item
        .opt_f64_list("ratios")?
        .ok_or_else(|| item.missing("ratios", "key 'ratios' (one per gear)"))?;
    let shafts = item
        .opt_f64_list("shafts")?
        .ok_or_else(|| item.missing("shafts", "key 'shafts' (1 or 2, one per gear)"))?;
    if ratios.len() != labels.len() || shafts.len() != labels.len() {
        return Err(item.err(
            Some("ratios"),
            format!(
                "{} gears, {} ratios and {} shafts: give one of each per gear",
                labels.len(),
                ratios.len(),
                shafts.len()
            ),
        ));
    }
    let mut gears = Vec::new();
    for (k, label) in labels.iter().enumerate() {
        let (r, s) = (ratios[k], shafts[k]);
        if r == 0.0 || (label != "R" && r < 0.0) {
            return Err(item.err(
                Some("ratios"),
                format!("gear {label}: ratio {r} must be positive (reverse: negative)"),
            ));
        }
        if s != 1.0 && s != 2.0 {
            return Err(item.err(
                Some("shafts"),
                format!("gear {label}: shaft {s} must be 1 or 2"),
            ));
        }
        let slot = driven_named(item, "gears", &format!("tcu_F_{label}"), sigs)?;
        let shaft = s as usize - 1;
        gears.push(Gear {
            label: label.clone(),
            ratio: r,
            shaft,
            slot,
        });
    }
    let fwd: Vec<&Gear> = gears.iter().filter(|g| g.label != "R").collect();
    if fwd
        .iter()
        .enumerate()
        .any(|(k, g)| g.label != (k + 1).to_string())
    {
        return Err(item.err(
            Some("gears"),
            "forward gears must be \"1\", \"2\", ... in order, then \"R\"",
        ));
    }
    Ok(gears)
}

/// The clutches' pressure signals and torque maps (`clutch_kiss_pressure`,
/// `clutch_torque_gain`, `clutch_max_pressure`, two entries each).
fn parse_clutches(item: &Item, sigs: &Signals) -> Result<[ClutchMap; 2]> {
    let pair = |key: &str| -> Result<[f64; 2]> {
        let v = item
            .opt_f64_list(key)?
            .ok_or_else(|| item.missing(key, &format!("key '{key}' ([clutch 1, clutch 2])")))?;
        match v.as_slice() {
            [a, b] if *a >= 0.0 && *b >= 0.0 => Ok([*a, *b]),
            _ => Err(item.err(
                Some(key),
                "expected two non-negative numbers [clutch 1, clutch 2]",
            )),
        }
    };
    let (kiss, gain, pmax) = (
        pair("clutch_kiss_pressure")?,
        pair("clutch_torque_gain")?,
        pair("clutch_max_pressure")?,
    );
    let mut out = [ClutchMap {
        slot: 0,
        p_kiss: 0.0,
        gain: 1.0,
        p_max: 0.0,
    }; 2];
    for k in 0..2 {
        if gain[k] <= 0.0 || pmax[k] <= kiss[k] {
            return Err(item.err(
                Some("clutch_max_pressure"),
                format!(
                    "clutch {}: needs a gain > 0 and p_max above the kiss pressure",
                    k + 1
                ),
            ));
        }
        let slot = driven_named(
            item,
            "clutch_kiss_pressure",
            &format!("tcu_p_K{}", k + 1),
            sigs,
        )?;
        out[k] = ClutchMap {
            slot,
            p_kiss: kiss[k],
            gain: gain[k],
            p_max: pmax[k],
        };
    }
    Ok(out)
}

/// A table over the oil temperature (degC): `[[T, value], ...]` or a number.
fn temperature_table(item: &Item, key: &str, dflt: f64) -> Result<Table1D> {
    match item.opt_f64(key) {
        Ok(Some(x)) => return Ok(Table1D::constant(x)),
        Ok(None) => return Ok(Table1D::constant(dflt)),
        Err(_) => {}
    }
    let rows = item.opt_rows(key, 2)?.expect("present: it is not a number");
    Table1D::new(&rows).map_err(|m| item.err(Some(key), m))
}

/// The shift lines `key = [[pedal, v_1, ..., v_n-1], ...]` (km/h), one table per gear step.
fn shift_lines(item: &Item, key: &str, n_fwd: usize, dflt: &[f64]) -> Result<Vec<Table1D>> {
    let ncols = n_fwd;
    let rows = match item.opt_rows(key, ncols)? {
        Some(r) => r,
        None => vec![std::iter::once(0.0)
            .chain(dflt.iter().copied().take(ncols - 1))
            .collect()],
    };
    (1..ncols)
        .map(|c| {
            let col: Vec<Vec<f64>> = rows.iter().map(|r| vec![r[0], r[c] * KMH]).collect();
            Table1D::new(&col).map_err(|m| item.err(Some(key), m))
        })
        .collect()
}

fn parse_calibration(item: &Item, n_fwd: usize) -> Result<Calibration> {
    // default lines: a gentle part-load schedule (km/h), docs/dct.md
    let up = shift_lines(
        item,
        "upshift",
        n_fwd,
        &[18.0, 32.0, 45.0, 58.0, 72.0, 88.0],
    )?;
    let down = shift_lines(
        item,
        "downshift",
        n_fwd,
        &[12.0, 20.0, 32.0, 44.0, 56.0, 70.0],
    )?;
    check_hysteresis(item, &up, &down)?;
    let cal = Calibration {
        pedal_launch: item.positive_or("pedal_launch", 0.02)?,
        neutral_below: item.f64_or("standstill_neutral_below", f64::NEG_INFINITY)?,
        w_guard: item.positive_or("antistall_rpm", 720.0)? * RPM,
        k_antistall: item.non_negative_or("antistall_gain", 0.0)?,
        p_standby: item.non_negative_or("standby_pressure", 0.0)?,
        w0: item.positive_or("launch_rpm", 700.0)? * RPM,
        k_launch: item.positive_or("launch_K", 60.0)? * RPM,
        onset_time: temperature_table(item, "onset_time", 0.3)?,
        onset_gain: temperature_table(item, "onset_gain", 1.0)?,
        w_close: item.positive_or("close_slip_rpm", 150.0)? * RPM,
        t_close: item.positive_or("close_time", 0.6)?,
        up,
        down,
        t_fill: {
            let k1 = temperature_table(item, "fill_time", 0.1)?;
            let k2 = match item.has("fill_time_K2") {
                true => temperature_table(item, "fill_time_K2", 0.1)?,
                false => k1.clone(),
            };
            [k1, k2]
        },
        p_fill: item.positive_or("fill_pressure", 3.0e5)?,
        t_torque: item.positive_or("torque_phase_time", 0.15)?,
        t_inertia: item.positive_or("inertia_phase_time", 0.3)?,
        landing: item.positive_or("landing", 0.01)?,
        slip_gain: item.positive_or("slip_gain", 10.0)?,
        k_red: item.f64_or("torque_reduction", 0.6)?,
        t_recover: item.positive_or("recover_time", 0.2)?,
        safety: item.positive_or("capacity_margin", 1.3)?,
        torque_max: item.positive_or("torque_estimate", 250.0)?,
        j_engine: item.positive_or("J_engine", 0.15)?,
        sleeve_force: item.positive_or("sleeve_force", 600.0)?,
        sleeve_delay: item.non_negative_or("sleeve_delay", 0.1)?,
    };
    if !(0.0..=1.0).contains(&cal.k_red) {
        return Err(item.err(
            Some("torque_reduction"),
            format!("must be in [0, 1], found {}", cal.k_red),
        ));
    }
    Ok(cal)
}

/// Every up-shift line lies above its down-shift line (at the pedal values of both tables).
fn check_hysteresis(item: &Item, up: &[Table1D], down: &[Table1D]) -> Result<()> {
    for (n, (u, d)) in up.iter().zip(down).enumerate() {
        for p in (0..=20).map(|k| k as f64 / 20.0) {
            let (vu, vd) = (u.eval(p), d.eval(p));
            if vu <= vd {
                return Err(item.err(
                    Some("downshift"),
                    format!(
                        "at pedal {p}: the {}-{} up-shift line ({:.1} km/h) lies below the {}-{} down-shift line ({:.1} km/h)",
                        n + 1, n + 2, vu / KMH, n + 2, n + 1, vd / KMH
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn start_gear(item: &Item, gears: &[Gear]) -> Result<usize> {
    let label = match item.raw("start_gear") {
        None => "1".to_string(),
        Some((_, _, v)) => match (v.as_f64(), item.opt_str("start_gear")) {
            (Some(x), _) => format!("{x}"),
            (None, Ok(Some(s))) => s,
            _ => return Err(item.err(Some("start_gear"), "expected a gear number or \"R\"")),
        },
    };
    gears
        .iter()
        .position(|g| g.label == label)
        .ok_or_else(|| item.err(Some("start_gear"), format!("no gear '{label}'")))
}

impl DctController {
    fn sense(&self, t: f64, u: &[f64], sig: &[f64]) -> Sense {
        let w_o = self.rows[3].dot(u);
        Sense {
            t,
            w_e: self.rows[0].dot(u),
            w_s: [self.rows[1].dot(u), self.rows[2].dot(u)],
            w_o,
            v: w_o * self.v_per_w,
            pedal: self.pedal.get(sig).clamp(0.0, 1.0),
            temp: self.temperature.get(sig),
        }
    }

    /// The phase, with the start decided from the speed before the first event.
    fn phase(&self, s: &Sense) -> Phase {
        self.st.phase.unwrap_or(match s.v.abs() < V_STANDING {
            true => Phase::Standby,
            false => Phase::Drive,
        })
    }

    fn shaft(&self, g: usize) -> usize {
        self.gears[g].shaft
    }

    /// Slip of gear `g`'s clutch: engine speed minus its input shaft's speed.
    fn slip(&self, g: usize, s: &Sense) -> f64 {
        s.w_e - s.w_s[self.shaft(g)]
    }

    /// The inertia phase's clutch torque beyond the engine's: it pulls the slip `s` along
    /// `s* = dw_0 ((1 - x)^2 - eps)`, `x = (t - t_0)/t_inertia`, which reaches 0 at
    /// `x = 1 - sqrt(eps)` with the small rate `2 sqrt(eps) dw_0 / t_inertia` (a soft landing),
    /// `T = J_e (-ds*/dt sign(dw_0) + w_c e)`, `e = sign(dw_0) (s - s*)` the slip behind plan.
    /// The same plan closes the launch clutch's slip over `t_close` (`duration`).
    fn landing_torque(&self, s: &Sense, duration: f64) -> f64 {
        let c = &self.cal;
        let dw0 = self.st.dw0;
        let x = ((s.t - self.st.t_phase) / duration).min(1.0);
        let target = dw0 * ((1.0 - x).powi(2) - c.landing);
        let rate = 2.0 * dw0.abs() * (1.0 - x) / duration;
        let behind = dw0.signum() * (self.slip(self.st.target, s) - target);
        c.j_engine * (rate + c.slip_gain * behind)
    }

    /// The launch law's pressure with the anti-stall guard: below `w_guard` the pressure
    /// falls by `k_as (w_guard - w_e)`, also below the kiss point, so that a clutch that drags
    /// the engine down (a cold film's viscous torque) is opened.
    fn launch_pressure(&self, m: &ClutchMap, s: &Sense) -> f64 {
        let c = &self.cal;
        let guard = c.k_antistall * (c.w_guard - s.w_e).max(0.0);
        (m.pressure(self.launch_torque(s)) - guard).max(0.0)
    }

    /// The fill pulse's duration at the oil temperature, for the clutch being filled: the
    /// launch clutch before a launch, the on-coming one in a shift.
    fn fill_time(&self, s: &Sense) -> f64 {
        let k = self.shaft(self.st.target);
        self.cal.t_fill[k].eval(s.temp).max(0.0)
    }

    fn torque_estimate(&self, s: &Sense) -> f64 {
        s.pedal * self.cal.torque_max
    }

    /// The launch law `T* = r(tau) ((w_e - w_0) / K)^2`.
    fn launch_torque(&self, s: &Sense) -> f64 {
        let c = &self.cal;
        let t_on = c.onset_time.eval(s.temp).max(1e-3);
        let g = c.onset_gain.eval(s.temp).clamp(0.0, 1.0);
        let x = ((s.t - self.st.t_launch) / t_on).clamp(0.0, 1.0);
        let r = x * (g + (1.0 - g) * x);
        let e = ((s.w_e - c.w0) / c.k_launch).max(0.0);
        r * e * e
    }

    fn commands(&self, s: &Sense) -> Commands {
        let c = &self.cal;
        let (on, off) = (self.shaft(self.st.target), self.shaft(self.st.gear));
        let (m_on, m_off) = (&self.clutches[on], &self.clutches[off]);
        let mut p = [0.0; 2];
        let mut k_tq = 1.0;
        let x = |d: f64| ((s.t - self.st.t_phase) / d).clamp(0.0, 1.0);
        let t_est = self.torque_estimate(s);
        match self.phase(s) {
            Phase::Standby => p[off] = c.p_standby,
            Phase::Prefill => p[off] = c.p_fill,
            Phase::Launch => p[off] = self.launch_pressure(m_off, s),
            Phase::Closing => {
                let t = self.launch_torque(s) + self.landing_torque(s, c.t_close);
                p[off] = m_off.pressure(t);
            }
            Phase::Drive => {
                p[off] = m_off.p_max;
                let r = ((s.t - self.st.t_shift_end) / c.t_recover).clamp(0.0, 1.0);
                k_tq = c.k_red + (1.0 - c.k_red) * r;
            }
            Phase::Fill => {
                p[on] = c.p_fill;
                p[off] = m_off.pressure(c.safety * t_est);
            }
            Phase::Torque => {
                let xt = x(c.t_torque);
                p[on] = m_on.pressure(t_est * xt);
                p[off] = m_off.pressure(c.safety * t_est * (1.0 - xt));
            }
            Phase::Inertia => {
                let power_on = self.gears[self.st.target].ratio < self.gears[self.st.gear].ratio;
                let k = if power_on { c.k_red } else { 1.0 };
                p[on] = m_on.pressure(k * t_est + self.landing_torque(s, c.t_inertia));
                k_tq = k;
            }
        }
        Commands { p, k_tq }
    }

    /// The sleeve force of gear `g`: pushed in while it is engaged, the target of a shift, or
    /// pre-selected (from `pre_from`); pulled out (negative) otherwise.
    fn sleeve(&self, g: usize, s: &Sense, phase: Phase) -> f64 {
        let t = s.t;
        let shifting = matches!(phase, Phase::Fill | Phase::Torque | Phase::Inertia);
        let neutral = self.standstill_neutral(s, phase);
        let on = (g == self.st.gear && !neutral)
            || (shifting && g == self.st.target)
            || (self.st.pre == Some(g) && (self.st.pre_applied || t >= self.st.pre_from - 1e-9));
        // out of gear the sleeve is pulled back (a positive engagement holds while F_s > 0)
        if on {
            self.cal.sleeve_force
        } else {
            -self.cal.sleeve_force
        }
    }

    /// Cold at a standstill, until the pedal asks for the launch: the engaged gear's sleeve is
    /// out, so that the open pack's drag spins its shaft instead of pushing the car.
    fn standstill_neutral(&self, s: &Sense, phase: Phase) -> bool {
        phase == Phase::Standby
            && s.temp < self.cal.neutral_below
            && s.pedal < self.cal.pedal_launch
    }

    /// The gear the driver or the schedule asks for, one step from the current one.
    fn wanted(&self, s: &Sense, sig: &[f64]) -> Option<usize> {
        let g = self.st.gear;
        if self.gears[g].label == "R" {
            return None;
        }
        let n = g + 1; // forward gear number
        let n_fwd = self.cal.up.len() + 1;
        let want = match &self.gear_demand {
            Some(d) => (d.get(sig).round() as usize).clamp(1, n_fwd),
            None if n < n_fwd && s.v >= self.cal.up[g].eval(s.pedal) => n + 1,
            None if n > 1 && s.v <= self.cal.down[g - 1].eval(s.pedal) => n - 1,
            None => n,
        };
        (want != n).then(|| if want > n { g + 1 } else { g - 1 })
    }

    /// Whether gear `g`'s input shaft turns at its ratio times the output speed.
    fn synchronised(&self, g: usize, s: &Sense) -> bool {
        let w = s.w_s[self.shaft(g)];
        (w - self.gears[g].ratio * s.w_o).abs() <= 1e-6 * (1.0 + w.abs())
    }

    /// One transition at `s`, if any is due; returns a description for the event log.
    fn step(&mut self, s: &Sense, sig: &[f64]) -> Option<String> {
        let c = &self.cal;
        let (pedal_launch, w_close) = (c.pedal_launch, c.w_close);
        let (t_close, t_torque) = (c.t_close, c.t_torque);
        let due = |d: f64| s.t >= self.st.t_phase + d - 1e-9;
        let phase = self.phase(s);
        if let Some(g) = self.st.pre.filter(|_| !self.st.pre_applied) {
            if s.t >= self.st.pre_from - 1e-9 {
                self.st.pre_applied = true;
                return Some(format!("sleeve of gear {} applied", self.gears[g].label));
            }
        }
        let next = match phase {
            // the launch clutch fills once its gear is in: a synchroniser never carries the
            // launch (the synchroniser's lock is an event, so this is looked at then too)
            Phase::Standby
                if s.pedal >= pedal_launch - 1e-9 && self.synchronised(self.st.gear, s) =>
            {
                Phase::Prefill
            }
            Phase::Prefill if due(self.fill_time(s)) => {
                self.st.t_launch = s.t;
                Phase::Launch
            }
            Phase::Launch if self.slip(self.st.gear, s) <= w_close * (1.0 + 1e-9) => {
                self.st.dw0 = self.slip(self.st.gear, s);
                Phase::Closing
            }
            Phase::Closing if due(t_close) => Phase::Drive,
            Phase::Drive => return self.drive_step(s, sig),
            Phase::Fill if due(self.fill_time(s)) => Phase::Torque,
            Phase::Torque if due(t_torque) => {
                self.st.dw0 = self.slip(self.st.target, s);
                Phase::Inertia
            }
            Phase::Inertia
                if self.st.dw0 * self.slip(self.st.target, s)
                    <= 1e-9 * self.st.dw0 * self.st.dw0 =>
            {
                return Some(self.finish_shift(s));
            }
            _ if self.st.phase.is_none() => phase,
            _ => return None,
        };
        self.st.phase = Some(next);
        self.st.t_phase = s.t;
        // the idle shaft is pre-selected once in gear (at a standstill it turns free with the
        // engine, so its open pack does not drag)
        if next == Phase::Drive && self.st.pre.is_none() {
            self.preselect(self.st.gear + 1, s.t);
        }
        Some(format!("phase {:?}", next))
    }

    /// Stopping in first gear with the pedal released (the engine pulled below the launch
    /// law's `w_0`): the clutch opens. Above `w_0` the car creeps on the idle governor.
    fn stopping(&self, s: &Sense) -> bool {
        self.st.gear == 0 && s.pedal < self.cal.pedal_launch && s.w_e < self.cal.w0 * (1.0 + 1e-9)
    }

    /// In gear: start a shift to the wanted gear once it is pre-selected and synchronised;
    /// open the clutch when stopping in first gear.
    fn drive_step(&mut self, s: &Sense, sig: &[f64]) -> Option<String> {
        if self.stopping(s) {
            self.st.phase = Some(Phase::Standby);
            self.st.t_phase = s.t;
            return Some("phase Standby".into());
        }
        if self.st.pre.is_none() && self.gears[self.st.gear].label != "R" {
            self.preselect(self.st.gear + 1, s.t);
        }
        let want = self.wanted(s, sig)?;
        if self.st.pre != Some(want) {
            self.preselect(want, s.t);
            return Some(format!("pre-select {}", self.gears[want].label));
        }
        if !self.st.pre_applied || !self.synchronised(want, s) {
            return None;
        }
        self.st.target = want;
        self.st.phase = Some(Phase::Fill);
        self.st.t_phase = s.t;
        Some(format!(
            "shift {} -> {}",
            self.gears[self.st.gear].label, self.gears[want].label
        ))
    }

    /// Pre-select gear `g` on the idle shaft (if it exists and is not on the engaged shaft).
    fn preselect(&mut self, g: usize, t: f64) {
        let ok = g < self.gears.len()
            && self.gears[g].label != "R"
            && self.shaft(g) != self.shaft(self.st.gear);
        let delay = if self.st.pre.is_some() {
            self.cal.sleeve_delay
        } else {
            0.0
        };
        self.st.pre = ok.then_some(g);
        self.st.pre_from = t + delay;
        self.st.pre_applied = false;
    }

    fn finish_shift(&mut self, s: &Sense) -> String {
        let from = self.st.gear;
        let up = self.st.target > from;
        self.st.gear = self.st.target;
        self.st.phase = Some(Phase::Drive);
        self.st.t_phase = s.t;
        self.st.t_shift_end = s.t;
        self.st.pre = None;
        let next = if up {
            self.st.gear + 1
        } else {
            self.st.gear.wrapping_sub(1)
        };
        self.preselect(next, s.t);
        // the old sleeve must be out before the next gear's comes in
        self.st.pre_from = s.t + self.cal.sleeve_delay;
        format!(
            "in gear {} (from {})",
            self.gears[self.st.gear].label, self.gears[from].label
        )
    }

    /// Output `gear` numbering: forward gears 1.., reverse -1.
    fn gear_number(&self, g: usize) -> f64 {
        match self.gears[g].label.as_str() {
            "R" => -1.0,
            _ => (g + 1) as f64,
        }
    }
}

impl Element for DctController {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        for k in 0..4 {
            self.rows[k] = net.relative_row(self.flanges[4], self.flanges[k]);
        }
    }
    fn eval(&self, _c: &Ctx, _x: &[f64], _dx: &mut [f64], _f: &mut [f64]) {}
    fn driven(&self) -> &[usize] {
        &self.driven
    }
    fn driven_units(&self) -> &[&'static str] {
        &self.driven_units
    }
    fn control(&self, t: f64, u: &[f64], _x: &[f64], sig: &mut [f64]) {
        let s = self.sense(t, u, sig);
        let cmd = self.commands(&s);
        let phase = self.phase(&s);
        for (k, c) in self.clutches.iter().enumerate() {
            sig[c.slot] = cmd.p[k];
        }
        for (g, gear) in self.gears.iter().enumerate() {
            sig[gear.slot] = self.sleeve(g, &s, phase);
        }
        sig[self.slot_torque] = cmd.k_tq;
    }
    fn n_roots(&self) -> usize {
        N_ROOTS
    }
    /// Each root is positive while its transition is not due: the pedal at launch, the slip
    /// at closing, the phase timers, the schedule's lines and the pre-selection timer.
    fn roots(&self, c: &Ctx, _x: &[f64], r: &mut [f64]) {
        let s = self.sense(c.t, c.u, c.sig);
        let cal = &self.cal;
        r.fill(1.0);
        let timer = |d: f64| self.st.t_phase + d - s.t;
        match self.phase(&s) {
            Phase::Standby => r[0] = cal.pedal_launch - s.pedal,
            Phase::Launch => r[0] = self.slip(self.st.gear, &s) - cal.w_close,
            Phase::Closing => r[0] = timer(cal.t_close),
            Phase::Prefill | Phase::Fill => r[0] = timer(self.fill_time(&s)),
            Phase::Torque => r[0] = timer(cal.t_torque),
            Phase::Inertia => r[0] = self.st.dw0.signum() * self.slip(self.st.target, &s),
            Phase::Drive => {
                let g = self.st.gear;
                if g == 0 {
                    r[0] = (s.pedal - cal.pedal_launch).max(s.w_e - cal.w0);
                }
                if g + 1 < cal.up.len() + 1 && self.gear_demand.is_none() {
                    r[1] = cal.up[g].eval(s.pedal) - s.v;
                }
                if g >= 1 && g < cal.up.len() + 1 && self.gear_demand.is_none() {
                    r[2] = s.v - cal.down[g - 1].eval(s.pedal);
                }
                if let Some(d) = &self.gear_demand {
                    let n = g as f64 + 1.0;
                    r[1] = (n + 0.5) - d.get(c.sig);
                    r[2] = d.get(c.sig) - (n - 0.5);
                }
            }
        }
        if self.st.pre.is_some() && !self.st.pre_applied {
            r[3] = self.st.pre_from - s.t;
        }
    }
    fn event(&mut self, c: &Ctx, _x: &[f64], changes: &mut Vec<String>) {
        let s = self.sense(c.t, c.u, c.sig);
        for _ in 0..6 {
            match self.step(&s, c.sig) {
                Some(m) => changes.push(format!("{}: {m}", self.name)),
                None => break,
            }
        }
    }
    fn quantities(&self) -> &'static [&'static str] {
        Q::NAMES
    }
    fn units(&self) -> &'static [&'static str] {
        Q::UNITS
    }
    fn output_needs_rhs(&self, _q: usize) -> bool {
        false
    }
    fn output(&self, q: usize, c: &Ctx, _x: &[f64]) -> f64 {
        let s = self.sense(c.t, c.u, c.sig);
        let demand = |k: usize| self.commands(&s).p[k] / self.clutches[k].p_max;
        match Q::ALL[q] {
            Q::Gear => self.gear_number(self.st.gear),
            Q::Target => self.gear_number(self.st.target),
            Q::Phase => self.phase(&s).code(),
            Q::Preselected => self.st.pre.map_or(0.0, |g| self.gear_number(g)),
            Q::DemandK1 => demand(0),
            Q::DemandK2 => demand(1),
            Q::TorqueFactor => self.commands(&s).k_tq,
            Q::V => s.v,
        }
    }
}
