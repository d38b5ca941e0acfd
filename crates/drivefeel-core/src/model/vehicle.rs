//! Vehicle templates and experiments (docs/vehicle-templates.md).
//!
//! An **experiment** file (`[experiment] vehicle = "car.toml"`) names a **vehicle** file and
//! adds the driver's inputs (`[driver]` time tables of pedal, brake and clutch demand, each in
//! 0..1), the simulation settings and the metrics. The vehicle file names a **template**
//! (`[vehicle] template = "front_engine_rwd"`) and fills its **slots** (`[engine]`,
//! `[mounts]`, `[engagement]`, `[gearset]`, `[gear_selection]`, `[driveline]`, `[chassis]`,
//! `[brakes]`), each a table with a `type`. The template expands the slots into ordinary
//! elements and connections, which the model compiler then treats exactly like a hand-written
//! model file; every key keeps the line of the vehicle file it came from, so errors name the
//! vehicle file, the line, the slot and the key.
//!
//! Templates (in the spirit of the VehicleInterfaces library):
//!
//! ```text
//! front_engine_rwd   engine - engagement - gearset - propshaft - final drive (bevel) - diff - rear wheels
//! mid_engine_rwd     engine - engagement - gearset - final drive (bevel, in the case) - diff - rear wheels
//! front_wheel_drive  transverse engine - engagement - gearset - final drive (spur) - diff - front wheels
//! four_wheel_drive   front_engine_rwd with a centre differential and a front propshaft and axle
//! ```
//!
//! Reactions: the engine block, the engagement device's housing and the gear case are one
//! rigid powertrain body (`mounts.block`) on the mounts; the mounts sit on the body's roll
//! axis for a longitudinal engine and on its pitch axis for a transverse one. A body-mounted
//! bevel final drive reacts its pinion torque on the body's roll axis and its crown torque on
//! the pitch axis; the mid-engine transaxle's final drive reacts its pinion torque in the
//! powertrain body and its crown torque on the body's pitch axis (the powertrain's pitch on its
//! mounts is not a degree of freedom of this template). Brake callipers react on the pitch axis.
//!
//! The dual-clutch transmission (`[engagement] type = "DualClutch"`, `[gearset] type =
//! "DualClutchGearset"` and its `[gear_selection]`) is expanded in dct.rs, the six-speed
//! automatic (`[gearset] type = "Lepelletier6"`) in lepelletier.rs.

use super::lepelletier_tcu::{Car, LOCKUP_SIGNAL};
use super::{dct, lepelletier};
use crate::error::{Error, Result};
use crate::spec::section;
use crate::spec::{parse_document, Entries, Item, SVal, V};
use std::path::Path;

/// One generated table (an element or a signal): its header line and its entries.
pub struct GenItem {
    pub file: String,
    pub line: usize,
    pub entries: Vec<(String, usize, SVal)>,
}

/// What a template expands into.
pub struct Expansion {
    pub vehicle_file: String,
    pub name: String,
    pub description: String,
    pub elements: Vec<GenItem>,
    pub signals: Vec<GenItem>,
    /// Connections, each with its line in the vehicle file.
    pub connections: Vec<(Vec<String>, usize)>,
    /// Outputs used when the experiment lists none.
    pub outputs: Vec<String>,
}

const TEMPLATES: &[&str] = &[
    "front_engine_rwd",
    "mid_engine_rwd",
    "front_wheel_drive",
    "four_wheel_drive",
];

/// Slots, the element types each accepts, and whether it must be filled.
const SLOTS: &[(&str, &[&str], bool)] = &[
    ("engine", &["Engine"], true),
    ("mounts", &["PowertrainMount"], true),
    (
        "engagement",
        &["Clutch", "WetClutch", "TorqueConverter", "DualClutch"],
        true,
    ),
    (
        "gearset",
        &["FixedGear", "DualClutchGearset", "Lepelletier6"],
        true,
    ),
    (
        "gear_selection",
        &["Fixed", "DCTController", "ATController"],
        false,
    ),
    ("driveline", &["Driveline"], true),
    ("chassis", &["Chassis"], true),
    ("brakes", &["WheelBrakes"], true),
];

/// Driver inputs of the experiment: key (also the signal's name), value when the table is absent.
const DRIVER: &[(&str, f64)] = &[("pedal", 0.0), ("brake", 0.0), ("clutch", 1.0)];

pub(super) fn num(line: usize, x: f64) -> SVal {
    SVal { line, v: V::Num(x) }
}

pub(super) fn text(line: usize, s: &str) -> SVal {
    SVal {
        line,
        v: V::Str(s.to_string()),
    }
}

pub(super) struct Builder {
    pub(super) file: String,
    /// Speed of an element's body per unit wheel speed (for `[experiment] v_start`).
    pub(super) speeds: Vec<(String, f64)>,
    pub(super) elements: Vec<GenItem>,
    pub(super) signals: Vec<GenItem>,
    connections: Vec<(Vec<String>, usize)>,
}

impl Builder {
    /// An element of `kind` named `name` from `pass` (a slot's or sub-table's own keys, minus
    /// `skip`), with `extra` keys added unless the user gave them.
    pub(super) fn element(
        &mut self,
        name: &str,
        kind: &str,
        line: usize,
        pass: &Entries,
        skip: &[&str],
        extra: &[(&str, SVal)],
    ) {
        let mut e: Vec<(String, usize, SVal)> = vec![
            ("name".into(), line, text(line, name)),
            ("type".into(), line, text(line, kind)),
        ];
        for (k, l, v) in pass {
            if k != "type" && k != "name" && !skip.contains(&k.as_str()) {
                e.push((k.clone(), *l, v.clone()));
            }
        }
        for (k, v) in extra {
            if !e.iter().any(|(kk, _, _)| kk == k) {
                e.push((k.to_string(), line, v.clone()));
            }
        }
        self.elements.push(GenItem {
            file: self.file.clone(),
            line,
            entries: e,
        });
    }

    /// Signal `name` = `p_max` x the driver's clutch demand: the pressure command of a
    /// pressure-actuated engagement element.
    pub(super) fn demand_pressure(&mut self, name: &str, p_max: f64, l: usize) {
        self.signals.push(GenItem {
            file: self.file.clone(),
            line: l,
            entries: vec![
                ("name".into(), l, text(l, name)),
                ("type".into(), l, text(l, "Gain")),
                ("input".into(), l, text(l, "clutch")),
                ("k".into(), l, num(l, p_max)),
            ],
        });
    }

    /// A signal `name` of constant value `k`.
    pub(super) fn constant(&mut self, name: &str, k: f64, l: usize) {
        self.signals.push(GenItem {
            file: self.file.clone(),
            line: l,
            entries: vec![
                ("name".into(), l, text(l, name)),
                ("type".into(), l, text(l, "Constant")),
                ("k".into(), l, num(l, k)),
            ],
        });
    }

    /// A signal `name` that a controller element writes (`type = "Driven"`).
    pub(super) fn driven(&mut self, name: &str, l: usize) {
        self.signals.push(GenItem {
            file: self.file.clone(),
            line: l,
            entries: vec![
                ("name".into(), l, text(l, name)),
                ("type".into(), l, text(l, "Driven")),
            ],
        });
    }

    /// Give the generated engine element a key (unless the user gave it).
    pub(super) fn engine_key(&mut self, key: &str, v: SVal) {
        let engine = self
            .elements
            .iter_mut()
            .find(|g| matches!(&g.entries[0].2.v, V::Str(n) if n == "engine"));
        if let Some(e) = engine {
            if !e.entries.iter().any(|(k, _, _)| k == key) {
                e.entries.push((key.to_string(), v.line, v));
            }
        }
    }

    pub(super) fn inertia(&mut self, name: &str, j: (f64, usize)) {
        self.element(name, "Inertia", j.1, &[], &[], &[("J", num(j.1, j.0))]);
    }

    pub(super) fn connect(&mut self, line: usize, flanges: &[&str]) {
        self.connections
            .push((flanges.iter().map(|s| s.to_string()).collect(), line));
    }
}

/// A filled slot: its table in the vehicle file and its type.
pub(super) struct Slot<'a> {
    pub(super) item: Item<'a>,
    pub(super) kind: String,
    pub(super) line: usize,
}

/// The keys of `[experiment]` (read by [`read_vehicle`] and [`expand`] alike, so that a bad
/// key is reported before the vehicle file is read).
struct ExpKeys {
    vehicle: String,
    v_start: Option<(f64, usize)>,
    name: String,
    description: String,
}

fn experiment_keys(ex: &Item) -> Result<ExpKeys> {
    let vehicle = ex.req_str("vehicle")?;
    let v_start = ex.opt_f64("v_start")?.map(|v| (v, line_of(ex, "v_start")));
    let name = ex.opt_str("name")?.unwrap_or_default();
    let description = ex.opt_str("description")?.unwrap_or_default();
    ex.finish(&[])?;
    Ok(ExpKeys {
        vehicle,
        v_start,
        name,
        description,
    })
}

/// A vehicle file's path and its parsed document.
pub type VehicleDoc = (String, Vec<(String, usize, SVal)>);

/// Read and parse the vehicle file an experiment document names (relative to the experiment
/// file), or take `cached` when it is that file already.
pub fn read_vehicle(
    exp: &Entries,
    exp_file: &str,
    cached: Option<&VehicleDoc>,
) -> Result<VehicleDoc> {
    let ex = section(exp, "experiment", exp_file)?.expect("caller checked [experiment]");
    let keys = experiment_keys(&ex)?;
    let base = Path::new(exp_file).parent().unwrap_or(Path::new(""));
    let vfile = base.join(&keys.vehicle).display().to_string();
    if let Some(c) = cached.filter(|c| c.0 == vfile) {
        return Ok(c.clone());
    }
    let src = crate::spec::read_model_file(Path::new(&vfile)).map_err(|e| {
        ex.err(
            Some("vehicle"),
            format!("cannot read vehicle file '{vfile}': {e}"),
        )
    })?;
    // a syntax error is the vehicle file's, at its line; say which key named that file
    let named_at = format!("{exp_file}:{}", line_of(&ex, "vehicle"));
    let vdoc = parse_document(&src, &vfile).map_err(|mut e| {
        e.message = format!(
            "{} (the vehicle file named by 'vehicle' at {named_at})",
            e.message
        );
        e
    })?;
    Ok((vfile, vdoc))
}

/// Expand an experiment document and its vehicle file's ([`read_vehicle`]) into elements,
/// signals and connections.
pub fn expand(exp: &Entries, exp_file: &str, vehicle: &VehicleDoc) -> Result<Expansion> {
    let ex = section(exp, "experiment", exp_file)?.expect("caller checked [experiment]");
    let keys = experiment_keys(&ex)?;
    let (vfile, vdoc) = (&vehicle.0, &vehicle.1);
    let mut b = Builder {
        speeds: vec![],
        file: vfile.clone(),
        elements: vec![],
        signals: vec![],
        connections: vec![],
    };
    driver_signals(exp, exp_file, &mut b)?;
    let (vname, outputs) = expand_vehicle(vdoc, vfile, &mut b, keys.v_start)?;
    Ok(Expansion {
        vehicle_file: vfile.clone(),
        name: if keys.name.is_empty() {
            vname
        } else {
            keys.name
        },
        description: keys.description,
        elements: b.elements,
        signals: b.signals,
        connections: b.connections,
        outputs,
    })
}

/// `[driver] pedal = [[t, value], ...]` and so on become Table signals; values must lie in
/// 0..1 (a demand), times are checked by the Table signal itself.
fn driver_signals(exp: &Entries, file: &str, b: &mut Builder) -> Result<()> {
    let drv = section(exp, "driver", file)?;
    for (key, absent) in DRIVER {
        let given = match &drv {
            Some(d) => d.raw(key).map(|(_, l, v)| (*l, v.clone())),
            None => None,
        };
        let Some((line, table)) = given else {
            let l = drv.as_ref().map_or(1, |d| d.line);
            b.signals.push(GenItem {
                file: file.to_string(),
                line: l,
                entries: vec![
                    ("name".into(), l, text(l, key)),
                    ("type".into(), l, text(l, "Constant")),
                    ("k".into(), l, num(l, *absent)),
                ],
            });
            continue;
        };
        let d = drv.as_ref().expect("a given key has a section");
        let bad = |l: usize, m: String| {
            let mut e = d.err(Some(key), m).with_element("driver");
            e.line = Some(l);
            e
        };
        let V::Arr(rows) = &table.v else {
            return Err(bad(line, "expected a time table [[t, value], ...]".into()));
        };
        for r in rows {
            let V::Arr(c) = &r.v else {
                return Err(bad(r.line, "each row must be [t, value]".into()));
            };
            let val = c.get(1).and_then(|v| v.as_f64());
            match val {
                Some(y) if c.len() == 2 && (0.0..=1.0).contains(&y) => {}
                Some(y) if c.len() == 2 => {
                    return Err(bad(
                        r.line,
                        format!(
                            "{key} demand {y} is outside 0..1 (0 = released, 1 = fully applied)"
                        ),
                    ))
                }
                _ => {
                    return Err(bad(
                        r.line,
                        "each row must be [t, value] with two numbers".into(),
                    ))
                }
            }
        }
        b.signals.push(GenItem {
            file: file.to_string(),
            line,
            entries: vec![
                ("name".into(), line, text(line, key)),
                ("type".into(), line, text(line, "Table")),
                ("table".into(), line, table),
            ],
        });
    }
    if let Some(d) = drv {
        driver_gear(&d, file, b)?;
        d.finish(&["gear"])?;
    }
    Ok(())
}

/// `[driver] gear = [[t, gear], ...]`: the driver's gear demand (manual mode of a transmission
/// controller, docs/dct.md), gears 1..7, interpolated linearly (the controller rounds it), as
/// the Table signal `gear`.
fn driver_gear(d: &Item, file: &str, b: &mut Builder) -> Result<()> {
    let Some((_, line, table)) = d.raw("gear") else {
        return Ok(());
    };
    let rows = d.opt_rows("gear", 2)?.expect("present");
    if let Some(r) = rows
        .iter()
        .find(|r| r[1].fract() != 0.0 || !(1.0..=7.0).contains(&r[1]))
    {
        let msg = format!("gear demand {} is not a forward gear 1..7", r[1]);
        return Err(d.err(Some("gear"), msg).with_element("driver"));
    }
    b.signals.push(GenItem {
        file: file.to_string(),
        line: *line,
        entries: vec![
            ("name".into(), *line, text(*line, "gear")),
            ("type".into(), *line, text(*line, "Table")),
            ("table".into(), *line, table.clone()),
        ],
    });
    Ok(())
}

/// Expand the vehicle file's slots; `start`: the experiment's `v_start` and its line.
/// Returns the vehicle's name and the default outputs.
fn expand_vehicle(
    doc: &Entries,
    file: &str,
    b: &mut Builder,
    start: Option<(f64, usize)>,
) -> Result<(String, Vec<String>)> {
    let v = section(doc, "vehicle", file)?.ok_or_else(|| {
        Error::model("missing [vehicle] section (template = \"front_engine_rwd\", ...)")
            .with_file(file)
            .with_line(1)
    })?;
    let template = v.req_str("template")?;
    if !TEMPLATES.contains(&template.as_str()) {
        return Err(v.err(
            Some("template"),
            format!(
                "unknown template '{template}' (known: {})",
                TEMPLATES.join(", ")
            ),
        ));
    }
    let vname = v.opt_str("name")?.unwrap_or_default();
    v.opt_str("description")?;
    v.finish(&[])?;
    for (k, line, _) in doc {
        if k != "vehicle" && !SLOTS.iter().any(|(s, _, _)| s == k) {
            return Err(Error::model(format!(
                "unknown section '{k}' in a vehicle file (slots: {})",
                SLOTS.iter().map(|s| s.0).collect::<Vec<_>>().join(", ")
            ))
            .with_file(file)
            .with_line(*line)
            .with_key(k));
        }
    }
    let mut slots: Vec<Option<Slot>> = Vec::new();
    for (key, kinds, required) in SLOTS {
        slots.push(slot(doc, file, &v, &template, key, kinds, *required)?);
    }
    let get = |k: &str| {
        let i = SLOTS.iter().position(|s| s.0 == k).expect("known slot");
        slots[i].as_ref()
    };
    let (engine, mounts) = (get("engine").unwrap(), get("mounts").unwrap());
    let (eng, gs) = (get("engagement").unwrap(), get("gearset").unwrap());
    let (dl, ch, br) = (
        get("driveline").unwrap(),
        get("chassis").unwrap(),
        get("brakes").unwrap(),
    );
    let automatic = gs.kind == "Lepelletier6";
    dct::check_pairing(eng, gs)?;
    let transverse = template == "front_wheel_drive";
    // Engine and mounts.
    b.element(
        "engine",
        "Engine",
        engine.line,
        engine.item.entries(),
        &[],
        &[("pedal", text(engine.line, "pedal"))],
    );
    b.element(
        "mounts",
        "PowertrainMount",
        mounts.line,
        mounts.item.entries(),
        &[],
        &[],
    );
    let l = mounts.line;
    b.connect(l, &["engine.support", "mounts.block"]);
    let axis = if transverse {
        "chassis.pitch"
    } else {
        "chassis.roll"
    };
    b.connect(l, &["mounts.body", axis]);
    b.element("chassis", "Chassis", ch.line, ch.item.entries(), &[], &[]);
    // the driveline first: its ratio sets the gearset's speeds for a start at speed
    let f_in = match template.as_str() {
        "front_engine_rwd" => driveline_axle(dl, b, Axle::Rear, true, Reaction::Body)?,
        "mid_engine_rwd" => driveline_axle(dl, b, Axle::Rear, false, Reaction::Powertrain)?,
        "front_wheel_drive" => driveline_axle(dl, b, Axle::Front, false, Reaction::Transverse)?,
        _ => four_wheel_drive(dl, b)?,
    };
    transmission((engine, eng, gs, get("gear_selection")), ch, b, f_in)?;
    brakes(br, b)?;
    if let Some((v, line)) = start {
        start_speeds(&ch.item, b, v, line)?;
    }
    let selection = get("gear_selection").map(|s| s.kind.as_str());
    let mut outputs = default_outputs(&eng.kind);
    match selection {
        Some("DCTController") => outputs.extend(CONTROLLER_OUTPUTS.iter().map(|s| s.to_string())),
        Some("ATController") => {
            outputs.extend(AT_OUTPUTS.iter().map(|s| s.to_string()));
            // the shift elements' slips, for the shift metrics' element energy
            outputs.extend(
                lepelletier::ELEMENTS
                    .iter()
                    .map(|x| format!("gearset_{x}.w_rel")),
            );
            if eng.item.has("lockup") {
                outputs.push("engagement_lockup.tau".into());
            }
        }
        _ => {}
    }
    if automatic {
        // the shift elements' torques (docs/vehicle-templates.md)
        outputs.extend(
            lepelletier::ELEMENTS
                .iter()
                .map(|x| format!("gearset_{x}.tau")),
        );
    }
    Ok((vname, outputs))
}

/// The engagement, gearset and gear selection slots: the dual-clutch transmission (dct.rs), the
/// six-speed automatic (lepelletier.rs) or a fixed gear, each behind its engagement device.
/// `f_in`: the gearset output's speed per unit wheel speed; the engine's follows from the gear
/// (none in neutral: the engine keeps its own start).
fn transmission(
    (engine, eng, gs, sel): (&Slot, &Slot, &Slot, Option<&Slot>),
    ch: &Slot,
    b: &mut Builder,
    f_in: f64,
) -> Result<()> {
    let f_engine = match gs.kind.as_str() {
        "DualClutchGearset" => {
            let r_wheel = wheel_radius(&ch.item)?;
            dct::expand((eng, gs, sel), b, (f_in, r_wheel))?
        }
        "Lepelletier6" => {
            let car = Car {
                engine,
                engagement: eng,
                f_out: f_in,
                r_wheel: wheel_radius(&ch.item)?,
            };
            let f = lepelletier::expand(gs, sel, b, &car)?;
            // the transmission controller applies the lock-up clutch, else the driver's demand
            let controlled = sel.is_some_and(|s| s.kind == "ATController");
            engagement(eng, b, controlled.then_some(LOCKUP_SIGNAL))?;
            f
        }
        _ => {
            if let Some(sel) = sel {
                // The hook where shift logic will go; with a fixed gearset it selects nothing.
                sel.item.opt_f64("gear")?;
                sel.item.finish(&["type"])?;
            }
            let f = fixed_gear(gs, b, f_in)?;
            engagement(eng, b, None)?;
            Some(f)
        }
    };
    if let Some(f) = f_engine {
        b.speeds.push(("engine".into(), f));
    }
    Ok(())
}

/// The outputs of an experiment that lists none, for the engagement device `kind`.
/// The transmission controller's default outputs (docs/dct.md).
const CONTROLLER_OUTPUTS: [&str; 6] = [
    "gear_selection.gear",
    "gear_selection.target",
    "gear_selection.phase",
    "gear_selection.demand_K1",
    "gear_selection.demand_K2",
    "gear_selection.torque_factor",
];

/// The automatic's controller's default outputs (docs/automatic.md).
const AT_OUTPUTS: [&str; 12] = [
    "gear_selection.gear",
    "gear_selection.target",
    "gear_selection.phase",
    "gear_selection.lockup",
    "gear_selection.kickdown",
    "gear_selection.torque_factor",
    "gear_selection.demand_A",
    "gear_selection.demand_B",
    "gear_selection.demand_C",
    "gear_selection.demand_D",
    "gear_selection.demand_E",
    "gear_selection.demand_lockup",
];

fn default_outputs(kind: &str) -> Vec<String> {
    let input: &[&str] = match kind {
        "DualClutch" => &["gearset_in1.w", "gearset_in2.w"],
        _ => &["gearset_in.w"],
    };
    let engagement: &[&str] = match kind {
        "TorqueConverter" => &[],
        "DualClutch" => &[
            "engagement_K1.tau",
            "engagement_K1.w_rel",
            "engagement_K2.tau",
            "engagement_K2.w_rel",
        ],
        _ => &["engagement.tau", "engagement.w_rel"],
    };
    let chassis = [
        "chassis.v",
        "chassis.a",
        "chassis.pitch_angle",
        "chassis.Fz_front",
        "chassis.Fz_rear",
    ];
    ["pedal.y", "brake.y", "clutch.y", "engine.w", "engine.tau"]
        .iter()
        .chain(input)
        .chain(chassis.iter())
        .chain(engagement)
        .map(|s| s.to_string())
        .collect()
}

/// The chassis slot's wheel radius `r_wheel` (m), or the chassis' default.
fn wheel_radius(ch: &Item) -> Result<f64> {
    Ok(ch
        .opt_f64("r_wheel")?
        .unwrap_or(crate::elements::chassis::Params::default().r))
}

/// `[experiment] v_start` (m/s): the car rolls at this speed in gear with the engagement
/// device closed: body, hubs and wheels (the chassis' `v_start`), and every driveline body and
/// the engine at `v / r_wheel` times its ratio to the wheels (an element's own `w_start` wins).
fn start_speeds(ch: &Item, b: &mut Builder, v: f64, line: usize) -> Result<()> {
    let omega = v / wheel_radius(ch)?;
    for g in b.elements.iter_mut() {
        let name = match &g.entries[0].2.v {
            V::Str(n) => n.clone(),
            _ => continue,
        };
        let (key, val) = if name == "chassis" {
            ("v_start", v)
        } else if let Some((_, f)) = b.speeds.iter().find(|(n, _)| *n == name) {
            ("w_start", f * omega)
        } else {
            continue;
        };
        if !g.entries.iter().any(|(k, _, _)| k == key) {
            g.entries.push((key.to_string(), line, num(line, val)));
        }
    }
    Ok(())
}

fn slot<'a>(
    doc: &'a Entries,
    file: &'a str,
    v: &Item,
    template: &str,
    key: &'a str,
    kinds: &[&str],
    required: bool,
) -> Result<Option<Slot<'a>>> {
    let Some(item) = section(doc, key, file)? else {
        if !required {
            return Ok(None);
        }
        return Err(v
            .err(
                Some("template"),
                format!(
                    "template '{template}' has an empty slot '{key}': add a [{key}] table with type = {}",
                    kinds.join(" | ")
                ),
            )
            .with_element(key));
    };
    let mut item = item;
    item.name = key.to_string();
    let kind = item.req_str("type")?;
    if !kinds.contains(&kind.as_str()) {
        return Err(item.err(
            Some("type"),
            format!(
                "slot '{key}' takes an element of type {}, not '{kind}'",
                kinds.join(" | ")
            ),
        ));
    }
    let line = item.line;
    Ok(Some(Slot { item, kind, line }))
}

/// The engagement device between the crank and the gearset input; `lockup_signal`: the
/// converter's lock-up pressure from this signal (a transmission controller's), else from the
/// driver's clutch demand.
fn engagement(s: &Slot, b: &mut Builder, lockup_signal: Option<&str>) -> Result<()> {
    let l = s.line;
    match s.kind.as_str() {
        "Clutch" => {
            b.element(
                "engagement",
                "Clutch",
                l,
                s.item.entries(),
                &[],
                &[("f_normalized", text(l, "clutch"))],
            );
        }
        "WetClutch" => {
            // clutch demand 1 = p_max (Pa)
            b.demand_pressure("engagement_pressure", s.item.positive("p_max")?, l);
            b.element(
                "engagement",
                "WetClutch",
                l,
                s.item.entries(),
                &["p_max"],
                &[("pressure", text(l, "engagement_pressure"))],
            );
        }
        _ => {
            b.element(
                "engagement",
                "TorqueConverter",
                l,
                s.item.entries(),
                &["lockup"],
                &[],
            );
            if let Some(lu) = s.item.sub("lockup")? {
                lockup(&lu, b, lockup_signal)?;
            }
            let dynamic = s.item.opt_str("model")?.as_deref() == Some("dynamic");
            b.connect(l, &["engine.flange", "engagement.impeller"]);
            b.connect(l, &["engagement.turbine", "gearset_in.flange_a"]);
            b.connect(l, &["engagement.housing", "mounts.block"]);
            if dynamic {
                // the stator's freewheel to the housing (a pure freewheel)
                b.element(
                    "engagement_freewheel",
                    "OneWayClutch",
                    l,
                    &[],
                    &[],
                    &[("fn_max", num(l, 1.0)), ("f_normalized", num(l, 0.0))],
                );
                b.connect(l, &["mounts.block", "engagement_freewheel.flange_a"]);
                b.connect(l, &["engagement_freewheel.flange_b", "engagement.stator"]);
            }
            return Ok(());
        }
    }
    b.connect(l, &["engine.flange", "engagement.flange_a"]);
    b.connect(l, &["engagement.flange_b", "gearset_in.flange_a"]);
    Ok(())
}

/// A converter's lock-up clutch `lockup = { p_max = ..., <LockupClutch keys> }` between the
/// crank and the gearbox input, applied by `signal` (Pa: a transmission controller's) or else
/// by the driver's clutch demand: pressure = `p_max` x demand (signal
/// `engagement_lockup_pressure`).
fn lockup(lu: &Item, b: &mut Builder, signal: Option<&str>) -> Result<()> {
    let l = lu.line;
    let p_max = lu.positive("p_max")?;
    let pressure = match signal {
        Some(sig) => sig.to_string(),
        None => {
            b.demand_pressure("engagement_lockup_pressure", p_max, l);
            "engagement_lockup_pressure".to_string()
        }
    };
    b.element(
        "engagement_lockup",
        "LockupClutch",
        l,
        lu.entries(),
        &["p_max"],
        &[("pressure", text(l, &pressure))],
    );
    b.connect(l, &["engine.flange", "engagement_lockup.flange_a"]);
    b.connect(l, &["engagement_lockup.flange_b", "gearset_in.flange_a"]);
    Ok(())
}

/// `FixedGear`: input shaft inertia, ideal gear (support: the gear case), output inertia.
/// `f_out`: the output's speed per unit wheel speed; returns the input's.
fn fixed_gear(s: &Slot, b: &mut Builder, f_out: f64) -> Result<f64> {
    let l = s.line;
    let ratio = s.item.req_f64("ratio")?;
    let j_in = s.item.positive("J_input")?;
    let j_out = s.item.positive("J_output")?;
    s.item.finish(&["type"])?;
    b.inertia("gearset_in", (j_in, line_of(&s.item, "J_input")));
    b.element(
        "gearset",
        "IdealGear",
        l,
        &[],
        &[],
        &[("ratio", num(line_of(&s.item, "ratio"), ratio))],
    );
    b.inertia("gearset_out", (j_out, line_of(&s.item, "J_output")));
    b.connect(l, &["gearset_in.flange_b", "gearset.flange_a"]);
    b.connect(l, &["gearset.flange_b", "gearset_out.flange_a"]);
    b.connect(l, &["gearset.support", "mounts.block"]);
    b.speeds.push(("gearset_out".into(), f_out));
    b.speeds.push(("gearset_in".into(), ratio * f_out));
    Ok(ratio * f_out)
}

pub(super) fn line_of(item: &Item, key: &str) -> usize {
    item.entries()
        .iter()
        .find(|(k, _, _)| k == key)
        .map_or(item.line, |(_, l, _)| *l)
}

#[derive(Clone, Copy)]
enum Axle {
    Front,
    Rear,
}

/// Where a final drive's reactions go. With the axle's `diff_mount` (Body and Powertrain only:
/// [`crown_axis`]) the crown axis is the housing's own body on its mount instead of the body's
/// pitch axis; the pinion axis stays where it is.
#[derive(Clone, Copy)]
enum Reaction {
    /// Body-mounted bevel drive: pinion axis on the body's roll, crown axis on its pitch.
    Body,
    /// Transaxle: pinion axis in the powertrain body, crown axis on the body's pitch.
    Powertrain,
    /// Transverse spur final drive in the powertrain body (which sits on the pitch axis).
    Transverse,
}

/// The flange the crown wheel's reaction and the differential's speed reference go to: the
/// body's pitch axis (rigid, without `diff_mount`), or the housing of an elastically mounted
/// final drive, `diff_mount = { c = N m/rad, d = N m s/rad, J = kg m^2 }` (all three required;
/// docs/vehicle-templates.md, "Elastically mounted differentials"). The housing `{p}_housing`
/// (Inertia `J` about the axle axis) hangs on `{p}_mount` (SpringDamper `c`, `d`, flange_a on
/// the body's pitch axis, flange_b on the housing): in the pitch flange's sense (the sense of
/// the forward-rolling wheels), `psi = phi_housing - phi_pitch` (`{p}_mount.phi_rel`),
///
/// ```text
/// tau_m = c psi + d psi'                     +tau_m on the body's pitch axis, -tau_m on the housing
/// J w_h' = -T_crown - tau_m                  w_h = w_pitch + psi', T_crown: the bevel's torque on the crown
/// (w_pinion - w_sa) = i (w_crown - w_h)      the bevel's kinematics, crown speed relative to the housing
/// static: psi = -T_crown / c                 a drive torque winds the housing back (pinion nose up)
/// ```
///
/// Modelled: the housing's rotation about the axle (pitch) axis, on which the crown's
/// reaction, `i` times the pinion's, acts. Not modelled (assumption): its roll about the pinion
/// axis, so the pinion's reaction stays on `w_sa` (the body's roll axis, or the powertrain of
/// the transaxle), and its translations. A transverse spur drive sits in the gear case on the
/// powertrain mounts, so it takes no `diff_mount`.
fn crown_axis(it: &Item, b: &mut Builder, p: &str, reaction: Reaction) -> Result<String> {
    let Some(m) = it.sub("diff_mount")? else {
        return Ok("chassis.pitch".into());
    };
    if let Reaction::Transverse = reaction {
        let msg = "front_wheel_drive takes no diff_mount: its spur final drive sits in the gear \
                   case, on the powertrain mounts ([mounts])";
        return Err(it.err(Some("diff_mount"), msg));
    }
    let c = m.positive("c")?;
    let d = m.req_f64("d")?;
    if d < 0.0 {
        return Err(m.err(Some("d"), format!("must be >= 0, found {d}")));
    }
    let j = (m.positive("J")?, line_of(&m, "J"));
    m.finish(&[])?;
    let (housing, mount, l) = (format!("{p}_housing"), format!("{p}_mount"), m.line);
    b.inertia(&housing, j);
    let law = [
        ("c", num(line_of(&m, "c"), c)),
        ("d", num(line_of(&m, "d"), d)),
    ];
    b.element(&mount, "SpringDamper", l, &[], &[], &law);
    b.connect(l, &["chassis.pitch", &format!("{mount}.flange_a")]);
    b.connect(
        l,
        &[&format!("{mount}.flange_b"), &format!("{housing}.flange_a")],
    );
    Ok(format!("{housing}.flange_b"))
}

/// One axle: optional propshaft, final drive, open differential, half-shafts to the wheels.
/// `p` prefixes the element names; the axle's keys are read from the slot (or its `front`
/// and `rear` sub-tables for four-wheel drive). Returns the wheel flanges.
fn driveline_axle(
    s: &Slot,
    b: &mut Builder,
    axle: Axle,
    propshaft: bool,
    reaction: Reaction,
) -> Result<f64> {
    let p = "driveline";
    let f = axle_from(
        &s.item,
        b,
        p,
        "gearset_out.flange_b",
        axle,
        propshaft,
        reaction,
    )?;
    s.item.finish(&["type"])?;
    Ok(f)
}

fn axle_from(
    it: &Item,
    b: &mut Builder,
    p: &str,
    input: &str,
    axle: Axle,
    propshaft: bool,
    reaction: Reaction,
) -> Result<f64> {
    let l = it.line;
    let mut from = input.to_string();
    if propshaft {
        let ps = it.sub("propshaft")?.ok_or_else(|| {
            it.err(None, "missing the propshaft: propshaft = { c = ..., d = ... } (a SpringDamper, or type = \"Shaft\")")
                .with_key("propshaft")
        })?;
        let kind = ps.opt_str("type")?.unwrap_or_else(|| "SpringDamper".into());
        b.element(&format!("{p}_prop"), &kind, ps.line, ps.entries(), &[], &[]);
        b.connect(l, &[&from, &format!("{p}_prop.flange_a")]);
        b.inertia(
            &format!("{p}_pinion"),
            (it.positive("J_pinion")?, line_of(it, "J_pinion")),
        );
        b.connect(
            l,
            &[
                &format!("{p}_prop.flange_b"),
                &format!("{p}_pinion.flange_a"),
            ],
        );
        from = format!("{p}_pinion.flange_b");
    }
    let ratio = it.req_f64("final_drive")?;
    if ratio == 0.0 {
        return Err(it.err(Some("final_drive"), "must not be 0"));
    }
    if propshaft {
        b.speeds.push((format!("{p}_pinion"), ratio));
    }
    let rl = line_of(it, "final_drive");
    let fd = format!("{p}_fd");
    let crown = crown_axis(it, b, p, reaction)?;
    match reaction {
        Reaction::Transverse => {
            b.element(&fd, "IdealGear", rl, &[], &[], &[("ratio", num(rl, ratio))]);
            b.connect(l, &[&format!("{fd}.support"), "mounts.block"]);
        }
        Reaction::Body | Reaction::Powertrain => {
            b.element(&fd, "BevelGear", rl, &[], &[], &[("ratio", num(rl, ratio))]);
            let pinion_axis = match reaction {
                Reaction::Body => "chassis.roll",
                _ => "mounts.block",
            };
            b.connect(l, &[&format!("{fd}.support_a"), pinion_axis]);
            b.connect(l, &[&format!("{fd}.support_b"), &crown]);
        }
    }
    b.connect(l, &[&from, &format!("{fd}.flange_a")]);
    let carrier = format!("{p}_carrier");
    b.inertia(
        &carrier,
        (it.positive("J_carrier")?, line_of(it, "J_carrier")),
    );
    b.connect(
        l,
        &[&format!("{fd}.flange_b"), &format!("{carrier}.flange_a")],
    );
    let diff = format!("{p}_diff");
    b.element(&diff, "Differential", l, &[], &[], &[]);
    b.connect(
        l,
        &[&format!("{carrier}.flange_b"), &format!("{diff}.carrier")],
    );
    let j_side = (it.positive("J_side")?, line_of(it, "J_side"));
    let hs = it.sub("halfshaft")?.ok_or_else(|| {
        it.err(None, "missing the half-shafts: halfshaft = { c = ..., d = ... } (a SpringDamper, or type = \"Shaft\"; both sides alike)")
            .with_key("halfshaft")
    })?;
    let kind = hs.opt_str("type")?.unwrap_or_else(|| "SpringDamper".into());
    let (wl, wr) = match axle {
        Axle::Front => ("chassis.wheel_fl", "chassis.wheel_fr"),
        Axle::Rear => ("chassis.wheel_rl", "chassis.wheel_rr"),
    };
    for (side, member, wheel) in [("left", "side_a", wl), ("right", "side_b", wr)] {
        let sg = format!("{p}_side_{side}");
        let h = format!("{p}_half_{side}");
        b.inertia(&sg, j_side);
        b.element(&h, &kind, hs.line, hs.entries(), &[], &[]);
        b.connect(l, &[&format!("{diff}.{member}"), &format!("{sg}.flange_a")]);
        b.connect(l, &[&format!("{sg}.flange_b"), &format!("{h}.flange_a")]);
        b.connect(l, &[&format!("{h}.flange_b"), wheel]);
    }
    // the differential's speed outputs are relative to the crown axis' housing
    b.connect(l, &[&format!("{diff}.support"), &crown]);
    b.speeds.push((carrier, 1.0));
    for side in ["left", "right"] {
        b.speeds.push((format!("{p}_side_{side}"), 1.0));
    }
    Ok(ratio)
}

/// Four-wheel drive: gearset -> centre differential (`torque_split` to the front) -> front
/// and rear axles (`front = {...}`, `rear = {...}`, each like a rear-drive driveline).
fn four_wheel_drive(s: &Slot, b: &mut Builder) -> Result<f64> {
    let it = &s.item;
    let l = s.line;
    let split = it.req_f64("torque_split")?;
    let sl = line_of(it, "torque_split");
    let j_out = (it.positive("J_transfer")?, line_of(it, "J_transfer"));
    b.element(
        "driveline_centre",
        "CentreDifferential",
        sl,
        &[],
        &[],
        &[("torque_split", num(sl, split))],
    );
    b.connect(l, &["gearset_out.flange_b", "driveline_centre.carrier"]);
    b.connect(l, &["driveline_centre.support", "mounts.block"]);
    let mut f_centre = 0.0;
    for (key, member, axle) in [
        ("front", "front", Axle::Front),
        ("rear", "rear", Axle::Rear),
    ] {
        let ax = it.sub(key)?.ok_or_else(|| {
            it.err(None, format!("missing the {key} axle: {key} = {{ final_drive = ..., propshaft = {{...}}, halfshaft = {{...}}, J_pinion, J_carrier, J_side }}"))
                .with_key(key)
        })?;
        let t = format!("driveline_{key}_out");
        b.inertia(&t, j_out);
        b.connect(
            l,
            &[
                &format!("driveline_centre.{member}"),
                &format!("{t}.flange_a"),
            ],
        );
        let f = axle_from(
            &ax,
            b,
            &format!("driveline_{key}"),
            &format!("{t}.flange_b"),
            axle,
            true,
            Reaction::Body,
        )?;
        ax.finish(&[])?;
        b.speeds.push((t, f));
        // w_c = a w_f + (1 - a) w_r
        f_centre += if key == "front" { split } else { 1.0 - split } * f;
    }
    it.finish(&["type"])?;
    Ok(f_centre)
}

/// `WheelBrakes`: a WheelBrake per wheel from `front = {...}` and `rear = {...}`, applied by
/// the driver's brake demand, callipers reacting on the body's pitch axis.
fn brakes(s: &Slot, b: &mut Builder) -> Result<()> {
    let it = &s.item;
    for (key, wheels) in [("front", ["fl", "fr"]), ("rear", ["rl", "rr"])] {
        let sub = it.sub(key)?.ok_or_else(|| {
            it.err(None, format!("missing the {key} brakes: {key} = {{ p_max = ..., A_piston = ..., mu = ..., r_eff = ... }}"))
                .with_key(key)
        })?;
        for w in wheels {
            let n = format!("brake_{w}");
            b.element(
                &n,
                "WheelBrake",
                sub.line,
                sub.entries(),
                &[],
                &[("pedal", text(sub.line, "brake"))],
            );
            b.connect(
                s.line,
                &[&format!("{n}.flange"), &format!("chassis.wheel_{w}")],
            );
            b.connect(s.line, &[&format!("{n}.support"), "chassis.pitch"]);
        }
    }
    it.finish(&["type"])?;
    Ok(())
}
