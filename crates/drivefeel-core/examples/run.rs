//! Developer tool: simulate a model file and print statistics, events and the last row.
//! `cargo run --release --example run -- examples/msl/CoupledClutches.toml [csv-out]`
//! Environment: `REPEAT=n` times the run n more times; `OUTPUT_INTERVAL=dt`, `AUDIT=0`,
//! `RTOL=x` override the file's settings.

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: run MODEL.toml [result.csv]");
        std::process::exit(2);
    };
    let model = match drivefeel_core::Model::from_file(std::path::Path::new(path)) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let env = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<f64>().ok());
    let opts = drivefeel_core::SimOptions {
        output_interval: env("OUTPUT_INTERVAL"),
        rtol: env("RTOL"),
        energy_audit: env("AUDIT").map(|a| a != 0.0),
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let r = match model.simulate_with(&opts) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(3);
        }
    };
    let mut wall = t.elapsed();
    let repeat: u32 = std::env::var("REPEAT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    if repeat > 0 {
        let t = std::time::Instant::now();
        for _ in 0..repeat {
            std::hint::black_box(model.simulate_with(&opts).unwrap());
        }
        wall = t.elapsed() / repeat;
    }
    println!("wall {:?}  rows {}", wall, r.columns[0].len());
    println!("{:?}", r.stats);
    println!("{:?}", r.energy);
    for e in &r.events {
        println!("  {:.9} {} {}", e.time, e.kind, e.description);
    }
    if let Some(out) = args.get(2) {
        let mut s = r.names.join(",") + "\n";
        for i in 0..r.columns[0].len() {
            let row: Vec<String> = r.columns.iter().map(|c| format!("{:e}", c[i])).collect();
            s += &(row.join(",") + "\n");
        }
        std::fs::write(out, s).unwrap();
    }
}
