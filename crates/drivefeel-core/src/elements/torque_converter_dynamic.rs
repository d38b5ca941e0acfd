//! Torque converter, dynamic model after Hrovat and Tobler (1985) (physics.md §1.1;
//! docs/torque-converter.md): impeller `p`, turbine `t`, stator `s` and the torus volume flow
//! `Q` (m^3/s) are velocities of the network.
//!
//! With `v = Q / A` (through-flow speed) and the tangential fluid speed leaving element i,
//! `c_i = R_i w_i + v tan(a_i)` (`R_i`, `a_i` exit radius and blade angle), the angular
//! momentum fluxes per unit mass flow are (the flow runs p -> t -> s -> p)
//!
//! ```text
//! b_p = R_p c_p - R_s c_s,   b_t = R_t c_t - R_p c_p,   b_s = R_s c_s - R_t c_t   (sum 0)
//! ```
//!
//! and the equations are
//!
//! ```text
//! I_i w_i' + rho S_i Q'                  = T_i - rho Q b_i            (i = p, t, s)
//! rho sum S_i w_i' + rho (L_f / A) Q'    = rho sum w_i b_i - P_L
//! ```
//!
//! `T_i` the external torque on element i (engine, minus the load, the one-way clutch). The
//! left sides are `M [w; Q]'` with the symmetric mass matrix of the kinetic energy
//! `1/2 sum I_i w_i^2 + rho Q sum S_i w_i + 1/2 rho (L_f / A) Q^2`, shared with the network
//! (`add_coupled_mass`). `rho sum w_i b_i` is the torus equation's pump head (physics.md's
//! right side, expanded). Power: `sum w_i (-rho Q b_i) + Q (rho sum w_i b_i - P_L) = -Q P_L`,
//! so the loss pressure opposes the flow:
//!
//! ```text
//! P_L = sign(Q) sum_j C_sh,j (rho/2) dv_j^2 + C_f (rho/2) v |v|,      Q P_L >= 0
//! ```
//!
//! with the incidences at the three inlets (the arriving fluid's tangential speed minus the
//! receiving blade's no-incidence speed at that radius, inlet angles `a_in`):
//! `dv_p = c_s - (R_s w_p + v tan a_in,p)`, `dv_t = c_p - (R_p w_t + v tan a_in,t)`,
//! `dv_s = c_t - (R_t w_s + v tan a_in,s)`.
//!
//! The shock loss reverses with the flow, and at `Q = 0` its pressure does not vanish (the
//! blades still meet the fluid at incidence): `sign(Q)` makes it a Coulomb-like force on the
//! torus flow. Near the coupling point with a freewheeling stator the pump head at zero flow
//! lies inside `[-shock_0, shock_0]` and the exact law holds the flow in a sliding mode at
//! `Q = 0`, which an integrator can only chatter through (the stall of issue 21: `Q ~ 1e-17`,
//! a million steps). The reversal is therefore spread linearly over `|Q| < Q_eps`:
//!
//! ```text
//! sign(Q) -> clamp(Q / Q_eps, -1, 1)         (Q_eps default 1e-6 m^3/s)
//! ```
//!
//! Outside the band the law is exact; inside it the loss power `Q P_L` stays `>= 0`, and the
//! sliding mode becomes a fast stable equilibrium `Q* = head Q_eps / shock_0` (time constant
//! `(rho L_f / A) Q_eps / shock_0`, well below a millisecond), whose torque `rho Q* b_i` is
//! what the exact law's stalled flow (no torque) differs by. `Params::steady` keeps the exact
//! law (its flow is 0 where the band's would be `Q*`).
//!
//! Speeds are absolute (the fluid's angular momentum is taken in the ground frame); the housing
//! flange carries no torque in this model: the stator reaction reaches ground through the
//! one-way clutch the model file connects to the `stator` flange. Valid up to about 50 Hz
//! (Hrovat and Tobler).
//!
//! [`Params::steady`] solves the same equations in a steady state (fixed speeds, all derivatives
//! zero; stator held or free) for the calibration (docs/torque-converter.md, "Calibration").

use super::{Ctx, Element, Power};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::spec::{Item, V};

/// Keys of the dynamic model (accepted and ignored by the steady one, so that `model` alone
/// switches).
pub const KEYS: &[&str] = &[
    "R_impeller",
    "R_turbine",
    "R_stator",
    "alpha_impeller",
    "alpha_turbine",
    "alpha_stator",
    "alpha_in_impeller",
    "alpha_in_turbine",
    "alpha_in_stator",
    "S_impeller",
    "S_turbine",
    "S_stator",
    "A_flow",
    "L_flow",
    "C_shock_impeller",
    "C_shock_turbine",
    "C_shock_stator",
    "C_friction",
    "rho",
    "oil",
    "oil_viscosity",
    "oil_density",
    "oil_expansion",
    "temperature",
    "J_stator",
    "Q_start",
    "Q_eps",
    "geometry",
];

/// The key of the initial torus flow (the speed key of the element's initial-speed rows).
const Q_START: &str = "Q_start";

/// Element order in the arrays: impeller, turbine, stator.
const NAMES: [&str; 3] = ["impeller", "turbine", "stator"];

// `Flow` is the torus volume flow Q, `L` the angular momentum of the elements and their fluid.
crate::quantities! {
    pub enum Q {
        WImpeller = "w_impeller" in "rad/s",
        WTurbine = "w_turbine" in "rad/s",
        Sr = "SR" in "1",
        TauImpeller = "tau_impeller" in "N m",
        TauTurbine = "tau_turbine" in "N m",
        Tr = "TR" in "1",
        PLoss = "P_loss" in "W",
        WStator = "w_stator" in "rad/s",
        TauStator = "tau_stator" in "N m",
        Flow = "Q" in "m^3/s",
        L = "L" in "N m s",
        DLDt = "dL_dt" in "N m",
        AImpeller = "a_impeller" in "rad/s^2",
        ATurbine = "a_turbine" in "rad/s^2",
        AStator = "a_stator" in "rad/s^2",
        DFlowDt = "dQ_dt" in "m^3/s^2",
    }
}

#[derive(Clone)]
pub struct DynamicConverter {
    name: String,
    /// impeller, turbine, stator, torus.
    flanges: [FlangeId; 4],
    p: Params,
    rows: [Row; 4],
}

/// The dynamic converter's parameters, parsed and checked as in a model file (shared by the
/// element and the steady-state solver [`Params::steady`]).
#[derive(Clone, Debug)]
pub struct Params {
    /// Exit radii (m), tangents of the exit and inlet blade angles: impeller, turbine, stator.
    r: [f64; 3],
    tan_out: [f64; 3],
    tan_in: [f64; 3],
    /// Shock loss coefficients at the inlets of impeller, turbine, stator.
    c_sh: [f64; 3],
    c_f: f64,
    area: f64,
    /// Mean streamline length (m).
    lf: f64,
    rho: f64,
    /// Coupling terms S_i (m^2) and element inertias I_i (kg m^2).
    s: [f64; 3],
    j: [f64; 3],
    q_start: QStart,
    /// Half-width of the band where the shock loss reverses (m^3/s).
    q_eps: f64,
}

/// Generalized forces of the fluid at one state.
struct Forces {
    /// `-rho Q b_i` on impeller, turbine, stator.
    elem: [f64; 3],
    /// On the torus flow (Pa).
    torus: f64,
    /// Loss pressure `P_L` (Pa).
    p_loss: f64,
}

fn angle(item: &Item, key: &str, default: Option<f64>) -> Result<f64> {
    let deg = match default {
        Some(d) => item.f64_or(key, d)?,
        None => item
            .opt_f64(key)?
            .ok_or_else(|| missing(item, key, "deg"))?,
    };
    if !(deg > -90.0 && deg < 90.0) {
        return Err(item.err(
            Some(key),
            format!("blade angle must be inside (-90, 90) degrees, found {deg}"),
        ));
    }
    Ok(deg.to_radians().tan())
}

fn missing(item: &Item, key: &str, unit: &str) -> crate::error::Error {
    item.missing(
        key,
        &format!("parameter '{key}' ({unit}) of the dynamic converter"),
    )
}

fn positive(item: &Item, key: &str, unit: &str) -> Result<f64> {
    let v = item.opt_f64(key)?.ok_or_else(|| missing(item, key, unit))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(item.err(Some(key), format!("must be > 0, found {v}")));
    }
    Ok(v)
}

/// `Q_eps` (m^3/s): positive, default 1e-6 (2e-5 of a 258 mm converter's stall flow).
fn q_eps(item: &Item) -> Result<f64> {
    let v = item.f64_or("Q_eps", 1e-6)?;
    if !(v.is_finite() && v > 0.0) {
        return Err(item.err(Some("Q_eps"), format!("must be > 0 (m^3/s), found {v}")));
    }
    Ok(v)
}

fn finite_or(item: &Item, key: &str, default: f64) -> Result<f64> {
    let v = item.f64_or(key, default)?;
    if !v.is_finite() {
        return Err(item.err(Some(key), format!("must be a finite number, found {v}")));
    }
    Ok(v)
}

/// The fluid density: `rho` (kg/m^3, default 850), or from the oil model (`oil` or
/// `oil_viscosity`, oil.rs) at `temperature` (degC, a number: the density enters the constant
/// mass matrix, so it cannot follow a signal).
fn density(item: &Item) -> Result<f64> {
    let has_oil = item.has("oil") || item.has("oil_viscosity");
    if has_oil {
        if item.has("rho") {
            return Err(item.err(
                Some("rho"),
                "give either 'rho' or an oil ('oil' / 'oil_viscosity' with 'temperature'), not both",
            ));
        }
        let oil = crate::elements::oil::parse_oil(item)?;
        let t = match item.raw("temperature").map(|(_, _, v)| v.as_f64()) {
            Some(Some(t)) => crate::elements::oil::check_temperature(item, t)?,
            Some(None) => {
                return Err(item.err(
                    Some("temperature"),
                    "must be a number (degC): the converter's fluid density enters its constant mass matrix",
                ))
            }
            None => {
                return Err(item.err(None, "missing 'temperature' (degC) for the oil's density")
                    .with_key("temperature"))
            }
        };
        return Ok(oil.density(t));
    }
    let rho = item.f64_or("rho", 850.0)?;
    if !(rho.is_finite() && rho > 0.0) {
        return Err(item.err(Some("rho"), format!("must be > 0, found {rho}")));
    }
    Ok(rho)
}

/// Checks each of the dynamic model's keys that `item` gives, by the rules [`Params::from_item`]
/// applies, without requiring the rest: the steady model accepts these keys so that `model`
/// alone switches, and a bad value must not wait for that switch to be found. (The inertias
/// `J_*` the steady model reads itself.)
pub fn check_given_keys(item: &Item) -> Result<()> {
    for n in NAMES {
        let given = |k: &str| item.has(k).then_some(k.to_string());
        if let Some(k) = given(&format!("R_{n}")) {
            positive(item, &k, "m")?;
        }
        for k in [format!("alpha_{n}"), format!("alpha_in_{n}")] {
            if item.has(&k) {
                angle(item, &k, Some(0.0))?;
            }
        }
        item.non_negative_or(&format!("C_shock_{n}"), 0.0)?;
        finite_or(item, &format!("S_{n}"), 0.0)?;
    }
    for k in ["A_flow", "L_flow"] {
        if item.has(k) {
            positive(item, k, "m")?;
        }
    }
    item.non_negative_or("C_friction", 0.0)?;
    density(item)?; // rho, or an oil at a temperature (850 kg/m^3 when neither is given)
    q_start(item)?;
    if item.has("Q_eps") {
        q_eps(item)?;
    }
    if let Some(g) = item.sub("geometry")? {
        super::torque_converter_geometry::Torus::from_item(&g)?;
    }
    Ok(())
}

/// The fluid inertias (kg m^2) of impeller, turbine and stator that `geometry` gives (none
/// without it): the steady model adds them to its `J_*` as the dynamic model does, so that
/// `model` alone switches a converter with the same inertias.
pub fn fluid_inertias(item: &Item) -> Result<Option<[f64; 3]>> {
    let Some(g) = item.sub("geometry")? else {
        return Ok(None);
    };
    let torus = super::torque_converter_geometry::Torus::from_item(&g)?;
    Ok(Some(
        torus.derive([0.0; 3], [0.0; 3], density(item)?).j_fluid,
    ))
}

/// The torus flow at the start (`Q_start`).
#[derive(Debug, Clone, Copy)]
pub enum QStart {
    /// Not given: the fluid at rest unless the initial speeds fix it.
    Rest,
    /// A flow, m^3/s.
    Given(f64),
    /// `"steady"`: the steady flow at the start speeds (`Element::start_speed`).
    Steady,
}

fn q_start(item: &Item) -> Result<QStart> {
    let Some((_, _, v)) = item.raw(Q_START) else {
        return Ok(QStart::Rest);
    };
    match (&v.v, v.as_f64()) {
        (V::Str(s), _) if s == "steady" => Ok(QStart::Steady),
        (_, Some(q)) if q.is_finite() => Ok(QStart::Given(q)),
        _ => Err(item.err(
            Some(Q_START),
            "expected a flow in m^3/s or \"steady\" (the steady flow at the start speeds)",
        )),
    }
}

/// Exit radii, coupling terms, flow area and streamline length given as keys.
fn flow_terms(item: &Item) -> Result<([f64; 3], [f64; 3], f64, f64)> {
    let mut r = [0.0; 3];
    let mut s = [0.0; 3];
    for (k, n) in NAMES.iter().enumerate() {
        r[k] = positive(item, &format!("R_{n}"), "m")?;
        s[k] = finite_or(item, &format!("S_{n}"), 0.0)?;
    }
    let area = positive(item, "A_flow", "m^2")?;
    let lf = positive(item, "L_flow", "m")?;
    Ok((r, s, area, lf))
}

/// The same terms from `geometry = { ... }` (torque_converter_geometry.rs); the keys it
/// replaces must not be given beside it.
fn from_geometry(
    item: &Item,
    g: &Item,
    (tan_in, tan_out): ([f64; 3], [f64; 3]),
    rho: f64,
) -> Result<super::torque_converter_geometry::Derived> {
    let replaced = NAMES
        .iter()
        .flat_map(|n| [format!("R_{n}"), format!("S_{n}")])
        .chain(["A_flow".to_string(), "L_flow".to_string()]);
    for k in replaced {
        if item.has(&k) {
            return Err(item.err(
                Some(&k),
                format!("'{k}' follows from 'geometry' here: give one or the other"),
            ));
        }
    }
    let torus = super::torque_converter_geometry::Torus::from_item(g)?;
    Ok(torus.derive(tan_in.map(f64::atan), tan_out.map(f64::atan), rho))
}

impl Params {
    /// Reads and checks the parameters of `item` (does not reject unknown keys: the caller's
    /// [`Item::finish`] does, knowing which other keys it accepts).
    pub fn from_item(item: &Item) -> Result<Params> {
        // the flow terms first when given as keys: a converter switched to `dynamic` is first
        // told what it lacks most (its radii)
        let geometry = item.sub("geometry")?;
        let keyed = match geometry {
            None => flow_terms(item)?,
            Some(_) => Default::default(),
        };
        let mut tan_out = [0.0; 3];
        let mut tan_in = [0.0; 3];
        let mut c_sh = [0.0; 3];
        let mut j = [0.0; 3];
        for (k, n) in NAMES.iter().enumerate() {
            tan_out[k] = angle(item, &format!("alpha_{n}"), None)?;
            tan_in[k] = angle(item, &format!("alpha_in_{n}"), Some(0.0))?;
            c_sh[k] = item.non_negative_or(&format!("C_shock_{n}"), 1.0)?;
            j[k] = positive(item, &format!("J_{n}"), "kg m^2")?;
        }
        let rho = density(item)?;
        let (r, s, area, lf) = match geometry {
            None => keyed,
            Some(g) => {
                let d = from_geometry(item, &g, (tan_in, tan_out), rho)?;
                for (jk, fluid) in j.iter_mut().zip(d.j_fluid) {
                    *jk += fluid; // the metal part plus the fluid it holds
                }
                (d.r, d.s, d.area, d.lf)
            }
        };
        let c_f = item.non_negative_or("C_friction", 0.0)?;
        let q_start = q_start(item)?;
        let q_eps = q_eps(item)?;
        let p = Params {
            r,
            tan_out,
            tan_in,
            c_sh,
            c_f,
            area,
            lf,
            rho,
            s,
            j,
            q_start,
            q_eps,
        };
        // The element's own mass block [diag(I); rho S; rho S'; rho L/A] must be positive
        // definite: its Schur complement on Q is rho L/A - sum (rho S_i)^2 / I_i.
        let m_q = p.inertance();
        let schur = m_q - (0..3).map(|k| (rho * s[k]).powi(2) / j[k]).sum::<f64>();
        if schur <= 1e-9 * m_q {
            return Err(item.err(
                Some("L_flow"),
                format!(
                    "the fluid inertance rho L_flow / A_flow = {m_q:.6} kg/m^4 must exceed sum (rho S_i)^2 / J_i = {:.6}: \
                     otherwise the mass matrix is not positive definite (lengthen L_flow or reduce the S_i)",
                    m_q - schur
                ),
            ));
        }
        Ok(p)
    }

    /// The parameters from TOML text: the converter's keys at the top level, or one
    /// `[[element]]` table holding them (`type`, `name` and `model = "dynamic"` allowed; the
    /// steady model's keys accepted and ignored, as in a model file). Errors name `file`, the
    /// line and the key.
    pub fn from_toml(text: &str, file: &str) -> Result<Params> {
        let doc = crate::spec::parse_document(text, file)?;
        let (line, entries): (usize, &crate::spec::Entries) =
            match doc.iter().find(|(k, _, _)| k == "element") {
                Some((_, _, v)) => match &v.v {
                    V::Arr(a) if a.len() == 1 => match &a[0].v {
                        V::Table(t) => (a[0].line, t),
                        _ => return Err(one_element(file)),
                    },
                    _ => return Err(one_element(file)),
                },
                None => (1, &doc),
            };
        let mut item = Item::new(file, "element", line, entries);
        item.name = item.opt_str("name")?.unwrap_or_else(|| "converter".into());
        match item.opt_str("model")?.as_deref() {
            None | Some("dynamic") => {}
            Some(m) => {
                return Err(item.err(
                    Some("model"),
                    format!("the steady-state solver needs model = \"dynamic\", found '{m}'"),
                ))
            }
        }
        let p = Params::from_item(&item)?;
        let mut allowed = vec!["type", "J_impeller", "J_turbine"];
        allowed.extend_from_slice(KEYS);
        allowed.extend_from_slice(STEADY_SIDE_KEYS);
        item.finish(&allowed)?;
        Ok(p)
    }

    /// Fluid inertance `rho L_f / A` (kg/m^4).
    fn inertance(&self) -> f64 {
        self.rho * self.lf / self.area
    }

    /// Angular momentum fluxes per unit mass flow `b_i` (out minus in; the flow runs
    /// s -> p -> t -> s) and the exit tangential speeds `c_i`, at `x = [w_p, w_t, w_s, Q]`.
    fn fluxes(&self, x: [f64; 4]) -> ([f64; 3], [f64; 3]) {
        let [rp, rt, rs] = self.r;
        let v = x[3] / self.area;
        // tangential speed of the fluid leaving each element
        let c: [f64; 3] = std::array::from_fn(|k| self.r[k] * x[k] + v * self.tan_out[k]);
        let b = [
            rp * c[0] - rs * c[2],
            rt * c[1] - rp * c[0],
            rs * c[2] - rt * c[1],
        ];
        (b, c)
    }

    /// The forces with the regularised reversal of the element (`Q_eps`).
    fn forces(&self, x: [f64; 4]) -> Forces {
        self.forces_with(x, self.q_eps)
    }

    /// The forces with the shock loss's `sign(Q)` spread over `|Q| < eps` (`eps = 0`: exact).
    fn forces_with(&self, x: [f64; 4], eps: f64) -> Forces {
        let [wp, wt, ws, q] = x;
        let [rp, rt, rs] = self.r;
        let v = q / self.area;
        let (b, c) = self.fluxes(x);
        // incidence at each inlet: arriving tangential speed minus the blade's no-incidence one
        let dv = [
            c[2] - (rs * wp + v * self.tan_in[0]),
            c[0] - (rp * wt + v * self.tan_in[1]),
            c[1] - (rt * ws + v * self.tan_in[2]),
        ];
        let half = 0.5 * self.rho;
        let shock: f64 = (0..3).map(|k| self.c_sh[k] * half * dv[k] * dv[k]).sum();
        let sign = if eps > 0.0 {
            (q / eps).clamp(-1.0, 1.0)
        } else if q > 0.0 {
            1.0
        } else if q < 0.0 {
            -1.0
        } else {
            0.0
        };
        let p_loss = sign * shock + self.c_f * half * v * v.abs();
        let head = self.rho * (wp * b[0] + wt * b[1] + ws * b[2]);
        let rq = self.rho * q;
        Forces {
            elem: [-rq * b[0], -rq * b[1], -rq * b[2]],
            torus: head - p_loss,
            p_loss,
        }
    }
}

/// Stator condition for [`Params::steady`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stator {
    /// Held by its one-way clutch: `w_s = 0`.
    Held,
    /// Freewheeling: no stator torque, `w_s` solved.
    Free,
    /// The one-way clutch's choice: held when the held stator's torque has the locking sign
    /// (`tau_stator >= 0`, the fluid pushes the stator backward), else freewheeling.
    Auto,
}

/// A steady state of the dynamic model at fixed impeller and turbine speeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyState {
    /// Torus flow (m^3/s) and stator speed (rad/s).
    pub q: f64,
    pub w_stator: f64,
    /// Hydrodynamic torques `rho Q b_i` (N m): absorbed by the impeller, taken from the
    /// turbine (minus the torque delivered to the load), taken by the stator from its support.
    /// Their sum is 0 (angular momentum, steady state).
    pub tau: [f64; 3],
    /// Whether the stator freewheels in this solution.
    pub stator_free: bool,
    /// Whether the solution satisfies the one-way clutch: held with `tau_stator >= 0`, or free
    /// with `w_s >= 0`.
    pub consistent: bool,
    /// The torus equation's residual `rho sum w_i b_i - P_L` at the solution (Pa).
    pub residual: f64,
    /// Dissipated power `Q P_L` (W).
    pub p_loss: f64,
}

impl Params {
    /// The steady state at fixed impeller and turbine speeds `wp`, `wt` (rad/s): the torus flow
    /// `Q` solving the torus equation with all derivatives zero,
    /// `rho sum w_i b_i(Q) - P_L(Q) = 0`, with the stator held (`w_s = 0`) or free (stator
    /// torque `rho Q b_s = 0`, i.e. `b_s = 0`, which is affine in `w_s`).
    ///
    /// The residual `f(Q)` is a quadratic on each side of `Q = 0` and jumps down by twice the
    /// shock loss at `Q = 0` (the loss reverses with the flow), so it is not monotone in general
    /// and may have two roots on one side. The solver returns a *stable* equilibrium of the
    /// torus flow `M_q Q' = f(Q)` (`f' < 0` there): on each side there is at most one, the root
    /// farthest from 0 (the lower root of a pair is unstable). It looks first on the side the
    /// pump head at zero flow drives the flow to, then on the other; if neither has one and the
    /// shock loss at zero flow exceeds the head both ways, `Q = 0` (flow stalled). The root is
    /// estimated from three samples of the quadratic and refined on the residual itself by a
    /// bracketed Illinois iteration, to the last bit. Errors (no panic) when there is no root.
    pub fn steady(&self, wp: f64, wt: f64, stator: Stator) -> Result<SteadyState> {
        if !(wp.is_finite() && wt.is_finite()) {
            return Err(crate::error::Error::model(format!(
                "steady state: the speeds must be finite, found w_p = {wp}, w_t = {wt}"
            )));
        }
        match stator {
            Stator::Held => self.steady_with(wp, wt, false),
            Stator::Free => self.steady_with(wp, wt, true),
            Stator::Auto => {
                let held = self.steady_with(wp, wt, false)?;
                if held.consistent {
                    Ok(held)
                } else {
                    self.steady_with(wp, wt, true)
                }
            }
        }
    }

    /// Stator speed at which the stator torque vanishes (`b_s = 0`), at `wp`, `wt`, `q`.
    fn free_stator_speed(&self, wp: f64, wt: f64, q: f64) -> f64 {
        // b_s is affine in w_s (slope R_s^2 > 0)
        let b0 = self.fluxes([wp, wt, 0.0, q]).0[2];
        let b1 = self.fluxes([wp, wt, 1.0, q]).0[2];
        -b0 / (b1 - b0)
    }

    fn steady_with(&self, wp: f64, wt: f64, free: bool) -> Result<SteadyState> {
        let state = |q: f64| {
            let ws = if free {
                self.free_stator_speed(wp, wt, q)
            } else {
                0.0
            };
            [wp, wt, ws, q]
        };
        let f = |q: f64| self.forces_with(state(q), 0.0).torus;
        let rmax = self.r.iter().fold(0.0_f64, |a, b| a.max(*b));
        let scale = self.area * rmax * wp.abs().max(wt.abs());
        let q = if scale == 0.0 {
            0.0
        } else {
            // the side the pump head at zero flow drives the flow to, first
            let first = if f(0.0) >= 0.0 { 1.0 } else { -1.0 };
            let tiny = f64::MIN_POSITIVE;
            match stable_root(&f, first, scale).or_else(|| stable_root(&f, -first, scale)) {
                Some(q) => q,
                // no stable flow either way, the shock loss at zero flow exceeds the head
                None if f(tiny) <= 0.0 && f(-tiny) >= 0.0 => 0.0,
                None => {
                    return Err(crate::error::Error::model(format!(
                        "steady state: no torus flow balances the pump head at w_p = {wp}, \
                         w_t = {wt} rad/s with the stator {} (check the loss coefficients \
                         and blade angles)",
                        if free { "free" } else { "held" }
                    )))
                }
            }
        };
        let x = state(q);
        let fs = self.forces_with(x, 0.0);
        let tau = [-fs.elem[0], -fs.elem[1], -fs.elem[2]];
        let consistent = if free { x[2] >= 0.0 } else { tau[2] >= 0.0 };
        Ok(SteadyState {
            q,
            w_stator: x[2],
            tau,
            stator_free: free,
            consistent,
            residual: fs.torus,
            p_loss: q * fs.p_loss,
        })
    }
}

/// The stable root of the torus residual `f` on the side `dir` (+1: Q > 0, -1: Q < 0), where
/// the flow equation `M_q Q' = f(Q)` returns to it (`f' < 0`), or None. On each side f is a
/// quadratic in Q (the speeds fixed; a free stator's speed is affine in Q), so three samples
/// give it; each side has at most one stable root, the root farthest from 0 (f falls to -inf for
/// Q -> +inf and rises to +inf for Q -> -inf, as the losses grow with v^2). The estimate is then
/// bracketed and refined on `f` itself by Illinois steps with bisection as a fallback, to the
/// last bit.
fn stable_root(f: &impl Fn(f64) -> f64, dir: f64, scale: f64) -> Option<f64> {
    // g(x) = f(dir x) = a x^2 + b x + c for x > 0
    let g = |x: f64| f(dir * x);
    let c = g(f64::MIN_POSITIVE);
    let (g1, g2) = (g(scale), g(2.0 * scale));
    let a = (g2 - 2.0 * g1 + c) / (2.0 * scale * scale);
    let b = (4.0 * g1 - g2 - 3.0 * c) / (2.0 * scale);
    // stable: f' < 0, i.e. g' < 0 for dir > 0 and g' > 0 for dir < 0
    let stable = |x: f64| dir * (2.0 * a * x + b) < 0.0;
    let disc = b * b - 4.0 * a * c;
    let est = if a.abs() <= 1e-12 * (b.abs() / scale + c.abs() / (scale * scale)) {
        Some(-c / b)
    } else if disc >= 0.0 {
        // the larger root of g (numerically stable form)
        let t = -0.5 * (b + b.signum() * disc.sqrt());
        let (r1, r2) = (t / a, if t != 0.0 { c / t } else { 0.0 });
        Some(r1.max(r2))
    } else {
        None
    }
    .filter(|x| x.is_finite() && *x > 0.0 && stable(*x))?;
    // bracket around the estimate: g has the sign of dir below the stable root, the other above
    let mut d = 1e-9;
    let (mut lo, mut hi) = loop {
        let (lo, hi) = (est * (1.0 - d), est * (1.0 + d));
        if g(lo) * dir >= 0.0 && g(hi) * dir <= 0.0 {
            break (lo.max(f64::MIN_POSITIVE), hi);
        }
        d *= 10.0;
        if d > 0.5 {
            return None;
        }
    };
    let (mut glo, mut ghi) = (g(lo), g(hi));
    let mut side = 0;
    for it in 0..200 {
        if glo == 0.0 {
            return Some(dir * lo);
        }
        if ghi == 0.0 || hi - lo <= 2.0 * f64::EPSILON * hi {
            break;
        }
        // Illinois: secant on the bracket, halving the weight of an end kept twice
        let mut m = (lo * ghi - hi * glo) / (ghi - glo);
        if it >= 60 || !(m > lo && m < hi) {
            m = 0.5 * (lo + hi);
        }
        let gm = g(m);
        if gm * dir > 0.0 {
            lo = m;
            glo = gm;
            if side == -1 {
                ghi *= 0.5;
            }
            side = -1;
        } else {
            hi = m;
            ghi = gm;
            if side == 1 {
                glo *= 0.5;
            }
            side = 1;
        }
    }
    // the end with the smaller residual
    Some(dir * if g(lo).abs() < g(hi).abs() { lo } else { hi })
}

fn one_element(file: &str) -> crate::error::Error {
    crate::error::Error::model(
        "the converter parameters must be top-level keys or a single [[element]] table",
    )
    .with_file(file)
}

/// The steady model's keys, accepted and ignored by [`Params::from_toml`] (as the dynamic
/// element accepts them).
const STEADY_SIDE_KEYS: &[&str] = &["model", "SR", "TR", "K", "K_unit", "capacity", "MP2000"];

pub fn parse(item: &Item, net: &mut NetBuilder, also: &[&str]) -> Result<Box<dyn Element>> {
    let p = Params::from_item(item)?;
    let mut allowed = vec!["type", "name", "J_impeller", "J_turbine"];
    allowed.extend_from_slice(also);
    item.finish(&allowed)?;
    let d = Domain::Rotational;
    let pf = net.flange(&item.name, "impeller", d, FlangeKind::Normal);
    let t = net.flange(&item.name, "turbine", d, FlangeKind::Normal);
    // kept so that a model switches with one key; the dynamic model puts no torque on it
    let _h = net.flange(&item.name, "housing", d, FlangeKind::Support);
    let st = net.flange(&item.name, "stator", d, FlangeKind::Normal);
    net.require_connection(
        st,
        "the dynamic converter's stator must be connected, normally to a OneWayClutch whose \
         other flange is fixed (flange_a on the case, flange_b on the stator)",
    );
    let q = net.internal_flange(&item.name, "torus");
    let fl = [pf, t, st];
    for (k, &f) in fl.iter().enumerate() {
        net.add_mass(f, p.j[k], &item.name);
        if p.s[k] != 0.0 {
            net.add_coupled_mass(f, q, p.rho * p.s[k]);
        }
    }
    net.add_mass(q, p.inertance(), &item.name);
    Ok(Box::new(DynamicConverter {
        name: item.name.clone(),
        flanges: [pf, t, st, q],
        p,
        rows: Default::default(),
    }))
}

impl DynamicConverter {
    fn state(&self, u: &[f64]) -> [f64; 4] {
        [
            self.rows[0].dot(u),
            self.rows[1].dot(u),
            self.rows[2].dot(u),
            self.rows[3].dot(u),
        ]
    }

    fn forces(&self, x: [f64; 4]) -> Forces {
        self.p.forces(x)
    }

    /// Hydrodynamic torque on element k: the shaft torque beyond `I_k w_k'`, i.e.
    /// `rho Q b_k + rho S_k Q'` (absorbed from the shaft when positive).
    fn hydro(&self, k: usize, f: &Forces, qd: f64) -> f64 {
        -f.elem[k] + self.p.rho * self.p.s[k] * qd
    }
}

impl Element for DynamicConverter {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        self.rows = std::array::from_fn(|k| net.row(self.flanges[k]));
    }
    fn eval(&self, c: &Ctx, _x: &[f64], _dx: &mut [f64], f: &mut [f64]) {
        let fs = self.forces(self.state(c.u));
        for k in 0..3 {
            self.rows[k].add_force(fs.elem[k], f);
        }
        self.rows[3].add_force(fs.torus, f);
    }
    fn power(&self, c: &Ctx, _x: &[f64]) -> Power {
        let x = self.state(c.u);
        Power {
            dissipated: x[3] * self.forces(x).p_loss,
            source: 0.0,
        }
    }
    fn quantities(&self) -> &'static [&'static str] {
        Q::NAMES
    }
    fn units(&self) -> &'static [&'static str] {
        Q::UNITS
    }
    fn output(&self, q: usize, c: &Ctx, _x: &[f64]) -> f64 {
        let x = self.state(c.u);
        let xd = self.state(c.ud);
        let f = self.forces(x);
        let tau_p = self.hydro(0, &f, xd[3]);
        let tau_t = -self.hydro(1, &f, xd[3]);
        let ratio = |a: f64, b: f64| if b == 0.0 { f64::NAN } else { a / b };
        let sum_s: f64 = self.p.s.iter().sum();
        match Q::ALL[q] {
            Q::WImpeller => x[0],
            Q::WTurbine => x[1],
            Q::Sr => ratio(x[1], x[0]),
            // absorbed by the impeller, delivered to the turbine, taken by the stator
            Q::TauImpeller => tau_p,
            Q::TauTurbine => tau_t,
            Q::Tr => ratio(tau_t, tau_p),
            Q::PLoss => x[3] * f.p_loss,
            Q::WStator => x[2],
            Q::TauStator => self.hydro(2, &f, xd[3]),
            Q::Flow => x[3],
            // angular momentum of the elements and their fluid, and its rate
            Q::L => (0..3).map(|k| self.p.j[k] * x[k]).sum::<f64>() + self.p.rho * x[3] * sum_s,
            Q::DLDt => {
                (0..3).map(|k| self.p.j[k] * xd[k]).sum::<f64>() + self.p.rho * xd[3] * sum_s
            }
            Q::AImpeller => xd[0],
            Q::ATurbine => xd[1],
            Q::AStator => xd[2],
            Q::DFlowDt => xd[3],
        }
    }
    fn initial_speeds(&self) -> Vec<(Row, f64, bool)> {
        let mut v: Vec<(Row, f64, bool)> =
            (0..3).map(|k| (self.rows[k].clone(), 0.0, false)).collect();
        let (q, given) = match self.p.q_start {
            QStart::Given(q) => (q, true),
            _ => (0.0, false),
        };
        v.push((self.rows[3].clone(), q, given));
        v
    }
    /// `Q_start = "steady"`: the torus flow of the stable steady state at the start speeds of
    /// impeller and turbine (the stator on its one-way clutch), as if the converter had run
    /// there for long; none when no steady flow exists there.
    fn start_speed(&self, u0: &[f64]) -> Option<(Row, f64)> {
        if !matches!(self.p.q_start, QStart::Steady) {
            return None;
        }
        let (wp, wt) = (self.rows[0].dot(u0), self.rows[1].dot(u0));
        let s = self.p.steady(wp, wt, Stator::Auto).ok()?;
        Some((self.rows[3].clone(), s.q))
    }
    fn speed_key(&self) -> &'static str {
        Q_START
    }
}
