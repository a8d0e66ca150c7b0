//! `swarmflow bench`: agent-steps per second at constant density (0.7 agents
//! per unit area, one obstacle per 50 units of area, sensor range 3,
//! thresholded flow, front view, repellents on) for growing swarms, every
//! connectivity, one thread and two.

use crate::failure::{Failure, Result, say};
use serde_json::json;
use std::time::Instant;
use swarmflow::sim::Frame;
use swarmflow_scenario::synthetic::constant_density;

/// Arguments of `swarmflow bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Swarm sizes (default 1000, 10000, 100000, 1000000).
    #[arg(long, value_delimiter = ',')]
    pub agents: Vec<usize>,
    /// Connectivities (default all, line-of-sight, random).
    #[arg(long, value_delimiter = ',')]
    pub connectivity: Vec<String>,
    /// Thread counts to compare (default 1 and 2).
    #[arg(long, value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// The flow method of the field.
    #[arg(long, default_value = "thresholded")]
    pub method: String,
    /// About this many agent-steps per measurement (runs of 10 steps, repeated; each timed from its first state to its last).
    #[arg(long, default_value_t = 4_000_000)]
    pub work: u64,
    /// Measure each thread count this many times, alternating between them,
    /// and keep the fastest of each: speed-ups that a moment of a shared
    /// machine's slowness cannot skew as much.
    #[arg(long, default_value_t = 1)]
    pub rounds: usize,
    /// Robot models to compare, interleaved round by round (default
    /// point): `point`, `unicycle`, `diff-drive` (wheelbase 0.5),
    /// `double-integrator`; each after the first also reports its cost
    /// against the first.
    #[arg(long, value_delimiter = ',')]
    pub robot: Vec<String>,
    /// `KEY=VALUE` overrides of the synthetic scenario (repeatable; e.g.
    /// `--set robot.max_turn_rate=3.0`, `--set sense.delay=0.02`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The overrides that make the synthetic scenario's robots `model`.
fn robot_overrides(model: &str) -> Vec<String> {
    match model {
        "point" => Vec::new(),
        "diff-drive" => vec![format!("robot.model=\"{model}\""), "robot.wheelbase=0.5".into()],
        _ => vec![format!("robot.model=\"{model}\"")],
    }
}

/// Steps per run: short, so the density stays what the table says.
const STEPS: u64 = 10;

struct Row {
    agents: usize,
    connectivity: String,
    robot: String,
    threads: usize,
    /// Steps timed, over all runs.
    steps: u64,
    /// The time of those steps.
    seconds: f64,
    /// The time of the whole runs (with the first state and the final
    /// metrics).
    run_seconds: f64,
    runs: u64,
    /// The share of CPU time the hypervisor took during the measurement.
    steal: Option<f64>,
    /// The rate and steal of every round, in order (this row is the
    /// fastest).
    rounds: Vec<(f64, Option<f64>)>,
}

/// The machine's CPU time counters (`/proc/stat`, Linux): `(steal, total)`
/// in ticks; `None` elsewhere.
fn cpu_ticks() -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let v: Vec<u64> = line.split_whitespace().skip(1).map(|t| t.parse().ok()).collect::<Option<_>>()?;
    // user nice system idle iowait irq softirq steal (guest counted in user)
    let total = v.iter().take(8).sum();
    Some((*v.get(7)?, total))
}

/// The share of CPU time the hypervisor took since `ticks` were read
/// (`None` without `/proc/stat`, or when no tick has passed).
fn steal_since(ticks: Option<(u64, u64)>) -> Option<f64> {
    match (ticks, cpu_ticks()) {
        (Some((s0, t0)), Some((s1, t1))) if t1 > t0 => Some((s1 - s0) as f64 / (t1 - t0) as f64),
        _ => None,
    }
}

impl Row {
    fn clone_row(&self) -> Row {
        Row {
            connectivity: self.connectivity.clone(),
            robot: self.robot.clone(),
            rounds: self.rounds.clone(),
            ..*self
        }
    }

    fn rate(&self) -> f64 {
        self.agents as f64 * self.steps as f64 / self.seconds
    }
}

fn measure(
    agents: usize,
    connectivity: &str,
    method: &str,
    threads: usize,
    steps: u64,
    work: u64,
    robot: &str,
    set: &[String],
) -> Result<Row> {
    let text = constant_density(agents, connectivity, method, steps, 1);
    let mut overrides = robot_overrides(robot);
    overrides.extend(set.iter().cloned());
    let s = swarmflow_scenario::parse(&text, "bench", &overrides)?;
    let prepared = s.prepare(None)?;
    let cfg = prepared.config;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure::Run(e.to_string()))?;
    // Short runs, repeated: long ones would let the swarm clump and change
    // the density the table is about.
    let repeats = (work / (agents as u64 * cfg.steps)).max(1);
    let ticks = cpu_ticks();
    // Each run is timed from its first state to its last, both seen by the
    // observer once their velocities are known: with the scenario's Euler
    // steps, exactly `cfg.steps` whole steps (move, grid, velocity pass with
    // every event, NaN check, stuck tracking, swarm radius), as a long run
    // takes them. (RK4 would run step 0's stages before the first frame.)
    // Building the simulation, the first state's pass and the end-of-run
    // metrics are timed apart.
    let (seconds, run_seconds) = pool.install(|| -> Result<(f64, f64)> {
        let (mut steady, mut whole) = (0.0, 0.0);
        for _ in 0..repeats {
            let mut sim = prepared.simulation().map_err(|e| Failure::Run(e.to_string()))?;
            let mut first = None;
            let mut last = None;
            let mut watch = |f: &Frame| {
                if f.step == 0 {
                    first = Some(Instant::now());
                }
                if f.last {
                    last = Some(Instant::now());
                }
                std::ops::ControlFlow::Continue(())
            };
            let t0 = Instant::now();
            sim.run(&mut watch).map_err(|e| Failure::Run(e.to_string()))?;
            whole += t0.elapsed().as_secs_f64();
            match (first, last) {
                (Some(a), Some(b)) => steady += (b - a).as_secs_f64(),
                _ => return Err(Failure::Run("the run ended before its last state".into())),
            }
        }
        Ok((steady, whole))
    })?;
    let steal = steal_since(ticks);
    Ok(Row {
        agents,
        connectivity: connectivity.to_string(),
        robot: robot.to_string(),
        threads,
        steps: cfg.steps * repeats,
        seconds,
        run_seconds,
        runs: repeats,
        steal,
        rounds: Vec::new(),
    })
}

/// Iterations of the ceiling's arithmetic loop (about 0.15 s on one core).
const CEILING_ITERATIONS: u64 = 40_000_000;

/// The throughput of `copies` threads each running the same independent
/// arithmetic loop (no memory, no sharing), in iterations per second. More
/// copies than cores share the work of as many as there are cores.
fn arithmetic_throughput(copies: usize) -> Option<f64> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let iterations = (CEILING_ITERATIONS * cores as u64 / copies.max(cores) as u64).max(1);
    let arithmetic = || -> f64 {
        // Sixteen independent chains: bound by the floating-point units.
        let mut x = [0.0f64; 16];
        for (k, v) in x.iter_mut().enumerate() {
            *v = std::hint::black_box(k as f64);
        }
        let (a, b) = (std::hint::black_box(0.999_999_9), std::hint::black_box(1e-7));
        for _ in 0..iterations {
            for v in &mut x {
                *v = *v * a + b;
            }
        }
        x.iter().sum()
    };
    let t0 = Instant::now();
    let spawned = std::thread::scope(|s| {
        (0..copies).all(|_| {
            std::thread::Builder::new()
                .spawn_scoped(s, || std::hint::black_box(arithmetic()))
                .is_ok()
        })
    });
    spawned.then(|| (copies as u64 * iterations) as f64 / t0.elapsed().as_secs_f64())
}

/// What `threads[k]` threads can gain over `threads[0]` on this machine at
/// best: independent copies of an arithmetic loop, best of three, so that a
/// reader can tell a program that does not scale from a machine that does
/// not (a virtual machine's cores may share a physical one, or be taken by
/// the hypervisor).
fn ceiling(threads: &[usize]) -> Vec<(usize, f64)> {
    let mut best = vec![0.0f64; threads.len()];
    for _ in 0..3 {
        for (b, &t) in best.iter_mut().zip(threads) {
            // A thread the system refuses: no ceiling rather than a wrong one.
            let Some(r) = arithmetic_throughput(t) else {
                return Vec::new();
            };
            *b = b.max(r);
        }
    }
    threads.iter().zip(&best).map(|(&t, &b)| (t, b / best[0])).collect()
}

/// What `bench` measures, its arguments checked (before anything is
/// measured): the swarm sizes, connectivities, thread counts and robots.
struct Plan {
    agents: Vec<usize>,
    conns: Vec<String>,
    threads: Vec<usize>,
    robots: Vec<String>,
}

/// The arguments of `bench`, checked.
fn plan(args: &BenchArgs) -> Result<Plan> {
    let agents = if args.agents.is_empty() {
        vec![1_000, 10_000, 100_000, 1_000_000]
    } else {
        args.agents.clone()
    };
    let conns = if args.connectivity.is_empty() {
        vec!["all".to_string(), "line-of-sight".into(), "random".into()]
    } else {
        args.connectivity.clone()
    };
    let threads = if args.threads.is_empty() {
        vec![1, 2]
    } else {
        args.threads.clone()
    };
    for c in &conns {
        if !["all", "line-of-sight", "random"].contains(&c.as_str()) {
            return Err(Failure::Input(format!("--connectivity {c}: not one of all, line-of-sight, random")));
        }
    }
    if !["exact", "thresholded", "superposed"].contains(&args.method.as_str()) {
        return Err(Failure::Input(format!(
            "--method {}: not one of exact, thresholded, superposed",
            args.method
        )));
    }
    if let Some(n) = agents.iter().find(|&&n| n == 0 || n as u64 > swarmflow_scenario::MAX_AGENTS as u64) {
        return Err(Failure::Input(format!(
            "--agents {n}: must be from 1 to {}",
            swarmflow_scenario::MAX_AGENTS
        )));
    }
    for &t in &threads {
        super::check_threads(t)?;
    }
    if args.rounds == 0 {
        return Err(Failure::Input("--rounds must be at least 1".into()));
    }
    let robots = if args.robot.is_empty() {
        vec!["point".to_string()]
    } else {
        args.robot.clone()
    };
    let names: Vec<&str> = swarmflow::sim::Model::ALL.iter().map(|m| m.name()).collect();
    for r in &robots {
        if !names.contains(&r.as_str()) {
            return Err(Failure::Input(format!("--robot {r}: not one of {}", names.join(", "))));
        }
    }
    // The overrides are checked once, before anything is measured.
    for r in &robots {
        let mut o = robot_overrides(r);
        o.extend(args.set.iter().cloned());
        swarmflow_scenario::parse(&constant_density(10, "all", &args.method, STEPS, 1), "bench", &o)?;
    }
    Ok(Plan {
        agents,
        conns,
        threads,
        robots,
    })
}

pub fn bench(args: &BenchArgs) -> Result {
    let Plan {
        agents,
        conns,
        threads,
        robots,
    } = plan(args)?;
    let mut rows = Vec::new();
    if !args.json {
        say!(
            "constant density: 0.7 agents/unit^2, 1 obstacle/50 unit^2, sensor range 3, {} flow, front view, repellents; {} cores available",
            args.method,
            std::thread::available_parallelism().map_or(1, |n| n.get())
        );
        say!(
            "{:>9} {:>14} {:>18} {:>7} {:>6} {:>14} {:>12} {:>9} {:>6}",
            "agents",
            "connectivity",
            "robot",
            "threads",
            "steps",
            "agent-steps/s",
            "ns/agent-step",
            "speed-up",
            "steal"
        );
    }
    for &n in &agents {
        for c in &conns {
            // Round by round, each robot and thread count in turn; the
            // fastest of each.
            let cells: Vec<(&String, usize)> = robots.iter().flat_map(|r| threads.iter().map(move |&t| (r, t))).collect();
            let mut best: Vec<Option<Row>> = cells.iter().map(|_| None).collect();
            let mut rates: Vec<Vec<(f64, Option<f64>)>> = vec![Vec::new(); cells.len()];
            for _ in 0..args.rounds {
                for (k, &(robot, t)) in cells.iter().enumerate() {
                    let r = measure(n, c, &args.method, t, STEPS, args.work, robot, &args.set)?;
                    rates[k].push((r.rate(), r.steal));
                    if best[k].as_ref().is_none_or(|b| r.rate() > b.rate()) {
                        best[k] = Some(r);
                    }
                }
            }
            let best: Vec<Row> = best
                .into_iter()
                .zip(rates)
                .map(|(r, rates)| {
                    let mut r = r.expect("at least one round");
                    r.rounds = rates;
                    r
                })
                .collect();
            for (k, r) in best.iter().enumerate() {
                // Against the first thread count of the same robot.
                let first = &best[k - k % threads.len()];
                let speedup = r.rate() / first.rate();
                // Against the first robot at the same thread count.
                let cost = (robots.len() > 1).then(|| best[k % threads.len()].rate() / r.rate());
                if !args.json {
                    say!(
                        "{:>9} {:>14} {:>18} {:>7} {:>6} {:>14.0} {:>12.1} {:>8.2}x {:>6}{}",
                        r.agents,
                        r.connectivity,
                        r.robot,
                        r.threads,
                        r.steps,
                        r.rate(),
                        1e9 / r.rate(),
                        speedup,
                        r.steal.map_or("-".to_string(), |s| format!("{:.0}%", 100.0 * s)),
                        cost.map_or(String::new(), |c| format!("  {c:.2}x the time of {}", robots[0]))
                    );
                }
                rows.push((r.clone_row(), speedup, cost));
            }
        }
    }
    // After the table: a moment of its own, with its own steal reading.
    let ticks = cpu_ticks();
    let ceiling = if threads.len() > 1 { ceiling(&threads) } else { Vec::new() };
    let ceiling_steal = steal_since(ticks);
    if !args.json && !ceiling.is_empty() {
        let gains: Vec<String> = ceiling.iter().skip(1).map(|(t, g)| format!("{t} threads {g:.2}x")).collect();
        say!(
            "ceiling, measured after the table (steal {}): independent arithmetic on this machine runs {} the speed of {} thread(s); the speed-ups above cannot go much past it",
            ceiling_steal.map_or("-".to_string(), |s| format!("{:.0}%", 100.0 * s)),
            gains.join(", "),
            threads[0]
        );
    }
    // Over every round, the dropped ones included.
    let worst = rows
        .iter()
        .flat_map(|(r, _, _)| r.rounds.iter().filter_map(|q| q.1))
        .fold(0.0, f64::max);
    if !args.json && worst > 0.05 {
        say!(
            "note: the hypervisor took up to {:.0}% of this machine's CPU time during these measurements (steal); times and speed-ups are unreliable",
            100.0 * worst
        );
    }
    if args.json {
        let out: Vec<_> = rows
            .iter()
            .map(|(r, s, cost)| {
                json!({"agents": r.agents, "connectivity": r.connectivity, "robot": r.robot, "time_over_first_robot": cost,
                       "threads": r.threads, "steps": r.steps, "seconds": r.seconds,
                       "runs": r.runs, "run_seconds": r.run_seconds,
                       "agent_steps_per_second": r.rate(), "ns_per_agent_step": 1e9 / r.rate(), "speedup_over_first_thread_count": s,
                       "cpu_steal_fraction": r.steal, "agent_steps_per_second_of_each_round": r.rounds.iter().map(|q| q.0).collect::<Vec<_>>(),
                       "cpu_steal_fraction_of_each_round": r.rounds.iter().map(|q| q.1).collect::<Vec<_>>()})
            })
            .collect();
        say!(
            "{}",
            json!({"method": args.method, "density": 0.7, "sensor_range": 3.0, "rounds": args.rounds, "set": args.set, "results": out,
                   "ceiling": ceiling.iter().map(|(t, g)| json!({"threads": t, "speedup_over_first_thread_count": g})).collect::<Vec<_>>(),
                   "ceiling_cpu_steal_fraction": ceiling_steal})
        );
    }
    Ok(())
}
