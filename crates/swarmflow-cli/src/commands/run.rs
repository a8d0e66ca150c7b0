//! `swarmflow run`.
use crate::failure::{Failure, Result};
use std::path::Path;

#[derive(clap::Args, Debug)]
pub struct RunArgs {}

pub fn run(_a: &RunArgs) -> Result {
    Err(Failure::Run("not yet".into()))
}

pub fn plot_run_dir(_dir: &Path, _set: &[String], _out: &Path, _time: f64) -> Result {
    Err(Failure::Run("not yet".into()))
}
