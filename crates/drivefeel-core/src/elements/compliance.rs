//! Torsional compliance laws of one part of a shaft (see `shaft.rs` and docs/shafts.md).
//!
//! A law maps the part's twist `x = phi_b - phi_a` (a state of the part, `dx/dt = w`) and its
//! relative speed `w = w_b - w_a` to the torque `tau` it transmits (`+tau` on the a side,
//! `-tau` on the b side, as `Spring`): a [`TorqueLaw`] on the part's [`Link`]. Units SI: twist
//! rad, torque N m, `c` and `h` N m/rad, `d` N m s/rad. Five laws, chosen by `model`:
//!
//! - `rigid`: no compliance; the shaft merges the part's two nodes (no state, no torque law).
//! - `linear`: `tau = c x + d w`; stored `c x^2/2`, dissipated `d w^2`.
//! - `backlash`: MSL `ElastoBacklash` (msl_cases.md §3.5) with total gap `b`, half-gap
//!   `hg = b/2`: `tau = 0` for `|x| <= hg`; for `x > hg` with `tau_c = c (x - hg)`, `tau_d = d w`:
//!   `tau = 0` if `tau_c + tau_d <= 0` (never pulls), else `tau_c + min(tau_c, tau_d)`; mirror
//!   image for `x < -hg`. Stored `c (|x| - hg)^2/2` in contact, dissipated `(tau - tau_c) w`.
//!   Kinks at `x = +-hg` are roots. `b <= 1e-10` is a plain linear law.
//! - `table`: `tau = T(x) + d w` with `T` the linear interpolation of rows `[x_i, tau_i]` (both
//!   columns strictly increasing; linear extrapolation from the end segments). Stored
//!   `E(x) = integral_0^x T(s) ds`, exact: piecewise quadratic, `E` at the breakpoints is
//!   precomputed by the trapezoid rule (exact for linear segments). Interior breakpoints are
//!   roots (kinks).
//! - `plastic`: 1-D elastic-plastic law with linear kinematic hardening (Simo & Hughes,
//!   *Computational Inelasticity*, Springer 1998, ch. 1, one-dimensional plasticity; the
//!   rheological model is a spring `c` in series with a Coulomb slider `tau_y` parallel to a
//!   hardening spring `h`). States: twist `x` and set angle `p`. Elastic torque `tau_e = c (x - p)`, back torque `h p`, relative torque
//!   `xi = tau_e - h p`. Elastic while `|xi| < tau_y` or unloading; yielding in direction
//!   `s = +-1` while `xi = s tau_y` and `s w > 0`: then `dp/dt = c/(c+h) w` (consistency
//!   `d xi/dt = 0`), tangent stiffness `c h/(c+h)`. `tau = tau_e + d w`. Stored
//!   `c (x-p)^2/2 + h p^2/2`; dissipated `d w^2 + xi dp/dt` (= `d w^2 + tau_y |dp/dt|`).
//!   Elastic/yielding is a discrete mode switched at events (`Element::event`): roots
//!   `xi - hi`, `xi - lo` while elastic (`hi`, `lo` = `+-tau_y` moved out by a rounding margin
//!   of 1e-12 at each event, so that every crossing is a sign change), `w` while yielding.
//!   Closed form: loading monotonically from the virgin state to `tau_max > tau_y` gives the set
//!   `p = (tau_max - tau_y)/h` (from `xi = tau_y`); unloading is elastic down to the reverse
//!   yield at `tau = tau_max - 2 tau_y`, so for `tau_max < 2 tau_y` unloading to `tau = 0`
//!   leaves the twist `x = p`. A closed cycle between `+tau_max` and `-tau_max` dissipates
//!   `4 tau_y (tau_max - tau_y)/h`, the area of its loop.

use super::backlash::contact_torques;
use super::compliant::{Link, TorqueLaw};
use crate::error::Result;
use crate::spec::Item;

/// The law names (for messages).
pub const MODELS: &str = "rigid, linear, backlash, table, plastic";

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Flow {
    Elastic,
    /// Yielding in direction +1 or -1.
    Yielding(f64),
}

#[derive(Debug, Clone)]
pub struct TableLaw {
    x: Vec<f64>,
    y: Vec<f64>,
    /// `integral_{x_0}^{x_i} T` at each breakpoint.
    f: Vec<f64>,
    /// `integral_{x_0}^{0} T`: stored energy is relative to zero twist.
    f0: f64,
    d: f64,
}

impl TableLaw {
    /// Rows `[x, tau]`, both columns strictly increasing, at least two rows.
    pub fn new(rows: &[Vec<f64>], d: f64) -> std::result::Result<TableLaw, String> {
        crate::table::validate_rows(rows, 2)?;
        if rows.len() < 2 {
            return Err("a compliance table needs at least two rows [twist, torque]".into());
        }
        for (i, w) in rows.windows(2).enumerate() {
            if w[1][1] <= w[0][1] {
                return Err(format!(
                    "torque is not strictly increasing: row {} has {} after {} (a compliance must get stiffer, not softer, with twist)",
                    i + 2,
                    w[1][1],
                    w[0][1]
                ));
            }
        }
        let x: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        let y: Vec<f64> = rows.iter().map(|r| r[1]).collect();
        let mut f = vec![0.0; x.len()];
        for i in 1..x.len() {
            f[i] = f[i - 1] + 0.5 * (x[i] - x[i - 1]) * (y[i] + y[i - 1]);
        }
        let mut t = TableLaw {
            x,
            y,
            f,
            f0: 0.0,
            d,
        };
        t.f0 = t.integral(0.0);
        Ok(t)
    }

    /// Segment used for `x` (the end segments extrapolate).
    fn segment(&self, x: f64) -> usize {
        let n = self.x.len();
        self.x
            .partition_point(|&xi| xi <= x)
            .saturating_sub(1)
            .min(n - 2)
    }

    /// `T(x)`: linear interpolation, linear extrapolation.
    pub fn spring(&self, x: f64) -> f64 {
        let i = self.segment(x);
        let (x0, x1, y0, y1) = (self.x[i], self.x[i + 1], self.y[i], self.y[i + 1]);
        y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    }

    /// `integral_{x_0}^{x} T(s) ds`, exact for the piecewise-linear `T`.
    fn integral(&self, x: f64) -> f64 {
        let i = self.segment(x);
        self.f[i] + 0.5 * (x - self.x[i]) * (self.y[i] + self.spring(x))
    }

    /// Stored energy `integral_0^x T(s) ds`.
    pub fn energy(&self, x: f64) -> f64 {
        self.integral(x) - self.f0
    }
}

#[derive(Debug, Clone)]
pub struct PlasticLaw {
    c: f64,
    h: f64,
    tau_y: f64,
    d: f64,
    flow: Flow,
    /// Yield levels of `xi` while elastic: `tau_y` and `-tau_y` moved out by a rounding margin
    /// at each event (see [`TorqueLaw::event`]).
    hi: f64,
    lo: f64,
}

impl PlasticLaw {
    fn xi(&self, x: f64, p: f64) -> f64 {
        self.c * (x - p) - self.h * p
    }
    /// `dp/dt` in the current mode.
    fn set_rate(&self, w: f64) -> f64 {
        match self.flow {
            Flow::Elastic => 0.0,
            Flow::Yielding(_) => self.c / (self.c + self.h) * w,
        }
    }
}

#[derive(Debug, Clone)]
pub enum Law {
    Rigid,
    Linear { c: f64, d: f64 },
    Backlash { c: f64, d: f64, hg: f64 },
    Table(TableLaw),
    Plastic(PlasticLaw),
}

/// The law of one compliant (or rigid) part, with the start value of its set angle.
#[derive(Debug, Clone)]
pub struct Compliance {
    pub law: Law,
    p_start: f64,
}

/// Read a law and the start twist from `item` (a part of a shaft). `c_geo` is a stiffness
/// computed from the geometry, used where the law takes a stiffness `c`; `c` may then not be
/// given as well.
pub fn parse(item: &Item, c_geo: Option<f64>) -> Result<Link<Compliance>> {
    let model = item.req_str("model")?;
    let stiffness = |positive: bool| stiffness(item, c_geo, positive);
    let damping = || item.non_negative_or("d", 0.0);
    let law = match model.as_str() {
        "rigid" => Law::Rigid,
        "linear" => Law::Linear {
            c: stiffness(false)?,
            d: damping()?,
        },
        "backlash" => {
            let c = stiffness(false)?;
            let d = damping()?;
            let b = item.req_f64("b")?;
            if b < 0.0 {
                return Err(item.err(Some("b"), format!("total backlash must be >= 0, found {b}")));
            }
            if b <= 1e-10 {
                Law::Linear { c, d }
            } else {
                Law::Backlash { c, d, hg: b / 2.0 }
            }
        }
        "table" => {
            let rows = item.opt_rows("table", 2)?.ok_or_else(|| {
                item.missing("table", "parameter 'table' (rows [[twist, torque], ...])")
            })?;
            let d = damping()?;
            Law::Table(TableLaw::new(&rows, d).map_err(|m| item.err(Some("table"), m))?)
        }
        "plastic" => Law::Plastic(plastic(item, stiffness(true)?)?),
        _ => {
            return Err(item.err(
                Some("model"),
                format!("unknown compliance model '{model}' (known: {MODELS})"),
            ))
        }
    };
    let x_start = if matches!(law, Law::Rigid) {
        0.0
    } else {
        item.f64_or("phi_rel_start", 0.0)?
    };
    let p_start = match &law {
        Law::Plastic(pl) => set_start(item, pl, x_start)?,
        _ => 0.0,
    };
    Ok(Link::new(Compliance { law, p_start }, x_start))
}

/// The stiffness `c` (N m/rad), given or from the geometry (`c_geo`); `> 0` if `positive`.
fn stiffness(item: &Item, c_geo: Option<f64>, positive: bool) -> Result<f64> {
    let c = match (item.opt_f64("c")?, c_geo) {
        (Some(_), Some(_)) => return Err(item.err(
            Some("c"),
            "give either the stiffness c or the tube's geometry (outer_diameter, ...), not both",
        )),
        (Some(c), None) | (None, Some(c)) => c,
        (None, None) => {
            return Err(item.missing(
                "c",
                "parameter 'c' (a number, N m/rad), or the tube's geometry",
            ))
        }
    };
    if positive && c <= 0.0 {
        return Err(item.err(Some("c"), format!("must be > 0, found {c}")));
    }
    if c < 0.0 {
        return Err(item.err(Some("c"), format!("must be >= 0, found {c}")));
    }
    Ok(c)
}

/// The plastic law's yield torque `tau_y`, hardening `h` and damping `d`, virgin and elastic.
fn plastic(item: &Item, c: f64) -> Result<PlasticLaw> {
    let tau_y = item.req_f64("tau_y")?;
    if tau_y < 0.0 {
        return Err(item.err(
            Some("tau_y"),
            format!("yield torque must be >= 0, found {tau_y}"),
        ));
    }
    let h = item.req_f64("h")?;
    if h < 0.0 {
        return Err(item.err(
            Some("h"),
            format!("hardening stiffness must be >= 0, found {h}"),
        ));
    }
    Ok(PlasticLaw {
        c,
        h,
        tau_y,
        d: item.non_negative_or("d", 0.0)?,
        flow: Flow::Elastic,
        hi: tau_y,
        lo: -tau_y,
    })
}

/// The start set angle `phi_p_start`, which with the start twist must be in the elastic range.
fn set_start(item: &Item, pl: &PlasticLaw, x_start: f64) -> Result<f64> {
    let p = item.f64_or("phi_p_start", 0.0)?;
    let xi = pl.xi(x_start, p);
    if xi.abs() > pl.tau_y {
        return Err(item.err(
            Some("phi_rel_start"),
            format!(
                "the start state is outside the elastic range: c (phi_rel_start - phi_p_start) - h phi_p_start = {xi} but |.| must be <= tau_y = {}",
                pl.tau_y
            ),
        ));
    }
    Ok(p)
}

impl Compliance {
    pub fn rigid() -> Compliance {
        Compliance {
            law: Law::Rigid,
            p_start: 0.0,
        }
    }

    pub fn is_rigid(&self) -> bool {
        matches!(self.law, Law::Rigid)
    }

    pub fn is_plastic(&self) -> bool {
        matches!(self.law, Law::Plastic(_))
    }

    /// Torque and its spring part `(tau, tau_c)`; `tau - tau_c` is the damping torque.
    fn torques(&self, x: &[f64], w: f64) -> (f64, f64) {
        match &self.law {
            Law::Rigid => (0.0, 0.0),
            Law::Linear { c, d } => (c * x[0] + d * w, c * x[0]),
            Law::Backlash { c, d, hg } => contact_torques(*c, *d, *hg, x[0], w),
            Law::Table(t) => {
                let tc = t.spring(x[0]);
                (tc + t.d * w, tc)
            }
            Law::Plastic(p) => {
                let tc = p.c * (x[0] - x[1]);
                (tc + p.d * w, tc)
            }
        }
    }

    /// The plastic set angle (0 for laws without one).
    pub fn set_angle(&self, x: &[f64]) -> f64 {
        if self.is_plastic() {
            x[1]
        } else {
            0.0
        }
    }
}

/// States: the twist (none for `rigid`), then the set angle of `plastic`.
impl TorqueLaw for Compliance {
    fn has_twist(&self) -> bool {
        !self.is_rigid()
    }

    fn n_inner(&self) -> usize {
        usize::from(self.is_plastic())
    }

    fn init_inner(&self, inner: &mut [f64]) {
        if self.is_plastic() {
            inner[0] = self.p_start;
        }
    }

    fn inner_rates(&self, _x: &[f64], w: f64, d_inner: &mut [f64]) {
        if let Law::Plastic(p) = &self.law {
            d_inner[0] = p.set_rate(w);
        }
    }

    fn tau(&self, x: &[f64], w: f64) -> f64 {
        self.torques(x, w).0
    }

    fn stored(&self, x: &[f64]) -> f64 {
        match &self.law {
            Law::Rigid => 0.0,
            Law::Linear { c, .. } => 0.5 * c * x[0] * x[0],
            Law::Backlash { c, hg, .. } => {
                let a = x[0].abs();
                if a > *hg {
                    0.5 * c * (a - hg).powi(2)
                } else {
                    0.0
                }
            }
            Law::Table(t) => t.energy(x[0]),
            Law::Plastic(p) => {
                let e = x[0] - x[1];
                0.5 * p.c * e * e + 0.5 * p.h * x[1] * x[1]
            }
        }
    }

    /// Power turned into heat (>= 0): damping, and plastic work `xi dp/dt` while yielding.
    fn dissipated(&self, x: &[f64], w: f64) -> f64 {
        let (tau, tc) = self.torques(x, w);
        let plastic = match &self.law {
            Law::Plastic(p) => p.xi(x[0], x[1]) * p.set_rate(w),
            _ => 0.0,
        };
        (tau - tc) * w + plastic
    }

    fn n_roots(&self) -> usize {
        match &self.law {
            Law::Backlash { .. } | Law::Plastic(_) => 2,
            Law::Table(t) => t.x.len() - 2,
            _ => 0,
        }
    }

    /// Kinks: contact begin and end, table breakpoints, yield and unloading.
    fn roots(&self, x: &[f64], w: f64, r: &mut [f64]) {
        match &self.law {
            Law::Backlash { hg, .. } => {
                r[0] = x[0] - hg;
                r[1] = x[0] + hg;
            }
            Law::Table(t) => {
                for (ri, xi) in r.iter_mut().zip(&t.x[1..t.x.len() - 1]) {
                    *ri = x[0] - xi;
                }
            }
            Law::Plastic(p) => match p.flow {
                Flow::Elastic => {
                    let xi = p.xi(x[0], x[1]);
                    r[0] = xi - p.hi;
                    r[1] = xi - p.lo;
                }
                Flow::Yielding(_) => {
                    r[0] = w;
                    r[1] = 1.0;
                }
            },
            _ => {}
        }
    }

    /// Switch elastic/yielding at an event.
    fn event(&mut self, x: &[f64], w: f64) -> Option<&'static str> {
        let Law::Plastic(p) = &mut self.law else {
            return None;
        };
        let xi = p.xi(x[0], x[1]);
        let before = p.flow;
        p.flow = match p.flow {
            Flow::Elastic if xi >= p.hi && w > 0.0 => Flow::Yielding(1.0),
            Flow::Elastic if xi <= p.lo && w < 0.0 => Flow::Yielding(-1.0),
            Flow::Yielding(s) if s * w > 0.0 => Flow::Yielding(s),
            _ => Flow::Elastic,
        };
        if p.flow == Flow::Elastic {
            // Yield levels for the restart, a rounding margin outside xi: the root functions
            // xi - hi < 0 < xi - lo then start strictly inside, so the next crossing is seen
            // (a root that starts at exactly 0 is not a sign change). The margin is 1e-12 of
            // the torque scale (plus 1e-15 c, for tau_y = 0); xi sits at the level it left
            // when it unloads, so that level is kept rather than reset to tau_y.
            let eps = 1e-12 * (p.tau_y + xi.abs()) + 1e-15 * p.c;
            p.hi = p.tau_y.max(xi) + eps;
            p.lo = (-p.tau_y).min(xi) - eps;
        }
        match (before, p.flow) {
            (Flow::Elastic, Flow::Yielding(s)) if s > 0.0 => Some("elastic -> yielding (+)"),
            (Flow::Elastic, Flow::Yielding(_)) => Some("elastic -> yielding (-)"),
            (Flow::Yielding(_), Flow::Elastic) => Some("yielding -> elastic"),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plastic(c: f64, h: f64, tau_y: f64) -> Compliance {
        Compliance {
            law: Law::Plastic(PlasticLaw {
                c,
                h,
                tau_y,
                d: 0.0,
                flow: Flow::Elastic,
                hi: tau_y,
                lo: -tau_y,
            }),
            p_start: 0.0,
        }
    }

    /// Move the twist by `dx` (quasi-statically, d = 0), exactly: within a mode the set angle
    /// is linear in the twist, and an elastic step is cut where `xi` reaches a yield level.
    /// Returns the dissipated energy.
    fn advance(law: &mut Compliance, x: &mut [f64; 2], mut dx: f64) -> f64 {
        let mut diss = 0.0;
        law.event(x, dx.signum());
        while dx != 0.0 {
            let Law::Plastic(p) = &law.law else {
                unreachable!()
            };
            let mut step = dx;
            if p.flow == Flow::Elastic {
                let xi = p.xi(x[0], x[1]);
                let lim = if dx > 0.0 { p.hi } else { p.lo };
                let to_yield = (lim - xi) / p.c;
                if to_yield.abs() < dx.abs() {
                    // a hair past the level, so that the event sees it reached
                    step = to_yield * (1.0 + 1e-12);
                }
            }
            let mut d = [step, 0.0];
            law.inner_rates(x, step, &mut d[1..]);
            diss += law.dissipated(x, step);
            x[0] += d[0];
            x[1] += d[1];
            dx -= step;
            if dx != 0.0 {
                law.event(x, dx.signum());
            }
        }
        diss
    }

    #[test]
    fn plastic_set_and_loop_area_closed_forms() {
        let (c, h, tau_y) = (1000.0, 250.0, 50.0);
        let mut law = plastic(c, h, tau_y);
        let kt = c * h / (c + h);
        let tau_max = 80.0;
        let x_max = tau_y / c + (tau_max - tau_y) / kt;
        let mut x = [0.0, 0.0];
        let d1 = advance(&mut law, &mut x, x_max);
        let p = (tau_max - tau_y) / h;
        assert!((x[1] - p).abs() < 1e-12, "set {} vs {p}", x[1]);
        // the cut a hair past the yield level leaves xi 5e-11 above tau_y
        assert!(
            (law.tau(&x, 0.0) - tau_max).abs() < 1e-9,
            "{}",
            law.tau(&x, 0.0) - tau_max
        );
        assert!((d1 - tau_y * p).abs() < 1e-10 * d1, "{d1}");
        // unloading to tau = 0 is elastic (tau_max < 2 tau_y): the twist is the set
        let d2 = advance(&mut law, &mut [x[0], x[1]], -tau_max / c);
        assert_eq!(d2, 0.0);
        // a closed cycle +tau_max -> -tau_max -> +tau_max: loop area 4 tau_y (tau_max - tau_y)/h
        let x_lo = -x_max; // by symmetry the state at -tau_max mirrors the one at +tau_max
        let d3 = advance(&mut law, &mut x, x_lo - x_max);
        assert!((x[1] + p).abs() < 1e-12, "{}", x[1]);
        assert!((law.tau(&x, 0.0) + tau_max).abs() < 1e-9);
        let d4 = advance(&mut law, &mut x, x_max - x_lo);
        assert!((x[1] - p).abs() < 1e-12);
        let area = 4.0 * tau_y * (tau_max - tau_y) / h;
        assert!(
            ((d3 + d4) - area).abs() < 1e-9 * area,
            "{} vs {area}",
            d3 + d4
        );
    }

    #[test]
    fn table_energy_is_the_exact_integral() {
        let rows = vec![
            vec![-0.1, -300.0],
            vec![0.0, 0.0],
            vec![0.05, 100.0],
            vec![0.1, 400.0],
        ];
        let t = TableLaw::new(&rows, 0.0).unwrap();
        // at 0.075: T = 250; area 0..0.05 = 2.5, 0.05..0.075 = 0.025 (100+250)/2 = 4.375
        assert!((t.energy(0.075) - (2.5 + 4.375)).abs() < 1e-12);
        // beyond the last row the last segment extrapolates with slope 6000
        let e = 2.5 + 0.05 * 250.0 + 0.05 * (400.0 + 700.0) / 2.0;
        assert!((t.energy(0.15) - e).abs() < 1e-12);
        // negative twists: integral_0^-0.05 T = 0.05 * 150 / 2 (T(-0.05) = -150)
        assert!((t.energy(-0.05) - 3.75).abs() < 1e-12);
        assert!(TableLaw::new(&[vec![0.0, 0.0], vec![1.0, 0.0]], 0.0).is_err());
    }
}
