//! What robots sense (MODEL.md section 12) in the stepper: a delayed swarm
//! against its recursion computed by hand, dropout 1 as no swarm at all,
//! zero values as no sensing, every knob set on 1 and 3 threads, and the
//! lane pass against its scalar twin under delay, dropout and noise.

use std::sync::Arc;
use swarmflow::Complex64;
use swarmflow::flow::{Field, FieldSpec, FreeStream, Method, Obstacle, Uniform};
use swarmflow::sim::{
    Contact, CounterRng, Integrator, Model, NoObserver, OnArrival, RobotSpec, ScalarPass, SenseSpec, SimConfig, Simulation, World,
};
use swarmflow::swarm::{Connectivity, Interaction, Repellent, SwarmLaws, View};

fn c(x: f64, y: f64) -> Complex64 {
    Complex64::new(x, y)
}

fn config(integrator: Integrator, steps: u64) -> SimConfig {
    SimConfig {
        dt: 0.01,
        steps,
        integrator,
        seed: 5,
        record_every: 1,
        stuck_speed: 1e-3,
        stuck_window: 20,
        agent_radius: 0.05,
        contact: Contact::Stop,
        on_arrival: OnArrival::Stay,
    }
}

fn uniform(obstacles: Vec<Obstacle>) -> Field {
    Field::build(FieldSpec {
        free: FreeStream {
            uniform: Some(Uniform { speed: 1.0, angle: 0.2 }),
            sinks: vec![],
        },
        obstacles,
        method: Method::Exact,
        escape: None,
    })
    .unwrap()
}

fn laws(connectivity: Connectivity, view: View, range: f64) -> SwarmLaws {
    SwarmLaws {
        interaction: Interaction::default(),
        sensor_range: range,
        view,
        connectivity,
        switching: None,
    }
}

/// An all-to-all swarm in a uniform flow from `starts`, seeing the others
/// `k` steps late.
fn delayed_swarm(starts: &[Complex64], k: u64, integrator: Integrator, steps: u64) -> Simulation {
    let world = World::of_field(Arc::new(uniform(vec![]))).with_swarm(Some(laws(Connectivity::All, View::All, f64::INFINITY)));
    let spec = SenseSpec {
        delay_steps: k,
        ..SenseSpec::default()
    };
    Simulation::new(world, config(integrator, steps), starts)
        .unwrap()
        .with_sensing(spec)
        .unwrap()
}

/// Three agents, all-to-all, a uniform flow, a delay of 3 steps: each step
/// by the recursion of MODEL.md section 12 written out here,
/// `x_i(n+1) = x_i(n) + dt (U + sum_j g(x_i(n) - x_j(n - 3)))`, with
/// `x_j(m) = x_j(0)` for `m < 0`.
#[test]
fn a_delayed_swarm_follows_its_recursion() {
    let field = uniform(vec![]);
    let u = field.velocity(c(0.0, 0.0), 0.0);
    let g = Interaction::default();
    let starts = [c(0.0, 0.0), c(0.9, 0.3), c(-0.4, 0.8)];
    let k = 3usize;
    let steps = 200;
    let mut sim = delayed_swarm(&starts, k as u64, Integrator::Euler, steps);
    sim.run(&mut NoObserver).unwrap();
    let mut history: Vec<Vec<Complex64>> = vec![starts.to_vec()];
    for n in 0..steps as usize {
        let now = &history[n];
        let seen = &history[n.saturating_sub(k)];
        let next: Vec<Complex64> = (0..3)
            .map(|i| {
                let mut v = u;
                for j in (0..3).filter(|&j| j != i) {
                    v += g.gazi_passino(now[i] - seen[j]);
                }
                now[i] + 0.01 * v
            })
            .collect();
        history.push(next);
    }
    let end = &history[steps as usize];
    let (x, y) = sim.positions();
    for i in 0..3 {
        assert!(
            (c(x[i], y[i]) - end[i]).norm() < 1e-9,
            "agent {i}: {} against {}",
            c(x[i], y[i]),
            end[i]
        );
    }
    // Without the delay the swarm ends elsewhere: the test measures it.
    let mut plain = Simulation::new(
        World::of_field(Arc::new(uniform(vec![]))).with_swarm(Some(laws(Connectivity::All, View::All, f64::INFINITY))),
        config(Integrator::Euler, steps),
        &starts,
    )
    .unwrap();
    plain.run(&mut NoObserver).unwrap();
    assert!((plain.positions().0[1] - x[1]).abs() > 1e-6);
}

/// A delay longer than the run sees only the start, like a delay of the
/// run's own length (the ring keeps the states taken, not `k` of them: a
/// delay of 10^9 steps runs in the memory of a few).
#[test]
fn a_delay_longer_than_the_run_sees_the_start() {
    let starts = [c(0.0, 0.0), c(0.9, 0.3), c(-0.4, 0.8)];
    let steps = 30;
    let end = |k: u64| {
        let mut sim = delayed_swarm(&starts, k, Integrator::Rk4, steps);
        sim.run(&mut NoObserver).unwrap();
        let (x, y) = sim.positions();
        (x.to_vec(), y.to_vec())
    };
    let whole = end(steps);
    assert_eq!(end(1_000_000_000), whole);
    // State 0 is the start: a delay of one step less still sees it only.
    assert_eq!(end(steps - 1), whole);
    assert_ne!(end(steps - 2), whole, "the last step sees state 1: the test measures");
}

/// A crowd among bodies with repellents and line of sight.
fn crowd(connectivity: Connectivity) -> (World, Vec<Complex64>) {
    let obstacles = vec![Obstacle::new(c(0.0, 1.5), 1.0), Obstacle::new(c(0.5, -1.8), 0.8)];
    let repellents = obstacles
        .iter()
        .map(|o| {
            Some(Repellent {
                strength: 3.0,
                width: o.radius,
                reach: 1.5,
            })
        })
        .collect();
    let world = World::of_field(Arc::new(uniform(obstacles)))
        .with_repellents(repellents)
        .with_swarm(Some(laws(connectivity, View::Front, 1.5)));
    let rng = CounterRng::new(2);
    let starts = (0..250)
        .map(|i| {
            let (u, v) = rng.start_draw(i, 0);
            c(-6.0 + 3.0 * u, -3.0 + 6.0 * v)
        })
        .collect();
    (world, starts)
}

fn every_knob() -> SenseSpec {
    SenseSpec {
        delay_steps: 4,
        dropout: 0.25,
        position_noise: 0.05,
        actuation_noise: 0.3,
    }
}

/// Dropout 1: no agent sees another, so the swarm term vanishes and the
/// run is a run of the same world without a swarm, bit for bit.
#[test]
fn dropout_one_is_a_run_without_the_swarm() {
    for connectivity in [Connectivity::All, Connectivity::LineOfSight, Connectivity::Random] {
        let (world, starts) = crowd(connectivity);
        let spec = SenseSpec {
            dropout: 1.0,
            ..SenseSpec::default()
        };
        let mut dropped = Simulation::new(world.clone(), config(Integrator::Rk4, 40), &starts)
            .unwrap()
            .with_sensing(spec)
            .unwrap();
        let mut alone = Simulation::new(world.with_swarm(None), config(Integrator::Rk4, 40), &starts).unwrap();
        let a = dropped.run(&mut NoObserver).unwrap();
        let b = alone.run(&mut NoObserver).unwrap();
        assert_eq!((a.x, a.y), (b.x, b.y), "{connectivity:?}");
    }
}

/// Every value zero is no sensing at all: the same bits.
#[test]
fn zero_sensing_changes_nothing() {
    let (world, starts) = crowd(Connectivity::Random);
    let mut zero = Simulation::new(world.clone(), config(Integrator::Euler, 30), &starts)
        .unwrap()
        .with_sensing(SenseSpec::default())
        .unwrap();
    let mut plain = Simulation::new(world, config(Integrator::Euler, 30), &starts).unwrap();
    let a = zero.run(&mut NoObserver).unwrap();
    let b = plain.run(&mut NoObserver).unwrap();
    assert_eq!((a.x, a.y, a.metrics), (b.x, b.y, b.metrics));
}

/// With every knob set, for points and unicycles, Euler and RK4, random
/// connectivity among them: the same bits on 1 and 3 threads.
#[test]
fn sensing_does_not_depend_on_the_thread_count() {
    for connectivity in [Connectivity::LineOfSight, Connectivity::Random] {
        let (world, starts) = crowd(connectivity);
        for robot in [None, Some(Model::Unicycle)] {
            for integrator in [Integrator::Euler, Integrator::Rk4] {
                let run = |threads: usize| {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    pool.install(|| {
                        let mut sim = Simulation::new(world.clone(), config(integrator, 40), &starts)
                            .unwrap()
                            .with_sensing(every_knob())
                            .unwrap();
                        if let Some(model) = robot {
                            let spec = RobotSpec {
                                model,
                                max_turn_rate: 3.0,
                                ..RobotSpec::default()
                            };
                            sim = sim.with_dynamics(spec.dynamics()).unwrap();
                        }
                        let out = sim.run(&mut NoObserver).unwrap();
                        (out.x, out.y, out.metrics)
                    })
                };
                assert_eq!(run(1), run(3), "{connectivity:?} {robot:?} {integrator:?}");
            }
        }
    }
}

/// The lane pass and its scalar twin sense the same: the same delayed,
/// dropped and noisy neighbours, to round-off, over a whole run (every
/// connectivity but random, whose draw a last-bit difference may turn).
#[test]
fn the_scalar_twin_senses_as_the_lane_pass() {
    for connectivity in [Connectivity::All, Connectivity::LineOfSight] {
        let (world, starts) = crowd(connectivity);
        let starts = &starts[..60];
        for spec in [SenseSpec::default(), every_knob()] {
            let run = |scalar: bool| {
                let mut sim = Simulation::new(world.clone(), config(Integrator::Rk4, 30), starts).unwrap();
                if scalar {
                    sim = sim.with_pass(Box::new(ScalarPass));
                }
                let mut sim = sim.with_sensing(spec).unwrap();
                let out = sim.run(&mut NoObserver).unwrap();
                (out.x, out.y, out.metrics.agents_collided)
            };
            let (lanes, scalar) = (run(false), run(true));
            for i in 0..starts.len() {
                let d = c(lanes.0[i], lanes.1[i]) - c(scalar.0[i], scalar.1[i]);
                assert!(d.norm() < 1e-9, "{connectivity:?} {spec:?}: agent {i} {d}");
            }
            assert_eq!(lanes.2, scalar.2);
        }
    }
}

/// With a delay the commands come from where the others were, but the
/// state's events are where the agents are: the closest pair, the close
/// pairs and the body hits of a run are those of its states counted
/// pair by pair, however far the agents moved in the delay. The short
/// sensor range and long delay are there for the stepper's second count
/// of the pairs (a delayed neighbour may then lie outside the window
/// where a present pair is sought): when this test was written, 200 of
/// its 1,604 states took that path and the rest the pass's own count.
/// The test asserts the outcome only, not which path was taken.
#[test]
fn a_delayed_run_counts_its_events_where_the_agents_are() {
    for (range, delay_steps) in [(1.5, 4), (0.25, 30)] {
        for spec in [
            SenseSpec {
                delay_steps,
                ..SenseSpec::default()
            },
            SenseSpec {
                delay_steps,
                ..every_knob()
            },
        ] {
            let (_, mut starts) = crowd(Connectivity::LineOfSight);
            // Some start inside the bodies, and some next to them.
            let obstacles = vec![Obstacle::new(c(0.0, 1.5), 1.0), Obstacle::new(c(0.5, -1.8), 0.8)];
            for (k, o) in obstacles.iter().enumerate() {
                for m in 0..6 {
                    let th = m as f64 + k as f64;
                    starts.push(o.center + Complex64::from_polar(o.radius * (0.7 + 0.1 * m as f64), th));
                }
            }
            let world =
                World::of_field(Arc::new(uniform(obstacles.clone()))).with_swarm(Some(laws(Connectivity::LineOfSight, View::Front, range)));
            let mut cfg = config(Integrator::Euler, 400);
            cfg.contact = Contact::Pass;
            let mut sim = Simulation::new(world, cfg, &starts).unwrap().with_sensing(spec).unwrap();
            let (mut closest, mut pairs, mut hit) = (f64::INFINITY, std::collections::BTreeSet::new(), std::collections::BTreeSet::new());
            let mut frames = 0;
            let out = sim
                .run(&mut |f: &swarmflow::sim::Frame| {
                    frames += 1;
                    let n = f.x.len();
                    for i in 0..n {
                        for o in &obstacles {
                            let (px, py) = (o.center.re - f.x[i], o.center.im - f.y[i]);
                            if px * px + py * py < o.body * o.body {
                                hit.insert(i);
                            }
                        }
                        for j in (i + 1)..n {
                            let (dx, dy) = (f.x[j] - f.x[i], f.y[j] - f.y[i]);
                            let d2 = dx * dx + dy * dy;
                            closest = closest.min(d2.sqrt());
                            if d2 < 4.0 * cfg.agent_radius * cfg.agent_radius {
                                pairs.insert((i, j));
                            }
                        }
                    }
                    std::ops::ControlFlow::Continue(())
                })
                .unwrap();
            assert_eq!(frames, 401);
            let m = out.metrics;
            assert!(
                !pairs.is_empty() && !hit.is_empty(),
                "a crowd that meets itself and the bodies: {} pairs, {} hit",
                pairs.len(),
                hit.len()
            );
            assert_eq!(m.min_agent_distance, Some(closest), "range {range}, {spec:?}");
            assert_eq!(m.agent_agent_collisions, pairs.len(), "range {range}, {spec:?}");
            assert_eq!(m.agents_collided, hit.into_iter().collect::<Vec<_>>(), "range {range}, {spec:?}");
        }
    }
}
