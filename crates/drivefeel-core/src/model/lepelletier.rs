//! The six-speed automatic of the vehicle templates (docs/vehicle-templates.md, "The six-speed
//! automatic (Lepelletier)"): `[gearset] type = "Lepelletier6"`, a simple planetary set PG1 in
//! front of a Ravigneaux set with the shift elements A, B, E (clutches) and C, D (brakes), as in
//! the ZF 6HP26 (physics.md 5.1), and its `Fixed` gear selection. vehicle.rs dispatches here.
//!
//! ```text
//!   gearset_in (turbine shaft) = PG1 ring ----------------------------- E (clutch) ---+
//!   PG1 sun held by the case                                                         |
//!   gearset_carrier1 (PG1 carrier) --- A (clutch) --- gearset_sun1 (small sun S1)      |
//!                                  \-- B (clutch) --- gearset_sun2 (large sun S2) --- C (brake) -- case
//!   gearset_carrier2 (Ravigneaux carrier) <-------------------------------------------+--- D (brake) -- case
//!   gearset_ring (Ravigneaux ring) --- [gearset_loss, the lumped losses] --- gearset_out --- driveline
//! ```
//!
//! Members and their speeds, each relative to the gear case `mounts.block` (the sets' support):
//! `w = (in, c1, s1, s2, c2, r)`. The train's rows (docs/gearsets.md; PG1 with its sun held):
//!
//! ```text
//! PG1:           z_r1 w_in - (z_s1 + z_r1) w_c1                    = 0
//! Ravigneaux 1:  z_S2 w_s2 - (z_S2 + z_R) w_c2 + z_R w_r           = 0   (S2 - long pinion - R)
//! Ravigneaux 2:  z_S1 w_s1 + (z_R - z_S1) w_c2 - z_R w_r           = 0   (S1 - short - long - R)
//! ```
//!
//! three rows for six members: three degrees of freedom. A closed shift element adds the row
//! `w_b - w_a = 0` (A: c1 to s1, B: c1 to s2, E: in to c2; the brakes C: s2, D: c2 to the case),
//! so a gear closes two elements and leaves one: every member's speed is a fixed multiple of the
//! output's, `w = n w_r`, with `n` the kernel of the 5 x 6 matrix of the five rows. The matrix is
//! integer (tooth counts), so its rank and kernel are computed exactly (fraction-free
//! elimination, `n_j = (-1)^j det M_j` with `M_j` the matrix without column `j`). A gear is
//! rejected at load when its rank leaves more than one degree of freedom (free) or when its
//! kernel holds the input or the output still (locked), and when its ratio `n_in / n_r` has the
//! wrong sign for its label (forward > 0, R < 0).
//!
//! Shift elements: `WetClutch` packs (docs/wet-clutch.md), flange_a on the driving member or the
//! case, flange_b on the driven member; their line pressure is the signal `tcu_p_<X>` (Pa) of the
//! gear selection (the contract a transmission controller will take over by driven signals of the
//! same names, as the DCT's `tcu_p_K1`). Each pack's capacity is `peak mu(0) n R_m (p A_p -
//! F_spring)`; the defaults (docs) are sized for the static element torques at the V6 3.0's full
//! torque times the converter's stall ratio 2.
//!
//! Losses (optional, `lossMap` rows `[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2]`, as the
//! `Gearbox`): the selected gear's rows are the `lossTable` of a `LossyGear` of ratio 1 between
//! the ring and the output shaft (`gearset_loss`, support on the case): the gear's losses lumped
//! on the output path, speed (`w`, the output's speed relative to the case) and torque (`1 -
//! eta`) dependent. With the `Fixed` selection the rows are those of the engaged gear
//! throughout; with the `ATController` the loss stage holds every gear's rows and uses those of
//! the controller's current gear (the signal `tcu_gear`, changed only at its events).

use super::lepelletier_tcu::{self, Car};
use super::vehicle::{line_of, num, text, Builder, Slot};
use crate::elements::planetary::{ravigneaux_teeth, simple_teeth};
use crate::error::Result;
use crate::spec::{Item, SVal, V};

/// The shift elements, in the order of [`ACTS`].
pub(super) const ELEMENTS: [&str; 5] = ["A", "B", "C", "D", "E"];

/// The members, in the order of the rows' columns, and the bodies that carry them.
const IN: usize = 0;
const C1: usize = 1;
const S1: usize = 2;
const S2: usize = 3;
const C2: usize = 4;
const RING: usize = 5;
const BODIES: [&str; 6] = [
    "gearset_in",
    "gearset_carrier1",
    "gearset_sun1",
    "gearset_sun2",
    "gearset_carrier2",
    "gearset_ring",
];

/// Each shift element's flange_a (a member, or None: the gear case) and flange_b (a member).
const ACTS: [(Option<usize>, usize); 5] = [
    (Some(C1), S1),
    (Some(C1), S2),
    (None, S2),
    (None, C2),
    (Some(IN), C2),
];

/// The gears and the 6HP26's engagement table (physics.md 5.1 [S]).
const GEARS: [&str; 7] = ["1", "2", "3", "4", "5", "6", "R"];
const TABLE_6HP26: [[usize; 2]; 7] = [[0, 3], [0, 2], [0, 1], [0, 4], [1, 4], [2, 4], [1, 3]];

/// Tooth counts of the 6HP26 (physics.md 5.1 [D]): PG1 sun, ring; Ravigneaux S1, S2, ring.
const PG1_TEETH: [f64; 2] = [37.0, 71.0];
const RV_TEETH: [f64; 3] = [31.0, 38.0, 85.0];

/// Member inertias (kg m^2), keys and defaults (assumptions, docs/vehicle-templates.md).
pub(super) const J_INPUT: f64 = 0.010;
const INERTIAS: [(&str, f64); 7] = [
    ("J_input", J_INPUT),
    ("J_carrier1", 0.015),
    ("J_sun1", 0.005),
    ("J_sun2", 0.008),
    ("J_carrier2", 0.020),
    ("J_ring", 0.020),
    ("J_output", 0.005),
];

/// Each pack's default `[n_surfaces, r_inner (m), r_outer (m), piston_area (m^2),
/// spring_preload (N), p_max (Pa)]` (assumptions sized in docs/vehicle-templates.md).
pub(super) const PACKS: [[f64; 6]; 5] = [
    [10.0, 0.075, 0.095, 0.0100, 500.0, 1.2e6],
    [8.0, 0.085, 0.105, 0.0110, 550.0, 1.2e6],
    [6.0, 0.085, 0.105, 0.0080, 400.0, 1.2e6],
    [12.0, 0.100, 0.125, 0.0160, 800.0, 1.2e6],
    [8.0, 0.075, 0.095, 0.0100, 500.0, 1.2e6],
];
/// The packs' default friction coefficient over the slip speed (rad/s): 0.11 at rest to the
/// sliding value 0.13 from 20 rad/s on (held: a table extrapolates linearly).
const MU_POS: [[f64; 2]; 3] = [[0.0, 0.11], [20.0, MU_SLIDING], [400.0, MU_SLIDING]];
pub(super) const MU_SLIDING: f64 = 0.13;
const PACK_KEYS: [&str; 5] = [
    "n_surfaces",
    "r_inner",
    "r_outer",
    "piston_area",
    "spring_preload",
];

/// One gear of the engagement table with its kinematics.
pub(super) struct Gear {
    pub(super) label: &'static str,
    pub(super) elements: [usize; 2],
    /// Every member's speed per unit output speed (`n / n_r`).
    speeds: [f64; 6],
}

/// `lossMap`'s rows `(gear label, [w, eta_mf1, eta_mf2, tau_bf1, tau_bf2])` and the key's line.
type LossRows = (Vec<(String, Vec<f64>)>, usize);

/// The parsed slot.
pub(super) struct Train {
    pub(super) pg1: ([f64; 2], usize),
    pub(super) rv: ([f64; 3], usize),
    pub(super) gears: Vec<Gear>,
    /// Each element's `p_max` (Pa) and its sub-table, if given.
    pub(super) p_max: [f64; 5],
    /// Member inertias with their lines, in the order of [`INERTIAS`].
    j: [(f64, usize); 7],
    losses: Option<LossRows>,
}

/// Expand `[gearset] type = "Lepelletier6"` and its `[gear_selection]` (`Fixed`, or the
/// `ATController`: lepelletier_tcu.rs). `car.f_out`: the output shaft's speed per unit wheel
/// speed. Returns the input's (the engine's, with the engagement closed) per unit wheel speed
/// at the start; none in neutral.
pub(super) fn expand(
    gs: &Slot,
    sel: Option<&Slot>,
    b: &mut Builder,
    car: &Car,
) -> Result<Option<f64>> {
    let train = parse(&gs.item)?;
    let sel = sel.ok_or_else(|| {
        gs.item.err(
            Some("type"),
            "a Lepelletier6 needs a [gear_selection] table: type = \"Fixed\", gear = 1..6 | \"R\" | 0 (neutral), or type = \"ATController\"",
        )
    })?;
    let (engaged, gear_signal) = match sel.kind.as_str() {
        "ATController" => (
            lepelletier_tcu::selection(sel, &gs.item, &train, b, car)?,
            Some(lepelletier_tcu::GEAR_SIGNAL),
        ),
        _ => (fixed_selection(sel, &train, b)?, None),
    };
    build(&gs.item, &train, engaged, gear_signal, b)?;
    packs(&gs.item, b)?;
    gs.item.finish(&["type"])?;
    Ok(start_speeds(&train, engaged, b, car.f_out))
}

fn parse(it: &Item) -> Result<Train> {
    let pg1 = match it.sub("pg1")? {
        Some(s) => {
            let z = simple_teeth(&s, Some(PG1_TEETH))?;
            s.finish(&[])?;
            (z, s.line)
        }
        None => (PG1_TEETH, it.line),
    };
    let rv = match it.sub("ravigneaux")? {
        Some(s) => {
            let z = ravigneaux_teeth(&s, Some(RV_TEETH))?;
            s.finish(&[])?;
            (z, s.line)
        }
        None => (RV_TEETH, it.line),
    };
    let gears = engagement_table(it, pg1.0, rv.0)?;
    let mut p_max = [0.0; 5];
    for (k, x) in ELEMENTS.iter().enumerate() {
        p_max[k] = match it.sub(x)? {
            Some(s) => s.positive_or("p_max", PACKS[k][5])?,
            None => PACKS[k][5],
        };
    }
    let mut j = [(0.0, 0); 7];
    for (k, (key, dflt)) in INERTIAS.iter().enumerate() {
        j[k] = (it.positive_or(key, *dflt)?, line_of(it, key));
    }
    let losses = loss_map(it, &gears)?;
    Ok(Train {
        pg1,
        rv,
        gears,
        p_max,
        j,
        losses,
    })
}

/// The train's three rows (PG1 with its sun held; the two Ravigneaux rows), integer.
fn train_rows(pg1: [f64; 2], rv: [f64; 3]) -> [[i128; 6]; 3] {
    let [zs, zr] = pg1.map(|z| z as i128);
    let [z1, z2, zrr] = rv.map(|z| z as i128);
    [
        [zr, -(zs + zr), 0, 0, 0, 0],
        [0, 0, 0, z2, -(z2 + zrr), zrr],
        [0, 0, z1, 0, zrr - z1, -zrr],
    ]
}

/// The row `w_b - w_a = 0` of shift element `k` closed.
fn element_row(k: usize) -> [i128; 6] {
    let mut r = [0; 6];
    let (a, b) = ACTS[k];
    r[b] = 1;
    if let Some(a) = a {
        r[a] = -1;
    }
    r
}

fn gcd(a: i128, b: i128) -> i128 {
    if b == 0 {
        a.abs()
    } else {
        gcd(b, a % b)
    }
}

/// The rank of integer rows, by elimination without division (each new row divided by the gcd
/// of its entries, so the numbers stay small): exact.
fn rank(rows: &[[i128; 6]]) -> usize {
    let mut m = rows.to_vec();
    let mut r = 0;
    for c in 0..6 {
        let Some(p) = (r..m.len()).find(|&i| m[i][c] != 0) else {
            continue;
        };
        m.swap(r, p);
        let top = m[r];
        for row in m.iter_mut().skip(r + 1) {
            let (pv, f) = (top[c], row[c]);
            let mut g = 0;
            for (x, t) in row.iter_mut().zip(top) {
                *x = pv * *x - f * t;
                g = gcd(g, *x);
            }
            if g > 1 {
                row.iter_mut().for_each(|x| *x /= g);
            }
        }
        r += 1;
    }
    r
}

/// The determinant of a square integer matrix (Laplace expansion: 5 x 5 at most here).
fn det(m: &[Vec<i128>]) -> i128 {
    if m.len() == 1 {
        return m[0][0];
    }
    let mut d = 0;
    for (j, &a) in m[0].iter().enumerate() {
        if a == 0 {
            continue;
        }
        let minor: Vec<Vec<i128>> = m[1..]
            .iter()
            .map(|r| [&r[..j], &r[j + 1..]].concat())
            .collect();
        let s = if j % 2 == 0 { 1 } else { -1 };
        d += s * a * det(&minor);
    }
    d
}

/// The kernel of five independent rows: `n_j = (-1)^j det(M without column j)`.
fn kernel(rows: &[[i128; 6]]) -> [i128; 6] {
    let mut n = [0; 6];
    for (j, x) in n.iter_mut().enumerate() {
        let minor: Vec<Vec<i128>> = rows
            .iter()
            .map(|r| [&r[..j], &r[j + 1..]].concat())
            .collect();
        *x = if j % 2 == 0 { 1 } else { -1 } * det(&minor);
    }
    n
}

/// The gear `label` with `elements` closed: its kinematics, or the error of a free or locked
/// train or a ratio of the wrong sign. `err` makes the error at the gear's key.
fn kinematics(
    label: &'static str,
    elements: [usize; 2],
    (pg1, rv): ([f64; 2], [f64; 3]),
    err: impl Fn(String) -> crate::error::Error,
) -> Result<Gear> {
    let mut rows: Vec<[i128; 6]> = train_rows(pg1, rv).to_vec();
    rows.extend(elements.iter().map(|&k| element_row(k)));
    let names = format!("{} + {}", ELEMENTS[elements[0]], ELEMENTS[elements[1]]);
    let free = 6 - rank(&rows);
    if free > 1 {
        return Err(err(format!(
            "gear {label}: closing {names} leaves the train free ({free} degrees of freedom remain; a gear leaves one, in which the input's speed sets every member's)"
        )));
    }
    let n = kernel(&rows);
    for (m, what) in [(IN, "input"), (RING, "output")] {
        if n[m] == 0 {
            return Err(err(format!(
                "gear {label}: closing {names} locks the train: the {what} is held by the case (no motion of the input relative to the output)"
            )));
        }
    }
    let ratio = n[IN] as f64 / n[RING] as f64;
    if (label == "R") != (ratio < 0.0) {
        let want = if label == "R" {
            "a reverse gear turns the output against the input (a negative ratio)"
        } else {
            "a forward gear turns the output with the input (a positive ratio)"
        };
        return Err(err(format!(
            "gear {label}: closing {names} gives the ratio {ratio:.6}, but {want}"
        )));
    }
    Ok(Gear {
        label,
        elements,
        speeds: n.map(|x| x as f64 / n[RING] as f64),
    })
}

/// `engagement = { 1 = ["A", "D"], ..., R = ["B", "D"] }` (default: the 6HP26's), each gear's
/// two shift elements, checked by the kinematics.
fn engagement_table(it: &Item, pg1: [f64; 2], rv: [f64; 3]) -> Result<Vec<Gear>> {
    let Some(t) = it.sub("engagement")? else {
        let err = |m: String| it.err(Some("engagement"), m);
        return GEARS
            .iter()
            .zip(TABLE_6HP26)
            .map(|(&g, e)| kinematics(g, e, (pg1, rv), err))
            .collect();
    };
    let mut gears = Vec::new();
    for (key, _, v) in t.entries() {
        t.raw(key);
        let err = |m: String| t.err(Some(key), m);
        let Some(&label) = GEARS.iter().find(|g| **g == key.as_str()) else {
            return Err(err(format!(
                "unknown gear '{key}' in the engagement table (the gears of a Lepelletier6: {})",
                GEARS.join(", ")
            )));
        };
        let V::Arr(cells) = &v.v else {
            return Err(err(format!(
                "expected the shift elements of gear {label}, e.g. [\"A\", \"D\"], found a {}",
                v.type_name()
            )));
        };
        let mut els = Vec::new();
        for c in cells {
            match &c.v {
                V::Str(s) if ELEMENTS.contains(&s.as_str()) => {
                    els.push(ELEMENTS.iter().position(|x| x == s).expect("known"))
                }
                _ => {
                    let shown = match &c.v {
                        V::Str(s) => format!("'{s}'"),
                        _ => format!("a {}", c.type_name()),
                    };
                    return Err(err(format!(
                        "unknown shift element {shown} in gear {label} (the elements: A, B, E clutches, C, D brakes)"
                    )));
                }
            }
        }
        if els.len() != 2 {
            let list: Vec<&str> = els.iter().map(|&k| ELEMENTS[k]).collect();
            return Err(err(format!(
                "gear {label} closes {} shift element(s) ({}): a gear of this train closes exactly two (the train has three degrees of freedom; two closed elements leave the one of the input and output)",
                els.len(),
                list.join(", ")
            )));
        }
        gears.push(kinematics(label, [els[0], els[1]], (pg1, rv), err)?);
    }
    t.finish(&[])?;
    if gears.is_empty() {
        return Err(it.err(Some("engagement"), "the engagement table has no gears"));
    }
    Ok(gears)
}

/// `lossMap = [[gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2], ...]`: the rows of each gear, every
/// gear of the engagement table with rows, each gear's rows a valid `lossTable`.
fn loss_map(it: &Item, gears: &[Gear]) -> Result<Option<LossRows>> {
    let Some((_, line, v)) = it.raw("lossMap") else {
        return Ok(None);
    };
    let bad = |l: usize, m: String| {
        let mut e = it.err(Some("lossMap"), m);
        e.line = Some(l);
        e
    };
    let V::Arr(rows) = &v.v else {
        return Err(bad(
            *line,
            "expected rows [gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2]".into(),
        ));
    };
    let mut out = Vec::new();
    for r in rows {
        let cells = match &r.v {
            V::Arr(c) if c.len() == 6 => c,
            _ => {
                return Err(bad(
                    r.line,
                    "each row is [gear, w, eta_mf1, eta_mf2, tau_bf1, tau_bf2] (six entries)"
                        .into(),
                ))
            }
        };
        let label = match &cells[0].v {
            V::Str(s) => s.clone(),
            V::Int(n) => n.to_string(),
            _ => String::new(),
        };
        if !gears.iter().any(|g| g.label == label) {
            let have: Vec<&str> = gears.iter().map(|g| g.label).collect();
            return Err(bad(
                r.line,
                format!(
                    "a row's gear must be one of the engagement table's ({}), found {}",
                    have.join(", "),
                    cells[0].shown()
                ),
            ));
        }
        let nums: Option<Vec<f64>> = cells[1..].iter().map(|c| c.as_f64()).collect();
        let Some(nums) = nums else {
            return Err(bad(r.line, "the entries after the gear are numbers".into()));
        };
        out.push((label, nums));
    }
    for g in gears {
        let rows: Vec<Vec<f64>> = out
            .iter()
            .filter(|(l, _)| l == g.label)
            .map(|(_, r)| r.clone())
            .collect();
        if rows.is_empty() {
            return Err(bad(*line, format!("has no rows for gear {}", g.label)));
        }
        crate::table::validate_rows(&rows, 5)
            .map_err(|m| bad(*line, format!("gear {}: {m}", g.label)))?;
        crate::elements::lossy_gear::loss_table(it, "lossMap", Some(rows)).map_err(|mut e| {
            e.message = format!("gear {}: {}", g.label, e.message);
            e
        })?;
    }
    Ok(Some((out, *line)))
}

/// `[gear_selection] type = "Fixed"`: `gear` = 1..6, "R" or 0 (neutral). The one place that makes
/// the shift elements' pressure signals `tcu_p_A` ... `tcu_p_E` (Pa): the engaged gear's two
/// elements at their `p_max`, the others 0 (all 0 in neutral). A transmission controller will
/// replace this function by driven signals of the same names. Returns the engaged gear's index.
fn fixed_selection(sel: &Slot, train: &Train, b: &mut Builder) -> Result<Option<usize>> {
    let it = &sel.item;
    if sel.kind != "Fixed" {
        return Err(it.err(
            Some("type"),
            format!(
                "a Lepelletier6 takes [gear_selection] type = \"Fixed\" or \"ATController\", not '{}'",
                sel.kind
            ),
        ));
    }
    let (_, gl, gv) = it
        .raw("gear")
        .ok_or_else(|| it.missing("gear", "key 'gear' (1..6, \"R\" or 0 for neutral)"))?;
    let label = gear_label(gv);
    let engaged = match train.gears.iter().position(|g| g.label == label) {
        _ if label == "0" => None,
        Some(k) => Some(k),
        None => {
            let have: Vec<&str> = train.gears.iter().map(|g| g.label).collect();
            return Err(it.err(
                Some("gear"),
                format!(
                    "unknown gear {}: this gearset's engagement table has gears {} (0 = neutral)",
                    gv.shown(),
                    have.join(", ")
                ),
            ));
        }
    };
    it.finish(&["type"])?;
    for (k, x) in ELEMENTS.iter().enumerate() {
        let on = engaged.is_some_and(|g| train.gears[g].elements.contains(&k));
        let p = if on { train.p_max[k] } else { 0.0 };
        b.constant(&format!("tcu_p_{x}"), p, *gl);
    }
    Ok(engaged)
}

/// A gear as a key gives it: `"R"`, `2` or `2.0` as its label ("R", "2"); "" for anything else.
pub(super) fn gear_label(v: &SVal) -> String {
    match &v.v {
        V::Str(s) => s.clone(),
        V::Int(n) => n.to_string(),
        V::Num(x) if x.fract() == 0.0 => format!("{}", *x as i64),
        _ => String::new(),
    }
}

/// The member bodies, the two sets, the loss stage and their connections; every reaction goes
/// to the gear case `mounts.block`. The losses are the engaged gear's (the `Fixed` selection),
/// or with `gear_signal` (a transmission controller's `tcu_gear`, 1..6, -1 for R) they follow
/// it: `gearset_loss` then holds the whole `lossMap` with `gear = "<gear_signal>"` and uses
/// the table of the signal's gear, chosen at each event (docs/gear-losses.md); `engaged` then
/// only starts the speeds.
fn build(
    it: &Item,
    train: &Train,
    engaged: Option<usize>,
    gear_signal: Option<&str>,
    b: &mut Builder,
) -> Result<()> {
    let l = it.line;
    for (k, body) in BODIES.iter().enumerate() {
        b.inertia(body, train.j[k]);
    }
    b.inertia("gearset_out", train.j[6]);
    let (pg, pl) = train.pg1;
    b.element(
        "gearset_pg1",
        "Planetary",
        pl,
        &[],
        &[],
        &[("z_sun", num(pl, pg[0])), ("z_ring", num(pl, pg[1]))],
    );
    let (rv, rl) = train.rv;
    b.element(
        "gearset_rv",
        "Ravigneaux",
        rl,
        &[],
        &[],
        &[
            ("z_sun1", num(rl, rv[0])),
            ("z_sun2", num(rl, rv[1])),
            ("z_ring", num(rl, rv[2])),
        ],
    );
    for (set, member, to) in [
        ("gearset_pg1", "ring", "gearset_in.flange_b"),
        ("gearset_pg1", "carrier", "gearset_carrier1.flange_a"),
        ("gearset_pg1", "sun", "mounts.block"),
        ("gearset_pg1", "support", "mounts.block"),
        ("gearset_rv", "sun1", "gearset_sun1.flange_a"),
        ("gearset_rv", "sun2", "gearset_sun2.flange_a"),
        ("gearset_rv", "carrier", "gearset_carrier2.flange_a"),
        ("gearset_rv", "ring", "gearset_ring.flange_a"),
        ("gearset_rv", "support", "mounts.block"),
    ] {
        b.connect(l, &[&format!("{set}.{member}"), to]);
    }
    match loss_keys(train, engaged, gear_signal) {
        Some((keys, ml)) => {
            b.element("gearset_loss", "LossyGear", ml, &[], &[], &keys);
            b.connect(l, &["gearset_ring.flange_b", "gearset_loss.flange_a"]);
            b.connect(l, &["gearset_loss.flange_b", "gearset_out.flange_a"]);
            b.connect(l, &["gearset_loss.support", "mounts.block"]);
        }
        None => b.connect(l, &["gearset_ring.flange_b", "gearset_out.flange_a"]),
    }
    Ok(())
}

/// The keys of `gearset_loss` (ratio 1) and its line: the engaged gear's rows as `lossTable`,
/// or with `gear_signal` every row as `lossMap` (gear labels as written: numbers, "R") and
/// `gear`. None without `lossMap`, and with neither a gear signal nor an engaged gear.
fn loss_keys(
    train: &Train,
    engaged: Option<usize>,
    gear_signal: Option<&str>,
) -> Option<(Vec<(&'static str, SVal)>, usize)> {
    let (map, ml) = train.losses.as_ref()?;
    let ml = *ml;
    let row = |label: Option<&str>, r: &[f64]| {
        let gear = label.map(|g| match g.parse::<i64>() {
            Ok(n) => SVal {
                line: ml,
                v: V::Int(n),
            },
            Err(_) => text(ml, g),
        });
        let cells = gear.into_iter().chain(r.iter().map(|x| num(ml, *x)));
        SVal {
            line: ml,
            v: V::Arr(cells.collect()),
        }
    };
    let table = |rows: Vec<SVal>| SVal {
        line: ml,
        v: V::Arr(rows),
    };
    let mut keys = vec![("ratio", num(ml, 1.0))];
    if let Some(sig) = gear_signal {
        let rows = map.iter().map(|(g, r)| row(Some(g), r)).collect();
        keys.extend([("lossMap", table(rows)), ("gear", text(ml, sig))]);
    } else {
        let label = train.gears[engaged?].label;
        let rows = map.iter().filter(|(g, _)| g == label);
        keys.push((
            "lossTable",
            table(rows.map(|(_, r)| row(None, r)).collect()),
        ));
    }
    Some((keys, ml))
}

/// The five shift elements `gearset_A` ... `gearset_E`: `WetClutch` packs with the element's
/// sub-table (`A = {...}`, every WetClutch key but `pressure`, and `p_max`) over the defaults
/// (`model = "coulomb"`, the geometry of [`PACKS`], `mu_pos` 0.11 to 0.13, a 20 ms actuator,
/// `p_start = "steady"`: the engaged gear's packs start at their pressure, so closed), line
/// pressure from `tcu_p_<X>`.
fn packs(it: &Item, b: &mut Builder) -> Result<()> {
    for (k, x) in ELEMENTS.iter().enumerate() {
        let sub = it.sub(x)?;
        if let Some(s) = &sub {
            if s.has("pressure") {
                return Err(s.err(
                    Some("pressure"),
                    format!("the pressure of {x} is the signal 'tcu_p_{x}' of the gear selection: give p_max instead"),
                ));
            }
        }
        let l = sub.as_ref().map_or(it.line, |s| s.line);
        let mut extra: Vec<(&str, SVal)> = PACK_KEYS
            .iter()
            .zip(PACKS[k])
            .map(|(key, v)| (*key, num(l, v)))
            .collect();
        let mu = SVal {
            line: l,
            v: V::Arr(
                MU_POS
                    .iter()
                    .map(|r| SVal {
                        line: l,
                        v: V::Arr(r.iter().map(|x| num(l, *x)).collect()),
                    })
                    .collect(),
            ),
        };
        extra.extend([
            ("model", text(l, "coulomb")),
            ("T_actuator", num(l, 0.02)),
            ("mu_pos", mu),
            ("p_start", text(l, "steady")),
            ("pressure", text(l, &format!("tcu_p_{x}"))),
        ]);
        let name = format!("gearset_{x}");
        let entries = sub.as_ref().map_or(&[][..], |s| s.entries());
        b.element(&name, "WetClutch", l, entries, &["p_max"], &extra);
        let (a, m) = ACTS[k];
        let from = a.map_or("mounts.block".to_string(), |a| {
            format!("{}.flange_b", BODIES[a])
        });
        b.connect(l, &[&from, &format!("{name}.flange_a")]);
        b.connect(
            l,
            &[
                &format!("{name}.flange_b"),
                &format!("{}.flange_b", BODIES[m]),
            ],
        );
    }
    Ok(())
}

/// Speeds per unit wheel speed for `[experiment] v_start`: the output from the driveline, in
/// gear every member at its multiple of the output's (the kernel); in neutral the output side
/// only. Returns the input's (none in neutral).
fn start_speeds(train: &Train, engaged: Option<usize>, b: &mut Builder, f_out: f64) -> Option<f64> {
    b.speeds.push(("gearset_out".into(), f_out));
    b.speeds.push(("gearset_ring".into(), f_out));
    let g = &train.gears[engaged?];
    for (k, body) in BODIES.iter().enumerate().take(RING) {
        b.speeds.push((body.to_string(), g.speeds[k] * f_out));
    }
    Some(g.speeds[IN] * f_out)
}
