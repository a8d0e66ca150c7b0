//! How fast the viewer streams: serves a scenario in this process, plays
//! it through a WebSocket client for a few seconds and prints the frames
//! per second, the agents per frame and the megabytes per second received.
//!
//! ```text
//! cargo run --release -p swarmflow-viewer --example frame_rate -- [SCENARIO] [SECONDS] [--set KEY=VALUE ...]
//! ```
//!
//! Without a scenario: 100,000 agents released upstream of Fig. 2's three
//! obstacles (thresholded flow, sink as the goal, no swarm terms), and the
//! same swarm with Gazi-Passino terms at a short sensor range.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use swarmflow_viewer::{Frame, Server, Source};
use tungstenite::Message;

const CROWD: &str = r#"
name = "crowd"
description = "100,000 agents released upstream of three obstacles"
[flow]
uniform = { speed = 1.0, angle = 0.0 }
sinks = [ { at = [10.0, 0.5], strength = 6.0, capture = 0.3 } ]
method = "thresholded"
influence = 3.0
[[obstacles]]
center = [-4.0, 1.0]
radius = 1.2
[[obstacles]]
center = [0.5, -1.8]
radius = 1.0
[[obstacles]]
center = [4.5, 1.5]
radius = 1.3
[agents]
random = { count = 100000, min = [-9.0, -5.0], max = [-6.0, 5.0] }
[plot]
region = { min = [-9.0, -6.0], max = [12.0, 6.0] }
[sim]
dt = 0.01
duration = 60.0
"#;

fn measure(source: Source, seconds: f64) {
    let server = Server::bind(source, "127.0.0.1", Some(0)).unwrap();
    let addr = server.local_addr();
    let stop = Arc::new(AtomicBool::new(false));
    let serving = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || server.run(stop))
    };
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    // The scene, the field and the first frame.
    let mut agents = 0;
    while agents == 0 {
        if let Message::Binary(b) = ws.read().unwrap() {
            agents = Frame::decode(&b).unwrap().agents.len();
        }
    }
    ws.send(Message::Text(r#"{"type":"play"}"#.into())).unwrap();
    let start = Instant::now();
    let (mut frames, mut bytes, mut steps) = (0u64, 0usize, (0u64, 0u64));
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        if let Message::Binary(b) = ws.read().unwrap() {
            // The step from the header alone (as a page reads it).
            let step = f64::from_le_bytes(b[24..32].try_into().unwrap()) as u64;
            if frames == 0 {
                steps.0 = step;
            }
            steps.1 = step;
            frames += 1;
            bytes += b.len();
        }
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{agents} agents: {:.1} frames/s, {:.1} steps/s, {:.1} MB/s over {wall:.1} s",
        frames as f64 / wall,
        (steps.1 - steps.0) as f64 / wall,
        bytes as f64 / wall / 1e6
    );
    stop.store(true, Ordering::Relaxed);
    drop(ws);
    serving.join().unwrap().unwrap();
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut sets = Vec::new();
    let mut plain = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--set" {
            sets.push(it.next().expect("--set KEY=VALUE").clone());
        } else {
            plain.push(a.clone());
        }
    }
    let seconds: f64 = plain.get(1).map_or(5.0, |s| s.parse().expect("SECONDS"));
    match plain.first() {
        Some(scenario) => measure(Source::open(scenario, &sets).unwrap(), seconds),
        None => {
            let dir = std::env::temp_dir().join(format!("swarmflow-frame-rate-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join("crowd.toml");
            std::fs::write(&path, CROWD).unwrap();
            let p = path.to_str().unwrap();
            println!("pure flow:");
            measure(Source::open(p, &sets).unwrap(), seconds);
            println!("with swarm terms (sensor range 0.05):");
            let swarm = [sets.clone(), vec!["swarm.sensor_range=0.05".into(), "swarm.view=all".into()]].concat();
            measure(Source::open(p, &swarm).unwrap(), seconds);
            std::fs::remove_dir_all(&dir).ok();
        }
    }
}
