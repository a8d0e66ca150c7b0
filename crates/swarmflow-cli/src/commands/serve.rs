//! `swarmflow serve`: the live viewer (docs/viewer.md).

use crate::failure::{Failure, Result, say, tell};
use swarmflow_viewer::{Server, Source};

/// Arguments of `swarmflow serve`.
#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// A scenario file or built-in name (run live, afresh for each page),
    /// or a run directory from `swarmflow run` (replayed).
    pub input: String,
    /// Override one value of the scenario (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The port (default: 8765 if it is free, else any free port; 0: any
    /// free port). The address is printed.
    #[arg(long)]
    pub port: Option<u16>,
    /// The address to listen on: 127.0.0.1 (the default) serves this
    /// machine only; 0.0.0.0 serves every network it is on.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
}

pub fn serve(args: &ServeArgs) -> Result {
    let source = super::run::quiet_panics(|| Source::open(&args.input, &args.set)).map_err(Failure::Input)?;
    let server = Server::bind(source, &args.host, args.port).map_err(Failure::Input)?;
    let addr = server.local_addr();
    if !addr.ip().is_loopback() {
        tell!("warning: serving {addr} beyond this machine: anyone who can reach it can watch and change the runs (there is no login)");
    }
    say!("swarmflow serve: http://{addr}/ (Ctrl-C stops)");
    let _watch = crate::interrupt::watch();
    server.run(std::sync::Arc::clone(&crate::interrupt::STOP)).map_err(Failure::Run)?;
    Err(Failure::Stopped("swarmflow serve: stopped (Ctrl-C)".into()))
}
