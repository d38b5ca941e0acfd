//! The dynamic converter's inertial and flow terms from a stated torus geometry
//! (`geometry = { ... }` of a `TorqueConverter` with `model = "dynamic"`;
//! docs/torque-converter.md, "Parameters from geometry").
//!
//! Idealisation (this project's, stated): the torus's meridional section is a circle of radius
//! `a = (D - d) / 4` about the radius `r_c = (D + d) / 4` (`D` its outer, `d` its inner
//! diameter), the core a concentric circle of radius `k a` (`core = k`), the passage the ring
//! between them, of width `b = a - k a`, and the mean streamline the circle of radius
//! `a_m = (a + k a) / 2` through its middle. With `theta` the angle along the streamline from
//! the impeller exit (the outermost point), `r(theta) = r_c + a_m cos(theta)`, the arc element
//! `ds = a_m dtheta` and the flow area normal to it `A(theta) = beta 2 pi r b` (`beta`:
//! `blockage`, the share the blades leave open):
//!
//! ```text
//! turbine   theta in [0, pi - g]        exit radius R_t = r_c - a_m cos(g)
//! stator    theta in [pi - g, pi + g]   exit radius R_s = r_c - a_m cos(g)
//! impeller  theta in [pi + g, 2 pi]     exit radius R_p = r_c + a_m
//! g = pi stator_arc / 2                 (stator_arc: the stator's share of the half loop)
//! A_flow = beta 2 pi r_c b              (the loop mean of A)
//! L_flow = 2 pi a_m
//! S_i    = int_i r tan(alpha(theta)) a_m dtheta       (Hrovat and Tobler's coupling term)
//! J_f,i  = rho int_i r^2 A(theta) a_m dtheta          (the fluid the element holds)
//! ```
//!
//! The blade angle runs linearly in `theta` from the element's inlet angle (`alpha_in_*`) to
//! its exit angle (`alpha_*`). `J_impeller`, `J_turbine`, `J_stator` are then the metal parts;
//! each element's fluid inertia is added to them. The loop's fluid inertia has the closed form
//! `rho beta (2 pi)^2 b a_m (r_c^3 + 3 r_c a_m^2 / 2)` (tests/torque_converter_dynamic.rs).

use crate::error::Result;
use crate::spec::Item;

/// The keys of the `geometry` table.
pub const KEYS: &[&str] = &["D", "d", "core", "blockage", "stator_arc"];

/// Gauss-Legendre nodes and weights on [-1, 1] (8 points: exact for polynomials of degree 15;
/// the integrands are smooth on each arc).
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

/// Panels per arc for the composite rule.
const PANELS: usize = 16;

/// The torus as the idealisation above describes it (SI).
#[derive(Clone, Copy, Debug)]
pub struct Torus {
    pub r_c: f64,
    pub a_m: f64,
    pub b: f64,
    pub blockage: f64,
    /// Half-angle `g` of the stator's arc about the innermost point (rad).
    pub g: f64,
}

/// What the geometry gives the dynamic model: exit radii, area, length, coupling terms and
/// the fluid inertias (impeller, turbine, stator).
#[derive(Clone, Copy, Debug)]
pub struct Derived {
    pub r: [f64; 3],
    pub area: f64,
    pub lf: f64,
    pub s: [f64; 3],
    pub j_fluid: [f64; 3],
}

impl Torus {
    /// Reads and checks `geometry = { D, d, core, blockage, stator_arc }`.
    pub fn from_item(g: &Item) -> Result<Torus> {
        let outer = g.positive("D")?;
        let inner = g.req_f64("d")?;
        if !(inner.is_finite() && inner >= 0.0 && inner < outer) {
            return Err(g.err(
                Some("d"),
                format!("the torus's inner diameter must lie in [0, D = {outer}) m, found {inner}: the flow area would not be positive"),
            ));
        }
        let core = g.f64_or("core", 0.5)?;
        if !(0.0..1.0).contains(&core) {
            return Err(g.err(
                Some("core"),
                format!("the core's share of the torus section must lie in [0, 1), found {core}: the flow area would not be positive"),
            ));
        }
        let blockage = g.f64_or("blockage", 0.9)?;
        if !(blockage > 0.0 && blockage <= 1.0) {
            return Err(g.err(
                Some("blockage"),
                format!(
                    "the share of the passage open to flow must lie in (0, 1], found {blockage}"
                ),
            ));
        }
        let arc = g.f64_or("stator_arc", 0.3)?;
        if !(arc > 0.0 && arc < 1.0) {
            return Err(g.err(
                Some("stator_arc"),
                format!("the stator's share of the half loop must lie in (0, 1), found {arc}"),
            ));
        }
        g.finish(&[])?;
        let a = (outer - inner) / 4.0;
        Ok(Torus {
            r_c: (outer + inner) / 4.0,
            a_m: a * (1.0 + core) / 2.0,
            b: a * (1.0 - core),
            blockage,
            g: std::f64::consts::PI * arc / 2.0,
        })
    }

    fn radius(&self, theta: f64) -> f64 {
        self.r_c + self.a_m * theta.cos()
    }

    /// The arcs `[start, end]` of impeller, turbine and stator (rad, along the flow).
    fn arcs(&self) -> [(f64, f64); 3] {
        let pi = std::f64::consts::PI;
        [
            (pi + self.g, 2.0 * pi),
            (0.0, pi - self.g),
            (pi - self.g, pi + self.g),
        ]
    }

    /// `int f(theta, x) a_m dtheta` over an arc, `x` in [0, 1] the position along it.
    fn along(&self, (t0, t1): (f64, f64), f: impl Fn(f64, f64) -> f64) -> f64 {
        let h = (t1 - t0) / PANELS as f64;
        let mut sum = 0.0;
        for k in 0..PANELS {
            let mid = t0 + (k as f64 + 0.5) * h;
            for (x, w) in GL8 {
                let theta = mid + 0.5 * h * x;
                sum += w * 0.5 * h * f(theta, (theta - t0) / (t1 - t0));
            }
        }
        sum * self.a_m
    }

    /// The derived terms with blade angles `alpha_in[i] -> alpha_out[i]` (rad) and density `rho`.
    pub fn derive(&self, alpha_in: [f64; 3], alpha_out: [f64; 3], rho: f64) -> Derived {
        let arcs = self.arcs();
        let two_pi = 2.0 * std::f64::consts::PI;
        let s = std::array::from_fn(|i| {
            let (a0, a1) = (alpha_in[i], alpha_out[i]);
            self.along(arcs[i], |th, x| {
                self.radius(th) * (a0 + (a1 - a0) * x).tan()
            })
        });
        let j_fluid = std::array::from_fn(|i| {
            let area = |th: f64| self.blockage * two_pi * self.radius(th) * self.b;
            rho * self.along(arcs[i], |th, _| self.radius(th).powi(2) * area(th))
        });
        Derived {
            r: [
                self.radius(0.0),
                self.radius(arcs[1].1),
                self.radius(arcs[2].1),
            ],
            area: self.blockage * two_pi * self.r_c * self.b,
            lf: two_pi * self.a_m,
            s,
            j_fluid,
        }
    }
}
