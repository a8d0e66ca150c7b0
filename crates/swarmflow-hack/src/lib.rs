//! No code: this crate's `Cargo.toml` writes out the features of shared
//! dependencies so that every build of the workspace compiles them, and
//! the core above them, once (see its comments).
