//! `swarmflow paper`.
use crate::failure::{Failure, Result};
#[derive(clap::Args, Debug)]
pub struct PaperArgs {}
pub fn paper(_a: &PaperArgs) -> Result {
    Err(Failure::Run("not yet".into()))
}
