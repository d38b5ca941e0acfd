//! `[gear_selection] type = "ATController"` on the six-speed automatic (docs/automatic.md,
//! "In the car"): the transmission controller element `gear_selection` with its driven signals,
//! its calibration from the slot, and what the car gives it.
//!
//! From the car (keys the slot must not give): the tooth counts and the engagement table of
//! `[gearset]`, the wheel radius and the output's speed per unit wheel speed (`final_drive`),
//! the signal names, and each shift element's torque map from its pack,
//!
//! ```text
//! T_X = mu_s n R_m (p A_p - F_0)  =>  p_kiss = F_0 / A_p,  gain = mu_s n R_m A_p,
//! ```
//!
//! `mu_s` the sliding friction coefficient (the pack's `mu_pos` at its last row: the value a
//! shifting element slides at), `R_m` the annulus' mean radius; the lock-up clutch's from its
//! piston, `F_n = A (p - p_release)`: `p_kiss = p_release`, `gain = mu_s n R_m A`. Defaults
//! the slot may override (the ECU's models of the car, which a calibration may set apart from
//! the truth): the engine's full-load and motoring tables (its preset's), the converter's steady
//! curves for the turbine torque estimate, `J_engine` (crank plus impeller) and `J_turbine`
//! (turbine plus the input shaft). Driven signals: `tcu_p_A` ... `tcu_p_E`, `tcu_p_lockup` (the
//! lock-up clutch's pressure), `tcu_torque_factor` (the engine's `torque_factor`) and `tcu_gear`
//! (the current gear's number, read by the lumped losses).

use super::lepelletier::{Train, ELEMENTS};
use super::vehicle::{num, text, Builder, Slot};
use crate::elements::friction::annulus_mean_radius;
use crate::elements::RPM;
use crate::error::Result;
use crate::spec::{speed_table, Item, SVal, V};

/// The controller's driven signals besides the five element pressures.
pub(super) const LOCKUP_SIGNAL: &str = "tcu_p_lockup";
pub(super) const GEAR_SIGNAL: &str = "tcu_gear";
const TORQUE_SIGNAL: &str = "tcu_torque_factor";

/// Keys the car sets: the slot giving one is an error.
const FROM_CAR: [&str; 10] = [
    "pg1",
    "ravigneaux",
    "engagement",
    "ratios",
    "r_wheel",
    "final_drive",
    "pressure_signals",
    "lockup_signal",
    "torque_factor_signal",
    "gear_signal",
];

/// What the controller reads from the rest of the car.
pub(super) struct Car<'s, 'f> {
    pub engine: &'s Slot<'f>,
    pub engagement: &'s Slot<'f>,
    /// The gearset output's speed per unit wheel speed, and the wheel radius (m).
    pub f_out: f64,
    pub r_wheel: f64,
}

/// Expand the controller; returns the start gear's index in the train's table.
pub(super) fn selection(
    sel: &Slot,
    gs: &Item,
    train: &Train,
    b: &mut Builder,
    car: &Car,
) -> Result<Option<usize>> {
    let it = &sel.item;
    let l = sel.line;
    if let Some(k) = FROM_CAR.iter().find(|k| it.has(k)) {
        return Err(it.err(
            Some(k),
            format!("'{k}' of the transmission controller is set by the car ([gearset], [chassis], [driveline]): remove it here"),
        ));
    }
    let mut driven: Vec<String> = ELEMENTS.iter().map(|x| format!("tcu_p_{x}")).collect();
    driven.extend([LOCKUP_SIGNAL, TORQUE_SIGNAL, GEAR_SIGNAL].map(String::from));
    for name in &driven {
        b.driven(name, l);
    }
    let mut extra = train_keys(train, l);
    extra.extend([
        ("r_wheel", num(l, car.r_wheel)),
        ("final_drive", num(l, car.f_out)),
        ("gear_signal", text(l, GEAR_SIGNAL)),
        ("brake", text(l, "brake")),
    ]);
    extra.extend(ecu_models(car, gs, l)?);
    for (k, x) in ELEMENTS.iter().enumerate() {
        let map = pack_map(gs, k, train.p_max[k])?;
        extra.push((x, merged(it, x, map, l)?));
    }
    if let Some(lu) = car.engagement.item.sub("lockup")? {
        extra.push(("lockup", merged(it, "lockup", lockup_map(&lu)?, l)?));
    }
    let demand = super::dct::driver_gear_start(b);
    if let Some(g) = demand {
        extra.push(("gear_demand", text(l, "gear")));
        extra.push(("start_gear", num(l, g)));
    }
    let mut skip: Vec<&str> = ELEMENTS.to_vec();
    skip.push("lockup");
    b.element(
        "gear_selection",
        "ATController",
        l,
        it.entries(),
        &skip,
        &extra,
    );
    b.engine_key("torque_factor", text(l, TORQUE_SIGNAL));
    for (f, to) in [
        ("engine", "engine.flange"),
        ("turbine", "gearset_in.flange_a"),
        ("output", "gearset_out.flange_a"),
        ("housing", "mounts.block"),
    ] {
        b.connect(l, &[&format!("gear_selection.{f}"), to]);
    }
    Ok(start_gear(it, train, demand))
}

/// The tooth counts and the engagement table, in the controller's order (forward gears 1, 2,
/// ..., then R).
fn train_keys(train: &Train, l: usize) -> Vec<(&'static str, SVal)> {
    let table = |kv: Vec<(&str, SVal)>| SVal {
        line: l,
        v: V::Table(kv.into_iter().map(|(k, v)| (k.to_string(), l, v)).collect()),
    };
    let (pg, rv) = (train.pg1.0, train.rv.0);
    let mut gears: Vec<&super::lepelletier::Gear> = train.gears.iter().collect();
    gears.sort_by_key(|g| g.label.parse::<usize>().unwrap_or(usize::MAX));
    let engagement = gears
        .iter()
        .map(|g| {
            let pair = g.elements.iter().map(|&e| text(l, ELEMENTS[e])).collect();
            (
                g.label,
                SVal {
                    line: l,
                    v: V::Arr(pair),
                },
            )
        })
        .collect();
    vec![
        (
            "pg1",
            table(vec![("z_sun", num(l, pg[0])), ("z_ring", num(l, pg[1]))]),
        ),
        (
            "ravigneaux",
            table(vec![
                ("z_sun1", num(l, rv[0])),
                ("z_sun2", num(l, rv[1])),
                ("z_ring", num(l, rv[2])),
            ]),
        ),
        ("engagement", table(engagement)),
    ]
}

/// The ECU's models: the engine's torque tables (rpm, N m), the converter's steady curves (K
/// in rpm/sqrt(N m)) and the inertias of the inertia phase.
fn ecu_models(car: &Car, gs: &Item, l: usize) -> Result<Vec<(&'static str, SVal)>> {
    let tables = crate::elements::engine::torque_tables(&car.engine.item)?;
    let rows = |t: &[Vec<f64>]| SVal {
        line: l,
        v: V::Arr(
            t.iter()
                .map(|r| list(l, &[r[0] / RPM, r[1]]))
                .collect::<Vec<_>>(),
        ),
    };
    let eng = &car.engagement.item;
    let j_impeller = eng.non_negative_or("J_impeller", 0.0)?;
    let j_turbine = eng.non_negative_or("J_turbine", 0.0)?;
    let j_input = gs.positive_or("J_input", super::lepelletier::J_INPUT)?;
    let mut out = vec![
        ("engine_full_load", rows(&tables.full_load)),
        ("engine_motoring", rows(&tables.motoring)),
        ("J_engine", num(l, tables.j + j_impeller)),
        ("J_turbine", num(l, j_turbine + j_input)),
    ];
    if let Some((sr, tr, cap)) = crate::elements::torque_converter::steady_curves(eng)? {
        let k: Vec<f64> = cap.iter().map(|c| 1.0 / c.sqrt() / RPM).collect();
        let conv = SVal {
            line: l,
            v: V::Table(vec![
                ("SR".into(), l, list(l, &sr)),
                ("TR".into(), l, list(l, &tr)),
                ("K".into(), l, list(l, &k)),
            ]),
        };
        out.push(("converter", conv));
    }
    Ok(out)
}

fn list(l: usize, x: &[f64]) -> SVal {
    SVal {
        line: l,
        v: V::Arr(x.iter().map(|v| num(l, *v)).collect()),
    }
}

/// The sliding friction coefficient of a `mu_pos` table (its last row's), or `dflt`.
fn sliding_mu(it: Option<&Item>, dflt: f64) -> Result<f64> {
    match it {
        Some(s) if s.has("mu_pos") => {
            let t = speed_table(s, "mu_pos", "friction coefficients", dflt)?;
            let x = t.breakpoints().last().copied().unwrap_or(0.0);
            Ok(t.eval(x))
        }
        _ => Ok(dflt),
    }
}

/// Shift element `k`'s map `[p_kiss, gain, p_max]` from its pack (the slot's defaults under
/// the gearset's sub-table).
fn pack_map(gs: &Item, k: usize, p_max: f64) -> Result<[f64; 3]> {
    let sub = gs.sub(ELEMENTS[k])?;
    let d = super::lepelletier::PACKS[k];
    let get = |key: &str, v: f64| match &sub {
        Some(s) => s.positive_or(key, v),
        None => Ok(v),
    };
    let (n, ri, ro, area) = (
        get("n_surfaces", d[0])?,
        get("r_inner", d[1])?,
        get("r_outer", d[2])?,
        get("piston_area", d[3])?,
    );
    let f0 = match &sub {
        Some(s) => s.non_negative_or("spring_preload", d[4])?,
        None => d[4],
    };
    let mu = sliding_mu(sub.as_ref(), super::lepelletier::MU_SLIDING)?;
    let gain = mu * n * annulus_mean_radius(ri, ro) * area;
    Ok([f0 / area, gain, p_max])
}

/// The lock-up clutch's map from its table (`lockup = {...}` of the converter).
fn lockup_map(lu: &Item) -> Result<[f64; 3]> {
    let area = lu.positive("A_piston")?;
    let n = lu.positive("n_surfaces")?;
    let r_m = annulus_mean_radius(lu.positive("R_inner")?, lu.positive("R_outer")?);
    let mu = sliding_mu(Some(lu), 0.12)?;
    Ok([
        lu.non_negative_or("p_release", 0.0)?,
        mu * n * r_m * area,
        lu.positive("p_max")?,
    ])
}

/// The controller's map table `key`: the slot's own `key = { fill_time = ..., ... }` over the
/// car's `p_kiss`, `gain`, `p_max` (the slot's values win).
fn merged(it: &Item, key: &'static str, map: [f64; 3], l: usize) -> Result<SVal> {
    let mut entries: Vec<(String, usize, SVal)> = match it.sub(key)? {
        Some(s) => s.entries().to_vec(),
        None => Vec::new(),
    };
    for (k, v) in ["p_kiss", "gain", "p_max"].into_iter().zip(map) {
        if !entries.iter().any(|(e, _, _)| e == k) {
            entries.push((k.to_string(), l, num(l, v)));
        }
    }
    Ok(SVal {
        line: l,
        v: V::Table(entries),
    })
}

/// The start gear (the driver's first gear demand `demand`, else `start_gear`, else 1) as an
/// index of the train's table; none when the label is unknown (the controller's parse names
/// the key).
fn start_gear(it: &Item, train: &Train, demand: Option<f64>) -> Option<usize> {
    let label = match (demand, it.raw("start_gear")) {
        (Some(g), _) => format!("{g}"),
        (None, None) => "1".to_string(),
        (None, Some((_, _, v))) => super::lepelletier::gear_label(v),
    };
    train.gears.iter().position(|g| g.label == label)
}
