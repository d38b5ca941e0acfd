//! diffsol's BDF (pinned `=0.19.0`) behind the project's [`Integrator`] trait:
//! `method = "diffsol_bdf"`, the reference the project's BDF is checked against. diffsol's API
//! changes every minor release, so nothing else in the crate touches diffsol; this module is
//! compiled only with the cargo feature `diffsol` (off by default).

use super::integrator::{Equations, Integrator, StepOutcome};
use crate::result::SolverStats;
use diffsol::{
    NalgebraContext, NalgebraLU, NalgebraMat, NalgebraVec, OdeBuilder, OdeEquationsImplicit,
    OdeSolverMethod, OdeSolverProblem, OdeSolverState, OdeSolverStopReason, Vector,
};

/// The equations diffsol builds from our closures, on nalgebra dense vectors and matrices.
pub trait DenseEqn:
    OdeEquationsImplicit<T = f64, V = NalgebraVec<f64>, M = NalgebraMat<f64>, C = NalgebraContext>
{
}

impl<E> DenseEqn for E where
    E: OdeEquationsImplicit<
        T = f64,
        V = NalgebraVec<f64>,
        M = NalgebraMat<f64>,
        C = NalgebraContext,
    >
{
}

/// diffsol's problem on `eq` from `(t0, y0)`: its right-hand side, Jacobian-vector product and
/// root functions are closures over `eq` (diffsol's API), at most `max_steps` steps.
pub fn problem<'a>(
    eq: &'a dyn Equations,
    t0: f64,
    y0: &[f64],
    rtol: f64,
    atol: f64,
    max_steps: usize,
) -> Result<OdeSolverProblem<impl DenseEqn + 'a>, String> {
    let y_init = y0.to_vec();
    let mut problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .t0(t0)
        .rtol(rtol)
        .atol(vec![atol; y0.len()])
        .rhs_implicit(
            move |x: &[f64], _p: &[f64], t: f64, dy: &mut [f64]| eq.rhs(t, x, dy),
            move |x: &[f64], _p: &[f64], t: f64, v: &[f64], out: &mut [f64]| {
                eq.jac_mul(t, x, v, out)
            },
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&y_init),
            y0.len(),
        )
        .root(
            move |x: &[f64], _p: &[f64], t: f64, r: &mut [f64]| eq.roots(t, x, r),
            eq.n_roots(),
        )
        .build()
        .map_err(|e| e.to_string())?;
    problem.ode_options.max_number_timesteps = max_steps;
    // Within a mode the rhs is nearly linear in the state, so its Jacobian hardly changes:
    // refresh it every 200 steps or when the step size doubles (diffsol's defaults, 50 steps and
    // 20 %, re-evaluate it about 3x as often for nothing). A mode change builds a fresh solver,
    // with a fresh Jacobian, anyway. The Newton matrix still follows every step-size change.
    problem.ode_options.update_rhs_jacobian_after_steps = 200;
    problem.ode_options.threshold_to_update_rhs_jacobian = 1.0;
    Ok(problem)
}

/// diffsol's BDF (nalgebra dense LU) behind the project trait. A restart after an event builds
/// a fresh solver from the modified state: order 1, a new step size, and a Jacobian of the new
/// mode (a Jacobian left over from the previous mode lets the Newton corrections leak across
/// the new stuck constraints).
pub struct Bdf<'a, Eqn>
where
    Eqn: DenseEqn + 'a,
{
    problem: &'a OdeSolverProblem<Eqn>,
    solver: Option<diffsol::Bdf<'a, Eqn, NalgebraLU<f64>>>,
    done: SolverStats,
    scratch: std::cell::RefCell<Option<NalgebraVec<f64>>>,
}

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

fn copy_out<V: Vector<T = f64>>(v: &V, y: &mut [f64]) {
    for (i, yi) in y.iter_mut().enumerate() {
        *yi = v.get_index(i);
    }
}

fn copy_in<V: Vector<T = f64>>(y: &[f64], v: &mut V) {
    for (i, yi) in y.iter().enumerate() {
        v.set_index(i, *yi);
    }
}

fn add_stats(acc: &mut SolverStats, s: &diffsol::ode_solver::OdeSolverStatistics) {
    acc.steps += s.number_of_steps;
    acc.error_test_failures += s.number_of_error_test_failures;
    acc.newton_iterations += s.number_of_nonlinear_solver_iterations;
    acc.newton_failures += s.number_of_nonlinear_solver_fails;
    // diffsol counts setups of its linear solver: each is a Jacobian and a factorization
    acc.jacobian_evaluations += s.number_of_linear_solver_setups;
    acc.factorizations += s.number_of_linear_solver_setups;
}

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
