//! The tables of a sweep: `runs.csv` (a row per run) and `summary.csv` (a
//! row per combination), as CSV and Arrow IPC.

use crate::stats::{mean_interval, wilson};
use crate::{RunSpec, Sweep};
use serde_json::Value as Json;
use std::path::Path;

/// The metrics `sweep.svg` draws, where a sweep has them.
pub const SUMMARY_METRICS: [&str; 6] = [
    "collisions.agent_obstacle",
    "min_clearance",
    "arrived_fraction",
    "mean_swarm_radius",
    "path_length_mean",
    "final_components",
];

/// A cell of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Text (a run id, a varied value that is not a number).
    Text(String),
    /// A number, or none (an empty field, a null).
    Number(Option<f64>),
}

/// A table: named columns, rows of cells; a column is numeric when every
/// cell of it is a number.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// The column names.
    pub columns: Vec<String>,
    /// The rows.
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// The values of a numeric column by name.
    pub fn column(&self, name: &str) -> Option<Vec<Option<f64>>> {
        let k = self.columns.iter().position(|c| c == name)?;
        self.rows
            .iter()
            .map(|r| match &r[k] {
                Cell::Number(v) => Some(*v),
                Cell::Text(_) => None,
            })
            .collect()
    }
}

/// Every numeric metric of a `metrics.json`, flattened with dots
/// (`collisions.agent_obstacle`), in its order; nulls as `None`.
/// `wall_seconds` is left out: it is not a result of the run, and the
/// tables of a resumed or sharded sweep are the same bits without it.
pub fn flatten(metrics: &Json) -> Vec<(String, Option<f64>)> {
    fn go(prefix: &str, v: &Json, out: &mut Vec<(String, Option<f64>)>) {
        match v {
            Json::Object(m) => {
                for (k, v) in m {
                    let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    go(&name, v, out);
                }
            }
            Json::Number(n) if prefix != "wall_seconds" => out.push((prefix.to_string(), n.as_f64())),
            Json::Null => out.push((prefix.to_string(), None)),
            _ => {}
        }
    }
    let mut out = Vec::new();
    go("", metrics, &mut out);
    out
}

/// The value cell of a varied key: a number where the key's values all
/// are, else text.
fn varied_cell(sweep: &Sweep, k: usize, label: &str) -> Cell {
    match &sweep.vary[k].numbers {
        Some(nums) => Cell::Number(sweep.vary[k].labels.iter().position(|l| l == label).map(|i| nums[i])),
        None => Cell::Text(label.to_string()),
    }
}

/// `runs.csv`: `run`, each varied key, `seed`, then every numeric metric
/// (in the order of `metrics.json`); one row per run of `results`, in the
/// order given (the plan's).
pub fn runs_table(sweep: &Sweep, results: &[(RunSpec, Json)]) -> Table {
    let mut metric_names: Vec<String> = Vec::new();
    for (_, m) in results {
        for (name, _) in flatten(m) {
            if !metric_names.contains(&name) {
                metric_names.push(name);
            }
        }
    }
    let mut columns = vec!["run".to_string()];
    columns.extend(sweep.vary.iter().map(|v| v.key.clone()));
    columns.push("seed".into());
    columns.extend(metric_names.iter().cloned());
    let rows = results
        .iter()
        .map(|(spec, m)| {
            let mut row = vec![Cell::Text(spec.id.clone())];
            row.extend(spec.labels.iter().enumerate().map(|(k, l)| varied_cell(sweep, k, l)));
            row.push(Cell::Number(Some(spec.seed as f64)));
            let flat = flatten(m);
            row.extend(
                metric_names
                    .iter()
                    .map(|n| Cell::Number(flat.iter().find(|(k, _)| k == n).and_then(|(_, v)| *v))),
            );
            row
        })
        .collect();
    Table { columns, rows }
}

/// `summary.csv`: one row per combination that has runs: each varied key,
/// `runs`, `collision_free_fraction` (runs with no agent-obstacle
/// collision) with its 95% Wilson interval (`collision_free_low`,
/// `collision_free_high`), then for each metric `M` of `runs`:
/// `M.mean`, `M.std`, `M.ci_low`, `M.ci_high` (Student t, 95%), over the
/// runs where it has a value.
pub fn summary_table(sweep: &Sweep, runs: &Table) -> Table {
    let nv = sweep.vary.len();
    let first_metric = nv + 2;
    let metrics: Vec<String> = runs.columns[first_metric.min(runs.columns.len())..].to_vec();
    let mut columns: Vec<String> = sweep.vary.iter().map(|v| v.key.clone()).collect();
    columns.extend(["runs", "collision_free_fraction", "collision_free_low", "collision_free_high"].map(String::from));
    for m in &metrics {
        for s in ["mean", "std", "ci_low", "ci_high"] {
            columns.push(format!("{m}.{s}"));
        }
    }
    // Combinations in the order of their first run.
    let mut groups: Vec<(Vec<Cell>, Vec<usize>)> = Vec::new();
    for (r, row) in runs.rows.iter().enumerate() {
        let key = row[1..1 + nv].to_vec();
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => g.1.push(r),
            None => groups.push((key, vec![r])),
        }
    }
    let collisions = metrics.iter().position(|m| m == "collisions.agent_obstacle");
    let rows = groups
        .into_iter()
        .map(|(key, members)| {
            let mut row = key;
            let n = members.len();
            row.push(Cell::Number(Some(n as f64)));
            let free = collisions.map(|c| {
                members
                    .iter()
                    .filter(|&&r| runs.rows[r][first_metric + c] == Cell::Number(Some(0.0)))
                    .count()
            });
            match free.and_then(|k| wilson(k, n).map(|w| (k, w))) {
                Some((k, (lo, hi))) => row.extend([Some(k as f64 / n as f64), Some(lo), Some(hi)].map(Cell::Number)),
                None => row.extend([None, None, None].map(Cell::Number)),
            }
            for m in 0..metrics.len() {
                let values: Vec<f64> = members
                    .iter()
                    .filter_map(|&r| match runs.rows[r][first_metric + m] {
                        Cell::Number(v) => v,
                        Cell::Text(_) => None,
                    })
                    .collect();
                let finite = |v: f64| v.is_finite().then_some(v);
                match mean_interval(&values) {
                    Some((mean, sd, lo, hi)) => row.extend([mean, sd, lo, hi].map(|v| Cell::Number(finite(v)))),
                    None => row.extend([None, None, None, None].map(Cell::Number)),
                }
            }
            row
        })
        .collect();
    Table { columns, rows }
}

/// A field of a CSV file: quoted where it must be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV text: a header line, numbers in Rust's shortest
/// round-trip form, an empty field for none.
pub fn csv_text(t: &Table) -> String {
    let mut out = t.columns.iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(",");
    out.push('\n');
    for row in &t.rows {
        let cells: Vec<String> = row
            .iter()
            .map(|c| match c {
                Cell::Text(s) => csv_field(s),
                Cell::Number(Some(v)) => v.to_string(),
                Cell::Number(None) => String::new(),
            })
            .collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Writes the table as CSV, whole or not at all.
pub fn write_csv(t: &Table, path: &Path) -> std::io::Result<()> {
    swarmflow_io::write_atomic(path, csv_text(t).as_bytes())
}

/// Writes the table as Arrow IPC (Feather v2): a text column as Utf8, a
/// numeric one as Float64 (nullable), whole or not at all.
pub fn write_arrow(t: &Table, path: &Path) -> std::io::Result<()> {
    use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray};
    use arrow_schema::{DataType, Field, Schema};
    let text_column = |k: usize| t.rows.iter().any(|r| matches!(r[k], Cell::Text(_)));
    let mut fields = Vec::new();
    let mut arrays: Vec<ArrayRef> = Vec::new();
    for (k, name) in t.columns.iter().enumerate() {
        if text_column(k) {
            fields.push(Field::new(name, DataType::Utf8, false));
            arrays.push(std::sync::Arc::new(StringArray::from_iter_values(t.rows.iter().map(
                |r| match &r[k] {
                    Cell::Text(s) => s.clone(),
                    Cell::Number(v) => v.map(|v| v.to_string()).unwrap_or_default(),
                },
            ))));
        } else {
            fields.push(Field::new(name, DataType::Float64, true));
            arrays.push(std::sync::Arc::new(Float64Array::from_iter(t.rows.iter().map(|r| match r[k] {
                Cell::Number(v) => v,
                Cell::Text(_) => None,
            }))));
        }
    }
    let schema = std::sync::Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(std::io::Error::other)?;
    let mut bytes = Vec::new();
    {
        let mut w = arrow_ipc::writer::FileWriter::try_new(&mut bytes, &schema).map_err(std::io::Error::other)?;
        w.write(&batch).map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)?;
    }
    swarmflow_io::write_atomic(path, &bytes)
}
