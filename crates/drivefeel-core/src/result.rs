//! What a run returns: signal columns on the output grid (both sides of every event), solver
//! statistics, the energy audit and the event log.

#[derive(Debug, Clone, Default)]
pub struct SolverStats {
    pub steps: usize,
    pub error_test_failures: usize,
    pub newton_iterations: usize,
    pub newton_failures: usize,
    pub jacobian_evaluations: usize,
    /// Factorizations of the Newton matrix (one per change of step size or Jacobian).
    pub factorizations: usize,
    pub rhs_evaluations: usize,
    pub time_events: usize,
    pub state_events: usize,
    pub mode_changes: usize,
    pub restarts: usize,
}

impl SolverStats {
    pub fn to_pairs(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("steps", self.steps as f64),
            ("error_test_failures", self.error_test_failures as f64),
            ("newton_iterations", self.newton_iterations as f64),
            ("newton_failures", self.newton_failures as f64),
            ("jacobian_evaluations", self.jacobian_evaluations as f64),
            ("factorizations", self.factorizations as f64),
            ("rhs_evaluations", self.rhs_evaluations as f64),
            ("time_events", self.time_events as f64),
            ("state_events", self.state_events as f64),
            ("mode_changes", self.mode_changes as f64),
            ("restarts", self.restarts as f64),
        ]
    }
}

/// Energy balance of a run (J):
/// `kinetic_end + stored_end + dissipated - source_work - (kinetic_start + stored_start) = residual`.
/// `throughput = kinetic_start + stored_start + sum over sources of the integral of |P_i|`.
#[derive(Debug, Clone, Default)]
pub struct EnergyAudit {
    pub kinetic_start: f64,
    pub kinetic_end: f64,
    pub stored_start: f64,
    pub stored_end: f64,
    pub dissipated: f64,
    pub source_work: f64,
    pub throughput: f64,
    pub residual: f64,
    pub relative_residual: f64,
}

impl EnergyAudit {
    pub fn to_pairs(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("kinetic_start", self.kinetic_start),
            ("kinetic_end", self.kinetic_end),
            ("stored_start", self.stored_start),
            ("stored_end", self.stored_end),
            ("dissipated", self.dissipated),
            ("source_work", self.source_work),
            ("throughput", self.throughput),
            ("residual", self.residual),
            ("relative_residual", self.relative_residual),
        ]
    }
}

#[derive(Debug, Clone)]
pub struct EventRecord {
    pub time: f64,
    /// "initial", "time" or "state"
    pub kind: String,
    /// Human-readable: which elements changed mode, e.g. "clutch2: -1 -> 0".
    pub description: String,
}

#[derive(Debug, Clone, Default)]
pub struct SimResult {
    /// Column names, "time" first.
    pub names: Vec<String>,
    /// One vector per name, all of the same length.
    pub columns: Vec<Vec<f64>>,
    pub stats: SolverStats,
    pub energy: EnergyAudit,
    pub events: Vec<EventRecord>,
}

impl SimResult {
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }
}
