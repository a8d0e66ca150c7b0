//! Synthetic scenarios for benchmarks: fields of constant density, so that
//! the work per agent does not change with the number of agents.

use std::fmt::Write;
use swarmflow::sim::CounterRng;

/// Agents per unit area.
pub const AGENT_DENSITY: f64 = 0.7;
/// Area per obstacle.
pub const AREA_PER_OBSTACLE: f64 = 50.0;
/// Sensor range.
pub const SENSOR_RANGE: f64 = 3.0;

/// A scenario with `agents` agents at 0.7 per unit area in a square,
/// obstacles of radius 1 (with repellents) tiled one per 50 units of area
/// on a jittered lattice, a uniform flow along x, the thresholded method,
/// front view, sensor range 3, and the given `connectivity`. `steps` steps
/// of `dt = 0.01`, recording only the last.
pub fn constant_density(agents: usize, connectivity: &str, method: &str, steps: u64, seed: u64) -> String {
    let area = agents as f64 / AGENT_DENSITY;
    let side = area.sqrt();
    let spacing = AREA_PER_OBSTACLE.sqrt();
    let cells = ((side / spacing).floor() as usize).max(1);
    let rng = CounterRng::new(seed ^ 0x5eed);
    let mut s = String::with_capacity(cells * cells * 120 + 1024);
    let _ = writeln!(s, "name = \"bench-{agents}-{connectivity}\"");
    let _ = writeln!(
        s,
        "description = \"Constant density: {AGENT_DENSITY} agents per unit area, one obstacle per {AREA_PER_OBSTACLE} units of area, sensor range {SENSOR_RANGE}\""
    );
    let _ = writeln!(
        s,
        "[flow]\nuniform = {{ speed = 1.0, angle = 0.0 }}\nmethod = \"{method}\"\ninfluence = 3.0\n"
    );
    for i in 0..cells {
        for j in 0..cells {
            let (u, v) = rng.uniform_pair(1 << 40, (i * cells + j) as u64);
            let x = (i as f64 + 0.5) * spacing + (u - 0.5) * (spacing - 3.0);
            let y = (j as f64 + 0.5) * spacing + (v - 0.5) * (spacing - 3.0);
            let _ = writeln!(
                s,
                "[[obstacles]]\ncenter = [{x}, {y}]\nradius = 1.0\nrepel = {{ strength = 5.0, width = 1.0, reach = 1.5 }}"
            );
        }
    }
    let _ = writeln!(
        s,
        "\n[swarm]\nsensor_range = {SENSOR_RANGE}\nview = \"front\"\nconnectivity = \"{connectivity}\""
    );
    let _ = writeln!(
        s,
        "\n[agents]\nrandom = {{ count = {agents}, min = [0.0, 0.0], max = [{side}, {side}] }}"
    );
    let _ = writeln!(
        s,
        "\n[sim]\ndt = 0.01\nduration = {}\nseed = {seed}\nrecord_every = {}",
        steps as f64 * 0.01,
        steps.max(1)
    );
    s
}
