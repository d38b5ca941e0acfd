//! One error type for everything a user can get wrong or a run can hit.
//!
//! Every model error names the file, the line, the element and the key where they are known, and
//! says what was expected. Solver failures name the time, the element and the state.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file could not be read or is not valid TOML.
    Parse,
    /// The file is valid TOML but does not describe a valid model.
    Model,
    /// The integration or the event iteration failed.
    Solver,
}

#[derive(Debug, Clone)]
pub struct Error {
    pub kind: ErrorKind,
    pub file: Option<String>,
    pub line: Option<usize>,
    pub element: Option<String>,
    pub key: Option<String>,
    pub time: Option<f64>,
    pub message: String,
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error {
            kind,
            file: None,
            line: None,
            element: None,
            key: None,
            time: None,
            message: message.into(),
        }
    }
    pub fn model(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Model, message)
    }
    pub fn solver(time: f64, message: impl Into<String>) -> Self {
        let mut e = Self::new(ErrorKind::Solver, message);
        e.time = Some(time);
        e
    }
    pub fn with_element(mut self, element: &str) -> Self {
        if self.element.is_none() {
            self.element = Some(element.to_string());
        }
        self
    }
    pub fn with_key(mut self, key: &str) -> Self {
        if self.key.is_none() {
            self.key = Some(key.to_string());
        }
        self
    }
    pub fn with_line(mut self, line: usize) -> Self {
        if self.line.is_none() {
            self.line = Some(line);
        }
        self
    }
    pub fn with_file(mut self, file: &str) -> Self {
        if self.file.is_none() {
            self.file = Some(file.to_string());
        }
        self
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut loc = String::new();
        if let Some(file) = &self.file {
            loc.push_str(file);
            if let Some(line) = self.line {
                loc.push_str(&format!(":{line}"));
            }
        }
        let mut ctx = Vec::new();
        if let Some(el) = &self.element {
            ctx.push(format!("element '{el}'"));
        }
        if let Some(key) = &self.key {
            ctx.push(format!("key '{key}'"));
        }
        if let Some(t) = self.time {
            ctx.push(format!("t = {t:.9} s"));
        }
        let kind = match self.kind {
            ErrorKind::Parse => "parse error",
            ErrorKind::Model => "model error",
            ErrorKind::Solver => "solver error",
        };
        if !loc.is_empty() {
            write!(f, "{loc}: ")?;
        }
        write!(f, "{kind}")?;
        if !ctx.is_empty() {
            write!(f, " ({})", ctx.join(", "))?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for Error {}
