//! `IdealRollingWheel` (MSL `Rotational.Components.IdealRollingWheel`): a wheel of radius `r`
//! that rolls without slip, coupling a rotational flange to a translational one,
//!
//! ```text
//! v_T = r (w_R - w_support)        (m/s; r in m, w in rad/s)
//! ```
//!
//! eliminated at build time like `IdealGear` (network.rs). The constraint is ideal: the
//! force on flangeT and the torque on flangeR are its multiplier times `-1` and `r`, so
//! `f_T v_T + tau_R (w_R - w_s) = 0` (no power is lost).

use super::constraints::Passive;
use super::Element;
use crate::error::Result;
use crate::network::{Domain, FlangeKind, NetBuilder};
use crate::spec::Item;

/// `radius` (m, > 0); flanges `flangeR` (rotational), `flangeT` (translational), `support`.
pub fn parse(item: &Item, net: &mut NetBuilder) -> Result<Box<dyn Element>> {
    let r = item.positive("radius")?;
    item.finish(&["type", "name"])?;
    let n = &item.name;
    let wheel = net.flange(n, "flangeR", Domain::Rotational, FlangeKind::Normal);
    let road = net.flange(n, "flangeT", Domain::Translational, FlangeKind::Normal);
    let s = net.flange(n, "support", Domain::Rotational, FlangeKind::Support);
    // r (w_R - w_s) - v_T = 0
    net.constrain(vec![(wheel, r), (s, -r), (road, -1.0)]);
    Ok(Passive::named(n))
}
