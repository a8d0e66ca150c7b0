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
        let again = parse(&s.to_resolved_toml(None).unwrap(), name, &[]).unwrap_or_else(|e| panic!("resolved {name}: {e}"));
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

/// `influence = "auto"` (MODEL.md section 10): each obstacle's `R_k` is
/// half the room to the nearest other circle, `(|b_k - b_j| - a_j) / 2`;
/// a lone obstacle's is infinite; a band of `2 a_k` that already reaches
/// another circle is refused with the pair; with moving bodies the room is
/// their closest approach over the run; the field blends with those radii.
#[test]
fn automatic_influence_follows_the_geometry() {
    let base = "name = \"a\"\n[flow]\nuniform = { speed = 1.0 }\nmethod = \"thresholded\"\ninfluence = \"auto\"\n";
    let two = format!("{base}[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\n[[obstacles]]\ncenter = [10.0, 0.0]\nradius = 2.0\n");
    let s = parse(&two, "a.toml", &[]).unwrap();
    let r: Vec<f64> = s.obstacles.iter().map(|o| o.obstacle.threshold.unwrap()).collect();
    assert_eq!(r, [(10.0 - 2.0) / 2.0, (10.0 - 1.0) / 2.0]);
    assert!(s.to_resolved_toml(None).unwrap().contains("influence = \"auto\""));
    // The field blends with them: obstacle 0's R_0 = 4 is a fixed
    // influence of 4 for it; at (-6.5, 0.5), in its blending band (4 to
    // 8 from it) and 16.5 from obstacle 1 (out of its band with either
    // R_1 = 4.5 or 8), both fields are the same.
    let field = s.field().unwrap();
    let fixed = parse(&two.replace("influence = \"auto\"", "influence = 4.0"), "b.toml", &[])
        .unwrap()
        .field()
        .unwrap();
    let z = swarmflow::Complex64::new(-6.5, 0.5);
    let (a, b) = (field.velocity(z, 0.0), fixed.velocity(z, 0.0));
    let bare = parse(&one_of(&two), "c.toml", &[]).unwrap().field().unwrap().velocity(z, 0.0);
    assert!((a - bare).norm() > 1e-3, "the blend matters there");
    assert!((a - b).norm() < 1e-15, "{a} vs {b}");
    // Alone: infinite, the superposed image everywhere.
    let one = format!("{base}[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\n");
    assert_eq!(
        parse(&one, "a.toml", &[]).unwrap().obstacles[0].obstacle.threshold,
        Some(f64::INFINITY)
    );
    // Too close: 2 a_0 = 2 reaches the other circle (room 3 - 1.5 = 1.5).
    let close = format!("{base}[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\n[[obstacles]]\ncenter = [3.0, 0.0]\nradius = 1.5\n");
    let e = parse(&close, "a.toml", &[]).unwrap_err().to_string();
    assert!(
        e.contains("a.toml:5: flow.influence: \"auto\": the band of obstacles[0]") && e.contains("obstacles[1]"),
        "{e}"
    );
    // A body that passes closer during the run leaves less room.
    let moving = format!(
        "{base}[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\n[[obstacles]]\ncenter = [20.0, 0.0]\nradius = 1.0\nmotion = {{ velocity = [-1.0, 0.0] }}\n[agents]\npositions = [[-5.0, 3.0]]\n[sim]\ndt = 0.1\nduration = 12.0\n"
    );
    let s = parse(&moving, "a.toml", &[]).unwrap();
    // Closest at t = 12: centres 8 apart, room (8 - 1) / 2.
    assert!((s.obstacles[0].obstacle.threshold.unwrap() - 3.5).abs() < 1e-12);
    // Not thresholded: nothing set.
    let exact = parse(&two.replace("\"thresholded\"", "\"exact\""), "a.toml", &[]).unwrap();
    assert_eq!(exact.obstacles[0].obstacle.threshold, None);
}

/// The scenario with its obstacles' flow left out (uniform flow only).
fn one_of(text: &str) -> String {
    text.split("[[obstacles]]")
        .next()
        .unwrap()
        .replace("method = \"thresholded\"\ninfluence = \"auto\"\n", "")
}

/// Keys of `[robot]` that the model does not use are type-checked and
/// ignored (MODEL.md section 11): their values are not checked, and they
/// change nothing; those it uses are checked as before.
#[test]
fn robot_keys_the_model_does_not_use_are_only_type_checked() {
    let scenario = |robot: &str| {
        format!(
            "name = \"r\"\n[flow]\nuniform = {{ speed = 1.0 }}\n[agents]\npositions = [[0.0, 0.0], [1.0, 1.0]]\n[robot]\n{robot}\n[sim]\ndt = 0.1\nduration = 1.0\n"
        )
    };
    let plain = parse(&scenario("model = \"double-integrator\""), "r", &[]).unwrap();
    let ignored = parse(
        &scenario("model = \"double-integrator\"\nmax_turn_rate = -1.0\nheading = [1.0]\nfeedforward = \"sideways\"\nwheelbase = 0"),
        "r",
        &[],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    // (Debug: the unused wheelbase is NaN, never equal to itself.)
    assert_eq!(
        format!("{:?}", ignored.robot),
        format!("{:?}", plain.robot),
        "an ignored key changed the robot"
    );
    // Of the wrong type: refused with its key and line.
    let e = parse(&scenario("model = \"double-integrator\"\nwheelbase = \"wide\""), "r", &[]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("robot.wheelbase"), "{e}");
    assert!(e.to_string().contains(":8:"), "{e}");
    let e = parse(&scenario("model = \"point\"\nheading = [1.0, \"x\"]"), "r", &[]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("robot.heading"), "{e}");
    // Used by the model: checked.
    for robot in [
        "model = \"unicycle\"\nmax_turn_rate = -1.0",
        "model = \"unicycle\"\nheading = [1.0]",
        "model = \"double-integrator\"\nmax_accel = 0.0",
    ] {
        assert!(parse(&scenario(robot), "r", &[]).is_err(), "{robot}");
    }
}
