//! Automatic transmission controller (`ATController`) for the six-speed Lepelletier train (ZF
//! 6HP26: PG1 + Ravigneaux, shift elements A, B, E clutches and C, D brakes; docs/automatic.md):
//! shift schedule with hysteresis, clutch-to-clutch shifts (fill, torque phase, inertia phase
//! with an engine torque reduction), power-on and power-off down-shifts, kickdown, a lock-up
//! schedule (open, slip-controlled, closed) and a manual gear demand. A controller element as
//! the `DCTController` (docs/dct.md): it adds no force; it senses speeds through its flanges
//! and writes driven signals; its decisions are discrete states changed at its own root
//! functions; between events every command is a smooth function of time, speeds and signals.
//!
//! Sensors (relative to `housing`, the gear case; ground when unconnected): `engine` (crank,
//! the converter's impeller) `w_e`, `turbine` (the gearset input) `w_t`, `output` (the gearset
//! output) `w_o`; vehicle speed estimate `v = w_o r_w / i_fd`. Signals read: `pedal`, optional
//! `gear_demand` (manual mode), optional `brake` (opens the lock-up). Driven signals written:
//! `tcu_p_A` ... `tcu_p_E` (Pa), `tcu_p_lockup` (Pa), `tcu_torque_factor` (1), and with
//! `gear_signal` the current gear's number (R = -1; it changes only at events).
//!
//! Train (train.rs). Members `w = (in, c1, s1, s2, c2, r)` relative to the case; rows
//! `z_r1 w_in - (z_s1 + z_r1) w_c1 = 0` (PG1, sun held), `z_S2 w_s2 - (z_S2 + z_R) w_c2 + z_R
//! w_r = 0`, `z_S1 w_s1 + (z_R - z_S1) w_c2 - z_R w_r = 0` (Ravigneaux, docs/gearsets.md).
//! Element slips `w_b - w_a`: A `s1 - c1`, B `s2 - c1`, C `s2`, D `c2`, E `c2 - in`. A gear
//! closes two elements X, Y: the five rows and `w_r = 1` give `w_in = i` (the ratio).
//! Static balance (massless members): with Y closed and the output held, one motion is left,
//! along which the slip of X is `a_X w_in`; by virtual work `T_in dw_in + T_X a_X dw_in = 0`,
//! so `|T_X| = |T_in| / |a_X|`: the **torque factor** `c_X = 1/|a_X|` of X in that gear. The
//! 6HP26 gives (element: factor): 1 A 1.5211 D 2.6497; 2 A 1.5211 C 0.8186; 3 A 0.9889 B
//! 0.5322; 4 A 0.4168 E 0.7260; 5 B 0.3877 E 1.2549; 6 C 0.3089 E 1.0000; R B 1.5211 D 4.9236
//! (unit test in train.rs; the same numbers as the member-equation balance of
//! docs/vehicle-templates.md). The same `a_X` says that, in a shift to gear m with its common
//! element closed, the on-coming element's slip is `a_X (w_t - i_m w_o)` and its torque
//! `T_X` acts on the turbine as `T_X / c_X`: the controller works in the turbine's slip
//! `s = w_t - i_m w_o` and commands element torques `c_X T` for turbine torques `T`.
//!
//! Torque maps: element (and lock-up) `k`: `T = g_k (p - p_kiss,k)`, `p = p_kiss + T/g`,
//! clamped to `[0, p_max]`. Turbine torque estimate `T_est`: with the converter's curves and
//! the lock-up open, the converter's `TR(SR) C(SR) w_e^2` (an engine torque reduction reaches
//! the turbine only through the converter's slip); else the engine's torque by the ECU's model
//! `T_mot(w_e) + pedal (T_full(w_e) - T_mot(w_e))` (default `T_full = torque_estimate`,
//! `T_mot = 0`), times the torque factor in a reduced inertia phase. A shift from gear n to m (one swap: off-going Y of
//! n, on-coming X of m, the common element held at `p_max`), `x` the phase's time fraction,
//! `T_tr = T_est` power on (pedal >= `power_on_pedal`), power off the converter's coast torque
//! (with its curves and the lock-up open) or else `T_coast`, `T_h = max(T_tr, T_coast)`:
//!
//! ```text
//! up-shifts and power-off down-shifts (the on-coming element leads):
//! fill     X at p_fill for t_fill(X); Y at the pressure of s_f c_Y T_h
//! torque   X: c_X T_tr x;  Y: s_f c_Y T_h (1 - x)                       (x over t_torque)
//! inertia  Y 0;  X: c_X (k T_tr + L);  L = J (2 |dw0| (1 - x)/t_inertia + w_c e)
//!          slip plan s* = dw0 ((1 - x)^2 - eps), e = sign(dw0) (s - s*); k = k_red and the
//!          engine's torque factor k_red in a power-on up-shift, else 1; from x = 1 the
//!          command ramps to p_max over t_close; ends at s = 0 (X locks)
//! power-on down-shifts (kickdown; the off-going element leads):
//! fill     as above (Y holds s_f c_Y T_est)
//! inertia  X at p_fill; Y: c_Y (T_est - L), the turbine rises along the same plan (dw0 < 0);
//!          ends at |s| = w_sync
//! torque   X: s_f c_X T_h (its full share at once);  Y: c_Y T_est (1 - x); X locks as the
//!          slip crosses 0
//! ```
//!
//! `J = J_turbine`, plus `J_engine` while the lock-up is closed. After a shift the torque factor
//! returns to 1 over `t_recover`. Schedule: from gear n up when `v >= v_up,n(pedal)`, down when
//! `v <= v_down,n(pedal)` (tables over the pedal, up above down at every pedal: checked).
//! Kickdown (latched while the pedal stays above `kickdown_release`): the pedal above
//! `kickdown_pedal`, or above `kickdown_rate_pedal` with a rate above `kickdown_rate` (the rate
//! `(pedal - q)/T_f` of a first-order filter state `q' = (pedal - q)/T_f`); the target is the
//! lowest gear whose full-pedal up-shift line lies above `v`, reached in one swap when the
//! table allows it, else through the gear between that is one swap from both (the one nearest
//! the target), else one gear at a time; the schedule then reads the pedal as 1. Lock-up:
//! open below gear `lockup_slip_gear`, at `v <= v_off(pedal)` or with the brake on; at `v >=
//! v_on(pedal)` slip-controlled (`T_lu = T_est + k_lu (w_e - w_t - s_lu)`) and from gear
//! `lockup_close_gear` closed (the command ramps from the slip law to `p_max` over
//! `t_close`); opened at the start of a power-on down-shift.

mod parse;
mod train;

use super::{Ctx, Element};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::signals::{driven_named, driven_slot, input_or, Input, Signals};
use crate::spec::Item;
use parse::{common, Calibration, ElemMap, Gear};

/// Number of root functions (see [`AtController::roots`]).
const N_ROOTS: usize = 6;
/// Below this speed (m/s) the car counts as standing at the start.
const V_STANDING: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Launch,
    Drive,
    Fill,
    Torque,
    Inertia,
}

impl Phase {
    fn code(self) -> f64 {
        match self {
            Phase::Launch => 0.0,
            Phase::Drive => 1.0,
            Phase::Fill | Phase::Torque => 2.0,
            Phase::Inertia => 3.0,
        }
    }
}

/// Which element controls the inertia phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lead {
    OnComing,
    OffGoing,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lockup {
    Open,
    Slip,
    Closed,
}

#[derive(Debug, Clone)]
struct State {
    phase: Option<Phase>,
    gear: usize,
    target: usize,
    lead: Lead,
    power_on: bool,
    t_phase: f64,
    dw0: f64,
    t_shift_end: f64,
    /// The torque factor at the end of the last shift (recovers to 1 from there).
    k_end: f64,
    lockup: Lockup,
    t_lockup: f64,
    kickdown: bool,
}

#[derive(Clone)]
pub struct AtController {
    name: String,
    /// engine, turbine, output, housing
    flanges: [FlangeId; 4],
    rows: [Row; 3],
    gears: Vec<Gear>,
    n_fwd: usize,
    maps: [ElemMap; 5],
    lockup: ElemMap,
    slot_torque: usize,
    /// `gear_signal` (optional): written with the current gear's number (R = -1).
    slot_gear: Option<usize>,
    driven: Vec<usize>,
    pedal: Input,
    brake: Option<Input>,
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
        Lockup = "lockup" in "",
        Kickdown = "kickdown" in "",
        TorqueFactor = "torque_factor" in "1",
        V = "v" in "m/s",
        DemandA = "demand_A" in "1",
        DemandB = "demand_B" in "1",
        DemandC = "demand_C" in "1",
        DemandD = "demand_D" in "1",
        DemandE = "demand_E" in "1",
        DemandLockup = "demand_lockup" in "1",
    }
}

/// The driven signals' units: A ... E, lock-up, torque factor, and the optional gear.
const DRIVEN_UNITS: [&str; 8] = ["Pa", "Pa", "Pa", "Pa", "Pa", "Pa", "1", ""];

/// Sensor values at an instant.
#[derive(Debug, Clone, Copy)]
struct Sense {
    t: f64,
    w_e: f64,
    w_t: f64,
    w_o: f64,
    v: f64,
    pedal: f64,
    brake: f64,
    rate: f64,
}

/// Commands at an instant.
struct Commands {
    p: [f64; 5],
    p_lu: f64,
    k_tq: f64,
}

pub fn parse(
    base: &str,
    item: &Item,
    net: &mut NetBuilder,
    sigs: &Signals,
) -> Result<Option<Box<dyn Element>>> {
    if base != "ATController" {
        return Ok(None);
    }
    let z = parse::teeth(item)?;
    let gears = parse::gears(item, &z)?;
    let n_fwd = gears.iter().filter(|g| g.label != "R").count();
    let maps = parse::element_maps(item, sigs)?;
    let lockup = parse::lockup_map(item, sigs)?;
    let slot_torque = driven_slot(item, "torque_factor_signal", "tcu_torque_factor", sigs)?;
    // the current gear's number for gear-dependent elements (the lumped losses)
    let slot_gear = match item.opt_str("gear_signal")? {
        Some(n) => Some(driven_named(item, "gear_signal", &n, sigs)?),
        None => None,
    };
    let mut driven: Vec<usize> = maps.iter().map(|m| m.slot).collect();
    driven.extend([lockup.slot, slot_torque]);
    driven.extend(slot_gear);
    let pedal = input_or(item, "pedal", Some("pedal"), sigs)?.expect("a default");
    let brake = input_or(item, "brake", None, sigs)?;
    let gear_demand = input_or(item, "gear_demand", None, sigs)?;
    let r_wheel = item.positive("r_wheel")?;
    let i_fd = item.req_f64("final_drive")?;
    if i_fd == 0.0 {
        return Err(item.err(Some("final_drive"), "must not be 0"));
    }
    let cal = parse::calibration(item, n_fwd)?;
    let start = start_gear(item, &gears)?;
    item.finish(&["type", "name"])?;
    let housing = net.flange(
        &item.name,
        "housing",
        Domain::Rotational,
        FlangeKind::Support,
    );
    let mut fl = |n: &str| net.flange(&item.name, n, Domain::Rotational, FlangeKind::Normal);
    let flanges = [fl("engine"), fl("turbine"), fl("output"), housing];
    Ok(Some(Box::new(AtController {
        name: item.name.clone(),
        flanges,
        rows: Default::default(),
        gears,
        n_fwd,
        maps,
        lockup,
        slot_torque,
        slot_gear,
        driven,
        pedal,
        brake,
        gear_demand,
        v_per_w: r_wheel / i_fd,
        cal,
        st: State {
            phase: None,
            gear: start,
            target: start,
            lead: Lead::OnComing,
            power_on: true,
            t_phase: 0.0,
            dw0: 0.0,
            t_shift_end: f64::NEG_INFINITY,
            k_end: 1.0,
            lockup: Lockup::Open,
            t_lockup: f64::NEG_INFINITY,
            kickdown: false,
        },
    })))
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

impl AtController {
    fn sense(&self, t: f64, u: &[f64], x: &[f64], sig: &[f64]) -> Sense {
        let w_o = self.rows[2].dot(u);
        let pedal = self.pedal.get(sig).clamp(0.0, 1.0);
        Sense {
            t,
            w_e: self.rows[0].dot(u),
            w_t: self.rows[1].dot(u),
            w_o,
            v: w_o * self.v_per_w,
            pedal,
            brake: self.brake.as_ref().map_or(0.0, |b| b.get(sig)),
            rate: (pedal - x[0]) / self.cal.t_filter,
        }
    }

    /// The phase, with the start decided from the speed before the first event.
    fn phase(&self, s: &Sense) -> Phase {
        self.st.phase.unwrap_or(match s.v.abs() < V_STANDING {
            true => Phase::Launch,
            false => Phase::Drive,
        })
    }

    fn shifting(&self, s: &Sense) -> bool {
        matches!(self.phase(s), Phase::Fill | Phase::Torque | Phase::Inertia)
    }

    /// The schedule's pedal: 1 while a kickdown is latched.
    fn pedal_eff(&self, s: &Sense) -> f64 {
        if self.st.kickdown {
            1.0
        } else {
            s.pedal
        }
    }

    /// The turbine's slip against the target gear, `s = w_t - i_m w_o`.
    fn slip(&self, s: &Sense) -> f64 {
        s.w_t - self.gears[self.st.target].ratio * s.w_o
    }

    /// (on-coming, off-going, common) elements of the shift under way.
    fn swap(&self) -> (usize, usize, usize) {
        let (n, m) = (&self.gears[self.st.gear], &self.gears[self.st.target]);
        let com = common(n, m).expect("a shift is one swap");
        let on = m.els.into_iter().find(|&e| e != com).expect("two elements");
        let off = n.els.into_iter().find(|&e| e != com).expect("two elements");
        (on, off, com)
    }

    /// The engine's torque at the pedal by the ECU's model,
    /// `T_mot(w_e) + pedal (T_full(w_e) - T_mot(w_e))`, at least 0: the turbine torque
    /// estimate without the converter's curves (its torque ratio near coupling taken as 1).
    fn torque_estimate(&self, s: &Sense) -> f64 {
        let (f, m) = (
            self.cal.full_load.eval(s.w_e),
            self.cal.motoring.eval(s.w_e),
        );
        (m + s.pedal * (f - m)).max(0.0)
    }

    /// The turbine torque estimate with the engine's torque factor `k`: with the converter's
    /// curves and the lock-up open, the converter's own torque `TR(SR) C(SR) w_e^2` (coast:
    /// `-C(w_e/w_t) w_t^2`), which an engine torque reduction does not reach at once; else
    /// `k T_est`.
    fn turbine_torque(&self, s: &Sense, k: f64) -> f64 {
        match &self.cal.converter {
            Some((cap, tr)) if self.lockup_state(s) == Lockup::Open => {
                let (we, wt) = (s.w_e.max(0.0), s.w_t);
                if wt <= we {
                    let sr = if we > 0.0 { wt / we } else { 0.0 };
                    tr.eval(sr.max(0.0)) * cap.eval(sr.max(0.0)) * we * we
                } else {
                    -cap.eval(we / wt) * wt * wt
                }
            }
            _ => k * self.torque_estimate(s),
        }
    }

    /// Whether the turbine torque comes from the converter's curves (given, lock-up open).
    fn estimates_converter(&self, s: &Sense) -> bool {
        self.cal.converter.is_some() && self.lockup_state(s) == Lockup::Open
    }

    /// The inertia phase's turbine torque beyond the load: it moves the slip along
    /// `s* = dw0 ((1 - x)^2 - eps)` (a soft landing), `L = J (-ds*/dt sign(dw0) + w_c e)`.
    fn landing_torque(&self, s: &Sense) -> f64 {
        let c = &self.cal;
        let dw0 = self.st.dw0;
        let x = ((s.t - self.st.t_phase) / c.t_inertia).min(1.0);
        let plan = dw0 * ((1.0 - x).powi(2) - c.landing);
        let rate = 2.0 * dw0.abs() * (1.0 - x) / c.t_inertia;
        let behind = dw0.signum() * (self.slip(s) - plan);
        let j = c.j_turbine
            + if self.st.lockup == Lockup::Closed {
                c.j_engine
            } else {
                0.0
            };
        j * (rate + c.slip_gain * behind)
    }

    /// The torque factor in gear after a shift: from `k_end` back to 1 over `t_recover`.
    fn recovering(&self, s: &Sense) -> f64 {
        let r = ((s.t - self.st.t_shift_end) / self.cal.t_recover).clamp(0.0, 1.0);
        self.st.k_end + (1.0 - self.st.k_end) * r
    }

    fn commands(&self, s: &Sense) -> Commands {
        let mut p = [0.0; 5];
        let phase = self.phase(s);
        let k_tq = if matches!(phase, Phase::Launch | Phase::Drive) {
            for e in self.gears[self.st.gear].els {
                p[e] = self.maps[e].p_max;
            }
            self.recovering(s)
        } else {
            self.shift_pressures(s, phase, &mut p)
        };
        Commands {
            p,
            p_lu: self.lockup_pressure(s),
            k_tq,
        }
    }

    /// The three elements' pressures in a shift; returns the engine's torque factor.
    fn shift_pressures(&self, s: &Sense, phase: Phase, p: &mut [f64; 5]) -> f64 {
        let c = &self.cal;
        let (on, off, com) = self.swap();
        let (m_on, m_off) = (&self.maps[on], &self.maps[off]);
        let c_on = self.gears[self.st.target].factor_of(on);
        let c_off = self.gears[self.st.gear].factor_of(off);
        p[com] = self.maps[com].p_max;
        let up = self.st.target > self.st.gear;
        let k = if self.st.power_on && up && phase == Phase::Inertia {
            c.k_red
        } else {
            1.0
        };
        let t_turb = self.turbine_torque(s, k);
        let t_est = t_turb.max(0.0);
        // coasting: the converter's coast torque when its curves are known, else the estimate
        let t_tr = match (self.st.power_on, self.estimates_converter(s)) {
            (true, _) => t_est,
            (false, true) => (-t_turb).max(0.0),
            (false, false) => c.coast_torque,
        };
        let t_h = t_tr.max(c.coast_torque);
        let x = |d: f64| ((s.t - self.st.t_phase) / d).clamp(0.0, 1.0);
        match (self.st.lead, phase) {
            (_, Phase::Fill) => {
                p[on] = m_on.p_fill;
                p[off] = m_off.pressure(c.safety * c_off * t_h);
            }
            (Lead::OnComing, Phase::Torque) => {
                let xt = x(c.t_torque);
                p[on] = m_on.pressure(c_on * t_tr * xt);
                p[off] = m_off.pressure(c.safety * c_off * t_h * (1.0 - xt));
            }
            (Lead::OnComing, _) => {
                let law = m_on.pressure(c_on * (t_tr + self.landing_torque(s)));
                // past the plan's end the command ramps to p_max over t_close: the element
                // locks also where its friction at low slip falls short of the map's
                let y = ((s.t - self.st.t_phase - c.t_inertia) / c.t_close).clamp(0.0, 1.0);
                p[on] = law + y * (m_on.p_max - law);
                return k;
            }
            (Lead::OffGoing, Phase::Inertia) => {
                p[on] = m_on.p_fill;
                p[off] = m_off.pressure(c_off * (t_est - self.landing_torque(s)));
            }
            (Lead::OffGoing, _) => {
                // X holds its full share at once (it locks as the slip crosses 0), Y hands over
                let xt = x(c.t_torque);
                p[on] = m_on.pressure(c.safety * c_on * t_h);
                p[off] = m_off.pressure(c_off * t_est * (1.0 - xt));
            }
        }
        1.0
    }

    /// The lock-up command: 0 open; slip control `T_est + k_lu (w_e - w_t - s_lu)`; closed: a
    /// ramp from the slip law to `p_max` over `t_close`.
    fn lockup_pressure(&self, s: &Sense) -> f64 {
        let c = &self.cal;
        let slip_law = || {
            let t = self.torque_estimate(s) + c.lu_gain * (s.w_e - s.w_t - c.lu_slip);
            self.lockup.pressure(t)
        };
        match self.lockup_state(s) {
            Lockup::Open => 0.0,
            Lockup::Slip => slip_law(),
            Lockup::Closed => {
                let y = ((s.t - self.st.t_lockup) / c.lu_close_time).clamp(0.0, 1.0);
                if y >= 1.0 {
                    self.lockup.p_max
                } else {
                    (1.0 - y) * slip_law() + y * self.lockup.p_max
                }
            }
        }
    }

    /// The lock-up state: before the first event the schedule's (a run that starts at speed
    /// starts with its lock-up closed, at `p_max`).
    fn lockup_state(&self, s: &Sense) -> Lockup {
        match self.st.phase {
            Some(_) => self.st.lockup,
            None => self.lockup_wanted(s),
        }
    }

    /// The lock-up state the schedule asks for in gear (hysteresis: between the lines the
    /// current state is kept, within what the gear allows).
    fn lockup_wanted(&self, s: &Sense) -> Lockup {
        let c = &self.cal;
        let g = self.st.gear;
        let fwd = self.gears[g].label != "R";
        if !fwd || g < c.lu_slip_gear || s.brake > c.brake_open || s.v <= c.lu_off.eval(s.pedal) {
            return Lockup::Open;
        }
        let on = s.v >= c.lu_on.eval(s.pedal) || self.st.lockup != Lockup::Open;
        match (on, g >= c.lu_close_gear) {
            (false, _) => Lockup::Open,
            (true, true) => Lockup::Closed,
            (true, false) => Lockup::Slip,
        }
    }

    /// The next gear of a shift from `from` toward `to`: `to` itself when one swap reaches
    /// it, else the gear between that is one swap from both (nearest `to`), else one step.
    fn route(&self, from: usize, to: usize) -> usize {
        let g = &self.gears;
        if common(&g[from], &g[to]).is_some() {
            return to;
        }
        let (lo, hi) = (from.min(to) + 1, from.max(to));
        let mut between: Vec<usize> = (lo..hi)
            .filter(|&j| common(&g[from], &g[j]).is_some() && common(&g[j], &g[to]).is_some())
            .collect();
        between.sort_by_key(|&j| j.abs_diff(to));
        match between.first() {
            Some(&j) => j,
            None if to > from => from + 1,
            None => from - 1,
        }
    }

    /// The gear the driver, the kickdown or the schedule asks for (the next swap), if any.
    fn wanted(&self, s: &Sense, sig: &[f64]) -> Option<usize> {
        let g = self.st.gear;
        if self.gears[g].label == "R" {
            return None;
        }
        let c = &self.cal;
        let last = self.n_fwd - 1;
        let want = match &self.gear_demand {
            Some(d) => {
                let n = (d.get(sig).round().clamp(1.0, self.n_fwd as f64)) as usize - 1;
                n.clamp(g.saturating_sub(1), (g + 1).min(last))
            }
            None if self.st.kickdown => {
                let k = (0..last).find(|&j| s.v < c.up[j].eval(1.0)).unwrap_or(last);
                if k < g {
                    self.route(g, k)
                } else {
                    self.schedule(s, g)
                }
            }
            None => self.schedule(s, g),
        };
        (want != g).then_some(want)
    }

    fn schedule(&self, s: &Sense, g: usize) -> usize {
        let c = &self.cal;
        let pe = self.pedal_eff(s);
        if g < self.n_fwd - 1 && s.v >= c.up[g].eval(pe) {
            g + 1
        } else if g >= 1 && s.v <= c.down[g - 1].eval(pe) {
            g - 1
        } else {
            g
        }
    }

    /// Whether a kickdown is due (pedal or pedal rate), `r <= 0`.
    fn kickdown_root(&self, s: &Sense) -> f64 {
        let c = &self.cal;
        if self.st.kickdown {
            s.pedal - c.kd_release
        } else {
            (c.kd_pedal - s.pedal).min((c.kd_rate_pedal - s.pedal).max(c.kd_rate - s.rate))
        }
    }

    /// One transition at `s`, if any is due; a description for the event log.
    fn step(&mut self, s: &Sense, sig: &[f64]) -> Option<String> {
        let c = &self.cal;
        let due = |d: f64| s.t >= self.st.t_phase + d - 1e-9;
        if self.kickdown_root(s) <= 0.0 {
            self.st.kickdown = !self.st.kickdown;
            return Some(format!(
                "kickdown {}",
                if self.st.kickdown { "on" } else { "off" }
            ));
        }
        let phase = self.phase(s);
        let (on, _, _) = match phase {
            Phase::Fill | Phase::Torque | Phase::Inertia => self.swap(),
            _ => (0, 0, 0),
        };
        let next = match (self.st.lead, phase) {
            _ if self.st.phase.is_none() => {
                self.st.lockup = self.lockup_wanted(s);
                phase
            }
            (_, Phase::Launch | Phase::Drive) => return self.drive_step(s, sig),
            (Lead::OnComing, Phase::Fill) if due(self.maps[on].t_fill) => Phase::Torque,
            (Lead::OffGoing, Phase::Fill) if due(self.maps[on].t_fill) => {
                self.st.dw0 = self.slip(s);
                if self.slip(s).abs() <= c.w_sync {
                    Phase::Torque
                } else {
                    Phase::Inertia
                }
            }
            (Lead::OnComing, Phase::Torque) if due(c.t_torque) => {
                self.st.dw0 = self.slip(s);
                Phase::Inertia
            }
            (Lead::OffGoing, Phase::Torque) if due(c.t_torque) => {
                return Some(self.finish_shift(s))
            }
            (Lead::OnComing, Phase::Inertia)
                if self.st.dw0 * self.slip(s) <= 1e-9 * self.st.dw0 * self.st.dw0 =>
            {
                return Some(self.finish_shift(s))
            }
            (Lead::OffGoing, Phase::Inertia)
                if self.st.dw0.signum() * self.slip(s) <= c.w_sync * (1.0 + 1e-9) =>
            {
                Phase::Torque
            }
            _ => return None,
        };
        self.st.phase = Some(next);
        self.st.t_phase = s.t;
        Some(format!("phase {next:?}"))
    }

    /// In gear: follow the lock-up schedule; start a shift to the wanted gear.
    fn drive_step(&mut self, s: &Sense, sig: &[f64]) -> Option<String> {
        let lu = self.lockup_wanted(s);
        if lu != self.st.lockup {
            if lu == Lockup::Closed {
                self.st.t_lockup = s.t;
            }
            self.st.lockup = lu;
            return Some(format!("lock-up {lu:?}"));
        }
        let want = self.wanted(s, sig)?;
        let from = self.st.gear;
        self.st.target = want;
        self.st.power_on = s.pedal >= self.cal.power_on_pedal;
        self.st.lead = match want > from || !self.st.power_on {
            true => Lead::OnComing,
            false => Lead::OffGoing,
        };
        if self.st.lead == Lead::OffGoing {
            self.st.lockup = Lockup::Open;
        }
        self.st.phase = Some(Phase::Fill);
        self.st.t_phase = s.t;
        let kind = match (want > from, self.st.power_on) {
            (true, true) => "power-on up",
            (true, false) => "power-off up",
            (false, true) => "power-on down",
            (false, false) => "power-off down",
        };
        Some(format!(
            "shift {} -> {} ({kind})",
            self.gears[from].label, self.gears[want].label
        ))
    }

    fn finish_shift(&mut self, s: &Sense) -> String {
        let from = self.st.gear;
        let up = self.st.target > from;
        self.st.k_end = if up && self.st.power_on {
            self.cal.k_red
        } else {
            1.0
        };
        self.st.gear = self.st.target;
        self.st.phase = Some(Phase::Drive);
        self.st.t_phase = s.t;
        self.st.t_shift_end = s.t;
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

    /// The root functions in gear: the schedule's lines (or the gear demand's half-gear
    /// margins), the lock-up lines and the brake.
    fn drive_roots(&self, s: &Sense, sig: &[f64], r: &mut [f64]) {
        let c = &self.cal;
        let g = self.st.gear;
        let fwd = self.gears[g].label != "R";
        let pe = self.pedal_eff(s);
        match &self.gear_demand {
            Some(d) if fwd => {
                let n = g as f64 + 1.0;
                r[1] = (n + 0.5) - d.get(sig);
                r[2] = d.get(sig) - (n - 0.5);
            }
            None if fwd => {
                if g + 1 < self.n_fwd {
                    r[1] = c.up[g].eval(pe) - s.v;
                }
                if g >= 1 {
                    r[2] = s.v - c.down[g - 1].eval(pe);
                }
            }
            _ => {}
        }
        if !fwd || g < c.lu_slip_gear {
            return;
        }
        match self.st.lockup {
            Lockup::Open => {
                r[3] = c.lu_on.eval(s.pedal) - s.v;
                if self.brake.is_some() {
                    r[4] = s.brake - c.brake_open;
                }
            }
            _ => {
                r[3] = s.v - c.lu_off.eval(s.pedal);
                if self.brake.is_some() {
                    r[4] = c.brake_open - s.brake;
                }
            }
        }
    }
}

impl Element for AtController {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        for k in 0..3 {
            self.rows[k] = net.relative_row(self.flanges[3], self.flanges[k]);
        }
    }
    /// The pedal filter of the kickdown's rate: `q' = (pedal - q) / T_f`.
    fn n_states(&self) -> usize {
        1
    }
    fn eval(&self, c: &Ctx, x: &[f64], dx: &mut [f64], _f: &mut [f64]) {
        let pedal = self.pedal.get(c.sig).clamp(0.0, 1.0);
        dx[0] = (pedal - x[0]) / self.cal.t_filter;
    }
    fn driven(&self) -> &[usize] {
        &self.driven
    }
    fn driven_units(&self) -> &[&'static str] {
        &DRIVEN_UNITS[..self.driven.len()]
    }
    fn control(&self, t: f64, u: &[f64], x: &[f64], sig: &mut [f64]) {
        let s = self.sense(t, u, x, sig);
        let cmd = self.commands(&s);
        for (k, m) in self.maps.iter().enumerate() {
            sig[m.slot] = cmd.p[k];
        }
        sig[self.lockup.slot] = cmd.p_lu;
        sig[self.slot_torque] = cmd.k_tq;
        if let Some(k) = self.slot_gear {
            sig[k] = self.gear_number(self.st.gear);
        }
    }
    fn n_roots(&self) -> usize {
        N_ROOTS
    }
    /// Each root is positive while its transition is not due: the phase (timers, the inertia
    /// phase's slip), the schedule's lines, the lock-up lines, the brake, the kickdown.
    fn roots(&self, c: &Ctx, x: &[f64], r: &mut [f64]) {
        let s = self.sense(c.t, c.u, x, c.sig);
        let cal = &self.cal;
        r.fill(1.0);
        let timer = |d: f64| self.st.t_phase + d - s.t;
        let phase = self.phase(&s);
        let on = if self.shifting(&s) { self.swap().0 } else { 0 };
        match (self.st.lead, phase) {
            (_, Phase::Launch | Phase::Drive) => self.drive_roots(&s, c.sig, r),
            (_, Phase::Fill) => r[0] = timer(self.maps[on].t_fill),
            (_, Phase::Torque) => r[0] = timer(cal.t_torque),
            (Lead::OnComing, Phase::Inertia) => r[0] = self.st.dw0.signum() * self.slip(&s),
            (Lead::OffGoing, Phase::Inertia) => {
                r[0] = self.st.dw0.signum() * self.slip(&s) - cal.w_sync
            }
        }
        r[5] = self.kickdown_root(&s);
    }
    fn event(&mut self, c: &Ctx, x: &[f64], changes: &mut Vec<String>) {
        let s = self.sense(c.t, c.u, x, c.sig);
        for _ in 0..8 {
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
    fn output(&self, q: usize, c: &Ctx, x: &[f64]) -> f64 {
        let s = self.sense(c.t, c.u, x, c.sig);
        let demand = |k: usize| self.commands(&s).p[k] / self.maps[k].p_max;
        match Q::ALL[q] {
            Q::Gear => self.gear_number(self.st.gear),
            Q::Target => self.gear_number(self.st.target),
            Q::Phase => self.phase(&s).code(),
            Q::Lockup => match self.lockup_state(&s) {
                Lockup::Open => 0.0,
                Lockup::Slip => 1.0,
                Lockup::Closed => 2.0,
            },
            Q::Kickdown => f64::from(u8::from(self.st.kickdown)),
            Q::TorqueFactor => self.commands(&s).k_tq,
            Q::V => s.v,
            Q::DemandA => demand(0),
            Q::DemandB => demand(1),
            Q::DemandC => demand(2),
            Q::DemandD => demand(3),
            Q::DemandE => demand(4),
            Q::DemandLockup => self.commands(&s).p_lu / self.lockup.p_max,
        }
    }
}
