//! Scenario errors: the file, the line (or the `--set` argument) and the key.

use crate::tree::Origin;
use std::fmt;

/// A scenario that cannot be used, and exactly where and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file (or built-in scenario name).
    pub file: String,
    /// Where the offending value came from.
    pub origin: Origin,
    /// The dotted key, when there is one (`obstacles[1].radius`).
    pub key: Option<String>,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.origin {
            Origin::Line(l) => write!(f, "{}:{}: ", self.file, l)?,
            Origin::Set(arg) => write!(f, "{}: --set {}: ", self.file, arg)?,
            Origin::Default => write!(f, "{}: ", self.file)?,
        }
        if let Some(k) = &self.key {
            write!(f, "{k}: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for ScenarioError {}
