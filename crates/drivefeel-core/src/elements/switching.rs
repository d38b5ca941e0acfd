//! Switching devices: elements whose motion switches between sliding, stuck and free (a
//! Coulomb friction contact, the lock of a lossy gear). The hybrid layer's event iteration (hybrid/events.rs) is written once over
//! this interface:
//!
//! 1. at an event every device says whether it is a candidate for sticking
//!    ([`Switching::start_event`]); a device that is not sets its sliding or free mode;
//! 2. the candidates are made stuck (their slip rows become constraints), the velocities are
//!    projected onto the constraints and the multipliers follow;
//! 3. the candidate with the largest excess over its holding range ([`Switching::excess`])
//!    is released into sliding in the direction of its torque ([`Switching::release`]), and
//!    2-3 repeat until every stuck device holds.
//!
//! Between events each device watches its mode through [`N_ROOTS`] root functions, each
//! positive while the mode holds ([`Switching::roots`]).

use crate::error::Result;
use crate::network::Row;

/// Root functions per switching device: while sliding the slip (and a lossy gear's driving
/// side), while stuck the upper and lower hold margins, and one of the device's own (a
/// friction contact's engagement).
pub const N_ROOTS: usize = 3;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Backward,
    Stuck,
    Forward,
    Free,
}

impl Mode {
    /// The MSL mode code: -1 backward, 0 stuck, 1 forward, 2 free.
    pub fn code(self) -> f64 {
        match self {
            Mode::Backward => -1.0,
            Mode::Stuck => 0.0,
            Mode::Forward => 1.0,
            Mode::Free => 2.0,
        }
    }
    /// The sliding direction: -1, +1, or 0 when not sliding.
    pub fn dir(self) -> f64 {
        match self {
            Mode::Backward => -1.0,
            Mode::Forward => 1.0,
            _ => 0.0,
        }
    }
    /// Sliding in the direction of `x`: forward for `x > 0`, else backward.
    pub fn sliding_with(x: f64) -> Mode {
        if x > 0.0 {
            Mode::Forward
        } else {
            Mode::Backward
        }
    }
    pub fn sliding(self) -> bool {
        matches!(self, Mode::Forward | Mode::Backward)
    }
}

/// The multipliers of a device's constraint rows: a friction contact's stuck torque in `[0]`;
/// a lossy gear's mesh torque `tau_a` in `[0]` and its loss (lock) torque in `[1]`.
pub type Multipliers = [f64; 2];

/// What a device sees at the start of an event.
pub struct EventStart<'a> {
    pub t: f64,
    /// The first event of a run (no previous mode: MSL's mode "unknown").
    pub initial: bool,
    /// Independent velocities.
    pub u: &'a [f64],
    /// Signals at the event (right limits) and just after it: a normal force exactly 0 at
    /// the event engages by its right limit (a ramp that starts here engages now).
    pub sig: &'a [f64],
    pub sig_right: &'a [f64],
    /// The device's own states.
    pub xs: &'a [f64],
    /// Velocity scale `1 + max |u|`: slips within `1e-10 scale` count as zero.
    pub scale: f64,
}

/// What a device sees in its root functions.
pub struct SwitchCtx<'a> {
    pub u: &'a [f64],
    pub sig: &'a [f64],
    pub xs: &'a [f64],
}

pub trait Switching {
    fn name(&self) -> &str;
    fn mode(&self) -> Mode;
    /// The slip row over `u`: the relative speed that the sliding modes follow.
    fn slip_row(&self) -> &Row;
    /// The device's own states within `y` (empty for most).
    fn states<'a>(&self, y: &'a [f64]) -> &'a [f64];
    /// The mode code written to outputs and the event log.
    fn mode_code(&self, sig: &[f64], xs: &[f64]) -> f64;
    /// At an event: refresh engagement and hysteresis; `Ok(true)` if the device is a
    /// candidate for sticking, else it sets its sliding or free mode and returns `Ok(false)`.
    fn start_event(&mut self, ev: &EventStart) -> Result<bool>;
    /// Tried as stuck by the event iteration.
    fn stick(&mut self);
    /// Stuck with multipliers `lam`: the excess over the holding range (> 0 breaks away)
    /// and the direction it would slide in.
    fn excess(&self, lam: Multipliers, sig: &[f64], xs: &[f64]) -> (f64, Mode);
    /// A rounding-level excess added when the device's own hold root fired: it then breaks
    /// away even if, at the located instant, its torque sits a rounding error inside the
    /// holding range (else the root would fire again and again at the same time).
    fn excess_nudge(&self, lam: Multipliers, sig: &[f64], xs: &[f64]) -> f64;
    /// Start to slide in direction `dir`.
    fn release(&mut self, dir: Mode);
    /// The event iteration has settled with multipliers `lam`.
    fn settled(&mut self, _lam: Multipliers) {}
    /// [`N_ROOTS`] root functions into `r`, each positive while the current mode holds.
    fn roots(&self, c: &SwitchCtx, lam: Multipliers, r: &mut [f64]);
}
