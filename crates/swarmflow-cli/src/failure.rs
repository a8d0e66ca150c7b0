//! The two ways a command fails, and their exit codes.

use swarmflow_scenario::ScenarioError;

/// A failed command.
#[derive(Debug)]
pub enum Failure {
    /// Bad input or usage: exit code 2.
    Input(String),
    /// A failure while running: exit code 1.
    Run(String),
}

impl Failure {
    pub fn message(&self) -> &str {
        match self {
            Failure::Input(m) | Failure::Run(m) => m,
        }
    }
    pub fn code(&self) -> u8 {
        match self {
            Failure::Input(_) => 2,
            Failure::Run(_) => 1,
        }
    }
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        Failure::Input(e.to_string())
    }
}

/// A failure to write `what`.
pub fn io(what: &std::path::Path, e: std::io::Error) -> Failure {
    Failure::Run(format!("{}: cannot write: {e}", what.display()))
}

pub type Result<T = ()> = std::result::Result<T, Failure>;
