//! One module per command.

pub mod animate;
pub mod bench;
pub mod check;
pub mod paper;
pub mod plot;
pub mod probe;
pub mod run;
