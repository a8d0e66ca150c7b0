//! Ctrl-C in every command and every phase.
//!
//! While a run steps ([`watch`]), the first Ctrl-C asks it to stop at the
//! state whose velocities are being computed, once they are (the rest of
//! its step, RK4's stages and the move, is not taken): that state is
//! observed as the last, and the outputs are written, marked incomplete
//! (`complete: false`); a pass that has not ended a second later (a swarm
//! of many millions) is abandoned as below. While
//! a whole run draws its plot.svg (watched too), the first Ctrl-C gives the
//! drawing up: the run is written without it, marked incomplete. Anywhere
//! else (loading, the exact solve, writing, `paper`, `bench`, or
//! a second Ctrl-C) the process ends at once with exit code 130, after
//! removing the temporary `.NAME.partial` files it was writing: what was
//! already written whole stays, and a run folder without `metrics.json`
//! (written last) is not a whole run. `serve` is watched too: the first
//! Ctrl-C closes its pages' connections and stops it (exit code 130).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock};

/// Set by the first Ctrl-C while a run (or `serve`) is watched.
pub static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));
static WATCHING: AtomicBool = AtomicBool::new(false);

/// Installs the handler (once, at start). If it cannot be installed,
/// Ctrl-C keeps its default: the process ends.
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        if WATCHING.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
            // One step of a huge swarm can outlast the wait a user will
            // give: if the run is still stepping a second from now, it
            // ends at once (what it streamed is removed; no metrics.json
            // claims a whole run).
            std::thread::spawn(|| {
                std::thread::sleep(std::time::Duration::from_millis(1000));
                if WATCHING.load(Ordering::SeqCst) {
                    abort();
                }
            });
            return;
        }
        abort();
    });
}

fn abort() -> ! {
    swarmflow_io::remove_temporaries();
    eprintln!("error: interrupted");
    std::process::exit(130);
}

/// While the guard lives, Ctrl-C stops the run gracefully ([`STOP`]).
pub struct Watch(());

/// Starts watching (the stepping loop).
pub fn watch() -> Watch {
    WATCHING.store(true, Ordering::SeqCst);
    Watch(())
}

impl Drop for Watch {
    fn drop(&mut self) {
        WATCHING.store(false, Ordering::SeqCst);
    }
}
