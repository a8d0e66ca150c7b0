//! Drives the real `swarmflow` binary in temporary directories: every
//! command, every exit code, the JSON shapes, a corpus of malformed
//! scenarios, determinism across thread counts, and an interrupted run.

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarmflow"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

fn corpus() -> Vec<(PathBuf, String, bool)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let mut out: Vec<(PathBuf, String, bool)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            let first = String::from_utf8_lossy(&bytes).lines().next().unwrap_or("").to_string();
            let expect = first
                .strip_prefix("# expect: ")
                .unwrap_or_else(|| panic!("{} lacks '# expect:'", p.display()))
                .to_string();
            // `# only: check run` limits a file to the commands that place agents.
            let only = String::from_utf8_lossy(&bytes)
                .lines()
                .nth(1)
                .is_some_and(|l| l.starts_with("# only: check run"));
            (p, expect, only)
        })
        .collect();
    out.sort();
    out
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn every_malformed_scenario_is_refused_cleanly() {
    let files = corpus();
    assert!(files.len() >= 25, "the corpus has {} files", files.len());
    for (path, expect, only_agents) in files {
        let p = path.to_str().unwrap();
        let mut cmds = vec![vec!["check", p]];
        if !only_agents {
            cmds.push(vec!["stagnation", p, "--json"]);
            cmds.push(vec!["probe", p, "--at", "5,5", "--json"]);
        }
        for cmd in cmds {
            let o = run(&cmd);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd:?}: {err}");
            assert!(err.starts_with("error: "), "{cmd:?}: {err}");
            assert!(err.contains(&expect), "{cmd:?}: expected {expect:?} in {err}");
            assert!(
                err.contains(path.file_name().unwrap().to_str().unwrap()),
                "{cmd:?}: the file is not named: {err}"
            );
            assert!(!err.contains("panicked"), "{cmd:?}: {err}");
            assert!(o.stdout.is_empty(), "{cmd:?}: wrote to stdout on error");
        }
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("o");
        let o = run(&["run", p, "--out", out.to_str().unwrap(), "-q"]);
        assert_eq!(o.status.code(), Some(2), "run {p}: {}", stderr(&o));
        assert!(!out.join("metrics.json").exists(), "run {p} left a metrics.json");
    }
}

#[test]
fn errors_name_the_line_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "s.toml",
        "name = \"x\"\n[flow]\nuniform = { speed = 1.0 }\n\n[[obstacles]]\ncenter = [0.0, 0.0]\nradius = -2.0\n",
    );
    let o = run(&["check", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("s.toml:7: obstacles[0].radius: must be > 0"), "{e}");
}

#[test]
fn missing_file_and_usage_errors_exit_2() {
    for args in [
        vec!["check", "/no/such/file.toml"],
        vec!["frobnicate"],
        vec![],
        vec!["probe", "paper/fig01a"],
        vec!["probe", "paper/fig01a", "--at", "x,y"],
        vec!["probe", "paper/fig01a", "--at", "1e160,0"],
        vec!["plot", "paper/fig01a", "--out", "a.jpg"],
        vec!["check", "paper/fig01a", "--set", "nokey"],
        vec!["check", "paper/fig01a", "--set", "flow.uniform.speed=-1"],
        vec!["run", "paper/fig01a", "--out", "/tmp/x"],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(args.is_empty() || stderr(&o).contains("error"), "{args:?}");
    }
    let o = run(&[
        "check",
        "paper/fig01a",
        "--set",
        "obstacles[3].radius=2",
        "--set",
        "agents.positions[0]=[1, 1]",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["check", "paper/fig01a", "--set", "agents.positions[0]=[1, 1]"]);
    assert!(stderr(&o).contains("cannot add them"), "{}", stderr(&o));
    let o = run(&["check", "paper/fig01a", "--set", "flow.uniform.speed=-1"]);
    assert!(stderr(&o).contains("--set flow.uniform.speed=-1"), "{}", stderr(&o));
    assert_eq!(run(&["--help"]).status.code(), Some(0));
    assert_eq!(run(&["--version"]).status.code(), Some(0));
}

/// Valid scenarios at the edges of the format: keys quoted as TOML allows,
/// and a plot region whose corner is an obstacle's centre or a sink, where
/// the flow has no value (the region is not part of the flow domain).
#[test]
fn quoted_keys_and_singular_region_corners_are_accepted() {
    let o = run(&[
        "probe",
        "paper/fig01a",
        "--set",
        "\"flow\".'uniform'.speed=2",
        "--at",
        "1e6,0",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!((json(&o)["points"][0]["u"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    let o = run(&["check", "paper/fig01a", "--set", "plot.region={min=[0.0,0.0],max=[4.0,4.0]}"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "sink.toml",
        "name = \"s\"\n[flow]\nuniform = { speed = 1.0 }\nsinks = [ { at = [5.0, 0.0], strength = 2.0 } ]\n[plot]\nregion = { min = [0.0, -3.0], max = [5.0, 0.0] }\n",
    );
    for cmd in ["check", "stagnation"] {
        let o = run(&[cmd, p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{cmd}: {}", stderr(&o));
    }
}

/// A reader that closes the pipe early (`swarmflow probe ... | head -1`)
/// ends the command quietly, with exit code 0, not a panic.
#[test]
fn a_closed_pipe_ends_a_command_quietly() {
    let points: Vec<String> = (0..2000).map(|k| format!("{},3", k as f64 * 0.01)).collect();
    let mut args = vec!["probe", "paper/fig01a"];
    for p in &points {
        args.extend(["--at", p.as_str()]);
    }
    for json in [false, true] {
        let mut a = args.clone();
        if json {
            a.push("--json");
        }
        let mut child = bin()
            .args(&a)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    // A closed standard error loses the message, not the exit code.
    let mut child = bin()
        .args(["check", "/no/such/file.toml"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take());
    assert_eq!(child.wait().unwrap().code(), Some(2));
}

#[test]
fn list_and_check_every_builtin() {
    let o = run(&["list"]);
    assert_eq!(o.status.code(), Some(0));
    let names: Vec<String> = stdout(&o)
        .lines()
        .map(|l| l.split_whitespace().next().unwrap().to_string())
        .collect();
    assert!(names.len() >= 14, "{names:?}");
    for n in names {
        let o = run(&["check", &n]);
        assert_eq!(o.status.code(), Some(0), "{n}: {}", stderr(&o));
        assert!(stdout(&o).starts_with("ok: "), "{n}");
    }
}

/// Probe against paper eqs. 6-7 (with the sign of v mended, see the flow tests).
#[test]
fn probe_json_matches_the_single_cylinder() {
    let o = run(&["probe", "paper/fig01a", "--at", "-3,1.5", "--at", "0.5,-2.5", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["time"], 0.0);
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 2);
    for p in pts {
        let (x, y) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
        let (a2, r2) = (4.0, x * x + y * y);
        let u = 1.0 - a2 / (r2 * r2) * (x * x - y * y);
        let vv = -a2 / (r2 * r2) * 2.0 * x * y;
        let psi = y * (1.0 - a2 / r2);
        assert!((p["u"].as_f64().unwrap() - u).abs() < 1e-12);
        assert!((p["v"].as_f64().unwrap() - vv).abs() < 1e-12);
        assert!((p["psi"].as_f64().unwrap() - psi).abs() < 1e-12);
        assert!(p["phi"].is_number());
        assert_eq!((&p["inside"], &p["obstacle"]), (&Value::Bool(false), &Value::Null), "{p}");
    }
    // Inside the cylinder the numbers are the image field's: said, in the
    // JSON and in the text's column.
    let o = run(&["probe", "paper/fig01a", "--at", "0.5,0.5", "--at", "2,0", "--json"]);
    let v = json(&o);
    assert_eq!(
        (&v["points"][0]["inside"], &v["points"][0]["obstacle"]),
        (&Value::Bool(true), &json!(0)),
        "{v}"
    );
    assert_eq!(v["points"][1]["inside"], false, "on the circle is in the flow: {v}");
    let o = run(&["probe", "paper/fig01a", "--at", "0.5,0.5", "--at", "-3,0"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.lines().next_back().is_some_and(|l| l.ends_with("  -")), "{text}");
    assert!(
        text.lines().any(|l| l.ends_with("obstacle 0")) && text.lines().nth(1).is_some_and(|l| l.ends_with("inside")),
        "{text}"
    );
    // At a sink's core the potential has no value, neither part of it.
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "sink.toml",
        "name = \"s\"\n[flow]\nsinks = [ { at = [1.0, 0.0], strength = 2.0 } ]\n",
    );
    let o = run(&["probe", p.to_str().unwrap(), "--at", "1,0", "--at", "2,0", "--json"]);
    let v = json(&o);
    let core = &v["points"][0];
    assert!(core["u"].is_null() && core["psi"].is_null() && core["phi"].is_null(), "{v}");
    // -C ln(z - s): inward speed C / r.
    assert!((v["points"][1]["u"].as_f64().unwrap() + 2.0).abs() < 1e-12, "{v}");
}

/// A step longer than a body is thick is warned about (collisions are
/// counted at the states only); the paper's steps are not.
#[test]
fn a_step_that_can_jump_a_body_is_warned_about() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "jump.toml",
        "name = \"j\"\n[flow]\nuniform = { speed = 1.0 }\n[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\n[agents]\npositions = [[-5.0, 0.05]]\n[sim]\ndt = 10.0\nduration = 10.0\n",
    );
    let out = tmp.path().join("o");
    let o = run(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: ") && stderr(&o).contains("smallest body radius"),
        "{}",
        stderr(&o)
    );
    let o = run(&["run", "paper/fig10", "--out", out.to_str().unwrap(), "--set", "sim.duration=0.01"]);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
}

#[test]
fn stagnation_json_shape_and_eq9() {
    let o = run(&["stagnation", "paper/fig04a", "--json"]);
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 2);
    for p in pts {
        assert_eq!(p["on_boundary"], true);
        assert!((p["y"].as_f64().unwrap() + 0.5).abs() < 1e-12);
        assert!((p["x"].as_f64().unwrap().abs() - 0.75f64.sqrt()).abs() < 1e-12);
    }
    let o = run(&["stagnation", "paper/fig04c", "--json", "--time", "2.5"]);
    let v = json(&o);
    assert_eq!(v["time"], 2.5);
    assert_eq!(v["points"][0]["on_boundary"], false);
    // Human-readable output too.
    let o = run(&["stagnation", "paper/fig02"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains("stagnation point"));
}

#[test]
fn plot_writes_svg_and_png() {
    let tmp = tempfile::tempdir().unwrap();
    let svg = tmp.path().join("f.svg");
    let png = tmp.path().join("sub/f.png");
    assert_eq!(run(&["plot", "paper/fig02", "--out", svg.to_str().unwrap()]).status.code(), Some(0));
    assert_eq!(
        run(&["plot", "paper/fig04b", "--out", png.to_str().unwrap()]).status.code(),
        Some(0)
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    assert!(text.matches("<path").count() > 20, "too few streamlines");
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    // A PDF for a paper, with the caption and the overrides as its subtitle.
    let pdf = tmp.path().join("f.pdf");
    let o = run(&[
        "plot",
        "paper/fig04b",
        "--out",
        pdf.to_str().unwrap(),
        "--set",
        "flow.uniform.speed=2",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bytes = std::fs::read(&pdf).unwrap();
    assert!(bytes.starts_with(b"%PDF-") && bytes.len() > 5000);
    let o = run(&[
        "plot",
        "paper/fig04b",
        "--out",
        svg.to_str().unwrap(),
        "--set",
        "flow.uniform.speed=2",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("fig04b-circulation: Paper Fig. 4 (b): a cylinder"), "the caption");
    assert!(text.contains("--set flow.uniform.speed=2"), "the overrides");
    // `[plot] title` replaces the caption.
    let o = run(&[
        "plot",
        "paper/fig04b",
        "--out",
        svg.to_str().unwrap(),
        "--set",
        "plot.title=\"Case (b) & more\"",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&svg).unwrap().contains(">Case (b) &amp; more</text>"));
}

/// Agents coloured as a group above ten (one legend line, not a cycle of
/// ten colours), or by time or speed with a colour bar; each snapshot
/// says its time.
#[test]
fn a_run_is_drawn_by_group_time_or_speed() {
    let (_t, out, o) = run_dir("paper/fig10", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let plot = std::fs::read_to_string(out.join("plot.svg")).unwrap();
    assert!(
        plot.contains(">15 agents</text>") && !plot.contains("agent 0<"),
        "grouped above ten agents"
    );
    // (The last, at t = 3, is past the drawing's right edge.)
    assert!(
        plot.contains(">t = 0</text>") && plot.contains(">t = 1</text>") && plot.contains(">t = 2</text>"),
        "snapshot times"
    );
    assert!(plot.contains(">goal line</text>") && plot.contains(">obstacle (body)</text>"));
    for (colour, bar) in [("time", ">t</text>"), ("speed", ">speed</text>"), ("agent", ">agent 9</text>")] {
        let svg = out.join(format!("{colour}.svg"));
        let o = run(&[
            "plot",
            out.to_str().unwrap(),
            "--out",
            svg.to_str().unwrap(),
            "--set",
            &format!("plot.color={colour}"),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains(bar), "{colour}: {bar}");
    }
    let o = run(&["check", "paper/fig10", "--set", "plot.color=rainbow"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("plot.color"), "{}", stderr(&o));
}

fn run_dir(scenario: &str, extra: &[&str]) -> (tempfile::TempDir, PathBuf, Output) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut args = vec!["run", scenario, "--out", out.to_str().unwrap(), "-q"];
    args.extend_from_slice(extra);
    let o = run(&args);
    (tmp, out, o)
}

#[test]
fn run_writes_every_output_and_repeats_from_the_resolved_scenario() {
    let (_t, out, o) = run_dir("paper/fig10", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in ["trajectory.csv", "timeseries.csv", "metrics.json", "scenario.toml", "plot.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert!(stderr(&o).is_empty() || !stderr(&o).contains("error"), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,agent,x,y,vx,vy"));
    // 6000 steps, every 10th, plus the last: 601 frames of 15 agents.
    assert_eq!(csv.lines().count(), 1 + 601 * 15);
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    for k in [
        "scenario",
        "complete",
        "agents",
        "steps",
        "time",
        "collisions",
        "agents_collided",
        "min_clearance",
        "min_agent_distance",
        "arrived",
        "arrived_fraction",
        "arrival_time_mean",
        "stuck",
        "max_swarm_radius",
        "final_swarm_radius",
        "final_components",
        "path_length_mean",
        "wall_seconds",
    ] {
        assert!(m.get(k).is_some(), "metrics.json lacks {k}");
    }
    assert_eq!(m["complete"], true);
    assert_eq!(m["agents"], 15);
    assert_eq!(m["steps"], 6000);
    assert!(m["collisions"]["agent_obstacle"].is_u64() && m["collisions"]["agent_agent"].is_u64());
    // The time series: a row per recorded state (the trajectory's frames),
    // its last row the metrics' end, its mean radius (over every state,
    // not only the recorded ones) close to that of the recorded states.
    let series = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut rows = series.lines();
    assert_eq!(
        rows.next(),
        Some("t,swarm_radius,components,min_clearance,min_agent_distance,arrived,stuck,collisions,mean_speed,agent_agent")
    );
    let rows: Vec<Vec<f64>> = rows.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 601);
    let last = rows.last().unwrap();
    assert_eq!(last[0], 3.0);
    // (serde_json's default float parsing may be one ulp off.)
    let radius = m["final_swarm_radius"].as_f64().unwrap();
    assert!((last[1] - radius).abs() <= 1e-15 * radius, "{} vs {radius}", last[1]);
    assert_eq!(last[2], m["final_components"].as_f64().unwrap());
    assert_eq!(last[5], m["arrived"].as_f64().unwrap());
    assert_eq!(last[6], m["stuck"].as_f64().unwrap());
    assert_eq!(last[7], m["collisions"]["agent_obstacle"].as_f64().unwrap());
    let least = rows.iter().map(|r| r[3]).fold(f64::INFINITY, f64::min);
    assert!(
        least >= m["min_clearance"].as_f64().unwrap(),
        "a recorded state is closer than the run's closest"
    );
    assert!(
        rows.windows(2).all(|w| w[1][5] >= w[0][5] && w[1][0] > w[0][0]),
        "arrivals only grow, time only forward"
    );
    let recorded = rows.iter().map(|r| r[1]).sum::<f64>() / rows.len() as f64;
    let mean = m["mean_swarm_radius"].as_f64().unwrap();
    assert!((recorded - mean).abs() < 0.05 * mean, "{recorded} vs {mean}");
    // A figure path that cannot be written is refused before anything is.
    let blocker = out.join("afile");
    std::fs::write(&blocker, "x").unwrap();
    let first = out.join("first.svg");
    let o = run(&[
        "plot",
        out.to_str().unwrap(),
        "--out",
        first.to_str().unwrap(),
        "--metrics",
        blocker.join("m.svg").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!first.exists(), "the other figure was written");
    // Its chart.
    let chart = out.join("series.svg");
    let o = run(&["plot", out.to_str().unwrap(), "--metrics", chart.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let svg = std::fs::read_to_string(&chart).unwrap();
    assert!(
        svg.contains("fig10: ") && svg.contains("min_clearance") && svg.contains("mean_speed"),
        "{svg}"
    );
    // A scenario has no time series.
    let o = run(&["plot", "paper/fig10", "--metrics", chart.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a run directory"), "{}", stderr(&o));
    // The resolved scenario alone repeats the run byte for byte.
    let resolved = out.join("scenario.toml");
    let (_t2, out2, o2) = run_dir(resolved.to_str().unwrap(), &[]);
    assert_eq!(o2.status.code(), Some(0), "{}", stderr(&o2));
    assert_eq!(std::fs::read(out2.join("trajectory.csv")).unwrap(), csv.as_bytes());
    assert_eq!(std::fs::read(out2.join("timeseries.csv")).unwrap(), series.as_bytes());
    // And a run directory can be plotted.
    let png = out.join("again.png");
    assert_eq!(
        run(&["plot", out.to_str().unwrap(), "--out", png.to_str().unwrap()]).status.code(),
        Some(0)
    );
}

#[test]
fn trajectories_do_not_depend_on_the_thread_count() {
    for s in ["paper/fig11", "paper/fig09"] {
        let (_a, one, o1) = run_dir(s, &["--threads", "1", "--set", "sim.duration=1.0"]);
        let (_b, four, o4) = run_dir(s, &["--threads", "4", "--set", "sim.duration=1.0"]);
        assert_eq!(o1.status.code(), Some(0), "{}", stderr(&o1));
        assert_eq!(o4.status.code(), Some(0));
        assert_eq!(
            std::fs::read(one.join("trajectory.csv")).unwrap(),
            std::fs::read(four.join("trajectory.csv")).unwrap(),
            "{s}"
        );
    }
}

#[test]
fn overrides_change_the_run() {
    let (_a, a, _) = run_dir("paper/fig11", &["--set", "sim.duration=0.05"]);
    let (_b, b, _) = run_dir("paper/fig11", &["--set", "sim.duration=0.05", "--set", "sim.seed=7"]);
    let first = |p: &Path| {
        std::fs::read_to_string(p.join("trajectory.csv"))
            .unwrap()
            .lines()
            .nth(1)
            .unwrap()
            .to_string()
    };
    assert_ne!(first(&a), first(&b), "the seed must move the random starts");
    let resolved = std::fs::read_to_string(b.join("scenario.toml")).unwrap();
    assert!(resolved.contains("seed = 7"), "{resolved}");
}

#[test]
fn a_singular_start_is_refused_before_the_run_with_its_key() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "sing.toml",
        "name = \"s\"\n[flow]\nsinks = [ { at = [0.0, 0.0], strength = 1.0 } ]\n[agents]\npositions = [[1.0, 0.0], [0.0, 0.0]]\n[sim]\ndt = 0.1\nduration = 1.0\n",
    );
    let out = tmp.path().join("o");
    for args in [
        vec!["check", p.to_str().unwrap()],
        vec!["run", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.starts_with("error: ")
                && e.contains("sing.toml:5:")
                && e.contains("agents.positions[1]")
                && e.contains("agent 1 starts at (0, 0)"),
            "{e}"
        );
    }
    assert!(!out.exists(), "a refused run leaves nothing behind");
    // At a sink that captures, the agent is captured at t = 0: no velocity
    // is needed, and the run goes ahead.
    let p = write(
        tmp.path(),
        "captured.toml",
        "name = \"s\"\n[flow]\nuniform = { speed = 1.0 }\nsinks = [ { at = [5.0, 0.0], strength = 2.0, capture = 0.5 } ]\n[agents]\npositions = [[0.0, 1.0], [5.0, 0.0]]\n[sim]\ndt = 0.1\nduration = 1.0\n",
    );
    let o = run(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(m["arrived"].as_u64().unwrap() >= 1, "{m}");
}

#[test]
fn an_interrupted_run_writes_what_it_has() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let mut child = bin()
        .args([
            "run",
            "paper/fig10",
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "1",
            "--set",
            "sim.duration=100000",
            "--set",
            "sim.record_every=1000",
        ])
        .env("SWARMFLOW_PROGRESS_SECONDS", "0.05")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Ctrl-C once the run is stepping (its first progress line), however
    // long a loaded machine takes to get there: before it, Ctrl-C ends the
    // process at once (exit 130), which another test covers.
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = std::io::BufRead::read_line(&mut err, &mut line).unwrap();
        assert!(n > 0, "the run ended before stepping: {seen}");
        seen.push_str(&line);
        if line.contains(": step ") {
            break;
        }
    }
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    std::io::Read::read_to_string(&mut err, &mut seen).unwrap();
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(1), "{seen}");
    assert!(seen.contains("interrupted"), "{seen}");
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], false);
    assert!(m["steps"].as_u64().unwrap() > 0);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,agent,x,y,vx,vy\n"));
    assert!(!csv.is_empty() && csv.ends_with('\n'));
    // The last frame is the state the run stopped at.
    let last_t: f64 = csv.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    // (serde_json's default float parsing may be one ulp off.)
    let time = m["time"].as_f64().unwrap();
    assert!((last_t - time).abs() <= 1e-12 * time, "{last_t} vs {m}");
}

/// Ctrl-C with a velocity pass still under way after the grace period
/// (here none, `SWARMFLOW_INTERRUPT_GRACE_SECONDS=0`, so that a swarm of
/// 20,000 agents plays a huge one): the pass is given up and the run ends
/// at the state before it, written whole. The trajectory's last frame is
/// that state, once, and metrics.json says so. (A Ctrl-C that comes as the
/// last chunk of a pass is under way finds the state whole: the run stops
/// there, as without the grace period; then it is tried again.)
#[test]
fn ctrl_c_gives_up_a_long_pass_and_ends_at_the_state_before() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = write(
        tmp.path(),
        "crowd.toml",
        "name = \"crowd\"\n[flow]\nuniform = { speed = 1.0 }\n[[obstacles]]\ncenter = [50.0, 50.0]\nradius = 3.0\n[swarm]\nsensor_range = 2.0\nview = \"front\"\n[agents]\nrandom = { count = 20000, min = [0.0, 0.0], max = [100.0, 100.0] }\n[sim]\ndt = 0.01\nduration = 10000.0\nrecord_every = 1000000\n",
    );
    let mut given_up = false;
    for _ in 0..3 {
        let out = tmp.path().join("o");
        let mut child = bin()
            .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1"])
            .env("SWARMFLOW_PROGRESS_SECONDS", "0.05")
            .env("SWARMFLOW_INTERRUPT_GRACE_SECONDS", "0")
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
        let mut seen = String::new();
        loop {
            let mut line = String::new();
            let n = std::io::BufRead::read_line(&mut err, &mut line).unwrap();
            assert!(n > 0, "the run ended before stepping: {seen}");
            seen.push_str(&line);
            if line.contains(": step ") {
                break;
            }
        }
        assert!(
            Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap()
                .success()
        );
        std::io::Read::read_to_string(&mut err, &mut seen).unwrap();
        assert_eq!(child.wait().unwrap().code(), Some(1), "{seen}");
        let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
        let steps = m["steps"].as_u64().unwrap();
        assert_eq!(m["complete"], false);
        assert!(steps > 0, "{m}");
        // Two frames: step 0 and the last, 20,000 rows each.
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let times: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        assert_eq!(times.len(), 40_000, "{seen}");
        let last: f64 = times[39_999].parse().unwrap();
        assert!((last - m["time"].as_f64().unwrap()).abs() <= 1e-12 * last, "{last} vs {m}");
        assert!(times[20_000..].iter().all(|t| *t == times[39_999]));
        let series = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        assert_eq!(series.lines().count(), 3, "{series}");
        if seen.contains(&format!(
            "interrupted at step {steps} of 1000000 (step {} was given up unfinished)",
            steps + 1
        )) {
            given_up = true;
            break;
        }
        assert!(seen.contains(&format!("interrupted at step {steps} of 1000000:")), "{seen}");
    }
    assert!(given_up, "no Ctrl-C of three found a pass under way");
}

/// Ctrl-C while a run draws its plot.svg (the stepping whole): the drawing
/// is given up at once, plot.svg is left out (an earlier one removed), the
/// rest is written whole, metrics.json says `"complete": false`, exit 1.
/// The drawing is long here: the stagnation search of 256 bodies in the
/// exact flow.
#[test]
fn ctrl_c_while_a_run_draws_leaves_the_drawing_out() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("plot.svg"), "<svg>an earlier run's</svg>").unwrap();
    let mut text = String::from("name = \"slow-drawing\"\n[flow]\nuniform = { speed = 1.0 }\nmethod = \"exact\"\n");
    // The most bodies whose stagnation points a run's plot.svg marks: a
    // search of seconds, through the multipole tree.
    for k in 0..256 {
        let (x, y) = ((k % 16) as f64 * 7.0 + (k * 7 % 13) as f64 / 10.0, (k / 16) as f64 * 7.0);
        text.push_str(&format!("[[obstacles]]\ncenter = [{x}, {y}]\nradius = 1.0\n"));
    }
    text.push_str("[agents]\npositions = [[-3.0, 5.0]]\n[sim]\ndt = 0.01\nduration = 0.02\n");
    let scenario = tmp.path().join("slow.toml");
    std::fs::write(&scenario, text).unwrap();
    let mut child = bin()
        .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The trajectory takes its name when the stepping has ended; the
    // drawing comes next.
    let began = std::time::Instant::now();
    while !out.join("trajectory.csv").is_file() {
        assert!(began.elapsed().as_secs() < 120, "no trajectory after two minutes");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended before its drawing: {status:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    std::thread::sleep(std::time::Duration::from_millis(200));
    let sent = std::time::Instant::now();
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let mut seen = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut seen).unwrap();
    let code = child.wait().unwrap().code();
    if code == Some(0) {
        return; // the drawing was done before the signal (a fast machine)
    }
    assert!(sent.elapsed().as_secs_f64() < 5.0, "took {:?}", sent.elapsed());
    assert_eq!(code, Some(1), "{seen}");
    assert!(seen.contains("interrupted while drawing plot.svg"), "{seen}");
    assert!(!out.join("plot.svg").exists(), "the earlier run's plot.svg stayed");
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], false, "{m}");
    assert_eq!(m["steps"].as_u64(), Some(2), "{m}");
    assert!(out.join("scenario.toml").is_file() && out.join("timeseries.csv").is_file());
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,agent,x,y,vx,vy\n") && csv.ends_with('\n'));
}

/// A run's plot.svg searches stagnation points up to 256 obstacles and
/// says in its legend when it did not.
#[test]
fn a_large_run_s_drawing_says_it_has_no_stagnation_search() {
    let tmp = tempfile::tempdir().unwrap();
    for (n, searched) in [(256, true), (257, false)] {
        let mut text = String::from("name = \"many\"\n[flow]\nuniform = { speed = 1.0 }\nmethod = \"thresholded\"\n");
        for k in 0..n {
            let (x, y) = ((k % 16) as f64 * 7.0, (k / 16) as f64 * 7.0);
            text.push_str(&format!("[[obstacles]]\ncenter = [{x}, {y}]\nradius = 1.0\n"));
        }
        text.push_str("[agents]\npositions = [[-3.0, 5.0]]\n[sim]\ndt = 0.01\nduration = 0.01\n");
        let scenario = tmp.path().join(format!("many{n}.toml"));
        std::fs::write(&scenario, text).unwrap();
        let out = tmp.path().join(format!("o{n}"));
        let o = run(&["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let svg = std::fs::read_to_string(out.join("plot.svg")).unwrap();
        assert_eq!(svg.contains("stagnation point"), searched, "{n} obstacles");
        assert_eq!(svg.contains("no stagnation search"), !searched, "{n} obstacles");
    }
}

/// A run into a folder of an earlier run: a failure leaves no
/// `metrics.json` (the mark of a whole run) to pass for its own, and never
/// touches the scenario it was given; a CSV run's trajectory does not stay
/// beside an Arrow run's.
#[test]
fn a_run_over_an_earlier_one_leaves_nothing_that_passes_for_it() {
    let (_t, out, o) = run_dir("paper/fig03b", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&["run", "paper/fig03b", "--out", out.to_str().unwrap(), "-q", "--format", "arrow"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(out.join("trajectory.arrow").is_file() && !out.join("trajectory.csv").exists());
    // Run the folder's own resolved scenario with a step that blows up.
    let scenario = out.join("scenario.toml");
    let before = std::fs::read(&scenario).unwrap();
    let o = run(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--set",
        "swarm.attraction=1000",
        "--set",
        "sim.dt=0.1",
        "--set",
        "sim.duration=50",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!out.join("metrics.json").exists(), "the earlier run's metrics.json is still there");
    assert_eq!(std::fs::read(&scenario).unwrap(), before, "the scenario being run was changed");
    // Nor any other output of the earlier run, which `plot DIR` would draw.
    for name in ["trajectory.arrow", "trajectory.csv", "plot.svg"] {
        assert!(!out.join(name).exists(), "the earlier run's {name} is still there");
    }
    let o = run(&["plot", out.to_str().unwrap(), "--out", out.join("again.svg").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // A scenario refused before the run leaves the folder as it was.
    let o = run(&["run", "paper/fig03b", "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&["run", "paper/fig03b", "--out", out.to_str().unwrap(), "-q", "--set", "sim.dt=-1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for name in ["trajectory.csv", "plot.svg", "scenario.toml", "metrics.json"] {
        assert!(out.join(name).is_file(), "a refused scenario removed {name}");
    }
}

/// A failed simulation takes the earlier run's animation with it; a
/// failure while writing the outputs after a whole simulation keeps this
/// run's trajectory, and removes the earlier animation too.
#[test]
fn failures_remove_only_what_the_run_would_have_replaced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let gif = tmp.path().join("anim.gif");
    let base = [
        "run",
        "paper/fig03b",
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--animate",
        gif.to_str().unwrap(),
    ];
    let o = run(&base);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(gif.is_file());
    let mut blow_up = base.to_vec();
    blow_up.extend(["--set", "swarm.attraction=1000", "--set", "sim.dt=0.1", "--set", "sim.duration=50"]);
    let o = run(&blow_up);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!gif.exists(), "the earlier run's animation is still there");
    // `plot.svg` cannot be written (a folder holds its name): the run's
    // trajectory, written whole before it, stays.
    // The earlier animation goes, as it would pass for this run's.
    let o = run(&base);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::remove_file(out.join("plot.svg")).unwrap();
    std::fs::create_dir_all(out.join("plot.svg")).unwrap();
    let o = run(&base);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("plot.svg"), "{}", stderr(&o));
    assert!(out.join("trajectory.csv").is_file() && out.join("scenario.toml").is_file());
    assert!(!out.join("metrics.json").exists() && !gif.exists());
}

#[test]
fn paper_reproduces_every_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    // An earlier run's files in a run folder that this paper does not
    // write (an Arrow trajectory) or writes last (metrics.json) go first.
    let stale = out.join("runs/fig10");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("trajectory.arrow"), "old").unwrap();
    std::fs::write(stale.join("metrics.json"), "{\"scenario\": \"old\"}").unwrap();
    let o = run(&["paper", "--out", out.to_str().unwrap(), "--no-png"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stale.join("trajectory.arrow").exists());
    assert!(std::fs::read_to_string(stale.join("metrics.json")).unwrap().contains("\"fig10\""));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let figs = s["figures"].as_array().unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f["figure"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["1", "2", "3", "4", "7", "8", "9", "10", "11", "moving", "robots", "robustness"]
    );
    for f in figs {
        assert!(f["scenario"].as_str().unwrap().starts_with("paper/"));
        assert!(f["claim"].is_string() && f["holds"].is_boolean() && f["metrics"].is_object());
        for file in f["files"].as_array().unwrap() {
            assert!(out.join(file.as_str().unwrap()).is_file(), "{file}");
        }
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("| 7 |") && md.contains("| moving |"));
    // The moving bodies' run and its comparison were drawn.
    assert!(out.join("moving.svg").is_file() && out.join("movingplain.svg").is_file());
    // Each run's directory is a whole run directory, which `plot` reads.
    let csv = std::fs::read_to_string(out.join("runs/fig10/trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,agent,x,y,vx,vy\n") && csv.lines().count() > 15);
    let svg = tmp.path().join("again.svg");
    let o = run(&["plot", out.join("runs/fig10").to_str().unwrap(), "--out", svg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// Usage errors found before any work: an animation into a missing folder,
/// absurd thread counts, swarm sizes past the limit.
#[test]
fn bad_targets_and_counts_are_refused_up_front() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("o");
    let gif = tmp.path().join("no/such/a.gif");
    let o = run(&[
        "run",
        "paper/fig03b",
        "--out",
        dir.to_str().unwrap(),
        "-q",
        "--animate",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no such folder"), "{}", stderr(&o));
    assert!(!dir.exists(), "nothing is left behind by a usage error");
    let nested = tmp.path().join("made/deeper");
    let o = run(&[
        "run",
        "paper/fig03b",
        "--out",
        nested.to_str().unwrap(),
        "-q",
        "--animate",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!tmp.path().join("made").exists(), "the folders made for --out are removed again");
    // An animation inside the `--out` folder that the run makes is fine.
    let inside = dir.join("run.gif");
    let o = run(&[
        "run",
        "paper/fig03b",
        "--out",
        dir.to_str().unwrap(),
        "-q",
        "--animate",
        inside.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(inside.is_file());
    let o = run(&["run", "paper/fig03b", "--out", dir.to_str().unwrap(), "-q", "--threads", "100000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--threads 100000: at most 1024"), "{}", stderr(&o));
    let o = run(&["bench", "--agents", "60000000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--agents 60000000: must be from 1 to 50000000"),
        "{}",
        stderr(&o)
    );
    // Past i64: it used to wrap to a negative count and pass the check.
    for n in ["9223372036854775808", "18446744073709551615"] {
        let o = run(&["bench", "--agents", n, "--work", "1"]);
        assert_eq!(o.status.code(), Some(2), "{n}: {}", stderr(&o));
        assert!(stderr(&o).contains("must be from 1 to 50000000"), "{}", stderr(&o));
    }
    let o = run(&["bench", "--threads", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let file = write(tmp.path(), "f", "");
    let o = run(&["run", "paper/fig03b", "--out", file.join("sub").to_str().unwrap(), "-q"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "an --out that cannot be made is bad input: {}",
        stderr(&o)
    );
}

/// `plot RUN_DIR` refuses a trajectory it cannot trust: a wrong header,
/// non-finite numbers, agents out of order; never an SVG with NaN in it.
/// A trajectory flung far outside the region (an agent near a cylinder's
/// centre in a superposed swarm, fig. 7) is drawn cut to the region; the
/// rasteriser used to abort on coordinates that large.
#[test]
fn plot_draws_a_trajectory_flung_far_away() {
    let (_t, out, o) = run_dir("paper/fig03b", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // fig03b has three robots: the third stays put.
    let csv = "t,agent,x,y,vx,vy\n0,0,-3,0.5,1,0\n0,1,-3,-0.5,1,0\n0,2,-4,0,0,0\n1,0,0,0.5,1,0\n1,1,8e6,-3e6,1,0\n1,2,-4,0,0,0\n2,0,2,0.5,1,0\n2,1,-1e9,2e8,1,0\n2,2,-4,0,0,0\n";
    std::fs::write(out.join("trajectory.csv"), csv).unwrap();
    for name in ["far.png", "far.svg"] {
        let target = out.join(name);
        let o = run(&["plot", out.to_str().unwrap(), "--out", target.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        assert!(target.is_file(), "{name}");
    }
    let svg = std::fs::read_to_string(out.join("far.svg")).unwrap();
    // Every number in an attribute value (colours aside).
    let largest = svg
        .split('"')
        .skip(1)
        .step_by(2)
        .filter(|v| !v.starts_with('#'))
        .flat_map(|v| v.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e')))
        .filter_map(|w| w.parse::<f64>().ok())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(largest < 1e5, "a coordinate of {largest} reached the SVG");
}

#[test]
fn plot_refuses_a_damaged_trajectory() {
    let (_t, out, o) = run_dir("paper/fig03b", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for (csv, want) in [
        (
            "t,agent,x,y,vx,vy\n0,0,nan,inf,1,1\n",
            "trajectory.csv:2: t, x, y, vx and vy must be finite",
        ),
        (
            "time,agent,x,y,vx,vy\n0,0,1,1,1,1\n",
            "trajectory.csv:1: not a trajectory: the header",
        ),
        (
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,2,1,1,1,1\n",
            "trajectory.csv:3: agent 2 where agent 1 comes next",
        ),
        (
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,1,1,1,1,\n",
            "trajectory.csv:3: not a trajectory row",
        ),
        (
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,1,1,1\n",
            "trajectory.csv:3: not a trajectory row",
        ),
        (
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,1,2,1,1,1\n1,0,1,1,1,1\n1,1,2,1,1,1\n2,0,1,1,1,1\n",
            "trajectory.csv:6: the last frame has 1 agents, the first 2",
        ),
        (
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,1,2,1,1,1\n1,0,1,1,1,1\n2,0,1,1,1,1\n2,1,2,1,1,1\n",
            "trajectory.csv:4: the frame that ends here has 1 agents, the first 2",
        ),
        (
            // Frames out of time order.
            "t,agent,x,y,vx,vy\n1,0,1,1,1,1\n1,1,2,1,1,1\n1,2,2,1,1,1\n0,0,1,1,1,1\n0,1,2,1,1,1\n0,2,2,1,1,1\n",
            "trajectory.csv:5: frame time 0 does not come after the previous frame's 1",
        ),
        (
            // One row's time is not its frame's.
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,1,2,1,1,1\n7,2,2,1,1,1\n",
            "trajectory.csv:4: time 7 within a frame at t = 0",
        ),
        (
            // Whole, but another scenario's: fig03b has three robots.
            "t,agent,x,y,vx,vy\n0,0,1,1,1,1\n0,1,2,1,1,1\n1,0,1,1,1,1\n1,1,2,1,1,1\n",
            "trajectory.csv: 2 agents per frame, but",
        ),
    ] {
        std::fs::write(out.join("trajectory.csv"), csv).unwrap();
        let svg = out.join("x.svg");
        let o = run(&["plot", out.to_str().unwrap(), "--out", svg.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{csv}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{csv}: {}", stderr(&o));
        assert!(!svg.exists());
    }
    // A damaged Arrow header says so (it said "Io error: Invalid argument").
    std::fs::remove_file(out.join("trajectory.csv")).unwrap();
    for bytes in [&b"ARROW1\0\0garbage"[..], &b"not arrow at all"[..], &b""[..]] {
        std::fs::write(out.join("trajectory.arrow"), bytes).unwrap();
        let svg = out.join("x.svg");
        let o = run(&["plot", out.to_str().unwrap(), "--out", svg.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("trajectory.arrow: not a readable Arrow IPC file"),
            "{}",
            stderr(&o)
        );
        assert!(!svg.exists());
    }
}

#[test]
fn run_writes_an_animation_and_arrow() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("o");
    let gif = tmp.path().join("a.gif");
    let o = run(&[
        "run",
        "paper/fig03b",
        "--out",
        dir.to_str().unwrap(),
        "-q",
        "--animate",
        gif.to_str().unwrap(),
        "--format",
        "arrow",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(&std::fs::read(&gif).unwrap()[..6], b"GIF89a");
    let arrow = std::fs::read(dir.join("trajectory.arrow")).unwrap();
    assert_eq!(&arrow[..6], b"ARROW1");
    let series = std::fs::read(dir.join("timeseries.arrow")).unwrap();
    assert_eq!(&series[..6], b"ARROW1");
    assert!(!dir.join("timeseries.csv").exists());
    assert!(!dir.join("trajectory.csv").exists());
    let png = tmp.path().join("p.png");
    let o = run(&["plot", dir.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "plot an Arrow run: {}", stderr(&o));
    let o = run(&["run", "paper/fig03b", "--out", dir.to_str().unwrap(), "-q", "--animate", "a.avi"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_prints_a_table_and_json() {
    let o = run(&[
        "bench",
        "--agents",
        "500",
        "--connectivity",
        "line-of-sight",
        "--threads",
        "1,2",
        "--work",
        "5000",
        "--rounds",
        "2",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let rows = v["results"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    // The machine's own ceiling, for each thread count against the first.
    let ceiling = v["ceiling"].as_array().unwrap();
    assert_eq!(ceiling.len(), 2);
    assert_eq!(ceiling[0]["speedup_over_first_thread_count"], 1.0);
    assert_eq!(ceiling[1]["threads"], 2);
    assert!(ceiling[1]["speedup_over_first_thread_count"].as_f64().unwrap() > 0.0);
    for r in rows {
        assert!(r["agent_steps_per_second"].as_f64().unwrap() > 0.0);
        assert_eq!(r["agents"], 500);
        // The steps are timed inside their runs: 10 steps a run.
        let (steady, whole) = (r["seconds"].as_f64().unwrap(), r["run_seconds"].as_f64().unwrap());
        assert!(steady > 0.0 && steady <= whole, "{steady} s of steps in {whole} s of runs");
        assert_eq!(r["steps"].as_u64().unwrap(), 10 * r["runs"].as_u64().unwrap());
        // Two rounds; the row is the faster.
        let rounds: Vec<f64> = r["agent_steps_per_second_of_each_round"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(rounds.len(), 2);
        assert_eq!(r["agent_steps_per_second"].as_f64().unwrap(), rounds[0].max(rounds[1]));
        // A share where /proc/stat exists, null elsewhere.
        let steal = &r["cpu_steal_fraction"];
        assert!(steal.is_null() || (0.0..=1.0).contains(&steal.as_f64().unwrap()), "{steal}");
    }
    let o = run(&[
        "bench",
        "--agents",
        "300",
        "--connectivity",
        "all",
        "--threads",
        "1",
        "--work",
        "3000",
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains("agent-steps/s"));
    assert_eq!(run(&["bench", "--connectivity", "telepathy"]).status.code(), Some(2));
    let o = run(&["bench", "--rounds", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--rounds"), "{}", stderr(&o));
}

#[test]
fn mp4_without_ffmpeg_is_refused_before_running() {
    if Command::new("ffmpeg").arg("-version").output().is_ok() {
        return; // ffmpeg is installed here: nothing to refuse
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let o = run(&["run", "paper/fig03a", "--out", out.to_str().unwrap(), "-q", "--animate", "x.mp4"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("ffmpeg"), "{}", stderr(&o));
    assert!(!out.exists(), "refused before anything was written");
}

/// `run DIR/scenario.toml --out DIR` (a successful run of the folder's own
/// scenario) leaves that file as it was: the scenario being run is never
/// written over (it was, with the resolved TOML, comments lost).
#[test]
fn a_run_of_the_folders_own_scenario_keeps_it() {
    let t = tempfile::tempdir().unwrap();
    let scenario = t.path().join("scenario.toml");
    let text = "# my notes\nname = \"mine\"\n[flow]\nuniform = { speed = 1.0 }\n[agents]\npositions = [[0.0, 0.0]]\n[sim]\ndt = 0.1\nduration = 1.0\n";
    std::fs::write(&scenario, text).unwrap();
    let o = run(&["run", scenario.to_str().unwrap(), "--out", t.path().to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), text);
    for name in ["trajectory.csv", "plot.svg", "metrics.json"] {
        assert!(t.path().join(name).is_file(), "{name}");
    }
}

/// `--quiet` hides the progress bar only: the step-length warning and the
/// closing summary are still printed.
#[test]
fn quiet_hides_progress_only() {
    let t = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        "paper/fig07",
        "--out",
        t.path().to_str().unwrap(),
        "-q",
        "--set",
        "sim.dt=0.5",
        "--set",
        "sim.duration=1.0",
    ]);
    let err = stderr(&o);
    assert!(err.contains("warning:") && err.contains("smallest body radius"), "{err}");
    assert!(err.contains("5 agents, 2 steps"), "{err}");
}

/// A disk that fills up while the outputs are written (a file size limit,
/// with SIGXFSZ ignored, so that a write fails with EFBIG) fails the run
/// with exit 1 and leaves no `.NAME.partial` file behind, whichever file
/// the limit hits: the streamed trajectory, or a file written whole.
#[test]
fn a_full_disk_leaves_no_temporary_file() {
    for duration in ["3.0", "0.002"] {
        let t = tempfile::tempdir().unwrap();
        let out = t.path().join("out");
        let script = format!(
            "trap '' XFSZ; ulimit -f 16; exec \"$0\" run paper/fig10 --out '{}' -q --set sim.duration={duration}",
            out.display()
        );
        let o = Command::new("sh")
            .arg("-c")
            .arg(script)
            .arg(env!("CARGO_BIN_EXE_swarmflow"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{duration}: {}", stderr(&o));
        assert!(stderr(&o).contains("error:"), "{}", stderr(&o));
        let left: Vec<String> = std::fs::read_dir(&out)
            .map(|d| d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        assert!(!left.iter().any(|n| n.ends_with(".partial")), "{duration}: {left:?}");
        assert!(
            !left.iter().any(|n| n == "metrics.json"),
            "{duration}: a failed run looks complete: {left:?}"
        );
    }
}

/// Moving obstacles from the command line: `probe --time` gives the flow
/// of that instant (on a moving body's surface the normal velocity is the
/// body's), `stagnation --time` finds points on the body where it is then,
/// `plot --time` draws it there, and a time at which the bodies would
/// overlap is refused with exit code 2.
#[test]
fn moving_obstacles_at_a_time() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "m.toml",
        "name = \"m\"\n[flow]\nuniform = { speed = 1.0 }\n[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\nmotion = { velocity = [0.0, 0.5] }\n[[obstacles]]\ncenter = [0.0, 10.0]\nradius = 1.0\n[sim]\ndt = 0.01\nduration = 4.0\n",
    );
    let p = p.to_str().unwrap();
    // At t = 2 the body is centred at (0, 1); (1, 1) is on its surface, n = +x.
    let o = run(&["probe", p, "--at", "1,1", "--time", "2", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let u = v["points"][0]["u"].as_f64().unwrap();
    assert!(u.abs() < 1e-9, "normal velocity {u} on a body moving along y");
    // Inside the body where it is at t = 2, not where it started.
    let o = run(&["probe", p, "--at", "0,1.5", "--at", "0,-0.5", "--time", "2", "--json"]);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (&v["points"][0]["obstacle"], &v["points"][1]["inside"]),
        (&json!(0), &json!(false)),
        "{v}"
    );
    let o = run(&["stagnation", p, "--time", "2", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let on: Vec<(f64, f64)> = v["points"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|q| q["on_boundary"] == true)
        .map(|q| (q["x"].as_f64().unwrap(), q["y"].as_f64().unwrap()))
        .collect();
    assert!(on.iter().any(|&(x, y)| (x.hypot(y - 1.0) - 1.0).abs() < 1e-8), "{on:?}");
    let svg = tmp.path().join("m.svg");
    let o = run(&["plot", p, "--time", "2", "--out", svg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // At t = 18 the moving body would sit on the fixed one; at 1e200 it
    // would be beyond 1e99: one rule for every command.
    for time in ["18", "1e200"] {
        for cmd in [
            vec!["probe", p, "--at", "5,5", "--time", time],
            vec!["stagnation", p, "--time", time],
            vec!["plot", p, "--time", time, "--out", svg.to_str().unwrap()],
        ] {
            let o = run(&cmd);
            assert_eq!(o.status.code(), Some(2), "{cmd:?}: {}", stderr(&o));
            assert!(stderr(&o).starts_with(&format!("error: --time {time}")), "{}", stderr(&o));
        }
    }
    // A body fast enough to pass an agent between two states is warned about.
    let fast = write(
        tmp.path(),
        "f.toml",
        "name = \"f\"\n[flow]\nuniform = { speed = 1.0 }\nmethod = \"superposed\"\n[[obstacles]]\ncenter = [0.0, -31.5]\nradius = 0.5\nmotion = { velocity = [0.0, 300.0] }\n[agents]\npositions = [[0.3, 0.0]]\n[sim]\ndt = 0.01\nduration = 0.2\n",
    );
    let out = tmp.path().join("fo");
    let o = run(&["run", fast.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("fastest moving body"), "{}", stderr(&o));
}

/// Ctrl-C outside a run's stepping (here in `paper`, between and inside
/// its runs and drawings) ends the command at once with exit code 130, and
/// leaves no temporary `.NAME.partial` file behind.
#[test]
fn ctrl_c_anywhere_ends_the_command_at_once() {
    for delay in [300u64, 900, 1700] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("p");
        let mut child = bin()
            .args(["paper", "--out", out.to_str().unwrap(), "--no-png"])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay));
        let sent = std::time::Instant::now();
        assert!(
            Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap()
                .success()
        );
        let status = child.wait().unwrap();
        // At once: well under a second on an idle machine; the bound leaves
        // room for a loaded one (the tests run side by side).
        assert!(sent.elapsed().as_secs_f64() < 5.0, "took {:?}", sent.elapsed());
        if status.code() == Some(0) {
            continue; // finished before the signal (a fast machine)
        }
        assert_eq!(status.code(), Some(130), "delay {delay}");
        let mut left = Vec::new();
        let mut stack = vec![out.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.to_string_lossy().ends_with(".partial") {
                    left.push(p);
                }
            }
        }
        assert!(left.is_empty(), "delay {delay}: {left:?}");
        assert!(!out.join("summary.json").exists());
    }
}

/// Two runs into one folder at once: the second is refused (exit code 2)
/// while the first holds the folder, and writes nothing there; once the
/// first has ended, the folder is free again.
#[test]
fn a_folder_in_use_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    std::fs::create_dir(&out).unwrap();
    // Hold the folder as a run does.
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join(".swarmflow.lock"))
        .unwrap();
    lock.lock().unwrap();
    for cmd in [
        vec!["run", "paper/fig09", "--out", out.to_str().unwrap(), "-q"],
        vec!["paper", "--out", out.to_str().unwrap(), "--no-png"],
    ] {
        let o = run(&cmd);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("another swarmflow run is writing there"), "{}", stderr(&o));
        let names: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, [".swarmflow.lock"], "{cmd:?}");
    }
    drop(lock);
    let o = run(&["run", "paper/fig09", "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(out.join("metrics.json").is_file());
    // A lock file that is not a plain file (a folder; a pipe would block
    // the open) makes a bad --out, refused at once.
    let odd = tmp.path().join("odd");
    std::fs::create_dir_all(odd.join(".swarmflow.lock")).unwrap();
    let o = run(&["run", "paper/fig09", "--out", odd.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is not a plain file"), "{}", stderr(&o));
}

/// A run whose standard error is a log, not a terminal, says how far it
/// is (every `SWARMFLOW_PROGRESS_SECONDS`, 5 by default); `--quiet` does not.
#[test]
fn a_run_in_a_log_prints_its_progress() {
    for quiet in [false, true] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("o");
        let mut args = vec!["run", "paper/fig09", "--out", out.to_str().unwrap()];
        if quiet {
            args.push("--quiet");
        }
        let o = bin().args(&args).env("SWARMFLOW_PROGRESS_SECONDS", "0").output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let err = stderr(&o);
        let lines = err.lines().filter(|l| l.starts_with("fig09: step ")).count();
        if quiet {
            assert_eq!(lines, 0, "{err}");
        } else {
            assert!(lines > 10, "{err}");
            assert!(err.contains("of 6000 (") && err.contains("steps/s, about"), "{err}");
        }
        assert!(err.contains("fig09: 5 agents, 6000 steps"), "{err}");
    }
}

/// `show` prints a template: the resolved scenario, which `check` accepts
/// and whose run is the built-in's, bit for bit.
#[test]
fn show_prints_a_scenario_that_gives_the_same_run() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&["show", "paper/fig09", "--set", "sim.duration=1.0"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.starts_with("# swarmflow show paper/fig09 --set 'sim.duration=1.0'\n"),
        "{text}"
    );
    let file = write(tmp.path(), "t.toml", &text);
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    let o = run(&["run", file.to_str().unwrap(), "--out", a.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&[
        "run",
        "paper/fig09",
        "--set",
        "sim.duration=1.0",
        "--out",
        b.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(a.join("trajectory.csv")).unwrap(),
        std::fs::read(b.join("trajectory.csv")).unwrap()
    );
    let o = run(&["show", "no/such/file.toml"]);
    assert_eq!(o.status.code(), Some(2));
    // Whatever an override holds, the header stays one comment line.
    let o = run(&["show", "paper/fig09", "--set", "description=\"a\\nb\"", "--set", "sim.seed=3\r"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let file = write(tmp.path(), "n.toml", &String::from_utf8(o.stdout).unwrap());
    let o = run(&["check", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// A sweep: its rows are single runs' metrics with the same settings; a
/// second call resumes (nothing rerun, the same tables); shards add up to
/// the whole, in one folder or merged from several; a bad sweep file is
/// refused with its line and key.
#[test]
fn a_sweep_is_single_runs_resumable_and_sharded() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = write(
        tmp.path(),
        "s.toml",
        "scenario = \"paper/fig09\"\nseeds = [0, 5]\n[vary]\n\"swarm.view\" = [\"front\", \"all\"]\n\"sim.duration\" = [0.5, 1.0]\n",
    );
    let out = tmp.path().join("o");
    let o = run(&["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = runs.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], ["run", "swarm.view", "sim.duration", "seed"]);
    assert!(header.contains(&"collisions.agent_obstacle") && header.contains(&"mean_swarm_radius"));
    assert!(!header.contains(&"wall_seconds"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 8);
    // Row c3-s5 (view all, duration 1.0, seed 5) against a run of its own.
    let row = rows.iter().find(|r| r[0] == "c3-s5").unwrap();
    assert_eq!(&row[1..4], ["all", "1", "5"]);
    let (_t, single, o) = run_dir(
        "paper/fig09",
        &["--set", "swarm.view=all", "--set", "sim.duration=1.0", "--set", "sim.seed=5"],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(single.join("metrics.json")).unwrap()).unwrap();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()].parse::<f64>().unwrap();
    assert_eq!(col("steps"), m["steps"].as_f64().unwrap());
    for k in ["mean_swarm_radius", "path_length_mean", "min_clearance"] {
        let (a, b) = (col(k), m[k].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-15 * b.abs(), "{k}: {a} vs {b}");
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 4);
    assert!(summary.starts_with("swarm.view,sim.duration,runs,collision_free_fraction,collision_free_low,collision_free_high,"));
    assert!(summary.contains("mean_swarm_radius.mean,mean_swarm_radius.std,mean_swarm_radius.ci_low,mean_swarm_radius.ci_high"));
    for f in [
        "runs.arrow",
        "summary.arrow",
        "sweep.svg",
        "runs/c0-s0/metrics.json",
        "runs/c0-s0/run.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // Resumed: nothing to run, the same tables.
    let o = run(&["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("(0 run now, 8 already finished"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap(), runs);
    // Three shards in three folders, merged.
    let mut shards = Vec::new();
    for i in 0..3 {
        let d = tmp.path().join(format!("shard{i}"));
        let o = run(&[
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
            "-q",
            "--shard",
            &format!("{i}/3"),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(!d.join("runs.csv").exists(), "a shard writes no tables");
        shards.push(d);
    }
    let merged = tmp.path().join("merged");
    let mut args = vec!["sweep", sweep.to_str().unwrap(), "--out", merged.to_str().unwrap(), "-q"];
    for d in &shards {
        args.extend(["--merge", d.to_str().unwrap()]);
    }
    let o = run(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("(0 run now, 8 already finished"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(merged.join("runs.csv")).unwrap(), runs);
    assert_eq!(std::fs::read_to_string(merged.join("summary.csv")).unwrap(), summary);
    // Refusals.
    let bad = write(
        tmp.path(),
        "bad.toml",
        "scenario = \"paper/fig09\"\nseeds = 2\n[vary]\n\"swarm.view\" = [\"front\", \"up\"]\n",
    );
    let o = run(&["sweep", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bad.toml:4: vary.\"swarm.view\"[1]: with swarm.view = \"up\""),
        "{}",
        stderr(&o)
    );
    // A broken scenario with nothing varied is the scenario's own error.
    let broken = write(tmp.path(), "broken.toml", "name = \"b\"\n[flow]\nuniform = { speed = -1.0 }\n");
    let plain = write(tmp.path(), "plain.toml", "scenario = \"broken.toml\"\nseeds = 2\n");
    let o = run(&["sweep", plain.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("flow.uniform.speed") && stderr(&o).contains(broken.to_str().unwrap()),
        "{}",
        stderr(&o)
    );
    // One key varied under two spellings.
    let twice = write(
        tmp.path(),
        "twice.toml",
        "scenario = \"paper/fig09\"\nseeds = 1\n[vary]\n\"obstacles[0].radius\" = [1.0]\n\"obstacles.0.radius\" = [1.1]\n",
    );
    let o = run(&["sweep", twice.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("twice.toml:5:") && stderr(&o).contains("a second time"),
        "{}",
        stderr(&o)
    );
    // An edit of the scenario file makes the finished runs stale.
    let own = write(tmp.path(), "own.toml", &std::fs::read_to_string(crate_scenario("fig09")).unwrap());
    let edited = write(tmp.path(), "edited.toml", "scenario = \"own.toml\"\nseeds = 1\n");
    let eo = tmp.path().join("eo");
    let o = run(&["sweep", edited.to_str().unwrap(), "--out", eo.to_str().unwrap(), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&own).unwrap().replace("duration = 6.0", "duration = 1.0");
    std::fs::write(&own, text).unwrap();
    let o = run(&["sweep", edited.to_str().unwrap(), "--out", eo.to_str().unwrap(), "-q"]);
    assert!(stderr(&o).contains("(1 run now, 0 already finished"), "{}", stderr(&o));
    for shard in ["3/3", "x", "1/0"] {
        let o = run(&["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap(), "--shard", shard]);
        assert_eq!(o.status.code(), Some(2), "{shard}");
        assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
    }
}

/// `paper --seeds N`: the rows whose scenarios start at random say how
/// often their claim holds over the seeds, with a Wilson interval; the
/// others (fixed starts, analytic rows) do not depend on the seed.
#[test]
fn paper_over_seeds_gives_rates_with_intervals() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("p");
    let o = run(&[
        "paper",
        "--out",
        out.to_str().unwrap(),
        "--no-png",
        "--seeds",
        "2",
        "--cohesion-sizes",
        "50,20",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for f in v["figures"].as_array().unwrap() {
        // (The robots, robustness and cohesion-vs-N rows judge themselves
        // over their own seeds, in their metrics.)
        let random = ["10", "11", "moving"].contains(&f["figure"].as_str().unwrap());
        assert_eq!(f.get("seeds").is_some(), random, "{}", f["figure"]);
        if random {
            assert_eq!(f["seeds"], 2);
            let p = f["holds_fraction"].as_f64().unwrap();
            let (lo, hi) = (f["holds_interval"][0].as_f64().unwrap(), f["holds_interval"][1].as_f64().unwrap());
            assert!((0.0..=1.0).contains(&p) && lo <= p && p <= hi && hi <= 1.0, "{f}");
            // The verdict is over the seeds: it holds only on every seed.
            let held = f["held"].as_u64().unwrap();
            assert_eq!(f["holds"], held == 2, "{f}");
            let want = ["no seed", "some seeds", "every seed"][held as usize];
            assert_eq!(f["verdict"], want, "{f}");
            assert!(f["holds_builtin"].is_boolean(), "{f}");
        }
    }
    assert!(v["headline"].as_str().unwrap().starts_with("over 2 seeds, "), "{}", v["headline"]);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("; the built-in starts: "), "{md}");
    // Cohesion against the swarm's size: both views at each size, the
    // theorem's own case within the bound.
    let rows = v["figures"].as_array().unwrap();
    let size = rows.iter().find(|f| f["figure"] == "cohesion-vs-N").expect("the cohesion-vs-N row");
    assert_eq!(size["metrics"]["sizes"], json!([20, 50]));
    for view in ["all", "front"] {
        let curve = size["metrics"][view].as_array().unwrap();
        assert_eq!(curve.len(), 2);
        assert_eq!(curve[1]["dt"], 0.002);
        assert_eq!(curve[1]["duration"], 8.0);
        assert_eq!(curve[0]["final_swarm_radius"].as_array().unwrap().len(), 2);
    }
    assert!(size["metrics"]["all"].as_array().unwrap().iter().all(|p| p["within_bound"] == 2));
    assert_eq!(size["holds"], true);
    assert!(size["files"].as_array().unwrap().contains(&json!("cohesion-vs-N.svg")));
    assert!(out.join("cohesion-vs-N.svg").is_file());
    // Fig. 2 as a fair measure: 2,000 robots by each method; thresholding
    // kept off the other circles lets none touch, as the exact flow, and
    // its circles have no inward flow; the fixed influence does not.
    let fig2 = &v["figures"][1]["metrics"];
    let dense = &fig2["dense_release"];
    assert_eq!(dense["robots"], 2000);
    assert_eq!(dense["thresholded_auto"], 0.0);
    assert_eq!(dense["exact"], 0.0);
    assert!(dense["thresholded_fixed"].as_f64().unwrap() > 0.0, "{dense}");
    let inward = &fig2["max_inward_normal_velocity"];
    assert!(
        inward["thresholded_auto"].as_f64().unwrap() < 1e-9 && inward["exact"].as_f64().unwrap() < 1e-9,
        "{inward}"
    );
    assert!(inward["thresholded_fixed"].as_f64().unwrap() > 0.01, "{inward}");
    // What one run cannot settle, over the same seeds.
    let comparisons = v["comparisons"].as_array().unwrap();
    let names: Vec<&str> = comparisons.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "fig09-vs-fig08",
            "random-vs-line-of-sight",
            "random-vs-line-of-sight-reach-1",
            "gazi-passino-bound"
        ]
    );
    for c in comparisons {
        assert_eq!(c["seeds"], 2);
        // Each effect has its interval, its test and a statement made
        // from them.
        let effects = c["effects"].as_array().unwrap();
        assert!(!effects.is_empty(), "{c}");
        for e in effects {
            let p = e["p"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&p), "{e}");
            assert!(
                ["McNemar exact", "Wilcoxon signed-rank"].contains(&e["test"].as_str().unwrap()),
                "{e}"
            );
            assert!(e["interval"].as_array().is_some_and(|i| i.len() == 2), "{e}");
            assert!(e["statement"].as_str().unwrap().contains(e["test"].as_str().unwrap()), "{e}");
        }
        for side in c["sides"].as_array().unwrap() {
            assert_eq!(side["values"].as_array().unwrap().len(), 2, "{side}");
            let (lo, hi) = (&side["collision_free_interval"][0], &side["collision_free_interval"][1]);
            assert!(lo.as_f64().unwrap() <= side["collision_free_fraction"].as_f64().unwrap());
            assert!(hi.as_f64().unwrap() >= side["collision_free_fraction"].as_f64().unwrap());
        }
    }
    // A side's seed-1 run is the built-in run (Fig. 10's own seed is 1).
    let fig10 = v["figures"].as_array().unwrap().iter().find(|f| f["figure"] == "10").unwrap();
    assert_eq!(comparisons[1]["sides"][0]["values"][1], fig10["metrics"]["min_clearance"]);
    // Gazi and Passino's theorem: all-to-all, every seed ends within the bound.
    let gp = &comparisons[3];
    let bound = gp["bound"].as_f64().unwrap();
    assert!((size["metrics"]["bound"].as_f64().unwrap() - bound).abs() < 1e-15);
    assert!((bound - 20.0 * 0.1f64.sqrt() * (-0.5f64).exp()).abs() < 1e-12);
    assert_eq!(gp["sides"][0]["holds"], 2);
    assert!(
        gp["sides"][0]["values"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r.as_f64().unwrap() <= bound)
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Over seeds") && md.contains("gazi-passino-bound"), "{md}");
    let o = run(&["paper", "--out", out.to_str().unwrap(), "--seeds", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["paper", "--out", out.to_str().unwrap(), "--seeds", "2", "--cohesion-sizes", "20,1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--cohesion-sizes 1"), "{}", stderr(&o));
}

/// The built-in scenario file of the source tree.
fn crate_scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../swarmflow-scenario/scenarios/paper/{name}.toml"))
}

#[test]
fn robots_and_sensing_reach_every_output_of_a_run() {
    let sets = [
        "--set",
        "sim.duration=0.2",
        "--set",
        "robot.model=diff-drive",
        "--set",
        "robot.wheelbase=0.4",
        "--set",
        "robot.wheel_speed=30",
        "--set",
        "sense.delay=0.001",
        "--set",
        "sense.dropout=0.2",
        "--set",
        "sense.position_noise=0.05",
    ];
    let mut check = vec!["check", "paper/fig10"];
    check.extend_from_slice(&sets);
    let o = run(&check);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let said = stdout(&o);
    assert!(said.contains("robot diff-drive"), "{said}");
    assert!(
        said.contains("sensing delay 0.001 s (2 steps), dropout 0.2, position noise 0.05"),
        "{said}"
    );
    let mut show = vec!["show", "paper/fig10"];
    show.extend_from_slice(&sets);
    let shown = stdout(&run(&show));
    for line in [
        "[robot]",
        "model = \"diff-drive\"",
        "wheelbase = 0.4",
        "[sense]",
        "delay = 0.001",
        "dropout = 0.2",
    ] {
        assert!(shown.contains(line), "show lacks {line}: {shown}");
    }

    let (_t, out, o) = run_dir("paper/fig10", &sets);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = traj.lines();
    assert_eq!(lines.next(), Some("t,agent,x,y,vx,vy,heading"));
    let mut rows = 0;
    for l in lines {
        let h: f64 = l.rsplit(',').next().unwrap().parse().unwrap();
        assert!(h > -std::f64::consts::PI && h <= std::f64::consts::PI, "heading {h} in {l}");
        rows += 1;
    }
    assert_eq!(rows, 15 * 41, "15 agents, frames at steps 0, 10, ..., 400");
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let t = &m["tracking"];
    assert!(t["heading_error_mean"].as_f64().unwrap() >= 0.0, "{t}");
    let sat = t["saturated_fraction"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&sat), "{t}");
    assert!(t["turn_rate_max"].as_f64().unwrap() > 0.0, "{t}");
    let series = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(
        series.lines().next().unwrap().ends_with(",heading_error,saturated,turn_rate"),
        "{series}"
    );
    assert!(series.lines().last().unwrap().ends_with(",,"), "the last state takes no step");

    // The resolved scenario holds both tables and repeats the run.
    let again = out.parent().unwrap().join("again");
    let o = run(&[
        "run",
        out.join("scenario.toml").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(again.join("trajectory.csv")).unwrap(), traj);

    // Arrow carries the heading too: `plot` reads it back and draws bodies.
    let arrow = out.parent().unwrap().join("arrow");
    let mut args = vec!["run", "paper/fig10", "--out", arrow.to_str().unwrap(), "-q", "--format", "arrow"];
    args.extend_from_slice(&sets);
    assert_eq!(run(&args).status.code(), Some(0));
    let svg = out.parent().unwrap().join("p.svg");
    let o = run(&["plot", arrow.to_str().unwrap(), "--out", svg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let drawn = std::fs::read_to_string(&svg).unwrap();
    let from_csv = std::fs::read_to_string(out.join("plot.svg")).unwrap();
    let bodies = |svg: &str| svg.matches(r#"stroke-width="1.3" stroke-linejoin="round"/>"#).count();
    assert_eq!(bodies(&drawn), 15 * 4, "15 robots at four snapshots, each a body");
    assert_eq!(bodies(&from_csv), 15 * 4);
    assert!(!from_csv.contains(r#"r="3.6""#), "robots are not drawn as dots");
}

#[test]
fn a_sweep_with_failed_runs_keeps_the_others_and_counts_them_all() {
    let tmp = tempfile::tempdir().unwrap();
    // Obstacles 1e-9 apart: the exact flow is refused when the run builds it.
    let sweep = write(
        tmp.path(),
        "s.toml",
        "scenario = \"paper/fig09\"\nseeds = [0, 1, 2]\n[vary]\n\"sim.duration\" = [0.05]\n\"obstacles[0].center\" = [[0.0, 2.0], [0.0, 1e-9]]\n",
    );
    let out = tmp.path().join("o");
    let o = run(&["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("sweep: 6 runs (3 run now, 0 already finished, 3 failed)"), "{err}");
    assert!(err.contains("error: 3 of the runs failed (c1-s0, c1-s1, c1-s2)"), "{err}");
    for s in 0..3 {
        assert!(out.join(format!("runs/c0-s{s}/metrics.json")).is_file());
        let e = std::fs::read_to_string(out.join(format!("runs/c1-s{s}/error.txt"))).unwrap();
        assert!(e.contains("flow.method") && e.contains("Laurent terms"), "{e}");
        assert!(!out.join(format!("runs/c1-s{s}/metrics.json")).exists());
    }
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 3, "the finished runs' rows");
    // Again: the failed runs are tried again, the finished ones kept.
    let o = run(&["sweep", sweep.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("sweep: 6 runs (0 run now, 3 already finished, 3 failed)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn sweeps_that_would_run_one_run_twice_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for (text, want) in [
        (
            "scenario = \"paper/fig09\"\nseeds = 1\n[vary]\n\"swarm.attraction\" = [1, 1.0]\n",
            "s.toml:4: vary.\"swarm.attraction\"[1]: 1.0 is 1 again",
        ),
        (
            "scenario = \"paper/fig09\"\nseeds = 1\n[vary]\n\"swarm\" = [{ attraction = 2.0 }]\n\"swarm.attraction\" = [1.0, 2.0]\n",
            "s.toml:5: vary.\"swarm.attraction\": varies `swarm.attraction` inside `swarm`",
        ),
    ] {
        let p = write(tmp.path(), "s.toml", text);
        let out = tmp.path().join("o");
        let o = run(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(want), "{}", stderr(&o));
        assert!(!out.join("runs").exists());
    }
}

#[cfg(unix)]
#[test]
fn inputs_that_never_end_are_refused_at_a_size_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.toml");
    // A sparse file past the 64 MiB limit: refused from its length.
    std::fs::File::create(&big).unwrap().set_len(65 << 20).unwrap();
    for path in ["/dev/zero", big.to_str().unwrap()] {
        for cmd in [
            vec!["check", path],
            vec!["sweep", path, "--out", tmp.path().join("o").to_str().unwrap()],
        ] {
            let started = std::time::Instant::now();
            let o = run(&cmd);
            assert_eq!(o.status.code(), Some(2), "{cmd:?}: {}", stderr(&o));
            assert!(stderr(&o).contains("longer than 64 MiB"), "{cmd:?}: {}", stderr(&o));
            assert!(started.elapsed().as_secs() < 30, "{cmd:?} read too long");
        }
    }
}

#[test]
fn a_body_riding_the_flow_is_one_stagnation_circle_not_a_thousand_points() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "ride.toml",
        "name = \"ride\"\n[flow]\nuniform = { speed = 2.0 }\n[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 1.0\nmotion = { velocity = [2.0, 0.0] }\n",
    );
    let o = run(&["stagnation", p.to_str().unwrap(), "--json", "--time", "0.5"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let points = json(&o)["points"].as_array().unwrap().clone();
    assert_eq!(points.len(), 1, "{points:?}");
    assert_eq!(points[0]["on_boundary"], true);
    assert!((points[0]["x"].as_f64().unwrap() - 2.0).abs() < 1e-12);
    assert!(stderr(&o).contains("obstacle 0 moves with the flow"), "{}", stderr(&o));
}

#[test]
fn a_retired_robot_hit_by_a_moving_body_counts_alike_with_solid_and_passable_bodies() {
    let tmp = tempfile::tempdir().unwrap();
    // Robot 0 crosses the goal line and retires at x = 1; the body comes
    // down through that point two seconds later.
    let p = write(
        tmp.path(),
        "retire.toml",
        "name = \"retire-hit\"\n[flow]\nuniform = { speed = 1.0 }\n[[obstacles]]\ncenter = [1.05, 5.0]\nradius = 0.5\nmotion = { velocity = [0.0, -2.0] }\n[agents]\npositions = [[0.9, 0.0], [-3.0, 3.0]]\n[goal]\nx = 1.0\n[sim]\ndt = 0.01\nduration = 4.0\non_arrival = \"retire\"\n",
    );
    let metrics = |contact: &str| {
        let out = tmp.path().join(contact);
        let o = run(&[
            "run",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
            "--set",
            &format!("sim.contact={contact}"),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        serde_json::from_str::<Value>(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
    };
    let (stop, pass) = (metrics("stop"), metrics("pass"));
    for key in ["collisions", "agents_collided", "min_clearance", "arrived"] {
        assert_eq!(stop[key], pass[key], "{key}");
    }
    assert_eq!(stop["collisions"]["agent_obstacle"], 0);
    assert_eq!(stop["arrived"], 2);
}

/// `check --json` gives each obstacle's influence radius R_k as the flow
/// uses it: resolved under `influence = "auto"` (half the room to the
/// nearest other circle), `influence * a_k` for a number, none for the
/// exact flow.
#[test]
fn check_json_lists_each_obstacles_influence_radius() {
    let o = run(&["check", "paper/fig02", "--json", "--set", "flow.influence=\"auto\""]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(
        (&v["ok"], &v["method"], &v["influence"]),
        (&json!(true), &json!("thresholded"), &json!("auto")),
        "{v}"
    );
    let obs = v["obstacles"].as_array().unwrap();
    assert_eq!(obs.len(), 3);
    let at = |k: usize| {
        (
            obs[k]["center"][0].as_f64().unwrap(),
            obs[k]["center"][1].as_f64().unwrap(),
            obs[k]["radius"].as_f64().unwrap(),
        )
    };
    for k in 0..3 {
        let (x, y, _) = at(k);
        // MODEL.md: R_k = min over j of (|c_k - c_j| - a_j) / 2.
        let want = (0..3)
            .filter(|&j| j != k)
            .map(|j| {
                let (xj, yj, aj) = at(j);
                0.5 * ((x - xj).hypot(y - yj) - aj)
            })
            .fold(f64::INFINITY, f64::min);
        let got = obs[k]["influence_radius"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-12, "obstacle {k}: {got} against {want}");
    }
    let v = json(&run(&["check", "paper/fig02", "--json"]));
    assert_eq!(v["influence"], 3.0);
    for o in v["obstacles"].as_array().unwrap() {
        assert!(
            (o["influence_radius"].as_f64().unwrap() - 3.0 * o["radius"].as_f64().unwrap()).abs() < 1e-12,
            "{o}"
        );
    }
    let v = json(&run(&["check", "paper/fig02", "--json", "--set", "flow.method=\"exact\""]));
    assert!(v["obstacles"][0]["influence_radius"].is_null(), "{v}");
}

/// A robot's feedback loop past the integrator's stability limit is
/// warned about before the run (it stays finite for a while, so nothing
/// fails); a stable one is not. An `--animate` path that cannot be written
/// is refused before the run, leaving nothing behind.
#[test]
fn unstable_gains_are_warned_about_and_unwritable_animations_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let text = |k: f64| {
        format!(
            "name = \"g\"\n[flow]\nuniform = {{ speed = 1.0 }}\n[agents]\npositions = [[0.0, 0.0], [1.0, 1.0]]\n[robot]\nmodel = \"double-integrator\"\nk_velocity = {k:?}\n[sim]\ndt = 0.01\nduration = 0.05\n"
        )
    };
    for (k, warned) in [(1e9, true), (5.0, false)] {
        let p = write(tmp.path(), "g.toml", &text(k));
        let (_t, _, o) = run_dir(p.to_str().unwrap(), &[]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_eq!(
            stderr(&o).contains("warning: ") && stderr(&o).contains("robot.k_velocity * sim.dt"),
            warned,
            "k {k}: {}",
            stderr(&o)
        );
    }
    let p = write(tmp.path(), "g.toml", &text(5.0));
    let (_t, out, o) = run_dir(p.to_str().unwrap(), &["--animate", "/proc/no/such.gif"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).starts_with("error: --animate /proc/no/such.gif"), "{}", stderr(&o));
    assert!(!out.exists(), "a refused run left its folder");
}
