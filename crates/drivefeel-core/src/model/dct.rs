//! The dual-clutch transmission of the vehicle templates (docs/vehicle-templates.md): the
//! `DualClutch` engagement, the `DualClutchGearset` (a three-shaft gearset: two concentric
//! input shafts, two output shafts, a common final-drive input; source paper section 3.1 and
//! Figure 7) and its `Fixed` gear selection. vehicle.rs dispatches here when a vehicle file's
//! `[gearset]` is a `DualClutchGearset`.
//!
//! ```text
//!            engagement_K1 (WetClutch, tcu_p_K1)
//! engine ---+----------------- gearset_in1 (inner shaft) --- drive gears 1 3 5 7 R
//!           +-- engagement_K2 (WetClutch, tcu_p_K2)               |     (mesh, -i_g)
//!                              gearset_in2 (outer shaft) --- drive gears 2 4 6
//!                                                                 |     (R: via gearset_idler_R)
//!             idlers gearset_gear_<g>, each on its output shaft through gearset_sync_<g>
//!                                                                 |     (sleeve force tcu_F_<g>)
//!               gearset_out1 --- pinion (-p_1) ---+
//!               gearset_out2 --- pinion (-p_2) ---+--- gearset_out --- driveline final drive
//! ```
//!
//! Speeds are physical, about one axis direction shared by the parallel shafts: an external
//! mesh reverses, so `w_in = -i_g w_idler` (an `IdealGear` of ratio `-i_g`, support on the gear
//! case `mounts.block`), and the output pinion `w_out_j = -p_j w_final`: forward gears turn the
//! output shafts backwards and the final-drive input forwards; the reverse idler adds a third
//! mesh, so in R the final-drive input turns backwards. The rigid path in gear `g` is
//! `w_engine / w_carrier = (+-) i_g p_j i_fd` (+ forward, - reverse).
//!
//! Inertias (SI) from geometry unless given: a steel gear as a full disc of its pitch radius,
//! `J = rho pi b r^4 / 2`, with the pitch radii of a pair on centre distance `a`
//! `r_drive = a / (1 + i)`, `r_idler = a i / (1 + i)` (`r_drive + r_idler = a`,
//! `r_idler / r_drive = i`). The drive gears are part of their input shaft's body.

use super::vehicle::{line_of, num, text, Builder, Slot};
use crate::error::Result;
use crate::spec::{Item, SVal, V};
use std::f64::consts::PI;

/// A gear of the gearset: forward 1..=7 or reverse.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Gear {
    Fwd(u8),
    Rev,
}

const GEARS: [Gear; 8] = [
    Gear::Fwd(1),
    Gear::Fwd(2),
    Gear::Fwd(3),
    Gear::Fwd(4),
    Gear::Fwd(5),
    Gear::Fwd(6),
    Gear::Fwd(7),
    Gear::Rev,
];

impl Gear {
    fn label(self) -> String {
        match self {
            Gear::Fwd(n) => n.to_string(),
            Gear::Rev => "R".into(),
        }
    }

    /// A gear written in the file: an integer 1..=7 or "R".
    fn from_value(v: &SVal) -> Option<Gear> {
        let n = match &v.v {
            V::Str(s) if s == "R" => return Some(Gear::Rev),
            V::Int(n) => *n as f64,
            V::Num(x) => *x,
            _ => return None,
        };
        (n.fract() == 0.0 && (1.0..=7.0).contains(&n)).then_some(Gear::Fwd(n as u8))
    }

    /// Default input shaft: odd gears and R on K1 and the inner shaft, even gears on K2 and
    /// the outer shaft (Porsche 997 PDK, physics.md 5.2 [S]).
    fn default_input(self) -> i64 {
        match self {
            Gear::Fwd(n) if n % 2 == 0 => 2,
            _ => 1,
        }
    }

    /// Default output shaft: 1-4 on the first, 5-7 and R on the second (assumption).
    fn default_output(self) -> i64 {
        match self {
            Gear::Fwd(n) if n <= 4 => 1,
            _ => 2,
        }
    }
}

/// Synchroniser keys (`synchro = {...}`, per gear overrides), the `Synchronizer` element's
/// (docs/friction.md) with its defaults (None: required): mean cone radius (m), cone half
/// angle (degrees), number of cones, cone friction coefficient, actuator lag (s), the dog
/// teeth's holding torque (N m).
const SYNCHRO_KEYS: [(&str, Option<f64>); 6] = [
    ("r_cone", None),
    ("cone_angle_deg", None),
    ("n_cones", Some(1.0)),
    ("mu", Some(0.1)),
    ("T_actuator", Some(0.02)),
    ("T_dog", None),
];

/// One synchroniser's keys as the file gave them (common ones, then the gear's overrides),
/// checked here so that an error names the gearset's key; passed on to the element.
#[derive(Clone)]
struct Synchro {
    entries: Vec<(String, usize, SVal)>,
}

/// One gear pair with its idler and synchroniser.
struct GearData {
    gear: Gear,
    /// The line of the gear's table.
    line: usize,
    /// `|w_in / w_idler|` (> 0).
    ratio: f64,
    input: usize,
    output: usize,
    j_drive: f64,
    j_idler: f64,
    /// The reverse idler: its inertia and `r_reverse_idler / r_drive`.
    reverse: Option<(f64, f64)>,
    synchro: Synchro,
}

impl GearData {
    /// `w_in / w_idler` with its sign: -i for an external pair, +i through the reverse idler.
    fn mesh(&self) -> f64 {
        match self.gear {
            Gear::Rev => self.ratio,
            Gear::Fwd(_) => -self.ratio,
        }
    }
}

/// The parsed gearset.
struct Layout {
    gears: Vec<GearData>,
    /// Bare input shafts (with the clutches' driven sides), output shafts (with pinions, hubs
    /// and sleeves), the final-drive input: (J, line).
    j_in: [(f64, usize); 2],
    j_out: [(f64, usize); 2],
    j_final: (f64, usize),
    /// Output pinion ratios `|w_out_j / w_final|` and path efficiencies, with their lines.
    pinion: [(f64, usize); 2],
    eta: [(f64, usize); 2],
}

impl Layout {
    fn find(&self, g: Gear) -> Option<&GearData> {
        self.gears.iter().find(|x| x.gear == g)
    }
}

/// The `[engagement]` and `[gearset]` slots must both be dual-clutch or both not.
pub(super) fn check_pairing(eng: &Slot, gs: &Slot) -> Result<()> {
    let dual = eng.kind == "DualClutch";
    let dct = gs.kind == "DualClutchGearset";
    if dual && !dct {
        return Err(eng.item.err(
            Some("type"),
            format!(
                "a DualClutch drives the two input shafts of a DualClutchGearset, but [gearset] is a '{}'",
                gs.kind
            ),
        ));
    }
    if dct && !dual {
        return Err(gs.item.err(
            Some("type"),
            format!(
                "a DualClutchGearset is driven by [engagement] type = \"DualClutch\" (K1 and K2), not by a '{}'",
                eng.kind
            ),
        ));
    }
    Ok(())
}

/// Expand the DualClutch engagement, the DualClutchGearset and the gear selection (Fixed or
/// the DCTController). `f_final`: the final-drive input's speed per unit wheel speed;
/// `r_wheel` (m). Returns the engine's speed per unit wheel speed (none in neutral).
pub(super) fn expand(
    (eng, gs, sel): (&Slot, &Slot, Option<&Slot>),
    b: &mut Builder,
    (f_final, r_wheel): (f64, f64),
) -> Result<Option<f64>> {
    let lay = parse_gearset(&gs.item)?;
    let sel = sel.ok_or_else(|| {
        gs.item.err(
            Some("type"),
            "a DualClutchGearset needs a [gear_selection] table: type = \"Fixed\", gear = 1..7 | \"R\" | 0 (neutral), or type = \"DCTController\"",
        )
    })?;
    let p_max = dual_clutch(eng, b)?;
    let (engaged, pre) = match sel.kind.as_str() {
        "DCTController" => {
            let maps = [clutch_map(eng, "K1")?, clutch_map(eng, "K2")?];
            controller_selection(sel, &lay, maps, b, (f_final, r_wheel))?
        }
        _ => (fixed_selection(sel, &lay, p_max, b)?, None),
    };
    build_gearset(&lay, b, gs.line);
    Ok(start_speeds(&lay, (engaged, pre), b, f_final))
}

/// The controller's torque map of clutch `key` (`K1` or `K2`): `[p_kiss, g, p_max]` with
/// `g = mu(0) n R_m A_p` and `p_kiss` the pressure that balances the return spring at the
/// kiss point (`F_0 + k n (h_clear - 3 sigma)`, the film at three roughnesses where the
/// asperities start to carry; `F_0` without the fill).
fn clutch_map(eng: &Slot, key: &str) -> Result<[f64; 3]> {
    let k = eng.item.sub(key)?.expect("dual_clutch checked it");
    let n = k.positive("n_surfaces")?;
    let (a, r) = (k.positive("r_inner")?, k.positive("r_outer")?);
    let r_m = crate::elements::friction::annulus_mean_radius(a, r);
    let area = k.positive("piston_area")?;
    // mu(0) as the clutch reads it (its default and interpolation)
    let mu0 = crate::spec::speed_table(&k, "mu_pos", "friction coefficients", 0.12)?
        .eval(0.0)
        .max(0.0);
    let f0 = k.non_negative_or("spring_preload", 0.0)?;
    let travel = match k.opt_f64("clearance")? {
        Some(h) => n * (h - 3.0 * k.positive_or("roughness", 8.41e-6)?).max(0.0),
        None => 0.0,
    };
    let f_kiss = f0 + k.non_negative_or("spring_rate", 0.0)? * travel;
    Ok([f_kiss / area, mu0 * n * r_m * area, k.positive("p_max")?])
}

/// `[gear_selection] type = "DCTController"` (docs/dct.md): the driven signals `tcu_p_K1`,
/// `tcu_p_K2`, `tcu_F_<g>` and `tcu_torque_factor` (the engine's `torque_factor`), and the
/// controller element `gear_selection` with the slot's calibration keys plus what the layout
/// gives (gears, ratios to the final-drive input with the pinions, shafts, the clutch maps, the
/// wheel radius and final drive), its sensors on the crank, the input shafts and the
/// final-drive input. Returns the start gear's and the pre-selected gear's indices.
fn controller_selection(
    sel: &Slot,
    lay: &Layout,
    maps: [[f64; 3]; 2],
    b: &mut Builder,
    (f_final, r_wheel): (f64, f64),
) -> Result<(Option<usize>, Option<usize>)> {
    let l = sel.line;
    let mut order: Vec<usize> = (0..lay.gears.len()).collect();
    order.sort_by_key(|&k| match lay.gears[k].gear {
        Gear::Fwd(n) => n as usize,
        Gear::Rev => 99,
    });
    let labels: Vec<String> = order.iter().map(|&k| lay.gears[k].gear.label()).collect();
    let mut driven: Vec<String> = vec![
        "tcu_p_K1".into(),
        "tcu_p_K2".into(),
        "tcu_torque_factor".into(),
    ];
    driven.extend(labels.iter().map(|g| format!("tcu_F_{g}")));
    for name in &driven {
        b.driven(name, l);
    }
    // input shaft speed over final-drive input speed: mesh x (-pinion), signed
    let ratio = |g: &GearData| g.mesh() * -lay.pinion[g.output - 1].0;
    let arr = |v: Vec<SVal>| SVal {
        line: l,
        v: V::Arr(v),
    };
    let pair = |i: usize| arr(vec![num(l, maps[0][i]), num(l, maps[1][i])]);
    let extra = [
        ("gears", arr(labels.iter().map(|g| text(l, g)).collect())),
        (
            "ratios",
            arr(order
                .iter()
                .map(|&k| num(l, ratio(&lay.gears[k])))
                .collect()),
        ),
        (
            "shafts",
            arr(order
                .iter()
                .map(|&k| num(l, lay.gears[k].input as f64))
                .collect()),
        ),
        ("r_wheel", num(l, r_wheel)),
        ("final_drive", num(l, f_final)),
        ("clutch_kiss_pressure", pair(0)),
        ("clutch_torque_gain", pair(1)),
        ("clutch_max_pressure", pair(2)),
    ];
    let mut extra: Vec<(&str, SVal)> = extra.into_iter().collect();
    if let Some((_, tl, tv)) = oil_temperature(b) {
        extra.push(("temperature", SVal { line: tl, v: tv }));
    }
    // the driver's gear demand (manual mode): its first gear is the start gear
    let demand = driver_gear_start(b);
    if let Some(g) = demand {
        extra.push(("gear_demand", text(l, "gear")));
        extra.push(("start_gear", num(l, g)));
    }
    b.element(
        "gear_selection",
        "DCTController",
        l,
        sel.item.entries(),
        &[],
        &extra,
    );
    b.engine_key("torque_factor", text(l, "tcu_torque_factor"));
    for (f, to) in [
        ("engine", "engine.flange"),
        ("shaft_1", "gearset_in1.flange_a"),
        ("shaft_2", "gearset_in2.flange_a"),
        ("output", "gearset_out.flange_a"),
        ("housing", "mounts.block"),
    ] {
        b.connect(l, &[&format!("gear_selection.{f}"), to]);
    }
    start_gears(sel, lay, &order, demand)
}

/// The first gear of the driver's gear demand (`[driver] gear`), if there is one.
pub(super) fn driver_gear_start(b: &Builder) -> Option<f64> {
    let g = b
        .signals
        .iter()
        .find(|g| matches!(&g.entries[0].2.v, V::Str(n) if n == "gear"))?;
    let (_, _, table) = g.entries.iter().find(|(k, _, _)| k == "table")?;
    let V::Arr(rows) = &table.v else { return None };
    let V::Arr(first) = &rows.first()?.v else {
        return None;
    };
    first.get(1)?.as_f64()
}

/// The start gear (`start_gear`, default 1, or the driver's first gear demand) and the gear
/// the controller pre-selects with it (the next one, on the other shaft), as layout indices.
fn start_gears(
    sel: &Slot,
    lay: &Layout,
    order: &[usize],
    demand: Option<f64>,
) -> Result<(Option<usize>, Option<usize>)> {
    let label = match (demand, sel.item.raw("start_gear")) {
        (Some(g), _) => format!("{g}"),
        (None, None) => "1".to_string(),
        (None, Some((_, _, v))) => v.shown().trim_matches('"').to_string(),
    };
    let Some(pos) = order
        .iter()
        .position(|&k| lay.gears[k].gear.label() == label)
    else {
        return Ok((None, None)); // the controller's own parse names the bad key
    };
    let g = order[pos];
    let pre = order
        .get(pos + 1)
        .copied()
        .filter(|&k| lay.gears[k].gear != Gear::Rev && lay.gears[k].input != lay.gears[g].input);
    Ok((Some(g), pre))
}

/// The `temperature` of the first clutch (the oil's), for the controller's onset tables.
fn oil_temperature(b: &Builder) -> Option<(String, usize, V)> {
    b.elements
        .iter()
        .find(|g| matches!(&g.entries[0].2.v, V::Str(n) if n == "engagement_K1"))
        .and_then(|g| g.entries.iter().find(|(k, _, _)| k == "temperature"))
        .map(|(k, l, v)| (k.clone(), *l, v.v.clone()))
}

/// `DualClutch`: `K1 = { <WetClutch keys>, p_max }` and `K2 = {...}`, two concentric wet
/// clutches from the crank to the inner (`gearset_in1`) and the outer (`gearset_in2`) input
/// shaft, pressures from the signals `tcu_p_K1`, `tcu_p_K2` (Pa). Like the single wet clutch
/// it acts between two rotating members: no reaction on the gear case. Returns each clutch's
/// `p_max` (Pa).
fn dual_clutch(eng: &Slot, b: &mut Builder) -> Result<[f64; 2]> {
    let it = &eng.item;
    let mut p_max = [0.0; 2];
    for (k, key) in ["K1", "K2"].into_iter().enumerate() {
        let sub = it.sub(key)?.ok_or_else(|| {
            it.err(
                None,
                format!("missing the clutch {key}: {key} = {{ p_max = ..., <WetClutch keys> }}"),
            )
            .with_key(key)
        })?;
        p_max[k] = sub.positive("p_max")?;
        if sub.has("pressure") {
            return Err(sub.err(
                Some("pressure"),
                format!("the pressure of {key} is the signal 'tcu_p_{key}' of the gear selection: give p_max instead"),
            ));
        }
        let name = format!("engagement_{key}");
        let signal = format!("tcu_p_{key}");
        let l = sub.line;
        b.element(
            &name,
            "WetClutch",
            l,
            sub.entries(),
            &["p_max"],
            &[("pressure", text(l, &signal))],
        );
        b.connect(l, &["engine.flange", &format!("{name}.flange_a")]);
        b.connect(
            l,
            &[
                &format!("{name}.flange_b"),
                &format!("gearset_in{}.flange_a", k + 1),
            ],
        );
    }
    it.finish(&["type"])?;
    Ok(p_max)
}

/// `[gear_selection] type = "Fixed"` for the DCT: `gear` = 1..7, "R" or 0 (neutral);
/// `sleeve_force` (N, default 1000). The one place that makes the transmission controller's
/// signals (the contract a shifting controller replaces by driven signals of the same names):
/// `tcu_p_K1`, `tcu_p_K2` (Pa): the engaged gear's clutch `p_max` x the driver's clutch
/// demand, the other 0; `tcu_F_<g>` (N) for every gear: the engaged gear's synchroniser the
/// sleeve force, the others 0. Returns the engaged gear's index in the layout.
fn fixed_selection(
    sel: &Slot,
    lay: &Layout,
    p_max: [f64; 2],
    b: &mut Builder,
) -> Result<Option<usize>> {
    let it = &sel.item;
    let (_, gl, gv) = it
        .raw("gear")
        .ok_or_else(|| it.missing("gear", "key 'gear' (1..7, \"R\" or 0 for neutral)"))?;
    let neutral = matches!(gv.v, V::Int(0)) || matches!(gv.v, V::Num(x) if x == 0.0);
    let engaged = match Gear::from_value(gv) {
        _ if neutral => None,
        Some(g) if lay.find(g).is_some() => lay.gears.iter().position(|x| x.gear == g),
        _ => {
            let have: Vec<String> = lay.gears.iter().map(|g| g.gear.label()).collect();
            return Err(it.err(
                Some("gear"),
                format!(
                    "unknown gear {}: this gearset has gears {} (0 = neutral)",
                    gv.shown(),
                    have.join(", ")
                ),
            ));
        }
    };
    let force = it.positive_or("sleeve_force", 1000.0)?;
    it.finish(&["type"])?;
    let l = *gl;
    let input = engaged.map(|k| lay.gears[k].input);
    for (k, p) in p_max.into_iter().enumerate() {
        let name = format!("tcu_p_K{}", k + 1);
        if input == Some(k + 1) {
            b.demand_pressure(&name, p, l);
        } else {
            b.constant(&name, 0.0, l);
        }
    }
    for (k, g) in lay.gears.iter().enumerate() {
        let f = if engaged == Some(k) { force } else { 0.0 };
        b.constant(&format!("tcu_F_{}", g.gear.label()), f, l);
    }
    Ok(engaged)
}

/// `DualClutchGearset`: the gears, shafts and sleeves of the slot.
fn parse_gearset(it: &Item) -> Result<Layout> {
    let synchro = it.sub("synchro")?.ok_or_else(|| {
        it.err(None, "missing the synchronisers: synchro = { r_cone = ..., cone_angle_deg = ..., T_dog = ..., n_cones = 1, mu = 0.1, T_actuator = 0.02 }")
            .with_key("synchro")
    })?;
    let common = synchro_params(&synchro, None)?;
    synchro.finish(&[])?;
    let rho = it.positive_or("density", 7850.0)?;
    let width = it.opt_f64("face_width")?;
    let mut gears = Vec::new();
    for g in GEARS {
        let key = format!("gear_{}", g.label());
        let Some((k, _, _)) = it.entries().iter().find(|(k, _, _)| *k == key) else {
            it.raw(&key); // asked: a misspelt gear key is matched against it
            continue;
        };
        let sub = it.sub(k.as_str())?.expect("present");
        gears.push(parse_gear(it, &sub, g, (rho, width), &common)?);
    }
    if gears.is_empty() {
        return Err(it.missing(
            "gear_1",
            "gear table 'gear_1' (and gear_2 ... gear_7, gear_R)",
        ));
    }
    let pair = |k: &str, dflt: Option<f64>| -> Result<(f64, usize)> {
        let x = match dflt {
            Some(d) => it.positive_or(k, d)?,
            None => it.positive(k)?,
        };
        Ok((x, line_of(it, k)))
    };
    let eta = |k: &str| -> Result<(f64, usize)> {
        let x = it.f64_or(k, 1.0)?;
        if !(x > 0.0 && x <= 1.0) {
            return Err(it.err(
                Some(k),
                format!("a path efficiency must lie in (0, 1], found {x}"),
            ));
        }
        Ok((x, line_of(it, k)))
    };
    let lay = Layout {
        j_in: [pair("J_in1", None)?, pair("J_in2", None)?],
        j_out: [pair("J_out1", None)?, pair("J_out2", None)?],
        j_final: pair("J_out", None)?,
        pinion: [
            pair("pinion_ratio_1", Some(1.0))?,
            pair("pinion_ratio_2", Some(1.0))?,
        ],
        eta: [eta("eta_1")?, eta("eta_2")?],
        gears,
    };
    parse_sleeves(it, &lay)?;
    it.finish(&["type", "centre_distance_1", "centre_distance_2"])?;
    Ok(lay)
}

/// An integer key in `allowed`, or `default`.
fn int_key(it: &Item, key: &str, allowed: &[i64], default: i64) -> Result<i64> {
    let Some((_, _, v)) = it.raw(key) else {
        return Ok(default);
    };
    match v.v {
        V::Int(n) if allowed.contains(&n) => Ok(n),
        _ => Err(it.err(
            Some(key),
            format!("expected 1 or 2 (the shaft), found {}", v.shown()),
        )),
    }
}

/// One gear's table: `ratio` (> 0, the magnitude `|w_in / w_idler|`), `input`, `output`,
/// `face_width`, `J_drive`, `J_idler`, for R `reverse_idler_ratio`, `J_reverse_idler`, and
/// `synchro = {...}` overrides. `gs` is the gearset (centre distances).
fn parse_gear(
    gs: &Item,
    it: &Item,
    gear: Gear,
    (rho, width): (f64, Option<f64>),
    common: &Synchro,
) -> Result<GearData> {
    let ratio = it.req_f64("ratio")?;
    if ratio <= 0.0 {
        return Err(it.err(
            Some("ratio"),
            format!(
                "a gear ratio must be > 0 (the magnitude |w_in / w_idler|; the meshes and the reverse idler give the signs), found {ratio}"
            ),
        ));
    }
    let input = int_key(it, "input", &[1, 2], gear.default_input())? as usize;
    let output = int_key(it, "output", &[1, 2], gear.default_output())? as usize;
    let b = match it.opt_f64("face_width")?.or(width) {
        Some(w) if w > 0.0 => Some(w),
        Some(w) => return Err(it.err(Some("face_width"), format!("must be > 0, found {w}"))),
        None => None,
    };
    // pitch radii on the output shaft's centre distance, computed only when an inertia needs them
    let radii = || -> Result<(f64, f64, f64)> {
        let ck = format!("centre_distance_{output}");
        let a = gs.positive(&ck)?;
        let b = b.ok_or_else(|| {
            it.missing(
                "face_width",
                "parameter 'face_width' (m; or J_drive and J_idler), here or in the gearset",
            )
        })?;
        Ok((a / (1.0 + ratio), a * ratio / (1.0 + ratio), b))
    };
    let given = |k: &str| -> Result<Option<f64>> {
        match it.opt_f64(k)? {
            Some(x) if x <= 0.0 => Err(it.err(Some(k), format!("must be > 0, found {x}"))),
            x => Ok(x),
        }
    };
    let j_drive = match given("J_drive")? {
        Some(j) => j,
        None => {
            let (r, _, b) = radii()?;
            disc(rho, b, r)
        }
    };
    let j_idler = match given("J_idler")? {
        Some(j) => j,
        None => {
            let (_, r, b) = radii()?;
            disc(rho, b, r)
        }
    };
    let reverse = match gear {
        Gear::Rev => {
            // the reverse idler: pitch radius k r_drive (default k = 1), a disc unless given
            let k = it.positive_or("reverse_idler_ratio", 1.0)?;
            let j = match given("J_reverse_idler")? {
                Some(j) => j,
                None => {
                    let (r, _, b) = radii()?;
                    disc(rho, b, k * r)
                }
            };
            Some((j, k))
        }
        Gear::Fwd(_) => None,
    };
    let synchro = match it.sub("synchro")? {
        Some(over) => {
            let s = synchro_params(&over, Some(common))?;
            over.finish(&[])?;
            s
        }
        None => common.clone(),
    };
    it.finish(&[])?;
    Ok(GearData {
        gear,
        line: it.line,
        ratio,
        input,
        output,
        j_drive,
        j_idler,
        reverse,
        synchro,
    })
}

/// A steel gear as a full disc of its pitch radius `r` and face width `b`:
/// `J = rho pi b r^4 / 2` (an upper bound: webs and bores take some of it away).
fn disc(rho: f64, b: f64, r: f64) -> f64 {
    rho * PI * b * r.powi(4) / 2.0
}

/// The synchroniser parameters of `it`, each key from `it`, else from `common`, else its
/// default (required when it has none): `r_cone` > 0 (m), `cone_angle_deg` in (0, 90),
/// `n_cones` 1, 2 or 3, `mu` > 0, `T_actuator` > 0 (s), `T_dog` > 0 (N m).
fn synchro_params(it: &Item, common: Option<&Synchro>) -> Result<Synchro> {
    let mut s = common.cloned().unwrap_or(Synchro {
        entries: Vec::new(),
    });
    for (key, default) in SYNCHRO_KEYS {
        let x = match (it.opt_f64(key)?, common, default) {
            (Some(x), _, _) => x,
            (None, Some(_), _) | (None, None, Some(_)) => continue,
            (None, None, None) => it.req_f64(key)?,
        };
        let (ok, want) = match key {
            "cone_angle_deg" => (x > 0.0 && x < 90.0, "a cone half-angle in (0, 90) degrees"),
            "n_cones" => (
                [1.0, 2.0, 3.0].contains(&x),
                "1, 2 or 3 (single, double, triple cone)",
            ),
            _ => (x > 0.0, "> 0"),
        };
        if !ok {
            return Err(it.err(Some(key), format!("{key} must be {want}, found {x}")));
        }
        let entry = it.raw(key).expect("read above").clone();
        s.entries.retain(|(kk, _, _)| kk != key);
        s.entries.push(entry);
    }
    Ok(s)
}

/// `sleeves = [[1, 3], [5, 7], [2, 4], [6, "R"]]`: the double-acting sleeves, each at most two
/// gears on one output shaft, every gear on exactly one (without the key each gear has a
/// sleeve of its own). A shifting controller engages at most one gear of a sleeve.
fn parse_sleeves(it: &Item, lay: &Layout) -> Result<()> {
    let Some((_, _, v)) = it.raw("sleeves") else {
        return Ok(());
    };
    let at = |line: usize, m: String| {
        let mut e = it.err(Some("sleeves"), m);
        e.line = Some(line);
        e
    };
    let V::Arr(rows) = &v.v else {
        return Err(at(v.line, "expected an array of sleeves, each an array of one or two gears: [[1, 3], [2, 4], ...]".into()));
    };
    let mut on: Vec<(Gear, usize)> = Vec::new();
    for (s, row) in rows.iter().enumerate() {
        let V::Arr(cells) = &row.v else {
            return Err(at(
                row.line,
                "each sleeve is an array of one or two gears, e.g. [1, 3]".into(),
            ));
        };
        if cells.is_empty() || cells.len() > 2 {
            return Err(at(
                row.line,
                format!(
                    "two gears on one synchroniser sleeve at most (one each side), found {}",
                    cells.len()
                ),
            ));
        }
        let mut shaft = None;
        for c in cells {
            let g = Gear::from_value(c)
                .and_then(|g| lay.find(g))
                .ok_or_else(|| {
                    at(
                        c.line,
                        format!(
                            "unknown gear {} in a sleeve (gears: {})",
                            c.shown(),
                            lay.gears
                                .iter()
                                .map(|g| g.gear.label())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })?;
            if let Some(&(_, first)) = on.iter().find(|(x, _)| *x == g.gear) {
                return Err(at(
                    c.line,
                    format!(
                        "gear {} is on two synchronisers (sleeves {} and {}): each gear has one",
                        g.gear.label(),
                        first + 1,
                        s + 1
                    ),
                ));
            }
            if let Some((o, other)) = shaft.filter(|(o, _)| *o != g.output) {
                return Err(at(row.line, format!(
                    "gears {} and {} share a sleeve but sit on output shafts {o} and {}: a sleeve slides on one shaft",
                    Gear::label(other), g.gear.label(), g.output)));
            }
            shaft = Some((g.output, g.gear));
            on.push((g.gear, s));
        }
    }
    if let Some(g) = lay
        .gears
        .iter()
        .find(|g| !on.iter().any(|(x, _)| *x == g.gear))
    {
        return Err(at(
            v.line,
            format!(
                "gear {} is on no sleeve: every gear needs its synchroniser",
                g.gear.label()
            ),
        ));
    }
    Ok(())
}

/// The gearset's elements and connections; every mesh and pinion reacts on the gear case.
fn build_gearset(lay: &Layout, b: &mut Builder, l: usize) {
    for (i, &(j, jl)) in lay.j_in.iter().enumerate() {
        // the bare shaft and the drive gears fixed on it
        let gears: f64 = lay
            .gears
            .iter()
            .filter(|g| g.input == i + 1)
            .map(|g| g.j_drive)
            .sum();
        b.inertia(&format!("gearset_in{}", i + 1), (j + gears, jl));
    }
    b.inertia("gearset_out", lay.j_final);
    for (j, &(jo, jl)) in lay.j_out.iter().enumerate() {
        let out = format!("gearset_out{}", j + 1);
        b.inertia(&out, (jo, jl));
        let (p, pl) = lay.pinion[j];
        let (eta, el) = lay.eta[j];
        let pin = format!("gearset_pinion_{}", j + 1);
        if eta < 1.0 {
            // the path's losses (gear mesh and pinion mesh) lumped on the pinion: a LossyGear
            let row = SVal {
                line: el,
                v: V::Arr([0.0, eta, eta, 0.0, 0.0].map(|x| num(el, x)).to_vec()),
            };
            let table = SVal {
                line: el,
                v: V::Arr(vec![row]),
            };
            b.element(
                &pin,
                "LossyGear",
                pl,
                &[],
                &[],
                &[("ratio", num(pl, -p)), ("lossTable", table)],
            );
        } else {
            b.element(&pin, "IdealGear", pl, &[], &[], &[("ratio", num(pl, -p))]);
        }
        b.connect(l, &[&format!("{out}.flange_b"), &format!("{pin}.flange_a")]);
        b.connect(l, &[&format!("{pin}.flange_b"), "gearset_out.flange_a"]);
        b.connect(l, &[&format!("{pin}.support"), "mounts.block"]);
    }
    for g in &lay.gears {
        let gl = g.line;
        let idler = format!("gearset_gear_{}", g.gear.label());
        let input = format!("gearset_in{}.flange_b", g.input);
        b.inertia(&idler, (g.j_idler, gl));
        match g.reverse {
            Some((j_ri, k)) => {
                // in -> reverse idler (external, -k) -> R idler (external, -i / k): +i overall
                b.inertia("gearset_idler_R", (j_ri, gl));
                mesh(
                    b,
                    "gearset_mesh_R",
                    gl,
                    -k,
                    &input,
                    "gearset_idler_R.flange_a",
                );
                mesh(
                    b,
                    "gearset_mesh_R2",
                    gl,
                    -g.ratio / k,
                    "gearset_idler_R.flange_b",
                    &format!("{idler}.flange_a"),
                );
            }
            None => {
                let name = format!("gearset_mesh_{}", g.gear.label());
                mesh(b, &name, gl, g.mesh(), &input, &format!("{idler}.flange_a"));
            }
        }
        synchroniser(
            b,
            g,
            &format!("gearset_out{}.flange_a", g.output),
            &format!("{idler}.flange_b"),
        );
    }
}

/// An ideal mesh `w_a = ratio w_b` (relative to the gear case) between two flanges.
fn mesh(b: &mut Builder, name: &str, l: usize, ratio: f64, a: &str, bf: &str) {
    b.element(name, "IdealGear", l, &[], &[], &[("ratio", num(l, ratio))]);
    b.connect(l, &[a, &format!("{name}.flange_a")]);
    b.connect(l, &[&format!("{name}.flange_b"), bf]);
    b.connect(l, &[&format!("{name}.support"), "mounts.block"]);
}

/// The synchroniser `gearset_sync_<g>` (a `Synchronizer`, docs/friction.md) between the
/// output shaft (`hub`, flange_a) and the idler (flange_b): the gear's merged synchro keys, its
/// sleeve force from the signal `tcu_F_<g>` (N), and `F_start = "steady"`: the sleeve force
/// starts at its command's value, so a gear selected before the run is engaged at the start.
fn synchroniser(b: &mut Builder, g: &GearData, hub: &str, idler: &str) {
    let name = format!("gearset_sync_{}", g.gear.label());
    let force = format!("tcu_F_{}", g.gear.label());
    let l = g.line;
    b.element(
        &name,
        "Synchronizer",
        l,
        &g.synchro.entries,
        &[],
        &[("force", text(l, &force)), ("F_start", text(l, "steady"))],
    );
    b.connect(l, &[hub, &format!("{name}.flange_a")]);
    b.connect(l, &[&format!("{name}.flange_b"), idler]);
}

/// Speeds per unit wheel speed for `[experiment] v_start`: the output side from the final
/// drive; in gear the engaged input shaft at the rigid path's speed, the other input shaft at
/// the engine's (as its open clutch's drag would leave it), every idler with its input shaft.
/// Returns the engine's (none in neutral).
fn start_speeds(
    lay: &Layout,
    (engaged, pre): (Option<usize>, Option<usize>),
    b: &mut Builder,
    f_final: f64,
) -> Option<f64> {
    b.speeds.push(("gearset_out".into(), f_final));
    let out = [-lay.pinion[0].0 * f_final, -lay.pinion[1].0 * f_final];
    for (j, f) in out.iter().enumerate() {
        b.speeds.push((format!("gearset_out{}", j + 1), *f));
    }
    let g = &lay.gears[engaged?];
    let f_engine = g.mesh() * out[g.output - 1];
    // the other input shaft at its pre-selected gear's speed, else at the engine's
    let mut f_in = [f_engine; 2];
    if let Some(p) = pre.map(|k| &lay.gears[k]) {
        f_in[p.input - 1] = p.mesh() * out[p.output - 1];
    }
    b.speeds.push(("gearset_in1".into(), f_in[0]));
    b.speeds.push(("gearset_in2".into(), f_in[1]));
    for g in &lay.gears {
        let f_shaft = f_in[g.input - 1];
        b.speeds.push((
            format!("gearset_gear_{}", g.gear.label()),
            f_shaft / g.mesh(),
        ));
        if let Some((_, k)) = g.reverse {
            b.speeds.push(("gearset_idler_R".into(), -f_shaft / k));
        }
    }
    Some(f_engine)
}
