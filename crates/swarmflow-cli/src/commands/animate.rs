//! `--animate`: a GIF (or an MP4 through ffmpeg) of a run.

use crate::failure::{Failure, Result};
use std::path::Path;

pub fn check_target(path: &Path) -> Result {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("gif") => Ok(()),
        Some("mp4") => {
            if std::process::Command::new("ffmpeg").arg("-version").output().is_ok() {
                Ok(())
            } else {
                Err(Failure::Input(format!(
                    "--animate {}: writing MP4 needs ffmpeg on the PATH (e.g. `apt-get install ffmpeg`); use a .gif instead",
                    path.display()
                )))
            }
        }
        _ => Err(Failure::Input(format!(
            "--animate {}: the file must end in .gif or .mp4",
            path.display()
        ))),
    }
}

pub fn animate(_s: &swarmflow_scenario::Scenario, _field: &swarmflow::flow::Field, _r: &super::run::RunResult, path: &Path) -> Result {
    Err(Failure::Run(format!("--animate {}: not available yet", path.display())))
}
