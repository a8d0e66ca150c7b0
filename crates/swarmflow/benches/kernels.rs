//! Kernels: flow evaluation per method and obstacle count, the exact
//! method's build, the neighbour grid, and one full step of a
//! constant-density swarm. `cargo bench -p swarmflow`.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::Arc;
use swarmflow::Complex64;
use swarmflow::flow::{Field, FieldSpec, FreeStream, Method, Obstacle, Uniform};
use swarmflow::sim::grid::NeighborGrid;
use swarmflow::sim::{CounterRng, Integrator, NoObserver, SimConfig, Simulation, World};
use swarmflow::swarm::{Connectivity, Interaction, Repellent, SwarmLaws, View};

/// `n` obstacles of radius 1 on a jittered lattice of spacing 7.
fn obstacles(n: usize) -> Vec<Obstacle> {
    let side = (n as f64).sqrt().ceil() as usize;
    let r = CounterRng::new(5);
    (0..n)
        .map(|k| {
            let (u, v) = r.start_draw(k, 0);
            let (i, j) = (k % side, k / side);
            Obstacle::new(
                Complex64::new(7.0 * i as f64 + 2.0 * (u - 0.5), 7.0 * j as f64 + 2.0 * (v - 0.5)),
                1.0,
            )
        })
        .collect()
}

fn field(n: usize, method: Method) -> Field {
    Field::build(FieldSpec {
        free: FreeStream {
            uniform: Some(Uniform { speed: 1.0, angle: 0.2 }),
            sinks: vec![],
        },
        obstacles: obstacles(n),
        method,
        escape: None,
    })
    .unwrap()
}

fn points(n: usize, side: f64) -> Vec<Complex64> {
    let r = CounterRng::new(9);
    (0..n)
        .map(|i| {
            let (u, v) = r.start_draw(i, 1);
            Complex64::new(side * u - 3.5, side * v - 3.5)
        })
        .collect()
}

fn flow(c: &mut Criterion) {
    let mut g = c.benchmark_group("velocity");
    // 1,000 and 4,000: past `FAST_MIN`, superposed and exact go through
    // the multipole tree.
    for &k in &[1usize, 10, 100, 1000, 4000] {
        let side = 7.0 * (k as f64).sqrt().ceil();
        let pts = points(1024, side);
        for (name, m) in [
            ("superposed", Method::Superposed),
            ("thresholded", Method::Thresholded { influence: 3.0 }),
            ("exact", Method::Exact),
        ] {
            let f = field(k, m);
            g.throughput(Throughput::Elements(pts.len() as u64));
            g.bench_with_input(BenchmarkId::new(name, k), &pts, |b, pts| {
                b.iter(|| {
                    let mut acc = Complex64::new(0.0, 0.0);
                    for &z in pts {
                        acc += f.velocity(z, 0.0);
                    }
                    black_box(acc)
                })
            });
        }
    }
    g.finish();
    let mut g = c.benchmark_group("exact_build");
    g.sample_size(10);
    for &k in &[2usize, 10, 50, 100, 127, 128, 1000] {
        g.bench_function(BenchmarkId::from_parameter(k), |b| b.iter(|| black_box(field(k, Method::Exact))));
    }
    g.finish();
}

fn grid(c: &mut Criterion) {
    let n = 100_000;
    let side = (n as f64 / 0.7).sqrt();
    let pts = points(n, side);
    let xs: Vec<f64> = pts.iter().map(|z| z.re).collect();
    let ys: Vec<f64> = pts.iter().map(|z| z.im).collect();
    let mut g = c.benchmark_group("neighbour_grid");
    g.throughput(Throughput::Elements(n as u64));
    let mut grid = NeighborGrid::default();
    g.bench_function("build_100k", |b| b.iter(|| grid.build(black_box(&xs), black_box(&ys), 3.0)));
    grid.build(&xs, &ys, 3.0);
    g.bench_function("query_all_100k", |b| {
        b.iter(|| {
            let mut count = 0usize;
            for i in 0..n {
                grid.for_each_candidate(xs[i], ys[i], |_, x, y| {
                    if (x - xs[i]).powi(2) + (y - ys[i]).powi(2) <= 9.0 {
                        count += 1;
                    }
                })
            }
            black_box(count)
        })
    });
    g.finish();
}

fn step(c: &mut Criterion) {
    let n = 20_000usize;
    let side = (n as f64 / 0.7).sqrt();
    let k = (side * side / 50.0) as usize;
    let f = Field::build(FieldSpec {
        free: FreeStream {
            uniform: Some(Uniform { speed: 1.0, angle: 0.0 }),
            sinks: vec![],
        },
        obstacles: obstacles(k),
        method: Method::Thresholded { influence: 3.0 },
        escape: None,
    })
    .unwrap();
    let obs = f.obstacles().to_vec();
    let rep = vec![
        Some(Repellent {
            strength: 5.0,
            width: 1.0,
            reach: 1.5
        });
        obs.len()
    ];
    let starts: Vec<Complex64> = points(n, side).into_iter().filter(|z| f.in_domain(*z)).collect();
    let mut g = c.benchmark_group("full_step");
    g.sample_size(10);
    g.throughput(Throughput::Elements(starts.len() as u64 * 5));
    for (name, conn) in [
        ("all", Connectivity::All),
        ("line-of-sight", Connectivity::LineOfSight),
        ("random", Connectivity::Random),
    ] {
        let laws = SwarmLaws {
            interaction: Interaction::default(),
            sensor_range: 3.0,
            view: View::Front,
            connectivity: conn,
            switching: None,
        };
        let world = World {
            flow: Arc::new(f.clone()),
            obstacles: obs.clone(),
            repellents: rep.clone(),
            sinks: vec![],
            swarm: Some(laws),
            goal: None,
        };
        let cfg = SimConfig {
            dt: 0.01,
            steps: 4,
            integrator: Integrator::Euler,
            seed: 1,
            record_every: 1,
            stuck_speed: 1e-3,
            stuck_window: 100,
            agent_radius: 0.0,
            contact: swarmflow::sim::Contact::Stop,
            on_arrival: swarmflow::sim::OnArrival::Stay,
        };
        g.bench_function(BenchmarkId::new("20k_agents_5_states", name), |b| {
            b.iter_batched(
                || Simulation::new(world.clone(), cfg, &starts).unwrap(),
                |mut s| black_box(s.run(&mut NoObserver).unwrap().x.len()),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, flow, grid, step);
criterion_main!(benches);
