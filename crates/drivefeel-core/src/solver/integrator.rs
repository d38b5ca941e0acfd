//! The project's integrator trait, [`Integrator`], and the helpers its implementations share.
//!
//! The hybrid layer drives the integrator one step at a time: stop at the next time event,
//! locate roots, move the state back to a root, and restart at order 1 with a new state
//! after an event.

use crate::result::SolverStats;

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
