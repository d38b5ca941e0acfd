//! Root functions and the event iteration: at an event the friction elements and lossy gears
//! that may stick are tried as stuck, the worst violation of a holding range is released,
//! and so on until every stuck element holds and every released one accelerates in its
//! sliding direction.

use super::{EventOutcome, System};
use crate::elements::friction::{Kind, Mode};
use crate::elements::Ctx;
use crate::error::{Error, Result};

impl System {
    pub fn roots(&self, t: f64, y: &[f64], r: &mut [f64]) {
        let ws = &mut *self.ws.borrow_mut();
        ws.has_base = false;
        if self.n_roots_real == 0 {
            r[0] = 1.0;
            return;
        }
        // the multipliers (stuck torques, gear mesh torques) need all the forces; otherwise
        // the roots need the velocities, states and signals only
        if !self.active.is_empty() {
            let mut dy = std::mem::take(&mut ws.dy);
            self.eval_forces_only(t, y, &mut dy, ws);
            ws.dy = dy;
        } else {
            ws.signals(&self.signals, t, self.t_seg);
        }
        let u = &y[..self.n_u];
        let ctx = Ctx {
            t,
            u,
            ud: &[],
            sig: &ws.sig,
            derivs: true,
        };
        for &e in &self.root_elems {
            let el = &self.elements[e];
            let (ro, ro1) = (self.elem_root_off[e], self.elem_root_off[e + 1]);
            el.roots(&ctx, &y[self.elem_states(e)], &mut r[ro..ro1]);
        }
        for (i, fr) in self.frictions.iter().enumerate() {
            let ro = self.fric_root_off + 3 * i;
            fr.roots(
                fr.g.dot(u),
                ws.lam[i],
                &ws.sig,
                fr.xs(y),
                &mut r[ro..ro + 3],
            );
        }
        for (j, g) in self.gears.iter().enumerate() {
            let ro = self.gear_root_off + 3 * j;
            g.roots(g.g.dot(u), ws.tau_a[j], ws.loss[j], &mut r[ro..ro + 3]);
        }
    }

    /// Which element owns root `idx` (for messages).
    pub fn root_owner(&self, idx: usize) -> String {
        if idx >= self.gear_root_off {
            if let Some(g) = self.gears.get((idx - self.gear_root_off) / 3) {
                return g.name.clone();
            }
        }
        if idx >= self.fric_root_off {
            let i = (idx - self.fric_root_off) / 3;
            if let Some(f) = self.frictions.get(i) {
                return f.name.clone();
            }
        }
        for (e, el) in self.elements.iter().enumerate() {
            let ro = self.elem_root_off[e];
            if idx >= ro && idx < ro + el.n_roots() {
                return el.name().to_string();
            }
        }
        String::from("?")
    }

    /// Pick the driving side of every sliding lossy gear so that it agrees with the `tau_a` it
    /// produces (msl_cases.md §3.4: solve for both assumptions, keep the consistent one).
    pub(super) fn settle_quadrants(&mut self, t: f64, y: &[f64]) -> Result<()> {
        let n = self.n_u;
        let ng = self.gears.len();
        for _ in 0..(2 * ng + 2) {
            let (_, _, gl) = self.lambdas(t, y);
            let mut flipped = false;
            for (j, g) in self.gears.iter_mut().enumerate() {
                if !matches!(g.mode, Mode::Forward | Mode::Backward) {
                    continue;
                }
                let te = g.tau_eta(g.g.dot(&y[..n]), gl[j].0);
                let tol = 1e-9 * (1.0 + gl[j].0.abs() + gl[j].1.abs());
                let ok = if g.a_drives { te >= -tol } else { te <= tol };
                if !ok {
                    g.a_drives = !g.a_drives;
                    flipped = true;
                }
            }
            if !flipped {
                return Ok(());
            }
        }
        let names: Vec<&str> = self.gears.iter().map(|g| g.name.as_str()).collect();
        Err(Error::solver(
            t,
            format!(
                "the driving side of the lossy gears {} cannot be decided (no consistent choice of the loss quadrants)",
                names.join(", ")
            ),
        )
        .with_element(names.first().copied().unwrap_or("?")))
    }

    /// Settle the friction modes at an event at `t` and make `y` consistent with them.
    /// `initial`: the first call, where no previous mode exists (MSL mode = unknown).
    /// `fired`: the root that stopped the integrator, if any. A stuck element whose capacity
    /// root fired breaks away even when, at the located instant, its torque sits a rounding
    /// error inside the capacity (else the root would fire again and again at the same time).
    pub fn handle_event(
        &mut self,
        t: f64,
        y: &mut [f64],
        initial: bool,
        fired: Option<usize>,
    ) -> Result<EventOutcome> {
        let fired_fric = fired
            .filter(|&i| {
                i >= self.fric_root_off && i < self.fric_root_off + 3 * self.frictions.len()
            })
            .map(|i| ((i - self.fric_root_off) / 3, (i - self.fric_root_off) % 3));
        let fired_gear = fired
            .filter(|&i| i >= self.gear_root_off && i < self.gear_root_off + 3 * self.gears.len())
            .map(|i| ((i - self.gear_root_off) / 3, (i - self.gear_root_off) % 3));
        let n = self.n_u;
        // mode codes before the event use the signals' left limits
        let mut sig = vec![0.0; self.signals.len()];
        self.signals
            .eval(t, if initial { t } else { self.t_seg }, &mut sig);
        let old: Vec<Mode> = self.frictions.iter().map(|f| f.mode).collect();
        let old_codes: Vec<f64> = self
            .frictions
            .iter()
            .map(|f| f.mode_code(&sig, f.xs(y)))
            .collect();
        let old_gear: Vec<Mode> = self.gears.iter().map(|g| g.mode).collect();
        self.t_seg = t;
        self.signals.eval(t, t, &mut sig);
        // A normal force exactly 0 at the event engages or not by its right limit (a ramp
        // that starts here engages now, not one root later at the same instant).
        let mut sig_right = vec![0.0; sig.len()];
        self.signals
            .eval(t + 1e-12 * t.abs().max(1.0), t, &mut sig_right);
        let scale = 1.0 + y[..n].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let vtol = 1e-10 * scale;
        let nf = self.frictions.len();
        let ng = self.gears.len();
        let mut cand = vec![false; nf];
        for (i, fr) in self.frictions.iter_mut().enumerate() {
            let v = fr.g.dot(&y[..n]);
            let xs = &y[fr.state_off..fr.state_off + fr.n_states()];
            let engaged = if fr.f_norm(&sig, xs) == 0.0 {
                fr.engaged(&sig_right, xs)
            } else {
                fr.engaged(&sig, xs)
            };
            fr.engaged_flag = engaged;
            fr.v_hyst = 1e-12 * scale;
            let at_zero = if initial {
                v.abs() <= vtol
            } else {
                match fr.mode {
                    Mode::Forward | Mode::Backward => fr.mode.dir() * v <= vtol,
                    Mode::Stuck => true,
                    Mode::Free => v.abs() <= vtol,
                }
            };
            if fr.kind == Kind::OneWayClutch {
                if initial && v < -vtol {
                    return Err(Error::solver(
                        t,
                        format!("one-way clutch starts with negative relative speed w_rel = {v} (it must be >= 0)"),
                    )
                    .with_element(&fr.name));
                }
                if at_zero || v <= vtol {
                    cand[i] = true;
                } else {
                    fr.mode = Mode::Forward;
                }
            } else if !engaged {
                fr.mode = Mode::Free;
            } else if at_zero {
                cand[i] = true;
            } else {
                fr.mode = if v > 0.0 {
                    Mode::Forward
                } else {
                    Mode::Backward
                };
            }
        }
        // lossy gears: stuck candidates where w_a is at 0, else sliding on
        let mut gcand = vec![false; ng];
        for (j, g) in self.gears.iter_mut().enumerate() {
            let w = g.g.dot(&y[..n]);
            g.v_hyst = 1e-12 * scale;
            let at_zero = if initial {
                w.abs() <= vtol
            } else {
                match g.mode {
                    Mode::Forward | Mode::Backward => g.mode.dir() * w <= vtol,
                    _ => true,
                }
            };
            if at_zero {
                gcand[j] = true;
            } else if initial || g.mode == Mode::Stuck {
                g.mode = if w > 0.0 {
                    Mode::Forward
                } else {
                    Mode::Backward
                };
            }
        }
        let mut started = vec![false; nf];
        let mut gstarted = vec![false; ng];
        let mut iterations = 0;
        let mut ke_loss = 0.0;
        loop {
            let stuck: Vec<usize> = (0..nf).filter(|&i| cand[i]).collect();
            let locked: Vec<usize> = (0..ng).filter(|&j| gcand[j]).collect();
            for &i in &stuck {
                self.frictions[i].mode = Mode::Stuck;
            }
            for &j in &locked {
                self.gears[j].mode = Mode::Stuck;
            }
            self.set_stuck(stuck.clone(), locked.clone(), t)?;
            // Project the velocities onto the candidate constraints before judging them: the
            // torques are then those of the state the integrator restarts from, and an element
            // released below starts from a slip of exactly 0 (to rounding). The projection is
            // momentum-consistent; the kinetic energy it removes is dissipated.
            ke_loss += self.project(y);
            self.settle_quadrants(t, y)?;
            let (lam, _, gl) = self.lambdas(t, y);
            // the worst violation: (friction or gear, index, excess, direction)
            let mut worst: Option<(bool, usize, f64, Mode)> = None;
            for &i in &stuck {
                let fr = &self.frictions[i];
                let (mut ex, dir) = fr.excess(lam[i], &sig, fr.xs(y));
                if old[i] == Mode::Stuck && matches!(fired_fric, Some((k, 0 | 1)) if k == i) {
                    ex += 1e-9 * (lam[i].abs() + fr.capacity(&sig, fr.xs(y)));
                }
                if ex > 0.0 && worst.is_none_or(|w| ex > w.2) {
                    worst = Some((false, i, ex, dir));
                }
            }
            for &j in &locked {
                let (ta, sa) = gl[j];
                let (mut ex, dir) = self.gears[j].excess(ta, sa);
                if old_gear[j] == Mode::Stuck && matches!(fired_gear, Some((k, 0 | 1)) if k == j) {
                    ex += 1e-9 * (ta.abs() + sa.abs());
                }
                if ex > 0.0 && worst.is_none_or(|w| ex > w.2) {
                    worst = Some((true, j, ex, dir));
                }
            }
            let Some((is_gear, i, _, dir)) = worst else {
                break;
            };
            if is_gear {
                gcand[i] = false;
                gstarted[i] = true;
                self.gears[i].mode = dir;
                self.gears[i].a_drives = true;
            } else {
                cand[i] = false;
                started[i] = true;
                self.frictions[i].mode = dir;
            }
            iterations += 1;
            if iterations > nf + ng + 1 {
                return Err(self.unsettled(t, &started, &gstarted));
            }
        }
        // Elements that start to slide must accelerate in their sliding direction.
        let (_, dy, gl) = self.lambdas(t, y);
        let amax = dy[..n].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for i in (0..nf).filter(|&i| started[i]) {
            let fr = &self.frictions[i];
            let a = fr.g.dot(&dy[..n]);
            if fr.mode.dir() * a < -1e-9 * (1.0 + amax) {
                return Err(self.unsettled(t, &started, &gstarted));
            }
        }
        for j in (0..ng).filter(|&j| gstarted[j]) {
            let g = &self.gears[j];
            let a = g.g.dot(&dy[..n]);
            if g.mode.dir() * a < -1e-9 * (1.0 + amax) {
                return Err(self.unsettled(t, &started, &gstarted));
            }
        }
        for (j, g) in self.gears.iter_mut().enumerate() {
            g.tau_hyst = 1e-9 * (1.0 + gl[j].0.abs() + gl[j].1.abs());
        }
        // modes of the elements' own (plastic compliances), on the settled velocities
        let mut el_changes = Vec::new();
        let ctx = Ctx {
            t,
            u: &y[..n],
            ud: &[],
            sig: &sig,
            derivs: true,
        };
        for (e, el) in self.elements.iter_mut().enumerate() {
            // the field, not `elem_states`: the elements are borrowed mutably
            el.event(
                &ctx,
                &y[self.elem_off[e]..self.elem_off[e + 1]],
                &mut el_changes,
            );
        }
        let mut changes = Vec::new();
        for (i, fr) in self.frictions.iter().enumerate() {
            let code = fr.mode_code(&sig, fr.xs(y));
            if initial || fr.mode != old[i] || code != old_codes[i] {
                changes.push(format!("{}: {} -> {}", fr.name, old_codes[i], code));
            }
        }
        for (j, g) in self.gears.iter().enumerate() {
            if initial || g.mode != old_gear[j] {
                let before = if initial { 2.0 } else { old_gear[j].code() };
                changes.push(format!("{}: {} -> {}", g.name, before, g.mode.code()));
            }
        }
        changes.extend(el_changes);
        Ok(EventOutcome { changes, ke_loss })
    }

    pub(super) fn unsettled(&self, t: f64, started: &[bool], gstarted: &[bool]) -> Error {
        let mut names: Vec<&str> = self
            .frictions
            .iter()
            .zip(started)
            .filter(|(_, s)| **s)
            .map(|(f, _)| f.name.as_str())
            .collect();
        names.extend(
            self.gears
                .iter()
                .zip(gstarted)
                .filter(|(_, s)| **s)
                .map(|(g, _)| g.name.as_str()),
        );
        Error::solver(
            t,
            format!(
                "the friction event iteration cannot settle: elements {} keep switching between stuck and sliding",
                names.join(", ")
            ),
        )
        .with_element(names.first().copied().unwrap_or("?"))
    }
}
