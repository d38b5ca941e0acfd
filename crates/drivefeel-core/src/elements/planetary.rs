//! Epicyclic gear sets from tooth counts: the simple `Planetary` (sun, carrier, ring) and the
//! `Ravigneaux` set (small sun 1 on short pinions, large sun 2 on long pinions, one ring, one
//! carrier). Ideal (lossless, massless) permanent constraints, eliminated at build time like
//! `IdealGear` (`network.rs`). Equations and derivation: `docs/gearsets.md`.
//!
//! Willis relations (speeds in rad/s, `z` tooth counts):
//!
//! ```text
//! Planetary:   z_s (w_s - w_c) + z_r (w_r - w_c) = 0
//! Ravigneaux:  z_s2 (w_s2 - w_c) + z_r (w_r - w_c) = 0     (S2 - long pinion - R)
//!              z_s1 (w_s1 - w_c) - z_r (w_r - w_c) = 0     (S1 - short - long pinion - R)
//! ```
//!
//! Each relation is a velocity row whose coefficients sum to zero, so it is unchanged when every
//! member speed is taken relative to the housing (`support`): a free gear set puts no torque on
//! its housing. Reaction torque reaches a mount only through a member that is held by (connected
//! to) the housing, and then the elimination delivers it: the constraint torques are
//! `mu c_k` on member `k` (`c` the row), they do no work (`sum c_k w_k = 0`) and sum to zero.
//! The support is the reference of the speed outputs (`w_sun = w_s - w_support`, ...), ground
//! when unconnected (MSL `useSupport = false`).
//!
//! Checked at load: tooth counts are whole numbers >= 1; the ring has more teeth than every sun;
//! with `n_planets` given, equally spaced planets can be assembled: `(z_s + z_r) / n` whole for
//! the simple set, `(z_s2 + z_r) / n` and `(z_r - z_s1) / n` whole for the Ravigneaux set.

use super::{Ctx, Element};
use crate::error::Result;
use crate::network::{Domain, FlangeId, FlangeKind, NetBuilder, Network, Row};
use crate::spec::Item;

// The speed `w_<member>` of each gear-set member (flange `<member>`) relative to the support.
crate::quantities! {
    pub enum Member {
        Sun = "w_sun" in "rad/s",
        Carrier = "w_carrier" in "rad/s",
        Ring = "w_ring" in "rad/s",
        Sun1 = "w_sun1" in "rad/s",
        Sun2 = "w_sun2" in "rad/s",
        SideA = "w_side_a" in "rad/s",
        SideB = "w_side_b" in "rad/s",
        Front = "w_front" in "rad/s",
        Rear = "w_rear" in "rad/s",
    }
}

impl Member {
    /// The member's flange: its speed's name without `w_`.
    fn flange(self) -> &'static str {
        let name = self.name();
        name.strip_prefix("w_").unwrap_or(name)
    }
}

/// The members of a kind of gear set, in order, and their outputs' names and units.
pub struct Members {
    pub list: &'static [Member],
    pub names: &'static [&'static str],
    pub units: &'static [&'static str],
}

const SIMPLE: [Member; 3] = [Member::Sun, Member::Carrier, Member::Ring];
const RAVIGNEAUX: [Member; 4] = [Member::Sun1, Member::Sun2, Member::Carrier, Member::Ring];
static SIMPLE_MEMBERS: Members = Members {
    list: &SIMPLE,
    names: &Member::names(SIMPLE),
    units: &Member::units(SIMPLE),
};
static RAVIGNEAUX_MEMBERS: Members = Members {
    list: &RAVIGNEAUX,
    names: &Member::names(RAVIGNEAUX),
    units: &Member::units(RAVIGNEAUX),
};

/// Members of a coaxial gear set and its support; output `q` is the speed of member
/// `members.list[q]` relative to the support. Shared with the differentials.
#[derive(Clone)]
pub struct GearSet {
    name: String,
    /// Member flanges, then the support as the last entry.
    flanges: Vec<FlangeId>,
    /// Speeds of the members relative to the support, in the members' order.
    rows: Vec<Row>,
    members: &'static Members,
}

impl GearSet {
    /// Declare the `members` and a `support` flange on `net`.
    pub fn declare(item: &Item, net: &mut NetBuilder, members: &'static Members) -> GearSet {
        let d = Domain::Rotational;
        let mut flanges: Vec<FlangeId> = members
            .list
            .iter()
            .map(|m| net.flange(&item.name, m.flange(), d, FlangeKind::Normal))
            .collect();
        flanges.push(net.flange(&item.name, "support", d, FlangeKind::Support));
        GearSet {
            name: item.name.clone(),
            flanges,
            rows: vec![],
            members,
        }
    }

    /// Flange of member `k` (in the order given to [`GearSet::declare`]).
    pub fn member(&self, k: usize) -> FlangeId {
        self.flanges[k]
    }
}

impl Element for GearSet {
    fn clone_box(&self) -> Box<dyn Element> {
        Box::new(self.clone())
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn bind(&mut self, net: &Network) {
        let (members, support) = self.flanges.split_at(self.flanges.len() - 1);
        self.rows = members
            .iter()
            .map(|m| net.relative_row(support[0], *m))
            .collect();
    }
    fn eval(&self, _c: &Ctx, _x: &[f64], _dx: &mut [f64], _f: &mut [f64]) {}
    fn quantities(&self) -> &'static [&'static str] {
        self.members.names
    }
    fn units(&self) -> &'static [&'static str] {
        self.members.units
    }
    fn output(&self, q: usize, c: &Ctx, _x: &[f64]) -> f64 {
        // every output is a member's speed: rows follow `members.list`
        self.rows[q].dot(c.u)
    }
}

/// A count (`what`: "teeth", "planets"): a whole number >= 1, given as an integer or a whole
/// float.
fn count(item: &Item, key: &str, what: &str) -> Result<Option<f64>> {
    let Some(z) = item.opt_f64(key)? else {
        return Ok(None);
    };
    if z < 1.0 || z.fract() != 0.0 || z > 1e6 {
        return Err(item.err(
            Some(key),
            format!("must be a whole number of {what} >= 1, found {z}"),
        ));
    }
    Ok(Some(z))
}

fn teeth(item: &Item, key: &str) -> Result<Option<f64>> {
    count(item, key, "teeth")
}

fn req_teeth(item: &Item, key: &str) -> Result<f64> {
    teeth(item, key)?
        .ok_or_else(|| item.missing(key, &format!("parameter '{key}' (a tooth count)")))
}

/// The ring must be larger than a sun it surrounds.
fn ring_larger(item: &Item, z_r: f64, z_s: f64, sun: &str) -> Result<()> {
    if z_r <= z_s {
        return Err(item.err(
            Some("z_ring"),
            format!(
                "the ring must have more teeth than the sun it surrounds ({sun} = {z_s}), found {z_r}"
            ),
        ));
    }
    Ok(())
}

/// Equally spaced planets fit only if each of `sums` (a sun-ring tooth sum or difference, with
/// its description) is divisible by the planet count.
fn assembly(item: &Item, sums: &[(f64, &str)]) -> Result<()> {
    let Some(n) = count(item, "n_planets", "planets")? else {
        return Ok(());
    };
    for (s, what) in sums {
        if s % n != 0.0 {
            return Err(item.err(
                Some("n_planets"),
                format!(
                    "{n} equally spaced planets cannot be assembled: {what} = {s} is not divisible by {n}"
                ),
            ));
        }
    }
    Ok(())
}

pub fn parse(
    dom: Option<Domain>,
    base: &str,
    item: &Item,
    net: &mut NetBuilder,
) -> Result<Option<Box<dyn Element>>> {
    if dom == Some(Domain::Translational) {
        return Ok(None);
    }
    let set = match base {
        "Planetary" => planetary(item, net)?,
        "Ravigneaux" => ravigneaux(item, net)?,
        _ => return Ok(None),
    };
    Ok(Some(Box::new(set)))
}

/// A tooth count `key` of `item`, or `default` when absent (required when `default` is None).
fn teeth_or(item: &Item, key: &str, default: Option<f64>) -> Result<f64> {
    match (teeth(item, key)?, default) {
        (Some(z), _) => Ok(z),
        (None, Some(d)) => Ok(d),
        (None, None) => req_teeth(item, key),
    }
}

/// The checked tooth counts `(z_sun, z_ring)` of a simple set from `item` (each from
/// `defaults` when absent; required without them), with the checks of docs/gearsets.md: whole
/// numbers >= 1, the ring larger than the sun, the assembly condition when `n_planets` is
/// given. Errors name `item`'s element and key (a vehicle slot's sub-table reads them too).
pub fn simple_teeth(item: &Item, defaults: Option<[f64; 2]>) -> Result<[f64; 2]> {
    let z_s = teeth_or(item, "z_sun", defaults.map(|d| d[0]))?;
    let z_r = teeth_or(item, "z_ring", defaults.map(|d| d[1]))?;
    ring_larger(item, z_r, z_s, "z_sun")?;
    assembly(item, &[(z_s + z_r, "z_sun + z_ring")])?;
    Ok([z_s, z_r])
}

/// The checked tooth counts `(z_sun1, z_sun2, z_ring)` of a Ravigneaux set, as
/// [`simple_teeth`]; the pinion counts are checked as tooth counts only.
pub fn ravigneaux_teeth(item: &Item, defaults: Option<[f64; 3]>) -> Result<[f64; 3]> {
    let z_s1 = teeth_or(item, "z_sun1", defaults.map(|d| d[0]))?;
    let z_s2 = teeth_or(item, "z_sun2", defaults.map(|d| d[1]))?;
    let z_r = teeth_or(item, "z_ring", defaults.map(|d| d[2]))?;
    // Pinion counts do not enter the kinematics; they are validated as tooth counts only
    // (exact coaxiality depends on profile shifts the model does not know).
    teeth(item, "z_pinion_short")?;
    teeth(item, "z_pinion_long")?;
    ring_larger(item, z_r, z_s1, "z_sun1")?;
    ring_larger(item, z_r, z_s2, "z_sun2")?;
    assembly(
        item,
        &[
            (z_s2 + z_r, "z_sun2 + z_ring"),
            (z_r - z_s1, "z_ring - z_sun1"),
        ],
    )?;
    Ok([z_s1, z_s2, z_r])
}

fn planetary(item: &Item, net: &mut NetBuilder) -> Result<GearSet> {
    let [z_s, z_r] = simple_teeth(item, None)?;
    item.finish(&["type", "name"])?;
    let set = GearSet::declare(item, net, &SIMPLE_MEMBERS);
    let (s, c, r) = (set.member(0), set.member(1), set.member(2));
    // z_s (w_s - w_c) + z_r (w_r - w_c) = 0
    net.constrain(vec![(s, z_s), (r, z_r), (c, -(z_s + z_r))]);
    Ok(set)
}

fn ravigneaux(item: &Item, net: &mut NetBuilder) -> Result<GearSet> {
    let [z_s1, z_s2, z_r] = ravigneaux_teeth(item, None)?;
    item.finish(&["type", "name"])?;
    let set = GearSet::declare(item, net, &RAVIGNEAUX_MEMBERS);
    let (s1, s2, c, r) = (set.member(0), set.member(1), set.member(2), set.member(3));
    // z_s2 (w_s2 - w_c) + z_r (w_r - w_c) = 0: one external and one internal mesh
    net.constrain(vec![(s2, z_s2), (r, z_r), (c, -(z_s2 + z_r))]);
    // z_s1 (w_s1 - w_c) - z_r (w_r - w_c) = 0: two external meshes and one internal
    net.constrain(vec![(s1, z_s1), (r, -z_r), (c, z_r - z_s1)]);
    Ok(set)
}
