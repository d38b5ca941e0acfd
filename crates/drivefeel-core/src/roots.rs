//! State-event location shared by the integrators: after each accepted step the root functions
//! are sampled on the step's interpolant, and the earliest sign change is located by the
//! Illinois method (a regula falsi that halves the retained end's value when the same end is
//! kept twice; Dowell and Jarratt, BIT 11, 1971), with a bisection step wherever the secant
//! would not shrink the bracket.
//!
//! Samples inside the step (the explicit method's long steps use the quarter points) catch a
//! function that crosses zero twice within one step (a stuck torque that exceeds its capacity
//! for a while).

use crate::integrator::StateFn as RootFn;

/// Buffers of the root search (no allocation per step).
pub struct RootFinder {
    n: usize,
    /// The root functions are compared at this many equal sub-intervals of every step.
    samples: usize,
    /// The root functions at the start of the current step.
    g0: Vec<f64>,
    g1: Vec<f64>,
    gm: Vec<f64>,
    ga: Vec<f64>,
    gq: Vec<f64>,
    ybuf: Vec<f64>,
}

impl RootFinder {
    pub fn new(n_roots: usize, n_y: usize, samples: usize) -> Self {
        let z = || vec![0.0; n_roots];
        RootFinder {
            n: n_roots,
            samples: samples.max(1),
            g0: z(),
            g1: z(),
            gm: z(),
            ga: z(),
            gq: z(),
            ybuf: vec![0.0; n_y],
        }
    }

    /// The root functions at a (re)start.
    pub fn start(&mut self, g: &RootFn, t: f64, y: &[f64]) {
        if self.n > 0 {
            g(t, y, &mut self.g0);
        }
    }

    /// After an accepted step `[t0, t1]` ending in `y1`, with its interpolant `interp`: the
    /// earliest root (time, index) and the start values of the next step.
    pub fn after_step(
        &mut self,
        g: &RootFn,
        interp: &dyn Fn(f64, &mut [f64]),
        t0: f64,
        t1: f64,
        y1: &[f64],
    ) -> Option<(f64, usize)> {
        if self.n == 0 {
            return None;
        }
        g(t1, y1, &mut self.g1);
        let mut found = None;
        self.ga.copy_from_slice(&self.g0);
        let mut ta = t0;
        let m = self.samples;
        for q in 1..=m {
            let tq = if q == m {
                self.gq.copy_from_slice(&self.g1);
                t1
            } else {
                let tq = t0 + (t1 - t0) * q as f64 / m as f64;
                interp(tq, &mut self.ybuf);
                g(tq, &self.ybuf, &mut self.gq);
                tq
            };
            found = self.earliest(g, interp, ta, tq);
            if found.is_some() {
                break;
            }
            std::mem::swap(&mut self.ga, &mut self.gq);
            ta = tq;
        }
        std::mem::swap(&mut self.g0, &mut self.g1);
        found
    }

    /// The earliest sign change of any root function on `[t_a, t_b]` (values `ga`, `gq`).
    fn earliest(
        &mut self,
        g: &RootFn,
        interp: &dyn Fn(f64, &mut [f64]),
        t_a: f64,
        t_b: f64,
    ) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for r in 0..self.n {
            let (a0, b0) = (self.ga[r], self.gq[r]);
            // a non-finite value is no sign change (a root function that is NaN somewhere is
            // the element's error, not an event)
            let crossed = a0.is_finite()
                && b0.is_finite()
                && a0 != 0.0
                && (b0 == 0.0 || (a0 < 0.0) != (b0 < 0.0));
            if !crossed {
                continue;
            }
            let tb = self.illinois(g, interp, r, (t_a, a0), (t_b, b0));
            if best.is_none_or(|(tbest, _)| tb < tbest) {
                best = Some((tb, r));
            }
        }
        best
    }

    /// Illinois iteration on root function `r` over a bracket; returns the right end of the
    /// final bracket (the sign has changed there).
    fn illinois(
        &mut self,
        g: &RootFn,
        interp: &dyn Fn(f64, &mut [f64]),
        r: usize,
        (mut ta, mut ga): (f64, f64),
        (mut tb, mut gb): (f64, f64),
    ) -> f64 {
        let mut side = 0i8;
        for _ in 0..100 {
            if gb == 0.0 || (tb - ta) <= 4.0 * f64::EPSILON * tb.abs().max(1.0) {
                break;
            }
            // max/min, not clamp: clamp panics on NaN bounds
            let mut tm = (tb - (gb * (tb - ta) / (gb - ga))).max(ta).min(tb);
            if !tm.is_finite() {
                return tb;
            }
            if tm <= ta || tm >= tb {
                // the secant lands on an end and the bracket would not shrink: with one end's
                // value tiny against the other's (a root function that reads exactly 0 there,
                // nudged to the smallest positive number) it lands there again and again, and
                // the search used to end at the step's end. Bisect instead.
                tm = ta + 0.5 * (tb - ta);
            }
            interp(tm, &mut self.ybuf);
            g(tm, &self.ybuf, &mut self.gm);
            let gmv = self.gm[r];
            if gmv == 0.0 {
                return tm;
            }
            if !gmv.is_finite() {
                return tb;
            }
            if (gmv < 0.0) == (ga < 0.0) {
                ta = tm;
                ga = gmv;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                tb = tm;
                gb = gmv;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        tb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_a_linear_root_and_ignores_nan() {
        let mut rf = RootFinder::new(2, 1, 1);
        // y(t) = t on [0, 1]; root 0: y - 0.3; root 1: NaN beyond 0.5 (an element's error)
        let g = |_t: f64, y: &[f64], r: &mut [f64]| {
            r[0] = y[0] - 0.3;
            r[1] = if y[0] > 0.5 { f64::NAN } else { -1.0 };
        };
        let interp = |t: f64, y: &mut [f64]| y[0] = t;
        rf.start(&g, 0.0, &[0.0]);
        let found = rf.after_step(&g, &interp, 0.0, 1.0, &[1.0]);
        let (t, i) = found.expect("root 0 found");
        assert_eq!(i, 0);
        assert!((t - 0.3).abs() < 1e-14, "{t}");
        // a NaN inside the bracket ends the search without a panic
        let g2 = |t: f64, _y: &[f64], r: &mut [f64]| {
            r[0] = if (0.2..0.8).contains(&t) {
                f64::NAN
            } else {
                t - 0.5
            };
            r[1] = 1.0;
        };
        rf.start(&g2, 0.0, &[0.0]);
        let found = rf.after_step(&g2, &interp, 0.0, 1.0, &[1.0]);
        assert!(found.is_some_and(|(t, _)| (0.0..=1.0).contains(&t)));
    }

    #[test]
    fn locates_a_root_behind_a_plateau_of_the_smallest_positive_value() {
        // The friction elements' root functions read f64::MIN_POSITIVE where their value is
        // exactly 0 (friction.rs, `valid`). Here g = 0.25 - t, then that plateau on
        // [0.25, 0.5], then 0.5 - t: the sign changes at 0.5. The secant from [0, 1] lands at
        // 1/3, on the plateau, and from there on the plateau's end again and again (its value
        // is nothing against g(1) = -0.5); the search ended at the step's end, t = 1 (the
        // shipped launch's clutch engaged 0.29 ms late this way).
        let mut rf = RootFinder::new(1, 1, 1);
        let g = |_t: f64, y: &[f64], r: &mut [f64]| {
            r[0] = if y[0] < 0.25 {
                0.25 - y[0]
            } else if y[0] <= 0.5 {
                f64::MIN_POSITIVE
            } else {
                0.5 - y[0]
            };
        };
        let interp = |t: f64, y: &mut [f64]| y[0] = t;
        rf.start(&g, 0.0, &[0.0]);
        let (t, _) = rf
            .after_step(&g, &interp, 0.0, 1.0, &[1.0])
            .expect("a root");
        assert!(t >= 0.5 && t - 0.5 < 1e-12, "{t}");
    }
}
