//! drivefeel-core: the simulator. Mechanical network, friction elements with exact stick-slip,
//! hybrid BDF integration, model files. See `docs/architecture.md`.

pub mod error;
pub mod result;

pub use error::{Error, ErrorKind, Result};
pub use result::{EnergyAudit, EventRecord, SimResult, SolverStats};

use std::path::Path;

/// A compiled model: network, signals and settings, ready to simulate. Immutable; `simulate`
/// may be called any number of times.
pub struct Model {
    name: String,
}

impl Model {
    /// Read and compile a model file.
    pub fn from_file(path: &Path) -> Result<Model> {
        let src = std::fs::read_to_string(path).map_err(|e| {
            Error::new(ErrorKind::Parse, format!("cannot read file: {e}"))
                .with_file(&path.display().to_string())
        })?;
        Self::from_str(&src, &path.display().to_string())
    }

    /// Compile a model from TOML text; `file` names it in error messages.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(_src: &str, file: &str) -> Result<Model> {
        Err(Error::model("not implemented yet").with_file(file))
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Run the model from its start to its stop time.
    pub fn simulate(&self) -> Result<SimResult> {
        Err(Error::model("not implemented yet"))
    }
}
