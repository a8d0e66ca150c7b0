//! The steppable core: `step` against `run` (the same bits), metrics in
//! the middle of a run that leave it undisturbed, the control input
//! against its closed form, and the state set between steps.

use std::sync::Arc;
use swarmflow::Complex64;
use swarmflow::SimError;
use swarmflow::flow::{Field, FieldSpec, FlowField, FreeStream, Method, Obstacle, Sink, Uniform};
use swarmflow::sim::{CounterRng, Integrator, NoObserver, SimConfig, Simulation, StopReason, World};
use swarmflow::swarm::{Connectivity, Interaction, Repellent, SwarmLaws, View};

fn c(x: f64, y: f64) -> Complex64 {
    Complex64::new(x, y)
}

/// Three obstacles with repellents, a capturing sink, random connectivity
/// and a goal line: every branch of a step.
fn busy_world(connectivity: Connectivity) -> (World, Vec<Complex64>) {
    let obstacles = vec![
        Obstacle::new(c(0.0, 1.5), 1.0),
        Obstacle::new(c(0.5, -1.8), 0.8),
        Obstacle::new(c(4.0, 0.2), 0.7),
    ];
    let field = Field::build(FieldSpec {
        free: FreeStream {
            uniform: Some(Uniform { speed: 1.0, angle: 0.1 }),
            sinks: vec![Sink {
                at: c(8.0, 0.0),
                strength: 2.0,
                capture: 0.6,
            }],
        },
        obstacles: obstacles.clone(),
        method: Method::Exact,
        escape: None,
    })
    .unwrap();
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
    let world = World::of_field(Arc::new(field))
        .with_repellents(repellents)
        .with_swarm(Some(SwarmLaws {
            interaction: Interaction::default(),
            sensor_range: 2.5,
            view: View::Front,
            connectivity,
            switching: None,
        }));
    let rng = CounterRng::new(9);
    let starts = (0..60)
        .map(|i| {
            let (u, v) = rng.start_draw(i, 0);
            c(-6.0 + 2.0 * u, -2.0 + 4.0 * v)
        })
        .collect();
    (world, starts)
}

fn config(integrator: Integrator, steps: u64) -> SimConfig {
    SimConfig {
        dt: 0.01,
        steps,
        integrator,
        seed: 4,
        record_every: 1,
        stuck_speed: 1e-3,
        stuck_window: 20,
        agent_radius: 0.05,
        contact: swarmflow::sim::Contact::Stop,
        on_arrival: swarmflow::sim::OnArrival::Stay,
    }
}

/// `step` to the end and `finish` give `run`'s positions and metrics, bit
/// for bit, for both integrators and every connectivity.
#[test]
fn stepping_gives_the_bits_of_a_run() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        for connectivity in [Connectivity::All, Connectivity::LineOfSight, Connectivity::Random] {
            let (world, starts) = busy_world(connectivity);
            let cfg = config(integrator, 1500);
            let whole = Simulation::new(world.clone(), cfg, &starts).unwrap().run(&mut NoObserver).unwrap();
            let mut sim = Simulation::new(world, cfg, &starts).unwrap();
            let mut arrived = 0;
            while !sim.is_finished() {
                arrived += sim.step().unwrap().arrived.len();
            }
            let stepped = sim.finish().unwrap();
            assert_eq!(stepped.stop, StopReason::Completed);
            assert_eq!(stepped.x, whole.x, "{integrator:?} {connectivity:?}");
            assert_eq!(stepped.y, whole.y);
            assert_eq!(stepped.metrics, whole.metrics);
            // The events of the steps add up to the run's (those arriving
            // at the last state are seen by `finish`).
            assert!(arrived <= whole.metrics.arrived && whole.metrics.arrived > 0, "{arrived}");
            assert!(matches!(sim.step(), Err(SimError::Finished { step: 1500 })));
        }
    }
}

/// `metrics()` in the middle of a run describes the run so far (the
/// current state as its last) and leaves the simulation as it was.
#[test]
fn metrics_in_the_middle_leave_the_run_undisturbed() {
    let (world, starts) = busy_world(Connectivity::Random);
    let cfg = config(Integrator::Rk4, 300);
    let whole = Simulation::new(world.clone(), cfg, &starts).unwrap().run(&mut NoObserver).unwrap();
    let short = Simulation::new(world.clone(), config(Integrator::Rk4, 120), &starts)
        .unwrap()
        .run(&mut NoObserver)
        .unwrap();
    let mut sim = Simulation::new(world, cfg, &starts).unwrap();
    for _ in 0..120 {
        sim.step().unwrap();
    }
    let middle = sim.metrics().unwrap();
    assert!(!middle.complete);
    assert_eq!(middle.steps, 120);
    // The same as a run of 120 steps, but for `complete`.
    let mut expected = short.metrics.clone();
    expected.complete = false;
    assert_eq!(middle, expected);
    let end = sim.run(&mut NoObserver).unwrap();
    assert_eq!(end.x, whole.x);
    assert_eq!(end.metrics, whole.metrics);
}

/// The flow switched off.
struct Still;

impl FlowField for Still {
    fn velocity(&self, _: Complex64, _: f64) -> Complex64 {
        c(0.0, 0.0)
    }
}

/// With no flow and no swarm, an agent driven by a constant extra velocity
/// `u` is at `x0 + n dt u` after `n` steps, with either integrator; a
/// frozen agent ignores it, and taking it away stops the drive.
#[test]
fn the_extra_velocity_drives_agents() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let world = World::of_flow(Arc::new(Still));
        let cfg = SimConfig {
            dt: 0.25,
            steps: 100,
            integrator,
            seed: 0,
            record_every: 1,
            stuck_speed: 1e-3,
            stuck_window: 4,
            agent_radius: 0.0,
            contact: swarmflow::sim::Contact::Stop,
            on_arrival: swarmflow::sim::OnArrival::Stay,
        };
        let mut sim = Simulation::new(world, cfg, &[c(0.0, 0.0), c(1.0, 1.0)]).unwrap();
        sim.set_frozen(1, true).unwrap();
        sim.set_extra_velocity(Some((&[2.0, 5.0], &[-1.0, 5.0]))).unwrap();
        for _ in 0..8 {
            sim.step().unwrap();
        }
        let (x, y) = sim.positions();
        assert_eq!((x[0], y[0]), (4.0, -2.0), "{integrator:?}");
        assert_eq!((x[1], y[1]), (1.0, 1.0), "a frozen agent stays");
        assert_eq!(sim.velocities().0[0], 2.0);
        sim.set_extra_velocity(None).unwrap();
        sim.step().unwrap();
        assert_eq!(sim.positions().0[0], 4.0);
        assert!(sim.set_extra_velocity(Some((&[f64::NAN, 0.0], &[0.0, 0.0]))).is_err());
        assert!(sim.set_extra_velocity(Some((&[1.0], &[0.0]))).is_err());
        // Path length counts the moves: 8 steps of |u| dt.
        let m = sim.metrics().unwrap();
        assert!((m.path_length_mean - 0.5 * 8.0 * 0.25 * 5f64.sqrt()).abs() < 1e-12);
    }
}

/// Positions set between steps are where the next step starts; bad ones
/// are refused and change nothing.
#[test]
fn positions_can_be_set_between_steps() {
    let (world, starts) = busy_world(Connectivity::LineOfSight);
    let cfg = config(Integrator::Euler, 50);
    let mut a = Simulation::new(world.clone(), cfg, &starts).unwrap();
    for _ in 0..10 {
        a.step().unwrap();
    }
    let (x, y) = (a.positions().0.to_vec(), a.positions().1.to_vec());
    let mut b = Simulation::new(world, cfg, &starts).unwrap();
    assert!(b.set_positions(&x[..3], &y[..3]).is_err());
    let mut bad = x.clone();
    bad[7] = f64::INFINITY;
    assert!(b.set_positions(&bad, &y).is_err());
    assert_eq!(b.positions().0, &starts.iter().map(|z| z.re).collect::<Vec<_>>()[..]);
    b.set_positions(&x, &y).unwrap();
    a.step().unwrap();
    b.step().unwrap();
    // The same state and the same flow (time enters only the escape
    // vortex, absent here): the same move.
    assert_eq!(a.positions(), b.positions());
}

/// A run's outcome is the same however often it is asked for, also after
/// the agents are moved once it has ended (its final positions are the
/// state's until then, and kept when they are moved).
#[test]
fn the_outcome_keeps_its_final_positions() {
    let (world, starts) = busy_world(Connectivity::LineOfSight);
    let mut sim = Simulation::new(world, config(Integrator::Euler, 5), &starts).unwrap();
    let ran = sim.run(&mut NoObserver).unwrap();
    assert_eq!((ran.x.as_slice(), ran.y.as_slice()), sim.positions());
    let again = sim.finish().unwrap();
    assert_eq!((&again.x, &again.y), (&ran.x, &ran.y));
    let moved: Vec<f64> = ran.x.iter().map(|x| x + 1.0).collect();
    sim.set_positions(&moved, &ran.y).unwrap();
    assert_eq!(sim.positions().0, &moved[..]);
    let after = sim.finish().unwrap();
    assert_eq!((&after.x, &after.y), (&ran.x, &ran.y), "moving the agents changed the outcome");
    assert_eq!(format!("{:?}", after.metrics), format!("{:?}", ran.metrics));
}

/// A path whose squared steps overflow (or underflow) is still measured:
/// `path_length_mean` stays finite and right (it was infinite, printed as
/// null).
#[test]
fn path_lengths_of_huge_and_tiny_steps() {
    for (u, steps) in [(3e200, 4u64), (4e-160, 4)] {
        let world = World::of_flow(Arc::new(Still));
        let cfg = SimConfig {
            dt: 0.5,
            steps,
            integrator: Integrator::Euler,
            seed: 0,
            record_every: 1,
            stuck_speed: 0.0,
            stuck_window: 1,
            agent_radius: 0.0,
            contact: swarmflow::sim::Contact::Stop,
            on_arrival: swarmflow::sim::OnArrival::Stay,
        };
        let mut sim = Simulation::new(world, cfg, &[c(0.0, 0.0)]).unwrap();
        sim.set_extra_velocity(Some((&[u], &[u]))).unwrap();
        let m = sim.run(&mut NoObserver).unwrap().metrics;
        let want = steps as f64 * 0.5 * u * 2f64.sqrt();
        assert!(
            (m.path_length_mean - want).abs() <= 1e-14 * want,
            "{u}: {} vs {want}",
            m.path_length_mean
        );
    }
}

/// An agent added before the first step is the same as one started with
/// the others: the same bits, the same metrics (either integrator, with an
/// extra velocity in force and with arrivals retiring); one added in the
/// middle of a run is stepped and counted from there.
#[test]
fn agents_can_join_between_steps() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        for on_arrival in [swarmflow::sim::OnArrival::Stay, swarmflow::sim::OnArrival::Retire] {
            let (world, starts) = busy_world(Connectivity::LineOfSight);
            let cfg = SimConfig {
                on_arrival,
                ..config(integrator, 400)
            };
            let whole = Simulation::new(world.clone(), cfg, &starts).unwrap().run(&mut NoObserver).unwrap();
            let (last, first) = starts.split_last().unwrap();
            let mut sim = Simulation::new(world.clone(), cfg, first).unwrap();
            sim.set_extra_velocity(Some((&vec![0.0; first.len()], &vec![0.0; first.len()])))
                .unwrap();
            assert_eq!(sim.add_agent(*last).unwrap(), first.len());
            assert_eq!(sim.extra_velocity().unwrap().0.len(), starts.len());
            let joined = sim.run(&mut NoObserver).unwrap();
            assert_eq!(joined.x, whole.x, "{integrator:?} {on_arrival:?}");
            assert_eq!(joined.y, whole.y);
            assert_eq!(joined.metrics, whole.metrics);

            let mut sim = Simulation::new(world, cfg, &starts).unwrap();
            for _ in 0..100 {
                sim.step().unwrap();
            }
            let k = sim.add_agent(c(-5.0, 0.1)).unwrap();
            assert_eq!(k, starts.len());
            for _ in 0..50 {
                sim.step().unwrap();
            }
            let (x, _) = sim.positions();
            assert!(x[k] > -5.0, "the new agent moves downstream: {}", x[k]);
            let m = sim.finish().unwrap().metrics;
            assert_eq!(m.agents, starts.len() + 1);
            assert!(sim.add_agent(c(0.0, 0.0)).is_err(), "a finished run takes no agent");
        }
    }
    let (world, starts) = busy_world(Connectivity::All);
    let mut sim = Simulation::new(world, config(Integrator::Euler, 10), &starts).unwrap();
    assert!(sim.add_agent(c(f64::NAN, 0.0)).is_err());
    assert_eq!(sim.len(), starts.len());
}

/// Setting the same world again changes nothing; a world whose obstacle
/// has moved is where the next state's clearance and collisions are
/// measured.
#[test]
fn the_world_can_change_between_steps() {
    let (world, starts) = busy_world(Connectivity::Random);
    let cfg = config(Integrator::Rk4, 200);
    let whole = Simulation::new(world.clone(), cfg, &starts).unwrap().run(&mut NoObserver).unwrap();
    let mut sim = Simulation::new(world.clone(), cfg, &starts).unwrap();
    for _ in 0..80 {
        sim.step().unwrap();
    }
    sim.set_world(world.clone()).unwrap();
    let end = sim.run(&mut NoObserver).unwrap();
    assert_eq!(end.x, whole.x);
    assert_eq!(end.metrics, whole.metrics);

    // The first obstacle dragged onto agent 0.
    let mut sim = Simulation::new(world.clone(), config(Integrator::Euler, 200), &starts).unwrap();
    for _ in 0..10 {
        sim.step().unwrap();
    }
    let (x, y) = sim.positions();
    let onto = c(x[0], y[0] + 0.3);
    let mut spec = world.flow.spec().clone();
    spec.obstacles[0].center = onto;
    let field = Arc::new(Field::build(spec.clone()).unwrap());
    let mut moved = world.clone();
    moved.flow = field;
    moved.obstacles = spec.obstacles.clone();
    sim.set_world(moved).unwrap();
    let events = sim.step().unwrap();
    assert!(events.inside.contains(&0), "{:?}", events.inside);
    assert!(events.min_clearance.unwrap() < 0.0);
    assert!(sim.collided()[0]);
}

/// `step_summarized` takes the step `step` takes and measures the state
/// it starts from as a run's time series does.
#[test]
fn a_step_can_report_its_state_measures() {
    let (world, starts) = busy_world(Connectivity::LineOfSight);
    let cfg = config(Integrator::Euler, 120);
    let mut rows = Vec::new();
    struct Rows<'a>(&'a mut Vec<swarmflow::sim::StateSummary>);
    impl swarmflow::sim::Observer for Rows<'_> {
        fn observe(&mut self, f: &swarmflow::sim::Frame) -> std::ops::ControlFlow<()> {
            self.0.push(*f.summary.unwrap());
            std::ops::ControlFlow::Continue(())
        }
        fn wants_summary(&mut self, _: u64, _: bool) -> bool {
            true
        }
    }
    let whole = Simulation::new(world.clone(), cfg, &starts)
        .unwrap()
        .run(&mut Rows(&mut rows))
        .unwrap();
    let mut sim = Simulation::new(world, cfg, &starts).unwrap();
    for row in &rows[..120] {
        let (events, summary) = sim.step_summarized().unwrap();
        assert_eq!(&summary, row);
        assert_eq!(events.step, row.step);
    }
    assert_eq!(sim.finish().unwrap().x, whole.x);
    assert!(rows.iter().any(|r| r.arrived > 0 || r.min_clearance.is_some()));
}
