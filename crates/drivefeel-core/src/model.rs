//! Compile a model file into a [`System`]: sections, signals, elements, connections,
//! elimination, outputs and the initial state.

use crate::elements;
use crate::elements::friction;
use crate::elements::lossy_gear::{self, LossyGear};
use crate::error::{Error, Result};
use crate::hybrid::{OutputSrc, System, SystemParts};
use crate::network::{NetBuilder, Row};
use crate::signals::{self, Signals};
use crate::spec::{parse_document, section, table_entries, Entries, Item, SVal, V};
use crate::vehicle;
use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone)]
pub struct Settings {
    pub start_time: f64,
    pub stop_time: f64,
    pub output_interval: f64,
    pub rtol: f64,
    pub atol: f64,
    pub energy_audit: bool,
    pub max_steps: usize,
    pub method: Method,
    /// The largest result a run may hold in memory (MB of 8-byte samples, estimated from the
    /// output grid before the run): beyond it the run is refused, not started.
    pub max_output_mb: f64,
}

/// Default of `[simulation] max_output_mb`: 2 GB of result columns (a quarter of a billion
/// samples), far beyond what a launch needs and well inside a workstation's memory.
pub const MAX_OUTPUT_MB: f64 = 2048.0;

/// The integration method (`[simulation] method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The project's BDF (`bdf.rs`: variable order 1-5 NDF, sparse finite-difference
    /// Jacobian, banded LU): the default, for every model.
    Bdf,
    /// diffsol's BDF (`integrator.rs`, dense Jacobian and LU): the reference the project's
    /// BDF was checked against. Only with the cargo feature `diffsol`.
    #[cfg(feature = "diffsol")]
    DiffsolBdf,
    /// Dormand-Prince 5(4) explicit Runge-Kutta (`dopri.rs`): for non-stiff models only.
    Dopri5,
}

/// A table as the file gave it: its header line and its entries (key, line, value).
pub type MetricsTable = (usize, Vec<(String, usize, SVal)>);

pub struct Compiled {
    pub name: String,
    pub file: String,
    pub description: String,
    pub settings: Settings,
    /// The compiled system; each run clones it (behind a mutex so that a model can be shared
    /// between threads: the system holds its rhs workspace in a `RefCell`).
    pub system: std::sync::Mutex<System>,
    pub u0: Vec<f64>,
    /// An experiment's `[metrics]` table, which the Python layer checks: its line and its
    /// entries (key, line, value), so that its errors name them like every other table's.
    pub metrics_table: Option<MetricsTable>,
    /// Whether the file is an experiment (`[experiment] vehicle = ...`).
    pub experiment: bool,
}

const SECTIONS: &[&str] = &["model", "simulation", "network", "element", "signal"];
/// Sections of an experiment file (`[metrics]` is read by the Python layer).
const EXPERIMENT_SECTIONS: &[&str] = &[
    "experiment",
    "driver",
    "simulation",
    "metrics",
    "network",
    "element",
    "signal",
];

/// The tables of an array-of-tables section (`[[element]]`), each with its line.
fn table_array<'a>(doc: &'a Entries, key: &str, file: &str) -> Result<Vec<(usize, &'a Entries)>> {
    let Some((_, line, v)) = doc.iter().find(|(k, _, _)| k == key) else {
        return Ok(vec![]);
    };
    let V::Arr(items) = &v.v else {
        return Err(Error::model(format!(
            "'{key}' must be an array of tables: write [[{key}]]"
        ))
        .with_file(file)
        .with_line(*line));
    };
    items
        .iter()
        .map(|it| {
            table_entries(it).map(|t| (it.line, t)).ok_or_else(|| {
                Error::model(format!(
                    "each '{key}' entry must be a table: write [[{key}]]"
                ))
                .with_file(file)
                .with_line(it.line)
            })
        })
        .collect()
}

/// The tables a template generated (each from its own file), then the file's own `[[key]]`
/// tables: (file, line, entries).
fn tables<'a>(
    generated: &'a [vehicle::GenItem],
    doc: &'a Entries,
    key: &str,
    file: &'a str,
) -> Result<Vec<(&'a str, usize, &'a Entries)>> {
    let mut v: Vec<(&str, usize, &Entries)> = generated
        .iter()
        .map(|g| (g.file.as_str(), g.line, g.entries.as_slice()))
        .collect();
    v.extend(
        table_array(doc, key, file)?
            .into_iter()
            .map(|(l, t)| (file, l, t)),
    );
    Ok(v)
}

fn named_item<'a>(
    file: &'a str,
    section: &'a str,
    line: usize,
    t: &'a Entries,
) -> Result<(Item<'a>, String)> {
    let mut item = Item::new(file, section, line, t);
    let name = item.req_str("name")?;
    if name.is_empty() || name.contains('.') || name.contains(char::is_whitespace) {
        return Err(item.err(
            Some("name"),
            format!("'{name}' is not a valid name (no dots, no spaces, not empty)"),
        ));
    }
    item.name = name;
    let kind = item.req_str("type")?;
    Ok((item, kind))
}

pub fn compile(src: &str, file: &str) -> Result<Compiled> {
    let doc = parse_document(src, file)?;
    // An experiment names a vehicle file whose template expands into elements (vehicle.rs).
    let exp = match doc.iter().any(|(k, _, _)| k == "experiment") {
        true => Some(vehicle::expand(&doc, file)?),
        false => None,
    };
    let known = if exp.is_some() {
        EXPERIMENT_SECTIONS
    } else {
        SECTIONS
    };
    for (k, line, _) in &doc {
        if !known.contains(&k.as_str()) {
            return Err(Error::model(format!(
                "unknown section '{k}' (expected one of: {})",
                known.join(", ")
            ))
            .with_file(file)
            .with_line(*line)
            .with_key(k));
        }
    }
    let experiment = exp.is_some();
    let metrics_table = match exp {
        Some(_) => section(&doc, "metrics", file)?.map(|m| (m.line, m.entries().to_vec())),
        None => None,
    };
    let (name, description) = match section(&doc, "model", file)? {
        Some(m) => {
            let n = m.opt_str("name")?.unwrap_or_default();
            let d = m.opt_str("description")?.unwrap_or_default();
            m.finish(&[])?;
            (n, d)
        }
        None => match &exp {
            Some(x) => (x.name.clone(), x.description.clone()),
            None => (String::new(), String::new()),
        },
    };
    let sim = section(&doc, "simulation", file)?.ok_or_else(|| {
        Error::model("missing [simulation] section (stop_time, output_interval, ...)")
            .with_file(file)
            .with_line(1)
    })?;
    let settings = parse_settings(&sim)?;
    let outputs_req = sim.opt_str_list("outputs")?.unwrap_or_default();
    let outputs_line = doc
        .iter()
        .find(|(k, _, _)| k == "simulation")
        .map(|(_, l, _)| *l)
        .unwrap_or(1);
    let outputs_line = sim_key_line(&doc, "outputs").unwrap_or(outputs_line);
    sim.finish(&[])?;

    // Signals first: elements refer to them by name.
    let mut defs = Vec::new();
    let mut seen: Vec<String> = Vec::new();
    let gen_signals = exp.as_ref().map_or(&[][..], |x| &x.signals);
    for (sfile, line, t) in tables(gen_signals, &doc, "signal", file)? {
        let (item, kind) = named_item(sfile, "signal", line, t)?;
        if seen.contains(&item.name) {
            return Err(item.err(Some("name"), format!("duplicate name '{}'", item.name)));
        }
        seen.push(item.name.clone());
        defs.push(signals::parse_signal(&item, &kind)?);
    }
    let sigs = Signals::build(defs, file)?;

    let mut net = NetBuilder::new(file);
    let mut elem_lines: Vec<(String, &str, usize)> = Vec::new();
    // Errors found after parsing (network, initial state) name an element: give its file
    // (an experiment's elements come from its vehicle file) and line.
    let locate = |mut e: Error, lines: &[(String, &str, usize)]| match (&e.element, e.line) {
        (Some(el), None) => match lines.iter().find(|(n, _, _)| n == el) {
            Some((_, f, l)) => {
                e.file = Some(f.to_string());
                e.with_line(*l)
            }
            None => e,
        },
        _ => e,
    };
    let mut els: Vec<Box<dyn elements::Element>> = Vec::new();
    let mut frs: Vec<friction::Friction> = Vec::new();
    let mut gears: Vec<LossyGear> = Vec::new();
    let gen_elements = exp.as_ref().map_or(&[][..], |x| &x.elements);
    for (efile, line, t) in tables(gen_elements, &doc, "element", file)? {
        let (item, kind) = named_item(efile, "element", line, t)?;
        elem_lines.push((item.name.clone(), efile, line));
        if seen.contains(&item.name) {
            return Err(item.err(
                Some("name"),
                format!(
                    "duplicate name '{}' (element and signal names share one namespace)",
                    item.name
                ),
            ));
        }
        seen.push(item.name.clone());
        if let Some(mut f) = friction::parse(&kind, &item, &mut net, &sigs)? {
            // a lock-up clutch's torsional damper is an element of its own (`<name>.damper`)
            els.extend(
                f.damper
                    .take()
                    .map(|d| Box::new(d) as Box<dyn elements::Element>),
            );
            frs.push(f);
        } else if let Some(g) = lossy_gear::parse(&kind, &item, &mut net)? {
            // an ideal one is eliminated like IdealGear; it keeps no run-time part
            gears.extend(g);
        } else if let Some(e) = elements::parse(&kind, &item, &mut net, &sigs)? {
            els.push(e);
        } else {
            return Err(item.err(
                Some("type"),
                format!(
                    "unknown element type '{kind}' (known: {})",
                    KNOWN_TYPES.join(", ")
                ),
            ));
        }
    }
    if let Some(x) = &exp {
        for (names, line) in &x.connections {
            net.connect(names, *line).map_err(|mut e| {
                e.file = Some(x.vehicle_file.clone());
                e
            })?;
        }
    }
    if let Some(nw) = section(&doc, "network", file)? {
        let conns = network_connections(&doc, file)?;
        for (names, line) in conns {
            net.connect(&names, line)?;
        }
        nw.finish(&["connections"])?;
    }
    let network = net.finish().map_err(|e| locate(e, &elem_lines))?;
    // what each element reads and loads: the structure of the Jacobian
    network.take_touched();
    let mut deps = Vec::with_capacity(els.len() + frs.len());
    for e in els.iter_mut() {
        e.bind(&network);
        deps.push(network.take_touched());
    }
    for f in frs.iter_mut() {
        f.bind(&network);
        deps.push(network.take_touched());
        if f.g.idx.is_empty() {
            let e = Error::model(
                "its two sides are on the same body or both fixed, so it can never slip: connect its flanges to different bodies",
            )
            .with_file(file)
            .with_element(&f.name);
            return Err(locate(e, &elem_lines));
        }
    }
    for g in gears.iter_mut() {
        g.bind(&network);
    }
    let meshes: Vec<(&str, DVector<f64>)> = gears
        .iter()
        .map(|g| (g.name.as_str(), g.mesh.to_dense(network.n())))
        .collect();
    let u0 =
        initial_speeds(&els, &meshes, network.n(), file).map_err(|e| locate(e, &elem_lines))?;

    // Outputs: resolve names, allocate integrated angles on request.
    let mut probes: Vec<(Row, f64)> = Vec::new();
    let mut outputs: Vec<(String, OutputSrc)> = Vec::new();
    let want: Vec<String> = if let (true, Some(x)) = (outputs_req.is_empty(), &exp) {
        x.outputs.clone()
    } else if outputs_req.is_empty() {
        default_outputs(&els, &frs, &gears)
    } else {
        outputs_req
    };
    for o in want {
        let at_outputs = |m: String| {
            Error::model(m)
                .with_file(file)
                .with_line(outputs_line)
                .with_key("outputs")
        };
        if outputs.iter().any(|(n, _)| *n == o) {
            return Err(at_outputs(format!("'{o}' is listed twice")));
        }
        let src = resolve_output(&o, &els, &frs, &gears, &sigs, &mut probes).map_err(at_outputs)?;
        outputs.push((o, src));
    }
    let mut system = System::new(SystemParts {
        elements: els,
        frictions: frs,
        gears,
        signals: sigs,
        mass: network.mass.clone(),
        minv: network.mass_inv.clone(),
        probes,
        energy_audit: settings.energy_audit,
        dof_names: network.dof_names.clone(),
        deps,
    });
    system.set_outputs(outputs);
    Ok(Compiled {
        file: file.to_string(),
        name,
        description,
        settings,
        system: std::sync::Mutex::new(system),
        u0,
        metrics_table,
        experiment,
    })
}

pub const KNOWN_TYPES: &[&str] = &[
    "Inertia",
    "Mass",
    "Fixed",
    "IdealGear",
    "BevelGear",
    "Planetary",
    "Ravigneaux",
    "Differential",
    "CentreDifferential",
    "Spring",
    "Damper",
    "SpringDamper",
    "ElastoBacklash",
    "Shaft",
    "Torque",
    "ConstantTorque",
    "QuadraticSpeedDependentTorque",
    "LinearSpeedDependentTorque",
    "Force",
    "ConstantForce",
    "Clutch",
    "Brake",
    "OneWayClutch",
    "BearingFriction",
    "WetClutch",
    "LockupClutch",
    "WheelBrake",
    "LossyGear",
    "Gearbox",
    "TorqueConverter",
    "Engine",
    "PowertrainMount",
    "Chassis",
    "Translational.Brake",
    "Translational.Spring",
    "Translational.Damper",
    "Translational.SpringDamper",
    "Translational.Fixed",
];

fn sim_key_line(doc: &Entries, key: &str) -> Option<usize> {
    let (_, _, v) = doc.iter().find(|(k, _, _)| k == "simulation")?;
    table_entries(v)?
        .iter()
        .find(|(k, _, _)| k == key)
        .map(|(_, l, _)| *l)
}

fn parse_settings(sim: &Item) -> Result<Settings> {
    let start_time = sim.f64_or("start_time", 0.0)?;
    let stop_time = sim.req_f64("stop_time")?;
    if stop_time <= start_time {
        return Err(sim.err(
            Some("stop_time"),
            format!("must be after start_time = {start_time}, found {stop_time}"),
        ));
    }
    let output_interval = match sim.opt_f64("output_interval")? {
        Some(x) if x <= 0.0 => {
            return Err(sim.err(Some("output_interval"), format!("must be > 0, found {x}")))
        }
        Some(x) => x,
        None => (stop_time - start_time) / 500.0,
    };
    if (stop_time - start_time) / output_interval > 5e7 {
        return Err(sim.err(
            Some("output_interval"),
            "more than 5e7 output points: choose a larger interval",
        ));
    }
    let rtol = sim.f64_or("rtol", 1e-6)?;
    let atol = sim.f64_or("atol", 1e-8)?;
    for (k, v) in [("rtol", rtol), ("atol", atol)] {
        if !(v > 0.0 && v < 1.0) {
            return Err(sim.err(Some(k), format!("must be in (0, 1), found {v}")));
        }
    }
    let max_output_mb = sim.positive_or("max_output_mb", MAX_OUTPUT_MB)?;
    let max_steps = sim.f64_or("max_steps", 1e6)?;
    if max_steps < 1.0 {
        return Err(sim.err(Some("max_steps"), "must be >= 1"));
    }
    let method = match sim.opt_str("method")?.as_deref() {
        None | Some("bdf") => Method::Bdf,
        Some("dopri5") => Method::Dopri5,
        #[cfg(feature = "diffsol")]
        Some("diffsol_bdf") => Method::DiffsolBdf,
        #[cfg(not(feature = "diffsol"))]
        Some("diffsol_bdf") => {
            const NOT_BUILT: &str = "\"diffsol_bdf\" (diffsol's BDF, the reference solver of the \
                tests) is not in this build of drivefeel: build it with the cargo feature \
                `diffsol` (`maturin develop --release --features drivefeel-core/diffsol`; cargo: \
                `--features drivefeel-core/diffsol`), or use \"bdf\", the default";
            return Err(sim.err(Some("method"), NOT_BUILT));
        }
        Some(m) => {
            return Err(sim.err(
                Some("method"),
                format!("unknown method '{m}' (expected \"bdf\", \"dopri5\" or \"diffsol_bdf\")"),
            ))
        }
    };
    Ok(Settings {
        method,
        start_time,
        stop_time,
        output_interval,
        rtol,
        atol,
        energy_audit: sim.opt_bool("energy_audit")?.unwrap_or(true),
        max_steps: max_steps as usize,
        max_output_mb,
    })
}

/// `[network] connections = [["a.flange_b", "b.flange_a"], ...]` with a line per entry.
fn network_connections(doc: &Entries, file: &str) -> Result<Vec<(Vec<String>, usize)>> {
    let Some((_, _, nw)) = doc.iter().find(|(k, _, _)| k == "network") else {
        return Ok(vec![]);
    };
    let Some(t) = table_entries(nw) else {
        return Ok(vec![]);
    };
    let Some((_, line, v)) = t.iter().find(|(k, _, _)| k == "connections") else {
        return Ok(vec![]);
    };
    let bad = |l: usize| {
        Error::model("expected an array of connections, each an array of flange names: [[\"J1.flange_b\", \"clutch1.flange_a\"], ...]")
            .with_file(file)
            .with_line(l)
            .with_key("connections")
    };
    let V::Arr(list) = &v.v else {
        return Err(bad(*line));
    };
    list.iter()
        .map(|c| {
            let V::Arr(names) = &c.v else {
                return Err(bad(c.line));
            };
            let names = names
                .iter()
                .map(|n| match &n.v {
                    V::Str(s) => Ok(s.clone()),
                    _ => Err(bad(n.line)),
                })
                .collect::<Result<Vec<_>>>()?;
            Ok((names, c.line))
        })
        .collect()
}

/// Solve for the independent velocities from the speeds the elements prescribe: given ones
/// first, default zeros only where the given ones leave freedom. Inconsistent given speeds
/// are an error naming the elements.
/// The meshes of lossy gears (kept as constraint rows, not eliminated) come first, as given
/// zero relative speeds.
fn initial_speeds(
    els: &[Box<dyn elements::Element>],
    meshes: &[(&str, DVector<f64>)],
    n: usize,
    file: &str,
) -> Result<Vec<f64>> {
    // sparse rows: (nonzeros, value, given, element, key)
    type SpeedRow<'a> = (Vec<(usize, f64)>, f64, bool, &'a str, &'a str);
    let sparse = |r: &DVector<f64>| -> Vec<(usize, f64)> {
        r.iter()
            .enumerate()
            .filter(|(_, c)| **c != 0.0)
            .map(|(i, c)| (i, *c))
            .collect()
    };
    let mut rows: Vec<SpeedRow> = meshes
        .iter()
        .map(|(name, r)| (sparse(r), 0.0, true, *name, "ratio"))
        .collect();
    for e in els {
        for (row, v, given) in e.initial_speeds() {
            let nz = row
                .idx
                .iter()
                .copied()
                .zip(row.val.iter().copied())
                .collect();
            rows.push((nz, v, given, e.name(), e.speed_key()));
        }
    }
    rows.sort_by_key(|r| !r.2);
    // Speeds that no row links are independent: solve each group of linked speeds on its own
    // (the same arithmetic as one dense solve, where the other groups only add zeros; loading
    // then grows with the groups' sizes, not with the cube of the model's).
    let groups = crate::network::connected_groups(n, rows.iter().map(|r| r.0.iter().map(|x| x.0)));
    let mut u = vec![0.0; n];
    for cols in &groups {
        let local = |j: usize| cols.binary_search(&j).ok();
        let mine: Vec<&SpeedRow> = rows
            .iter()
            .filter(|r| r.0.first().is_some_and(|&(j, _)| local(j).is_some()))
            .collect();
        let dense = |r: &SpeedRow| {
            let mut v = DVector::zeros(cols.len());
            for &(j, c) in &r.0 {
                v[local(j).expect("a row's speeds are in one group")] = c;
            }
            v
        };
        let ug = solve_speed_group(&mine.iter().map(|r| (dense(r), r.1)).collect::<Vec<_>>());
        for (k, &j) in cols.iter().enumerate() {
            u[j] = ug[k];
        }
    }
    for (r, v, given, name, key) in &rows {
        if *given {
            let got: f64 = r.iter().map(|&(j, c)| c * u[j]).sum();
            if (got - v).abs() > 1e-9 * (1.0 + v.abs()) {
                let first = rows.iter().find(|x| x.2).map(|x| x.3).unwrap_or("?");
                return Err(Error::model(format!(
                    "inconsistent initial speeds: '{name}' is given {v} but the constraints and the speeds given to the other \
                     bodies (first: '{first}') imply {got}; give the speed of one body per rigid group"
                ))
                .with_file(file)
                .with_element(name)
                .with_key(key));
            }
        }
    }
    Ok(u)
}

/// The speeds of one group from its rows `(row, value)`, given rows first: the rows that are
/// independent (Gram-Schmidt, in order) are solved exactly; the rest are checked by the
/// caller.
fn solve_speed_group(rows: &[(DVector<f64>, f64)]) -> DVector<f64> {
    let n = rows.first().map_or(0, |r| r.0.len());
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let mut chosen: Vec<usize> = Vec::new();
    for (i, (r, _)) in rows.iter().enumerate() {
        let mut q = r.clone();
        for b in &basis {
            let c = b.dot(&q);
            q -= b * c;
        }
        let nq = q.norm();
        if nq > 1e-9 * r.norm().max(1e-300) {
            basis.push(q / nq);
            chosen.push(i);
        }
        if basis.len() == n {
            break;
        }
    }
    let mut a = DMatrix::zeros(chosen.len(), n);
    let mut b = DVector::zeros(chosen.len());
    for (k, &i) in chosen.iter().enumerate() {
        a.set_row(k, &rows[i].0.transpose());
        b[k] = rows[i].1;
    }
    if chosen.len() == n {
        a.lu().solve(&b).unwrap_or_else(|| DVector::zeros(n))
    } else {
        // fewer bodies than DOFs cannot happen with a positive definite mass matrix; keep
        // the least-squares answer
        a.svd(true, true)
            .solve(&b, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(n))
    }
}

fn default_outputs(
    els: &[Box<dyn elements::Element>],
    frs: &[friction::Friction],
    gears: &[LossyGear],
) -> Vec<String> {
    let mut v = Vec::new();
    for e in els {
        for q in e.quantities() {
            v.push(format!("{}.{q}", e.name()));
        }
    }
    for f in frs {
        for q in f.quantities() {
            v.push(format!("{}.{q}", f.name));
        }
    }
    for g in gears {
        for q in g.quantities() {
            v.push(format!("{}.{q}", g.name));
        }
    }
    v
}

fn resolve_output(
    o: &str,
    els: &[Box<dyn elements::Element>],
    frs: &[friction::Friction],
    gears: &[LossyGear],
    sigs: &Signals,
    probes: &mut Vec<(Row, f64)>,
) -> std::result::Result<OutputSrc, String> {
    let Some((el, q)) = o.rsplit_once('.') else {
        return Err(format!(
            "output '{o}' is not of the form \"element.quantity\""
        ));
    };
    if let Some((i, e)) = els.iter().enumerate().find(|(_, e)| e.name() == el) {
        if let Some(k) = e.quantities().iter().position(|x| *x == q) {
            return Ok(OutputSrc::Element(i, k));
        }
        if let Some(p) = e.integrated(q) {
            probes.push(p);
            return Ok(OutputSrc::Quad(probes.len() - 1));
        }
        return Err(format!(
            "element '{el}' has no output '{q}' (it has: {})",
            e.quantities().join(", ")
        ));
    }
    if let Some((i, f)) = frs.iter().enumerate().find(|(_, f)| f.name == el) {
        if let Some(k) = f.quantities().iter().position(|x| *x == q) {
            return Ok(OutputSrc::Friction(i, k));
        }
        if let Some(p) = f.integrated(q) {
            probes.push(p);
            return Ok(OutputSrc::Quad(probes.len() - 1));
        }
        return Err(format!(
            "element '{el}' has no output '{q}' (it has: {})",
            f.quantities().join(", ")
        ));
    }
    if let Some((j, g)) = gears.iter().enumerate().find(|(_, g)| g.name == el) {
        if let Some(k) = g.quantities().iter().position(|x| *x == q) {
            return Ok(OutputSrc::Gear(j, k));
        }
        if let Some(p) = g.integrated(q) {
            probes.push(p);
            return Ok(OutputSrc::Quad(probes.len() - 1));
        }
        return Err(format!(
            "element '{el}' has no output '{q}' (it has: {}, phi)",
            g.quantities().join(", ")
        ));
    }
    if let Some(s) = sigs.index(el) {
        if q == "y" {
            return Ok(OutputSrc::Signal(s));
        }
        return Err(format!("signal '{el}' has only the output 'y'"));
    }
    Err(format!(
        "output '{o}' refers to undefined element or signal '{el}'"
    ))
}
