//! The run loop: integrate within a mode, stop at time events and roots, settle the modes,
//! restart; record outputs on the grid plus both sides of every event.
//!
//! The energy audit's quadratures (dissipated energy, source work) feed nothing back into the
//! dynamics. They are integrated outside the integrator's state, by Gauss-Legendre over each
//! step on the integrator's dense output (auditing does not change the steps): two points
//! (degree 3) after the BDFs, whose steps are accuracy-bound and short against the motion, so
//! that the rule's error `h^5 q''''/4320` stays far below the solution's own energy error
//! (docs/architecture.md (a): 13 models measured); three points (degree 5) after dopri5, whose
//! steps are long. Angles asked for as outputs are ordinary states (an output row then needs
//! one interpolation).

use crate::error::{Error, Result};
use crate::hybrid::System;
use crate::model::{Method, Settings};
use crate::result::{EnergyAudit, EventRecord, SimResult, AUDIT_TOLERANCE};
use crate::solver::bdf::Bdf;
#[cfg(feature = "diffsol")]
use crate::solver::diffsol_bdf;
use crate::solver::dopri::Dopri5;
use crate::solver::integrator::{Integrator, StepOutcome};
#[cfg(feature = "diffsol")]
use diffsol::{NalgebraMat, OdeBuilder, OdeSolverProblem};
use std::cell::RefCell;
use std::rc::Rc;

struct Recorder {
    columns: Vec<Vec<f64>>,
    row: Vec<f64>,
    /// The first recorded state that is not finite: its time, the index of the first bad
    /// component, and the state. (Outputs may be NaN by definition where a ratio is undefined,
    /// a converter's speed ratio at a standing impeller; a state never may.)
    bad: Option<(f64, usize, Vec<f64>)>,
}

impl Recorder {
    /// Columns for the output grid plus both sides of a few events, reserved up front (no
    /// regrowth while recording). A grid whose result would exceed `max_output_mb`, or that
    /// the allocator cannot give, is an error before the run, never an abort during it.
    fn new(names: &[String], s: &Settings, t0: f64) -> Result<Recorder> {
        let grid = ((s.stop_time - t0) / s.output_interval).floor() + 1.0;
        let rows = grid as usize + 64;
        let mb = rows as f64 * names.len() as f64 * 8.0 / 1e6;
        let too_large = |why: String| {
            Error::model(format!(
                "the result would hold {rows} rows x {} columns = {mb:.0} MB{why}: choose a larger \
                 output_interval or fewer outputs, or raise max_output_mb ([simulation], \
                 `drivefeel run --max-output-mb`, `simulate(max_output_mb=...)`)",
                names.len()
            ))
            .with_key("max_output_mb")
        };
        if mb > s.max_output_mb {
            return Err(too_large(format!(
                ", above max_output_mb = {}",
                s.max_output_mb
            )));
        }
        let mut columns = Vec::with_capacity(names.len());
        for _ in names {
            let mut c = Vec::new();
            c.try_reserve_exact(rows)
                .map_err(|_| too_large(", more than this machine can allocate".into()))?;
            columns.push(c);
        }
        Ok(Recorder {
            columns,
            row: Vec::with_capacity(names.len()),
            bad: None,
        })
    }

    fn push(&mut self, sys: &System, t: f64, y: &[f64]) {
        self.row.clear();
        sys.outputs_at(t, y, &mut self.row);
        if self.bad.is_none() {
            if let Some(k) = y.iter().position(|v| !v.is_finite()) {
                self.bad = Some((t, k, y.to_vec()));
            }
        }
        self.columns[0].push(t);
        for (c, v) in self.columns[1..].iter_mut().zip(&self.row) {
            c.push(*v);
        }
    }
}

/// Quadrature state: the integrals at the start `ta` of the current step.
struct Quads {
    /// Gauss-Legendre nodes on [-1, 1] and weights.
    rule: &'static [(f64, f64)],
    ta: f64,
    at_ta: Vec<f64>,
    scratch: Vec<f64>,
    rates: Vec<f64>,
    ybuf: Vec<f64>,
}

/// Two-point Gauss-Legendre, `x = -+1/sqrt(3)`, `w = 1` (exact to degree 3).
const GAUSS2: [(f64, f64); 2] = [
    (-0.577_350_269_189_625_8, 1.0),
    (0.577_350_269_189_625_8, 1.0),
];

/// Three-point Gauss-Legendre, `x = (-sqrt(3/5), 0, sqrt(3/5))`, `w = (5, 8, 5)/9` (exact to
/// degree 5).
const GAUSS3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

impl Quads {
    /// Integrals from `ta` to `tb` (inside the last step) added to `at_ta`, into `scratch`.
    fn integrate_to(
        &mut self,
        sys: &System,
        integ: &dyn Integrator,
        tb: f64,
    ) -> std::result::Result<(), String> {
        self.scratch.copy_from_slice(&self.at_ta);
        let h = tb - self.ta;
        if h <= 0.0 {
            return Ok(());
        }
        for &(x, w) in self.rule {
            let t = self.ta + 0.5 * h * (1.0 + x);
            integ.interpolate(t, &mut self.ybuf)?;
            sys.quad_rates(t, &self.ybuf, &mut self.rates);
            for (s, r) in self.scratch.iter_mut().zip(&self.rates) {
                *s += 0.5 * h * w * r;
            }
        }
        Ok(())
    }
    /// Accept the integral up to `tb` as the new start of the next step.
    fn advance(
        &mut self,
        sys: &System,
        integ: &dyn Integrator,
        tb: f64,
    ) -> std::result::Result<(), String> {
        self.integrate_to(sys, integ, tb)?;
        self.at_ta.copy_from_slice(&self.scratch);
        self.ta = tb;
        Ok(())
    }
}

/// Simulate a fresh copy `sys0` of the compiled system from `u0`.
pub fn run(sys0: System, u0: &[f64], s: &Settings) -> Result<SimResult> {
    run_inner(sys0, u0, s).map(|(r, _, _)| r)
}

/// Simulate like [`run`] and also hand back the system (with the friction modes of the last
/// segment, i.e. the left limit at the stop time) and the state `y` at the stop time: the
/// operating point of a linearization (`linearize.rs`).
pub fn run_to_end_state(sys0: System, u0: &[f64], s: &Settings) -> Result<(System, Vec<f64>)> {
    run_inner(sys0, u0, s).map(|(_, sys, y)| (sys, y))
}

/// diffsol's problem over the system's closures (`method = "diffsol_bdf"`).
#[cfg(feature = "diffsol")]
fn diffsol_problem(
    sys: &Rc<RefCell<System>>,
    y: &[f64],
    t0: f64,
    nroots: usize,
    s: &Settings,
) -> Result<OdeSolverProblem<impl diffsol_bdf::DenseEqn>> {
    let (s1, s2, s3) = (sys.clone(), sys.clone(), sys.clone());
    let y_init = y.to_vec();
    let mut problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .t0(t0)
        .rtol(s.rtol)
        .atol(vec![s.atol; y.len()])
        .rhs_implicit(
            move |x: &[f64], _p: &[f64], t: f64, dy: &mut [f64]| s1.borrow().rhs(t, x, dy),
            move |x: &[f64], _p: &[f64], t: f64, v: &[f64], out: &mut [f64]| {
                s2.borrow().jac_mul(t, x, v, out)
            },
        )
        .init(
            move |_p: &[f64], _t: f64, y0: &mut [f64]| y0.copy_from_slice(&y_init),
            y.len(),
        )
        .root(
            move |x: &[f64], _p: &[f64], t: f64, r: &mut [f64]| s3.borrow().roots(t, x, r),
            nroots,
        )
        .build()
        .map_err(|e| Error::solver(t0, format!("cannot set up the integrator: {e}")))?;
    problem.ode_options.max_number_timesteps = s.max_steps;
    // Within a mode the rhs is nearly linear in the state, so its Jacobian hardly changes:
    // refresh it every 200 steps or when the step size doubles (diffsol's defaults, 50 steps and
    // 20 %, re-evaluate it about 3x as often for nothing). A mode change builds a fresh solver,
    // with a fresh Jacobian, anyway. The Newton matrix still follows every step-size change.
    problem.ode_options.update_rhs_jacobian_after_steps = 200;
    problem.ode_options.threshold_to_update_rhs_jacobian = 1.0;
    Ok(problem)
}

fn run_inner(mut sys0: System, u0: &[f64], s: &Settings) -> Result<(SimResult, System, Vec<f64>)> {
    sys0.set_energy_audit(s.energy_audit);
    let t0 = s.start_time;
    let mut y = sys0.initial_state(t0, u0);
    let init = sys0.handle_event(t0, &mut y, true, None)?;
    let n_y = sys0.n_y;
    let e_kin0 = sys0.kinetic_energy(&y[..sys0.n_u]);
    let e_sto0 = sys0.stored_energy(&y);
    let nroots = sys0.n_roots();
    let nq = sys0.n_quad();
    let mut quads = Quads {
        rule: match s.method {
            Method::Bdf => &GAUSS2,
            #[cfg(feature = "diffsol")]
            Method::DiffsolBdf => &GAUSS2,
            Method::Dopri5 => &GAUSS3,
        },
        ta: t0,
        at_ta: sys0.initial_quads(),
        scratch: sys0.initial_quads(),
        rates: vec![0.0; nq],
        ybuf: vec![0.0; n_y],
    };
    let sys = Rc::new(RefCell::new(sys0));

    // diffsol's problem is only built when its BDF is asked for; it must outlive the solver
    #[cfg(feature = "diffsol")]
    let problem;
    let mut integ: Box<dyn Integrator + '_> = match s.method {
        #[cfg(feature = "diffsol")]
        Method::DiffsolBdf => {
            problem = diffsol_problem(&sys, &y, t0, nroots, s)?;
            Box::new(
                diffsol_bdf::Bdf::new(&problem)
                    .map_err(|e| Error::solver(t0, format!("cannot start the integrator: {e}")))?,
            )
        }
        Method::Bdf => {
            let (s4, s5, s6, s7) = (sys.clone(), sys.clone(), sys.clone(), sys.clone());
            let mut dy0 = vec![0.0; n_y];
            sys.borrow().rhs(t0, &y, &mut dy0);
            Box::new(Bdf::new(
                Box::new(move |t, x, dy| s4.borrow().rhs(t, x, dy)),
                Box::new(move |t, x, jac| s5.borrow().jacobian(t, x, jac)),
                Box::new(move |t, x, r| s6.borrow().roots(t, x, r)),
                Box::new(move |pat| s7.borrow().jacobian_pattern(pat)),
                nroots,
                t0,
                &y,
                &dy0,
                s.rtol,
                s.atol,
                s.stop_time - t0,
            ))
        }
        Method::Dopri5 => {
            let (s4, s5) = (sys.clone(), sys.clone());
            Box::new(Dopri5::new(
                Box::new(move |t, x, dy| s4.borrow().rhs(t, x, dy)),
                Box::new(move |t, x, r| s5.borrow().roots(t, x, r)),
                nroots,
                t0,
                &y,
                s.rtol,
                s.atol,
                s.stop_time - t0,
            ))
        }
    };

    let names: Vec<String> = std::iter::once("time".to_string())
        .chain(sys.borrow().outputs.iter().map(|(n, _)| n.clone()))
        .collect();
    let mut rec = Recorder::new(&names, s, t0)?;
    let mut events = vec![EventRecord {
        time: t0,
        kind: "initial".into(),
        description: init.changes.join("; "),
    }];
    let mut stats_ev = (0usize, 0usize, 0usize, 0usize); // time, state, mode changes, restarts
    rec.push(&sys.borrow(), t0, &y);

    let t_end = s.stop_time;
    let dt = s.output_interval;
    let tscale = t_end.abs().max(t0.abs()).max(1.0);
    let mut k_grid: u64 = 1;
    let grid = |k: u64| t0 + k as f64 * dt;
    let mut ybuf = vec![0.0; n_y];
    let mut dy = vec![0.0; n_y];
    let mut last_event_t = f64::NEG_INFINITY;
    let mut t_restart = t0;
    let mut same_time_events = 0;
    let mut root_owner = String::new();
    let mut fired: Option<usize>;
    let mut steps: usize = 0;

    // a failure names the state that dominated the integrator's last failed test, and its
    // element
    let fail = |t: f64, msg: String, sys: &System, y: &[f64], worst: Option<usize>| {
        let owner = worst.map(|i| sys.state_owner(i));
        let by = match &owner {
            Some((_, state)) => format!(" (dominated by {state})"),
            None => String::new(),
        };
        let e = Error::solver(t, format!("{msg}{by}; state: {}", sys.describe_state(y)));
        match owner {
            Some((Some(el), _)) => e.with_element(&el),
            _ => e,
        }
    };

    // a state that turns non-finite ends the run at once, naming its element
    let finite = |rec: &mut Recorder, sys: &System| match rec.bad.take() {
        None => Ok(()),
        Some((t, k, yb)) => {
            let (el, state) = sys.state_owner(k);
            let msg = format!("{state} is not finite ({})", yb[k]);
            let e = fail(t, msg, sys, &yb, None);
            Err(match el {
                Some(el) => e.with_element(&el),
                None => e,
            })
        }
    };

    'outer: loop {
        let t_now = integ.t();
        if t_now >= t_end - 1e-14 * tscale {
            break;
        }
        let next_ev = sys.borrow().signals.next_event(t_now);
        let t_stop = next_ev.map_or(t_end, |e| e.min(t_end));
        let is_time_event = next_ev.is_some_and(|e| e <= t_end);
        // A stop time within rounding of the current time cannot be set (diffsol refuses it):
        // the event is due now.
        let mut immediate = t_stop - t_now <= 1e-13 * tscale;
        if !immediate {
            integ
                .set_stop_time(t_stop)
                .map_err(|e| fail(t_now, e, &sys.borrow(), &y, None))?;
        }
        loop {
            finite(&mut rec, &sys.borrow())?;
            steps += 1;
            if steps > s.max_steps {
                integ.state(&mut ybuf);
                let sb = sys.borrow();
                let worst = integ
                    .worst_state()
                    .or_else(|| fastest_rate(&sb, integ.t(), &ybuf, s));
                let msg = format!("more than max_steps = {} integration steps", s.max_steps);
                return Err(fail(integ.t(), msg, &sb, &ybuf, worst));
            }
            let outcome = if std::mem::take(&mut immediate) {
                StepOutcome::Stop
            } else {
                integ.step().map_err(|e| {
                    integ.state(&mut ybuf);
                    let sb = sys.borrow();
                    let worst = integ
                        .worst_state()
                        .or_else(|| fastest_rate(&sb, integ.t(), &ybuf, s));
                    fail(
                        integ.t(),
                        format!("integration failed: {e}"),
                        &sb,
                        &ybuf,
                        worst,
                    )
                })?
            };
            let (t_ev, state_event) = match outcome {
                StepOutcome::Internal => {
                    let tc = integ.t();
                    let sb = sys.borrow();
                    while grid(k_grid) <= tc && grid(k_grid) < t_stop - 1e-12 * tscale {
                        let tg = grid(k_grid);
                        integ
                            .interpolate(tg, &mut ybuf)
                            .map_err(|e| fail(tc, e, &sb, &y, None))?;
                        rec.push(&sb, tg, &ybuf);
                        k_grid += 1;
                    }
                    quads
                        .advance(&sb, &*integ, tc)
                        .map_err(|e| fail(tc, e, &sb, &y, None))?;
                    continue;
                }
                StepOutcome::Root(tr, idx) => {
                    root_owner = sys.borrow().root_owner(idx);
                    fired = Some(idx);
                    // the root search may land a rounding error before the segment's start
                    (tr.max(t_restart), true)
                }
                StepOutcome::Stop => {
                    fired = None;
                    (t_stop, false)
                }
            };
            {
                let sb = sys.borrow();
                // grid points strictly before the event
                while grid(k_grid) < t_ev - 1e-12 * tscale {
                    let tg = grid(k_grid);
                    integ
                        .interpolate(tg, &mut ybuf)
                        .map_err(|e| fail(t_ev, e, &sb, &y, None))?;
                    rec.push(&sb, tg, &ybuf);
                    k_grid += 1;
                }
                while grid(k_grid) <= t_ev + 1e-12 * tscale {
                    k_grid += 1; // covered by the event rows
                }
                quads
                    .advance(&sb, &*integ, t_ev)
                    .map_err(|e| fail(t_ev, e, &sb, &y, None))?;
            }
            if state_event {
                integ
                    .move_back(t_ev)
                    .map_err(|e| fail(t_ev, e, &sys.borrow(), &y, None))?;
            }
            integ.state(&mut y);
            rec.push(&sys.borrow(), t_ev, &y);
            if !state_event && (!is_time_event || t_ev >= t_end) {
                break 'outer;
            }
            // the event itself
            if t_ev - last_event_t <= 1e-12 * tscale {
                same_time_events += 1;
                if same_time_events > 50 {
                    return Err(fail(
                        t_ev,
                        "more than 50 events at the same instant (chattering)".into(),
                        &sys.borrow(),
                        &y,
                        None,
                    ));
                }
            } else {
                same_time_events = 0;
            }
            last_event_t = t_ev;
            let out = sys.borrow_mut().handle_event(t_ev, &mut y, false, fired)?;
            quads.at_ta[0] += out.ke_loss; // dissipated
            if state_event {
                stats_ev.1 += 1;
            } else {
                stats_ev.0 += 1;
            }
            stats_ev.2 += out.changes.len();
            stats_ev.3 += 1;
            events.push(EventRecord {
                time: t_ev,
                kind: if state_event { "state" } else { "time" }.into(),
                description: if state_event && out.changes.is_empty() {
                    format!("({root_owner}: no mode change)")
                } else {
                    out.changes.join("; ")
                },
            });
            sys.borrow().rhs(t_ev, &y, &mut dy);
            integ
                .restart(t_ev, &y, &dy)
                .map_err(|e| fail(t_ev, e, &sys.borrow(), &y, None))?;
            t_restart = t_ev;
            rec.push(&sys.borrow(), t_ev, &y);
            if t_ev >= t_end - 1e-14 * tscale {
                break 'outer;
            }
            continue 'outer;
        }
    }

    finite(&mut rec, &sys.borrow())?;
    let sysb = sys.borrow();
    let mut stats = integ.stats();
    stats.time_events = stats_ev.0;
    stats.state_events = stats_ev.1;
    stats.mode_changes = stats_ev.2;
    stats.restarts = stats_ev.3;
    stats.rhs_evaluations = sysb.rhs_count();
    let energy = match sysb.energy_states(&quads.at_ta) {
        Some([diss, work, abs]) => {
            let e_kin = sysb.kinetic_energy(&y[..sysb.n_u]);
            let e_sto = sysb.stored_energy(&y);
            let residual = e_kin + e_sto + diss - work - (e_kin0 + e_sto0);
            let throughput = e_kin0 + e_sto0 + abs;
            EnergyAudit {
                kinetic_start: e_kin0,
                kinetic_end: e_kin,
                stored_start: e_sto0,
                stored_end: e_sto,
                dissipated: diss,
                source_work: work,
                throughput,
                residual,
                relative_residual: if throughput > 0.0 {
                    residual.abs() / throughput
                } else {
                    residual.abs()
                },
            }
        }
        None => EnergyAudit::default(),
    };
    let end = sysb.clone();
    let mut warnings = Vec::new();
    let rel = energy.relative_residual;
    // a NaN residual fails too
    if s.energy_audit && (rel.is_nan() || rel > AUDIT_TOLERANCE) {
        warnings.push(format!(
            "the energy audit does not close: relative residual {rel:.3e} > {AUDIT_TOLERANCE:e} \
             (residual {:.6e} J of a throughput of {:.6e} J), so the results are doubtful; \
             look for parameters so large that the arithmetic loses them",
            energy.residual, energy.throughput
        ));
    }
    Ok((
        SimResult {
            names,
            columns: rec.columns,
            stats,
            energy,
            events,
            warnings,
        },
        end,
        y,
    ))
}

/// The state whose rate is not finite, else the one that changes fastest against its
/// tolerance: what a failure without a failed error test (a step size that collapses at once)
/// is reported against.
fn fastest_rate(sys: &System, t: f64, y: &[f64], s: &Settings) -> Option<usize> {
    let mut dy = vec![0.0; y.len()];
    sys.rhs(t, y, &mut dy);
    let scaled = |i: usize| dy[i].abs() / (s.atol + s.rtol * y[i].abs());
    dy.iter()
        .position(|d| !d.is_finite())
        .or_else(|| (0..y.len()).max_by(|&i, &j| scaled(i).total_cmp(&scaled(j))))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `int_{-1}^{1} x^k dx` by the rule.
    fn moment(rule: &[(f64, f64)], k: i32) -> f64 {
        rule.iter().map(|&(x, w)| w * x.powi(k)).sum()
    }

    #[test]
    fn gauss_rules_are_exact_to_their_degree_and_not_beyond() {
        let exact = |k: i32| {
            if k % 2 == 1 {
                0.0
            } else {
                2.0 / (k + 1) as f64
            }
        };
        for (rule, degree) in [(&GAUSS2[..], 3), (&GAUSS3[..], 5)] {
            for k in 0..=degree {
                assert!(
                    (moment(rule, k) - exact(k)).abs() < 1e-15,
                    "degree {degree}, x^{k}"
                );
            }
            let k = degree + 1;
            assert!(
                (moment(rule, k) - exact(k)).abs() > 1e-3,
                "degree {degree}, x^{k}"
            );
        }
    }
}
