//! Studies: a sweep runs one scenario over every combination of varied
//! values and over seeds, each run independent and deterministic; its
//! tables give a row per run and, per combination, each metric's mean,
//! spread and 95% interval (docs/studies.md).
//!
//! The engine is shared: the CLI (`swarmflow sweep`) and Python
//! (`swarmflow.sweep`, on a Dask cluster or not) plan the same runs with
//! the same ids, run them with [`run_one`], and make the same rows with
//! [`runs_table`].
#![warn(missing_docs)]

pub mod stats;
mod tables;

pub use tables::{Cell, SUMMARY_METRICS, Table, csv_text, flatten, runs_table, summary_table, write_arrow, write_csv};

use serde_json::Value as Json;
use std::fmt;
use std::path::{Path, PathBuf};
use swarmflow_scenario::tree::{Node, Value, parse_document};

/// The most runs one sweep may plan.
pub const MAX_RUNS: usize = 1_000_000;

/// A sweep file that cannot be used, or a run that failed: the file, the
/// line and the key where known.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyError {
    /// The sweep file.
    pub file: String,
    /// The line, if known.
    pub line: Option<usize>,
    /// The key, if any (`vary."swarm.view"[1]`).
    pub key: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for StudyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: ", self.file)?,
            None => write!(f, "{}: ", self.file)?,
        }
        if let Some(k) = &self.key {
            write!(f, "{k}: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for StudyError {}

/// One varied key: its values as `--set` takes them, and as the tables
/// show them.
#[derive(Debug, Clone, PartialEq)]
pub struct Varied {
    /// The dotted key (`swarm.connectivity`, `obstacles[0].repel.reach`).
    pub key: String,
    /// Each value as TOML text (the right side of `--set KEY=VALUE`).
    pub values: Vec<String>,
    /// Each value as the tables show it (a string without its quotes).
    pub labels: Vec<String>,
    /// Each value as a number, where every value is one.
    pub numbers: Option<Vec<f64>>,
}

/// A sweep file: `scenario`, `seeds` and `[vary]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The sweep file, for messages.
    pub file: String,
    /// The scenario: a path (relative ones taken from the sweep file's
    /// folder) or a built-in name.
    pub scenario: String,
    /// `scenario` as the sweep file gives it (recorded with each run: the
    /// same whatever folder the command runs from).
    pub scenario_given: String,
    /// The seeds (`sim.seed` of each run).
    pub seeds: Vec<u64>,
    /// The varied keys, in file order.
    pub vary: Vec<Varied>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Its stable id: the combination's index and the seed (`c03-s7`).
    pub id: String,
    /// The combination's index (the first varied key's values change
    /// slowest).
    pub combination: usize,
    /// The seed.
    pub seed: u64,
    /// The varied values, as [`Varied::labels`].
    pub labels: Vec<String>,
    /// The overrides that make it (`KEY=VALUE`, the seed last).
    pub overrides: Vec<String>,
}

impl Sweep {
    /// Reads a sweep file.
    pub fn load(path: &Path) -> Result<Sweep, StudyError> {
        let file = path.display().to_string();
        let fail = |message: String| StudyError {
            file: file.clone(),
            line: None,
            key: None,
            message,
        };
        let bytes = swarmflow_scenario::source::read_limited(path, swarmflow_scenario::source::MAX_FILE_BYTES).map_err(|e| match e {
            swarmflow_scenario::source::ReadFailure::Io(e) => fail(format!("cannot read the sweep file: {e}")),
            e => fail(e.to_string()),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            fail(format!(
                "not a text file: invalid UTF-8 at byte {}; a sweep file is TOML text",
                e.utf8_error().valid_up_to()
            ))
        })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Sweep::parse(&text, &file, &base)
    }

    /// Parses sweep text; `file` names it in messages, relative scenario
    /// paths are taken from `base`.
    pub fn parse(text: &str, file: &str, base: &Path) -> Result<Sweep, StudyError> {
        let err = |line: Option<usize>, key: &str, message: String| StudyError {
            file: file.to_string(),
            line,
            key: (!key.is_empty()).then(|| key.to_string()),
            message,
        };
        let doc = parse_document(text).map_err(|e| err(e.line, "", format!("not valid TOML: {}", e.message)))?;
        let Value::Table(top) = &doc.value else {
            return Err(err(None, "", "not a table".into()));
        };
        for (k, n) in top {
            if !["scenario", "seeds", "vary"].contains(&k.as_str()) {
                return Err(err(
                    line_of(n),
                    k,
                    "unknown key; a sweep file has `scenario`, `seeds` and `[vary]`".into(),
                ));
            }
        }
        let get = |k: &str| top.iter().find(|(key, _)| key == k).map(|(_, n)| n);
        let scenario_given = match get("scenario").map(|n| &n.value) {
            Some(Value::Str(s)) => s.clone(),
            _ => String::new(),
        };
        let scenario = match get("scenario") {
            None => {
                return Err(err(
                    None,
                    "scenario",
                    "missing: the scenario to sweep (a file, relative to this one, or a built-in name)".into(),
                ));
            }
            Some(n) => match &n.value {
                Value::Str(s) => {
                    let local = base.join(s);
                    if local.is_file() {
                        local.display().to_string()
                    } else if swarmflow_scenario::builtin::get(s).is_some() {
                        s.clone()
                    } else {
                        return Err(err(
                            line_of(n),
                            "scenario",
                            format!(
                                "`{s}`: no such file ({}) and not a built-in scenario (`swarmflow list` shows those)",
                                local.display()
                            ),
                        ));
                    }
                }
                v => return Err(err(line_of(n), "scenario", format!("expected a string, got {}", v.type_name()))),
            },
        };
        let seeds = match get("seeds") {
            None => {
                return Err(err(
                    None,
                    "seeds",
                    "missing: `seeds = N` (seeds 0 to N-1) or a list of seeds".into(),
                ));
            }
            Some(n) => match &n.value {
                Value::Int(k) if *k >= 1 && (*k as usize) <= MAX_RUNS => (0..*k as u64).collect(),
                Value::Int(k) => {
                    return Err(err(line_of(n), "seeds", format!("must be 1 to {MAX_RUNS}, got {k}")));
                }
                Value::Array(items) if !items.is_empty() => {
                    let mut seeds: Vec<u64> = Vec::new();
                    for (i, it) in items.iter().enumerate() {
                        match it.value {
                            Value::Int(s) if s >= 0 && !seeds.contains(&(s as u64)) => seeds.push(s as u64),
                            Value::Int(s) if s >= 0 => {
                                return Err(err(line_of(it), &format!("seeds[{i}]"), format!("seed {s} is listed twice")));
                            }
                            _ => {
                                return Err(err(line_of(it), &format!("seeds[{i}]"), "a seed is an integer >= 0".into()));
                            }
                        }
                    }
                    seeds
                }
                v => {
                    return Err(err(
                        line_of(n),
                        "seeds",
                        format!(
                            "expected a count (an integer >= 1) or a non-empty list of seeds, got {}",
                            v.type_name()
                        ),
                    ));
                }
            },
        };
        let vary = match get("vary") {
            Some(n) => parse_vary(n, &err)?,
            None => Vec::new(),
        };
        let combos = vary.iter().try_fold(1usize, |a, v| a.checked_mul(v.values.len()));
        let runs = combos.and_then(|c| c.checked_mul(seeds.len()));
        if runs.is_none_or(|r| r > MAX_RUNS) {
            return Err(err(None, "vary", format!("plans more than {MAX_RUNS} runs; split the sweep")));
        }
        let sweep = Sweep {
            file: file.to_string(),
            scenario,
            scenario_given,
            seeds,
            vary,
        };
        // The scenario itself must be valid: its own error, as it is.
        let scenario_line = get("scenario").and_then(line_of);
        swarmflow_scenario::load(&sweep.scenario, &[format!("sim.seed={}", sweep.seeds[0])])
            .map_err(|e| err(scenario_line, "scenario", e.to_string()))?;
        // Every combination must be a valid scenario: found now, with the
        // value's key, not halfway through.
        for c in 0..sweep.combinations() {
            let spec = sweep.run(c, sweep.seeds[0]);
            if let Err(e) = swarmflow_scenario::load(&sweep.scenario, &spec.overrides) {
                let message = e.to_string();
                let idx = sweep.indices(c);
                // The varied key the message names (any spelling), else the
                // combination as a whole.
                let named = sweep
                    .vary
                    .iter()
                    .position(|v| message.contains(&v.key) || message.contains(&canonical_key(&v.key)));
                return Err(match named {
                    Some(k) => err(
                        keys_line(n_vary(top), &sweep.vary[k].key, idx[k]),
                        &format!("vary.\"{}\"[{}]", sweep.vary[k].key, idx[k]),
                        format!("with {} = {}: {e}", sweep.vary[k].key, sweep.vary[k].values[idx[k]]),
                    ),
                    None => err(
                        get("vary").and_then(line_of),
                        "vary",
                        format!("the combination {}: {e}", spec.overrides[..spec.overrides.len() - 1].join(", ")),
                    ),
                });
            }
        }
        Ok(sweep)
    }

    /// How many combinations of the varied values.
    pub fn combinations(&self) -> usize {
        self.vary.iter().map(|v| v.values.len()).product()
    }

    /// Every run, combination by combination, seed by seed.
    pub fn plan(&self) -> Vec<RunSpec> {
        (0..self.combinations())
            .flat_map(|c| self.seeds.iter().map(move |&s| self.run(c, s)))
            .collect()
    }

    /// The indices of combination `c`'s values, one per varied key.
    pub fn indices(&self, c: usize) -> Vec<usize> {
        let mut rest = c;
        let mut idx = vec![0; self.vary.len()];
        for (k, v) in self.vary.iter().enumerate().rev() {
            idx[k] = rest % v.values.len();
            rest /= v.values.len();
        }
        idx
    }

    /// The run of combination `c` with `seed`.
    pub fn run(&self, c: usize, seed: u64) -> RunSpec {
        let idx = self.indices(c);
        let width = (self.combinations().max(1) - 1).to_string().len();
        let mut overrides: Vec<String> = self
            .vary
            .iter()
            .zip(&idx)
            .map(|(v, &i)| format!("{}={}", v.key, v.values[i]))
            .collect();
        overrides.push(format!("sim.seed={seed}"));
        RunSpec {
            id: format!("c{c:0width$}-s{seed}"),
            combination: c,
            seed,
            labels: self.vary.iter().zip(&idx).map(|(v, &i)| v.labels[i].clone()).collect(),
            overrides,
        }
    }
}

/// A dotted key with every index written `[N]` (`obstacles.0.radius` and
/// `obstacles[0].radius` are one key).
pub fn canonical_key(key: &str) -> String {
    let mut out: Vec<String> = Vec::new();
    for part in key.split('.') {
        if !part.is_empty() && part.chars().all(|c| c.is_ascii_digit()) && !out.is_empty() {
            let last = out.pop().unwrap_or_default();
            out.push(format!("{last}[{part}]"));
        } else {
            out.push(part.to_string());
        }
    }
    out.join(".")
}

fn n_vary(top: &[(String, Node)]) -> Option<&Node> {
    top.iter().find(|(k, _)| k == "vary").map(|(_, n)| n)
}

/// The line of value `i` of varied key `key`.
fn keys_line(vary: Option<&Node>, key: &str, i: usize) -> Option<usize> {
    let Value::Table(keys) = &vary?.value else { return None };
    let (_, list) = keys.iter().find(|(k, _)| k == key)?;
    let node = match &list.value {
        Value::Array(items) => items.get(i).unwrap_or(list),
        _ => list,
    };
    match node.origin {
        swarmflow_scenario::Origin::Line(l) => Some(l),
        _ => None,
    }
}

/// A value as TOML text, as `--set` reads it back.
fn toml_text(v: &Value) -> String {
    match v {
        Value::Str(s) => {
            let mut out = String::from("\"");
            for c in s.chars() {
                match c {
                    '"' => out.push_str("\\\""),
                    '\\' => out.push_str("\\\\"),
                    '\n' => out.push_str("\\n"),
                    '\t' => out.push_str("\\t"),
                    c if (c as u32) < 0x20 || c == '\u{7f}' => out.push_str(&format!("\\u{:04X}", c as u32)),
                    c => out.push(c),
                }
            }
            out.push('"');
            out
        }
        Value::Int(i) => i.to_string(),
        // `{:?}` keeps a float a float (`1.0`, `1e-7`), and says inf/NaN
        // as TOML does not; those are refused by the scenario with its key.
        Value::Float(f) if f.is_finite() => format!("{f:?}"),
        Value::Float(f) if f.is_nan() => "nan".into(),
        Value::Float(f) => {
            if *f > 0.0 {
                "inf".into()
            } else {
                "-inf".into()
            }
        }
        Value::Bool(b) => b.to_string(),
        Value::Datetime(d) => d.clone(),
        Value::Array(items) => format!("[{}]", items.iter().map(|n| toml_text(&n.value)).collect::<Vec<_>>().join(", ")),
        Value::Table(kv) => format!(
            "{{ {} }}",
            kv.iter()
                .map(|(k, n)| format!("{} = {}", toml_key(k), toml_text(&n.value)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn toml_key(k: &str) -> String {
    if !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        k.to_string()
    } else {
        toml_text(&Value::Str(k.to_string()))
    }
}

/// Runs one run of `sweep` on the current rayon pool: its `metrics.json`
/// as `swarmflow run` writes it.
pub fn run_one(sweep: &Sweep, spec: &RunSpec) -> Result<Json, String> {
    run_one_with(sweep, spec, &mut swarmflow::sim::NoObserver)
}

/// [`run_one`] with `watch` watching (an interrupt): a run it stops ends
/// with `"complete": false` in its metrics.
pub fn run_one_with(sweep: &Sweep, spec: &RunSpec, watch: &mut dyn swarmflow::sim::Observer) -> Result<Json, String> {
    let s = swarmflow_scenario::load(&sweep.scenario, &spec.overrides).map_err(|e| e.to_string())?;
    if s.agents.is_none() {
        return Err(format!(
            "{}: agents: missing: a sweep runs a scenario with [agents] and [sim]",
            s.source
        ));
    }
    run_scenario(&s, watch)
}

/// Runs scenario `s` through the run pipeline with `watch` watching (an
/// interrupt, for a caller that can be stopped): its `metrics.json`.
pub fn run_scenario(s: &swarmflow_scenario::Scenario, watch: &mut dyn swarmflow::sim::Observer) -> Result<Json, String> {
    let field = std::sync::Arc::new(s.field().map_err(|e| e.to_string())?);
    let r = swarmflow_run::simulate(s, &field, None, watch).map_err(|e| e.to_string())?;
    let dt = s.sim.map_or(1.0, |x| x.dt);
    Ok(swarmflow_io::metrics_json(&s.name, &r.metrics, dt, r.wall_seconds))
}

/// The folder of a run under a sweep's output folder: `runs/<id>`.
pub fn run_dir(out: &Path, spec: &RunSpec) -> PathBuf {
    out.join("runs").join(&spec.id)
}

/// What identifies a run's settings in its folder (`run.json`): its id,
/// the scenario as the sweep file names it, the seed, the varied values,
/// the overrides, and the resolved scenario of the run (so that an edit
/// of the scenario file makes the run stale).
pub fn run_json(sweep: &Sweep, spec: &RunSpec) -> Result<Json, String> {
    let resolved = swarmflow_scenario::load(&sweep.scenario, &spec.overrides)
        .map_err(|e| e.to_string())?
        .to_resolved_toml(None)?;
    Ok(serde_json::json!({
        "run": spec.id,
        "scenario": sweep.scenario_given,
        "resolved": resolved,
        "seed": spec.seed,
        "vary": sweep.vary.iter().zip(&spec.labels).map(|(v, l)| (v.key.clone(), Json::String(l.clone()))).collect::<serde_json::Map<_, _>>(),
        "overrides": spec.overrides,
    }))
}

/// The metrics of a run already in `out` with these settings (its
/// `run.json` the same, its `metrics.json` whole), if there is one.
pub fn finished(out: &Path, sweep: &Sweep, spec: &RunSpec) -> Option<Json> {
    let dir = run_dir(out, spec);
    let settings: Json = serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).ok()?).ok()?;
    if settings != run_json(sweep, spec).ok()? {
        return None;
    }
    let metrics: Json = serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).ok()?).ok()?;
    metrics.get("complete").and_then(Json::as_bool).map(|_| metrics)
}

/// Writes a finished run's folder: `run.json`, then `metrics.json` (last:
/// its mark of a whole run).
pub fn write_run(out: &Path, sweep: &Sweep, spec: &RunSpec, metrics: &Json) -> std::io::Result<()> {
    let dir = run_dir(out, spec);
    std::fs::create_dir_all(&dir)?;
    let text = |v: &Json| swarmflow_run::json_text(v).map_err(std::io::Error::other);
    let settings = run_json(sweep, spec).map_err(std::io::Error::other)?;
    swarmflow_io::write_atomic(&dir.join("run.json"), text(&settings)?.as_bytes())?;
    swarmflow_io::write_atomic(&dir.join("metrics.json"), text(metrics)?.as_bytes())?;
    // An earlier attempt's failure is no longer this run's.
    match std::fs::remove_file(dir.join("error.txt")) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// Writes why run `spec` failed to `runs/<id>/error.txt` (its folder
/// holds no `metrics.json`, so a later call runs it again).
pub fn write_error(out: &Path, spec: &RunSpec, message: &str) -> std::io::Result<()> {
    let dir = run_dir(out, spec);
    std::fs::create_dir_all(&dir)?;
    swarmflow_io::write_atomic(&dir.join("error.txt"), format!("{message}\n").as_bytes())
}

/// The line a node of the sweep file is on.
fn line_of(n: &Node) -> Option<usize> {
    match n.origin {
        swarmflow_scenario::Origin::Line(l) => Some(l),
        _ => None,
    }
}

/// The `vary` table: each dotted key with its values, their labels and
/// (where all are numbers) their numbers, refused with key and line.
fn parse_vary(n: &Node, err: &dyn Fn(Option<usize>, &str, String) -> StudyError) -> Result<Vec<Varied>, StudyError> {
    let mut vary = Vec::new();
    let Value::Table(keys) = &n.value else {
        return Err(err(line_of(n), "vary", "expected a table of dotted keys to lists of values".into()));
    };
    let mut seen: Vec<String> = Vec::new();
    for (key, list) in keys {
        let name = format!("vary.\"{key}\"");
        let canonical = canonical_key(key.trim());
        if seen.contains(&canonical) {
            return Err(err(
                line_of(list),
                &name,
                format!("varies `{canonical}` a second time (spelled another way)"),
            ));
        }
        // A table and one of its keys: the same key set twice in
        // some combinations (and the table's value drops the keys
        // it does not name).
        let within = |outer: &str, inner: &str| {
            inner
                .strip_prefix(outer)
                .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
        };
        if let Some(other) = seen.iter().find(|o| within(o, &canonical) || within(&canonical, o)) {
            let (table, inner) = if within(other, &canonical) {
                (other, &canonical)
            } else {
                (&canonical, other)
            };
            return Err(err(
                line_of(list),
                &name,
                format!(
                    "varies `{inner}` inside `{table}`, which is varied too: vary the table's keys one by one (`{inner}`), or the table alone"
                ),
            ));
        }
        seen.push(canonical.clone());
        if canonical == "sim.seed" {
            return Err(err(line_of(list), &name, "the seeds are `seeds`, not a varied key".into()));
        }
        let Value::Array(items) = &list.value else {
            return Err(err(
                line_of(list),
                &name,
                format!("expected a list of values, got {}", list.value.type_name()),
            ));
        };
        if items.is_empty() {
            return Err(err(line_of(list), &name, "an empty list: give at least one value".into()));
        }
        let values: Vec<String> = items.iter().map(|v| toml_text(&v.value)).collect();
        let number = |v: &Value| match v {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        };
        for (i, v) in values.iter().enumerate() {
            // The same text, or the same number written two ways
            // (`1` and `1.0`): the same run twice.
            let twin = (0..i).find(|&j| values[j] == *v || number(&items[j].value).is_some_and(|a| Some(a) == number(&items[i].value)));
            if let Some(j) = twin {
                let what = if values[j] == *v {
                    format!("{v} is listed twice")
                } else {
                    format!("{v} is {} again (the same number): the same runs twice", values[j])
                };
                return Err(err(line_of(&items[i]), &format!("{name}[{i}]"), what));
            }
        }
        let labels = items
            .iter()
            .map(|v| match &v.value {
                Value::Str(s) => s.clone(),
                other => toml_text(other),
            })
            .collect();
        let numbers = items
            .iter()
            .map(|v| match v.value {
                Value::Int(i) => Some(i as f64),
                Value::Float(f) if f.is_finite() => Some(f),
                _ => None,
            })
            .collect();
        vary.push(Varied {
            key: key.clone(),
            values,
            labels,
            numbers,
        });
    }
    Ok(vary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Result<Sweep, StudyError> {
        Sweep::parse(text, "s.toml", Path::new("."))
    }

    #[test]
    fn a_plan_is_every_combination_and_seed_with_stable_ids() {
        let s = sweep(
            "scenario = \"paper/fig09\"\nseeds = [3, 1]\n[vary]\n\"swarm.view\" = [\"front\", \"all\"]\n\"swarm.attraction\" = [1, 2.5, 3.0]\n",
        )
        .unwrap();
        let plan = s.plan();
        assert_eq!(plan.len(), 12);
        assert_eq!(plan[0].id, "c0-s3");
        assert_eq!(plan[1].id, "c0-s1");
        assert_eq!(plan[11].id, "c5-s1");
        assert_eq!(plan[11].labels, ["all", "3.0"]);
        assert_eq!(plan[11].overrides, ["swarm.view=\"all\"", "swarm.attraction=3.0", "sim.seed=1"]);
        assert_eq!(s.vary[1].numbers, Some(vec![1.0, 2.5, 3.0]));
        assert_eq!(s.vary[0].numbers, None);
    }

    #[test]
    fn bad_sweeps_name_the_line_and_key() {
        let cases = [
            ("seeds = 2\n", "scenario: missing"),
            ("scenario = \"paper/nope\"\nseeds = 2\n", "s.toml:1: scenario: `paper/nope`"),
            ("scenario = \"paper/fig09\"\n", "seeds: missing"),
            ("scenario = \"paper/fig09\"\nseeds = 0\n", "s.toml:2: seeds: must be 1"),
            ("scenario = \"paper/fig09\"\nseeds = [1, 1]\n", "seeds[1]: seed 1 is listed twice"),
            (
                "scenario = \"paper/fig09\"\nseeds = 1\n[vary]\n\"swarm.attraction\" = [1, 1.0]\n",
                "vary.\"swarm.attraction\"[1]: 1.0 is 1 again (the same number)",
            ),
            (
                "scenario = \"paper/fig09\"\nseeds = 1\n[vary]\n\"swarm\" = [{ attraction = 2.0 }]\n\"swarm.attraction\" = [1.0, 2.0]\n",
                "varies `swarm.attraction` inside `swarm`, which is varied too",
            ),
            (
                "scenario = \"paper/fig09\"\nseeds = 1\n[vary]\n\"obstacles[0].radius\" = [1.0, 1.1]\n\"obstacles.0\" = [{ center = [0.0, 2.0], radius = 1.0 }]\n",
                "varies `obstacles[0].radius` inside `obstacles[0]`",
            ),
            ("scenario = \"paper/fig09\"\nseeds = 2\nextra = 1\n", "s.toml:3: extra: unknown key"),
            (
                "scenario = \"paper/fig09\"\nseeds = 2\n[vary]\n\"swarm.view\" = []\n",
                "s.toml:4: vary.\"swarm.view\": an empty list",
            ),
            (
                "scenario = \"paper/fig09\"\nseeds = 2\n[vary]\n\"swarm.view\" = [\"front\",\n \"sideways\"]\n",
                "s.toml:5: vary.\"swarm.view\"[1]: with swarm.view = \"sideways\"",
            ),
            (
                "scenario = \"paper/fig09\"\nseeds = 2\n[vary]\n\"sim.seed\" = [1]\n",
                "the seeds are `seeds`",
            ),
            ("scenario = [\n", "not valid TOML"),
        ];
        for (text, want) in cases {
            let e = sweep(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
