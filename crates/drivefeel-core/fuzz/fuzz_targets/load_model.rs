//! Fuzz the model loader: bytes -> UTF-8 (invalid input is skipped) -> `Model::from_str`.
//! Loading (parse + compile) only; nothing is simulated and nothing is written.
//!
//! The input is named as a file inside `examples/vehicles/`, so that an experiment's
//! `vehicle = "Car1500FR.toml"` resolves (the loader reads the vehicle file relative to the
//! directory of the file name it is given) and the vehicle templates are reached.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

/// `<repo>/examples/vehicles/fuzz_input.toml` (the file does not exist; only its directory
/// matters). `tests/fuzz_replay.rs` loads the regression inputs the same way.
fn input_name() -> &'static str {
    static NAME: OnceLock<String> = OnceLock::new();
    NAME.get_or_init(|| {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../examples/vehicles");
        let dir = std::fs::canonicalize(dir).expect("examples/vehicles exists");
        dir.join("fuzz_input.toml").display().to_string()
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = drivefeel_core::Model::from_str(text, input_name());
});
