//! Linear compliances between two flanges (MSL `Spring`, `Damper`, `SpringDamper`).
//!
//! With `phi_rel = phi_b - phi_a` (a state of the element, `d phi_rel/dt = w_rel`) and
//! `w_rel = w_b - w_a`: `tau = c (phi_rel - phi_rel0) + d w_rel`, acting `+tau` on flange_a and
//! `-tau` on flange_b. Stored energy `c (phi_rel - phi_rel0)^2 / 2`, dissipated power
//! `d w_rel^2`. Translational variants use `s_rel`, `v_rel`, `f` with the same equations.

use super::{two_flanges, Ctx, Element, Power};
use crate::error::Result;
use crate::network::{Domain, FlangeId, NetBuilder, Network, Row};
use crate::spec::Item;

/// The linear spring-damper law on one relative coordinate `x` (twist or stretch) with rate
/// `w`: `tau = c (x - x0) + d w`, stored energy `c (x - x0)^2 / 2`, dissipated power `d w^2`.
/// The one place of this law: SpringDamper, the lock-up clutch's torsional damper and the
/// powertrain mounts use it.
#[derive(Clone, Copy, Debug)]
pub struct LinearLaw {
    pub c: f64,
    pub d: f64,
    pub x0: f64,
}

impl LinearLaw {
    #[inline]
    pub fn tau(&self, x: f64, w: f64) -> f64 {
        self.c * (x - self.x0) + self.d * w
    }
    #[inline]
    pub fn stored(&self, x: f64) -> f64 {
        0.5 * self.c * (x - self.x0).powi(2)
    }
    #[inline]
    pub fn dissipated(&self, w: f64) -> f64 {
        self.d * w * w
    }
}

#[derive(Clone)]
pub struct SpringDamper {
    name: String,
    domain: Domain,
    flanges: [FlangeId; 2],
    rel: Row,
    /// A pure damper has c = 0 and reads no state.
    law: LinearLaw,
    x_start: f64,
    /// A pure damper owns no twist state.
    has_spring: bool,
}

pub fn parse(
    dom: Option<Domain>,
    base: &str,
    item: &Item,
    net: &mut NetBuilder,
) -> Result<Option<Box<dyn Element>>> {
    let domain = dom.unwrap_or(Domain::Rotational);
    let (xk, x0k) = match domain {
        Domain::Rotational => ("phi_rel_start", "phi_rel0"),
        Domain::Translational => ("s_rel_start", "s_rel0"),
    };
    let (c, d, has_spring) = match base {
        "Spring" => (item.req_f64("c")?, 0.0, true),
        "Damper" => (0.0, item.non_negative_or("d", f64::NAN)?, false),
        "SpringDamper" => (
            item.req_f64("c")?,
            item.non_negative_or("d", f64::NAN)?,
            true,
        ),
        _ => return Ok(None),
    };
    if d.is_nan() {
        return Err(item.missing("d", "parameter 'd' (a number)"));
    }
    if has_spring && c < 0.0 {
        return Err(item.err(Some("c"), format!("must be >= 0, found {c}")));
    }
    let x0 = if has_spring {
        item.f64_or(x0k, 0.0)?
    } else {
        0.0
    };
    let x_start = item.f64_or(xk, 0.0)?;
    item.finish(&["type", "name"])?;
    let flanges = two_flanges(net, &item.name, domain);
    Ok(Some(Box::new(SpringDamper {
        name: item.name.clone(),
        domain,
        flanges,
        rel: Row::default(),
        law: LinearLaw { c, d, x0 },
        x_start,
        has_spring,
    })))
}

impl SpringDamper {
    fn tau(&self, x: &[f64], w: f64) -> f64 {
        let twist = if self.has_spring { x[0] } else { self.law.x0 };
        self.law.tau(twist, w)
    }
}

impl Element for SpringDamper {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        self.rel = net.relative_row(self.flanges[0], self.flanges[1]);
    }
    fn n_states(&self) -> usize {
        usize::from(self.has_spring)
    }
    fn init_states(&self, x: &mut [f64]) {
        if self.has_spring {
            x[0] = self.x_start;
        }
    }
    fn eval(&self, c: &Ctx, x: &[f64], dx: &mut [f64], f: &mut [f64]) {
        let w = self.rel.dot(c.u);
        if self.has_spring {
            dx[0] = w;
        }
        self.rel.add_force(-self.tau(x, w), f);
    }
    fn stored_energy(&self, x: &[f64]) -> f64 {
        if self.has_spring {
            self.law.stored(x[0])
        } else {
            0.0
        }
    }
    fn power(&self, c: &Ctx, _x: &[f64]) -> Power {
        let w = self.rel.dot(c.u);
        Power {
            dissipated: self.law.dissipated(w),
            source: 0.0,
        }
    }
    fn quantities(&self) -> &'static [&'static str] {
        match (self.domain, self.has_spring) {
            (Domain::Rotational, true) => &["phi_rel", "w_rel", "tau"],
            (Domain::Rotational, false) => &["w_rel", "tau"],
            (Domain::Translational, true) => &["s_rel", "v_rel", "f"],
            (Domain::Translational, false) => &["v_rel", "f"],
        }
    }
    fn output_needs_rhs(&self, _q: usize) -> bool {
        false // twist, relative speed and torque are functions of the state
    }
    fn output(&self, q: usize, c: &Ctx, x: &[f64]) -> f64 {
        let w = self.rel.dot(c.u);
        let q = if self.has_spring { q } else { q + 1 };
        match q {
            0 => x[0],
            1 => w,
            _ => self.tau(x, w),
        }
    }
    fn integrated(&self, q: &str) -> Option<(Row, f64)> {
        let want = match self.domain {
            Domain::Rotational => "phi_rel",
            Domain::Translational => "s_rel",
        };
        (!self.has_spring && q == want).then(|| (self.rel.clone(), self.x_start))
    }
}
