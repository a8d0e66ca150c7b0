//! One module per command.

pub mod animate;
pub mod bench;
pub mod check;
pub mod paper;
pub mod plot;
pub mod probe;
pub mod run;
pub mod serve;
pub mod solve;
pub mod sweep;

/// The most worker threads a command takes: far past any machine's cores,
/// and short of what makes starting the threads the whole run.
pub const MAX_THREADS: usize = 1024;

/// Checks a `--threads` value.
pub fn check_threads(t: usize) -> crate::failure::Result {
    if t == 0 {
        return Err(crate::failure::Failure::Input("--threads 0: need at least 1 thread".into()));
    }
    if t > MAX_THREADS {
        return Err(crate::failure::Failure::Input(format!(
            "--threads {t}: at most {MAX_THREADS} (results do not depend on it; more threads than cores only slow a run)"
        )));
    }
    Ok(())
}
