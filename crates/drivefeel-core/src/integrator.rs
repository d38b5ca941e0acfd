//! The project's integrator trait, and its implementation on diffsol's BDF (pinned `=0.19.0`;
//! its API changes every minor release, so nothing else in the crate touches diffsol). diffsol
//! is the reference solver, behind the cargo feature `diffsol` (off by default): without it
//! only the trait and its helpers are compiled.
//!
//! The hybrid layer drives the integrator one step at a time: stop at the next time event,
//! locate roots, move the state back to a root, and restart at order 1 with a new state
//! after an event.

use crate::result::SolverStats;
#[cfg(feature = "diffsol")]
use diffsol::{
    NalgebraContext, NalgebraLU, NalgebraMat, NalgebraVec, OdeEquationsImplicit, OdeSolverMethod,
    OdeSolverProblem, OdeSolverState, OdeSolverStopReason, Vector,
};

pub enum StepOutcome {
    /// An internal step to `t()`.
    Internal,
    /// A root function changed sign at this time (the index of one of them).
    Root(f64, usize),
    /// The stop time was reached; `t()` equals it.
    Stop,
}

pub trait Integrator {
    fn t(&self) -> f64;
    /// The state at `t()`.
    fn state(&self, y: &mut [f64]);
    fn step(&mut self) -> Result<StepOutcome, String>;
    fn set_stop_time(&mut self, t: f64) -> Result<(), String>;
    /// Dense output between the last two steps.
    fn interpolate(&self, t: f64, y: &mut [f64]) -> Result<(), String>;
    /// Move the state back to a root inside the last step.
    fn move_back(&mut self, t: f64) -> Result<(), String>;
    /// Replace the state, at time `t` (the event instant), and restart at order 1 with a fresh
    /// step size.
    fn restart(&mut self, t: f64, y: &[f64], dy: &[f64]) -> Result<(), String>;
    fn stats(&self) -> SolverStats;
    /// The state that dominated the last failed error test or Newton iteration, if the
    /// integrator tracks it: a failure names its element.
    fn worst_state(&self) -> Option<usize> {
        None
    }
}

/// `g(t, y, out)`: a function of the state written into `out` (a right-hand side, root
/// functions, a row-major Jacobian), as the project's integrators take them.
pub type StateFn<'a> = dyn Fn(f64, &[f64], &mut [f64]) + 'a;

/// `t` as the new stop time, which must lie after the current time `now`.
pub fn checked_stop(t: f64, now: f64) -> Result<f64, String> {
    if t <= now {
        return Err(format!("stop time {t} is not after the current time {now}"));
    }
    Ok(t)
}

/// Whether a dense-output request `t` lies in the last step `[t0, t1]` (to a relative 1e-9 of
/// the step).
pub fn check_in_step(t: f64, t0: f64, t1: f64) -> Result<(), String> {
    let tol = 1e-9 * (t1 - t0).max(1e-300);
    if t < t0 - tol || t > t1 + tol {
        return Err(format!(
            "interpolation at {t} outside the last step [{t0}, {t1}]"
        ));
    }
    Ok(())
}

/// The equations diffsol builds from our closures, on nalgebra dense vectors and matrices.
#[cfg(feature = "diffsol")]
pub trait DenseEqn:
    OdeEquationsImplicit<T = f64, V = NalgebraVec<f64>, M = NalgebraMat<f64>, C = NalgebraContext>
{
}

#[cfg(feature = "diffsol")]
impl<E> DenseEqn for E where
    E: OdeEquationsImplicit<
        T = f64,
        V = NalgebraVec<f64>,
        M = NalgebraMat<f64>,
        C = NalgebraContext,
    >
{
}

/// diffsol's BDF (nalgebra dense LU) behind the project trait. A restart after an event builds
/// a fresh solver from the modified state: order 1, a new step size, and a Jacobian of the new
/// mode (a Jacobian left over from the previous mode lets the Newton corrections leak across
/// the new stuck constraints).
#[cfg(feature = "diffsol")]
pub struct Bdf<'a, Eqn>
where
    Eqn: DenseEqn + 'a,
{
    problem: &'a OdeSolverProblem<Eqn>,
    solver: Option<diffsol::Bdf<'a, Eqn, NalgebraLU<f64>>>,
    done: SolverStats,
    scratch: std::cell::RefCell<Option<NalgebraVec<f64>>>,
}

#[cfg(feature = "diffsol")]
impl<'a, Eqn> Bdf<'a, Eqn>
where
    Eqn: DenseEqn + 'a,
{
    pub fn new(problem: &'a OdeSolverProblem<Eqn>) -> Result<Self, String> {
        let solver = problem
            .bdf::<NalgebraLU<f64>>()
            .map_err(|e| e.to_string())?;
        Ok(Bdf {
            problem,
            solver: Some(solver),
            done: SolverStats::default(),
            scratch: std::cell::RefCell::new(None),
        })
    }
    fn s(&self) -> &diffsol::Bdf<'a, Eqn, NalgebraLU<f64>> {
        self.solver.as_ref().expect("solver present between calls")
    }
    fn s_mut(&mut self) -> &mut diffsol::Bdf<'a, Eqn, NalgebraLU<f64>> {
        self.solver.as_mut().expect("solver present between calls")
    }
}

#[cfg(feature = "diffsol")]
fn copy_out<V: Vector<T = f64>>(v: &V, y: &mut [f64]) {
    for (i, yi) in y.iter_mut().enumerate() {
        *yi = v.get_index(i);
    }
}

#[cfg(feature = "diffsol")]
fn copy_in<V: Vector<T = f64>>(y: &[f64], v: &mut V) {
    for (i, yi) in y.iter().enumerate() {
        v.set_index(i, *yi);
    }
}

#[cfg(feature = "diffsol")]
fn add_stats(acc: &mut SolverStats, s: &diffsol::ode_solver::OdeSolverStatistics) {
    acc.steps += s.number_of_steps;
    acc.error_test_failures += s.number_of_error_test_failures;
    acc.newton_iterations += s.number_of_nonlinear_solver_iterations;
    acc.newton_failures += s.number_of_nonlinear_solver_fails;
    // diffsol counts setups of its linear solver: each is a Jacobian and a factorization
    acc.jacobian_evaluations += s.number_of_linear_solver_setups;
    acc.factorizations += s.number_of_linear_solver_setups;
}

#[cfg(feature = "diffsol")]
impl<'a, Eqn> Integrator for Bdf<'a, Eqn>
where
    Eqn: DenseEqn + 'a,
{
    fn t(&self) -> f64 {
        self.s().state().t
    }
    fn state(&self, y: &mut [f64]) {
        copy_out(self.s().state().y, y);
    }
    fn step(&mut self) -> Result<StepOutcome, String> {
        match self.s_mut().step() {
            Ok(OdeSolverStopReason::InternalTimestep) => Ok(StepOutcome::Internal),
            Ok(OdeSolverStopReason::RootFound(t, i)) => Ok(StepOutcome::Root(t, i)),
            Ok(OdeSolverStopReason::TstopReached) => Ok(StepOutcome::Stop),
            Err(e) => Err(e.to_string()),
        }
    }
    fn set_stop_time(&mut self, t: f64) -> Result<(), String> {
        self.s_mut().set_stop_time(t).map_err(|e| e.to_string())
    }
    fn interpolate(&self, t: f64, y: &mut [f64]) -> Result<(), String> {
        let mut slot = self.scratch.borrow_mut();
        let v = slot.get_or_insert_with(|| self.s().state().y.clone());
        self.s()
            .interpolate_inplace(t, v)
            .map_err(|e| e.to_string())?;
        copy_out(v, y);
        Ok(())
    }
    fn move_back(&mut self, t: f64) -> Result<(), String> {
        self.s_mut().state_mut_back(t).map_err(|e| e.to_string())
    }
    fn restart(&mut self, t: f64, y: &[f64], dy: &[f64]) -> Result<(), String> {
        let old = self.solver.take().expect("solver present between calls");
        add_stats(&mut self.done, old.get_statistics());
        let mut st = old.into_state();
        {
            let mut m = st.as_mut();
            *m.t = t;
            copy_in(y, m.y);
            copy_in(dy, m.dy);
            m.set_step_size(
                self.problem.h0,
                &self.problem.atol,
                self.problem.rtol,
                &self.problem.eqn,
                1,
            );
        }
        let solver = self
            .problem
            .bdf_solver::<NalgebraLU<f64>>(st)
            .map_err(|e| e.to_string())?;
        self.solver = Some(solver);
        Ok(())
    }
    fn stats(&self) -> SolverStats {
        let mut s = self.done.clone();
        add_stats(&mut s, self.s().get_statistics());
        s
    }
}
