//! Scenario files: parsing, overrides, the resolved round trip, the
//! built-in paper scenarios, and a fuzz of the parser.

use proptest::prelude::*;
use swarmflow::sim::{NoObserver, Simulation};
use swarmflow_scenario::{Starts, builtin, load, parse};

fn run_builtin(name: &str) -> swarmflow::sim::Metrics {
    let p = load(name, &[]).unwrap().prepare(None).unwrap();
    Simulation::new(p.world(), p.config, &p.starts)
        .unwrap()
        .run(&mut NoObserver)
        .unwrap()
        .metrics
}

/// Paper Fig. 3: stuck without the escape vortex, freed with it.
#[test]
fn fig3_stuck_then_freed() {
    let stuck = run_builtin("paper/fig03a");
    assert_eq!(stuck.stuck_agents, vec![1], "the middle robot sits on the stagnation point");
    assert!(stuck.agents_collided.is_empty());
    let freed = run_builtin("paper/fig03b");
    assert!(freed.stuck_agents.is_empty());
    assert_eq!(freed.arrived, 3);
    assert!(freed.agents_collided.is_empty());
}

#[test]
fn every_builtin_parses_and_builds() {
    for (name, _, text) in builtin::SCENARIOS {
        let s = parse(text, name, &[]).unwrap_or_else(|e| panic!("{e}"));
        s.field().unwrap_or_else(|e| panic!("{e}"));
        let again = parse(&s.to_resolved_toml(None), name, &[]).unwrap_or_else(|e| panic!("resolved {name}: {e}"));
        assert_eq!(again.flow, s.flow, "{name}");
        assert_eq!(again.obstacles, s.obstacles, "{name}");
        assert_eq!(again.swarm, s.swarm, "{name}");
        assert_eq!(again.agents, s.agents, "{name}");
        assert_eq!(again.sim, s.sim, "{name}");
        assert_eq!(again.region(), s.region(), "{name}");
    }
}

#[test]
fn overrides_by_path_and_index() {
    let s = load(
        "paper/fig10",
        &[
            "swarm.connectivity=random".into(),
            "obstacles[1].radius=1.0".into(),
            "sim.seed=7".into(),
            "agents.random.count=4".into(),
        ],
    )
    .unwrap();
    assert_eq!(s.swarm.unwrap().connectivity, swarmflow::swarm::Connectivity::Random);
    assert_eq!(s.obstacles[1].obstacle.radius, 1.0);
    assert_eq!(s.sim.unwrap().seed, 7);
    assert!(matches!(s.agents.unwrap().starts, Starts::Random { count: 4, .. }));
    // A table that is not there is created.
    let s = load("paper/fig01a", &["swarm.view=all".into()]).unwrap();
    assert_eq!(s.swarm.unwrap().view, swarmflow::swarm::View::All);
    // An index past the end is refused.
    let e = load("paper/fig01a", &["obstacles[3].radius=1".into()]).unwrap_err().to_string();
    assert!(e.contains("no index 3"), "{e}");
}

#[test]
fn defaults_follow_the_model() {
    let s = parse("name = \"d\"\n[flow]\nuniform = { speed = 2.0 }\n[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\nrepel = { strength = 1.0, width = 1.0 }\n[swarm]\n[agents]\npositions = [[-3.0, 0.0]]\n[sim]\ndt = 0.1\nduration = 1.0\n", "d", &[]).unwrap();
    let w = s.swarm.unwrap();
    assert_eq!(
        (w.interaction.attraction, w.interaction.repulsion, w.interaction.spread),
        (1.0, 20.0, 0.2)
    );
    assert!(w.sensor_range.is_infinite());
    assert_eq!(w.view, swarmflow::swarm::View::Front);
    assert_eq!(w.connectivity, swarmflow::swarm::Connectivity::All);
    assert_eq!(s.obstacles[0].repel.unwrap().reach, 1.5);
    assert_eq!(s.obstacles[0].obstacle.body, 1.0);
    assert_eq!(s.flow.method, swarmflow::flow::Method::Exact);
    let sim = s.sim.unwrap();
    assert_eq!((sim.seed, sim.record_every, sim.stuck_window), (0, 1, 1.0));
    let cfg = s.sim_config(2.0).unwrap();
    assert_eq!(cfg.stuck_speed, 2e-3);
    assert_eq!(cfg.steps, 10);
}

#[test]
fn random_starts_avoid_obstacles_and_follow_the_seed() {
    let s = load(
        "paper/fig10",
        &[
            "agents.random.count=2000".into(),
            "agents.random.min=[-10.0, -10.0]".into(),
            "agents.random.max=[10.0, 10.0]".into(),
        ],
    )
    .unwrap();
    let a = s.starts().unwrap();
    assert_eq!(a.len(), 2000);
    for z in &a {
        assert!(s.obstacle_list().iter().all(|o| (z - o.center).norm() > o.radius));
        assert!(z.re >= -10.0 && z.re <= 10.0 && z.im >= -10.0 && z.im <= 10.0);
    }
    assert_eq!(a, s.starts().unwrap());
}

fn fragment() -> impl Strategy<Value = String> {
    let key = prop::sample::select(vec![
        "name",
        "flow",
        "uniform",
        "speed",
        "angle",
        "sinks",
        "at",
        "strength",
        "capture",
        "method",
        "influence",
        "escape",
        "gain",
        "omega",
        "obstacles",
        "center",
        "radius",
        "body",
        "circulation",
        "repel",
        "width",
        "reach",
        "swarm",
        "attraction",
        "repulsion",
        "spread",
        "sensor_range",
        "view",
        "connectivity",
        "switching",
        "distance",
        "agents",
        "positions",
        "random",
        "count",
        "min",
        "max",
        "goal",
        "x",
        "plot",
        "region",
        "sim",
        "dt",
        "duration",
        "integrator",
        "seed",
        "record_every",
        "stuck_speed",
        "stuck_window",
        "bogus",
    ]);
    let value = prop::sample::select(vec![
        "1.0",
        "-1",
        "0",
        "nan",
        "inf",
        "-inf",
        "\"exact\"",
        "\"random\"",
        "\"front\"",
        "[0.0, 1.0]",
        "[]",
        "[[0.0, 0.0]]",
        "{ speed = 1.0 }",
        "{ count = 3, min = [0.0, 0.0], max = [1.0, 1.0] }",
        "true",
        "1e308",
        "9223372036854775807",
        "1979-05-27",
        "\"\"",
        "{ distance = 0.1 }",
        "{ strength = 1.0, width = 1.0 }",
    ]);
    let header = prop::sample::select(vec![
        "",
        "[flow]\n",
        "[[obstacles]]\n",
        "[swarm]\n",
        "[agents]\n",
        "[sim]\n",
        "[goal]\n",
        "[plot]\n",
        "[flow.uniform]\n",
    ]);
    prop::collection::vec((header, key, value), 0..14).prop_map(|items| {
        let mut s = String::from("name = \"fuzz\"\n");
        for (h, k, v) in items {
            s.push_str(h);
            s.push_str(&format!("{k} = {v}\n"));
        }
        s
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(600)))]
    /// Arbitrary bytes never panic the parser.
    #[test]
    fn fuzz_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = parse(&text, "fuzz.toml", &[]);
    }

    /// Arbitrary TOML built from the schema's own keys never panics any
    /// stage: parse, build the field, place the agents, resolve.
    #[test]
    fn fuzz_schema_shaped_toml(text in fragment(), set in prop::option::of("[a-z_.\\[\\]0-9]{1,20}=[-a-z0-9.\\[\\], ]{0,12}")) {
        let overrides: Vec<String> = set.into_iter().collect();
        if let Ok(s) = parse(&text, "fuzz.toml", &overrides)
            && s.field().is_ok() {
                if let Some(a) = &s.agents {
                    let small = match &a.starts { Starts::Random { count, .. } => *count <= 10_000, _ => true };
                    if small {
                        let _ = s.starts();
                    }
                }
                let _ = s.to_resolved_toml(None);
                let _ = s.region();
            }
    }
}
