//! `swarmflow bench`.
use crate::failure::{Failure, Result};
#[derive(clap::Args, Debug)]
pub struct BenchArgs {}
pub fn bench(_a: &BenchArgs) -> Result {
    Err(Failure::Run("not yet".into()))
}
