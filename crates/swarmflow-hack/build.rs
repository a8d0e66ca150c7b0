//! Nothing to build: present so that the build-dependencies of
//! `Cargo.toml` take part in the host's feature resolution.
fn main() {}
