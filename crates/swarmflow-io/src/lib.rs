//! swarmflow's output files (SCENARIO.md): the trajectory (CSV, or Arrow
//! IPC for big swarms), `metrics.json`, and the readers that take a
//! trajectory back for plots. Every file is written whole or not at all (a
//! temporary name, then a rename).
//!
//! The time series (`timeseries.csv`, [`Timeseries`]) has one row of
//! measures per recorded state.
//!
//! The trajectory writers are [`Observer`]s of a run: [`Recorder`] hands
//! the states that a run records (step 0, every `record_every` steps, the
//! last) to any [`FrameWriter`].
#![warn(missing_docs)]

use std::io::Write;
use std::path::{Path, PathBuf};

pub mod number;
mod timeseries;
pub use timeseries::{
    COLUMNS as TIMESERIES_COLUMNS, SeriesRecorder, SeriesTable, TRACKING_COLUMNS, Timeseries, read_timeseries_arrow, read_timeseries_csv,
};

/// Writes `bytes` to `path` through a temporary file in the same directory
/// and a rename, so a reader never sees a partial file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_path(path);
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all().ok();
        std::fs::rename(&tmp, path)
    })();
    // A failure anywhere (a full disk while writing, a rename refused)
    // leaves no temporary file behind.
    written.inspect_err(|_| {
        std::fs::remove_file(&tmp).ok();
    })
}

/// The temporary name used for `path` while it is written. Every name
/// given out is remembered, so that a process interrupted at any point can
/// remove what it was writing ([`remove_temporaries`]).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    let mut given = TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner());
    if !given.contains(&tmp) {
        given.push(tmp.clone());
    }
    tmp
}

static TEMPORARIES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Ends a file streamed under its temporary name `tmp`: `complete`
/// writes what is left, then the file takes its name `path`. On any
/// failure the temporary file is removed (none is left behind).
pub(crate) fn commit(tmp: &Path, path: &Path, complete: impl FnOnce() -> std::io::Result<()>) -> std::io::Result<()> {
    complete().and_then(|()| std::fs::rename(tmp, path)).inspect_err(|_| {
        std::fs::remove_file(tmp).ok();
    })
}

/// Removes every temporary file this process may be writing (those whose
/// names [`temp_path`] gave out and that still exist): for an interrupt
/// handler that ends the process.
pub fn remove_temporaries() {
    let given = TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner());
    for p in given.iter() {
        std::fs::remove_file(p).ok();
    }
}

use std::ops::ControlFlow;
use swarmflow::sim::{Frame, Metrics, Observer};

/// Streams `trajectory.csv` (`t,agent,x,y,vx,vy`, and `heading` for
/// robots that have one) to a temporary file; the file takes its real
/// name only in [`TrajectoryCsv::finish`].
pub struct TrajectoryCsv {
    path: PathBuf,
    tmp: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    line: String,
    frames: u64,
    heading: bool,
}

impl TrajectoryCsv {
    /// Starts `path` (written as a temporary file until finished); with
    /// `heading`, a `heading` column after `vy`.
    pub fn create(path: &Path, heading: bool) -> std::io::Result<Self> {
        let tmp = temp_path(path);
        let mut out = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        out.write_all(if heading {
            b"t,agent,x,y,vx,vy,heading\n"
        } else {
            b"t,agent,x,y,vx,vy\n"
        })?;
        Ok(TrajectoryCsv {
            path: path.to_path_buf(),
            tmp,
            out,
            line: String::with_capacity(128),
            frames: 0,
            heading,
        })
    }

    /// Appends one frame, every agent in order. Large frames are
    /// formatted in blocks of agents on every core and written in order:
    /// the same bytes.
    pub fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        use rayon::prelude::*;
        const BLOCK: usize = 8192;
        let mut t = String::new();
        number::push_f64(&mut t, frame.time);
        t.push(',');
        let heading = self.heading.then_some(frame.heading.unwrap_or(&[]));
        // `t,agent,x,y,vx,vy[,heading]`, as `Display` writes each number.
        let format = |range: std::ops::Range<usize>, text: &mut String| {
            for i in range {
                text.push_str(&t);
                number::push_usize(text, i);
                for v in [frame.x[i], frame.y[i], frame.vx[i], frame.vy[i]] {
                    text.push(',');
                    number::push_f64(text, v);
                }
                if let Some(h) = heading {
                    text.push(',');
                    number::push_f64(text, h.get(i).copied().unwrap_or(0.0));
                }
                text.push('\n');
            }
        };
        let n = frame.x.len();
        if n <= BLOCK {
            self.line.clear();
            format(0..n, &mut self.line);
            self.out.write_all(self.line.as_bytes())?;
        } else {
            // A few blocks per core at a time, so that memory stays small.
            let group = BLOCK * 4 * rayon::current_num_threads();
            for start in (0..n).step_by(group) {
                let end = (start + group).min(n);
                let texts: Vec<String> = (start..end)
                    .into_par_iter()
                    .step_by(BLOCK)
                    .map(|b| {
                        let mut text = String::with_capacity(BLOCK * 96);
                        format(b..(b + BLOCK).min(end), &mut text);
                        text
                    })
                    .collect();
                for text in texts {
                    self.out.write_all(text.as_bytes())?;
                }
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Flushes and gives the file its real name.
    pub fn finish(mut self) -> std::io::Result<()> {
        commit(&self.tmp, &self.path, || {
            self.out.flush()?;
            self.out.get_ref().sync_all().ok();
            Ok(())
        })
    }

    /// Drops the temporary file.
    pub fn abandon(self) {
        let tmp = self.tmp.clone();
        drop(self);
        std::fs::remove_file(tmp).ok();
    }
}

/// A number as JSON, `null` where it is not finite (JSON has no NaN or
/// infinity): the one rule of every output file and front end.
pub fn finite_or_null(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

fn opt(v: Option<f64>) -> serde_json::Value {
    v.map_or(serde_json::Value::Null, finite_or_null)
}

/// `metrics.json` as SCENARIO.md gives it, plus `agents_stuck` and
/// `first_collisions` (which agent, when and where).
pub fn metrics_json(scenario: &str, m: &Metrics, dt: f64, wall_seconds: f64) -> serde_json::Value {
    let mut json = serde_json::json!({
        "scenario": scenario,
        "complete": m.complete,
        "agents": m.agents,
        "steps": m.steps,
        "time": finite_or_null(m.time),
        "collisions": { "agent_obstacle": m.agents_collided.len(), "agent_agent": m.agent_agent_collisions },
        "agents_collided": m.agents_collided,
        "min_clearance": opt(m.min_clearance),
        "min_agent_distance": opt(m.min_agent_distance),
        "arrived": m.arrived,
        "arrived_fraction": finite_or_null(m.arrived_fraction()),
        "arrival_time_mean": opt(m.arrival_time_mean),
        "stuck": m.stuck_agents.len(),
        "agents_stuck": m.stuck_agents,
        "max_swarm_radius": finite_or_null(m.max_swarm_radius),
        "final_swarm_radius": finite_or_null(m.final_swarm_radius),
        "mean_swarm_radius": finite_or_null(m.mean_swarm_radius),
        "final_components": m.final_components,
        "path_length_mean": finite_or_null(m.path_length_mean),
        "first_collisions": m.first_collisions.iter().map(|&(a, s, x, y)| serde_json::json!({"agent": a, "t": s as f64 * dt, "x": x, "y": y})).collect::<Vec<_>>(),
        "wall_seconds": finite_or_null(wall_seconds),
    });
    if let Some(t) = &m.tracking
        && let Some(o) = json.as_object_mut()
    {
        o.insert(
            "tracking".into(),
            serde_json::json!({
                "heading_error_mean": opt(t.heading_error_mean),
                "saturated_fraction": opt(t.saturated_fraction),
                "turn_rate_max": opt(t.turn_rate_max),
            }),
        );
    }
    json
}

/// A run's `metrics.json` read back: the keys plots and replays use,
/// typed. Keys that are missing or of another type read as absent (an
/// older or damaged file is shown with what it has).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMetrics {
    /// The scenario's name.
    pub scenario: Option<String>,
    /// `complete`.
    pub complete: Option<bool>,
    /// `agents`.
    pub agents: Option<usize>,
    /// `steps`.
    pub steps: Option<u64>,
    /// `time`: the last state's.
    pub time: Option<f64>,
    /// `agents_collided`.
    pub agents_collided: Vec<usize>,
    /// `agents_stuck`.
    pub agents_stuck: Vec<usize>,
    /// `first_collisions`.
    pub first_collisions: Vec<FirstCollision>,
    /// The whole file, for keys not typed here.
    pub json: serde_json::Value,
}

/// An agent's first collision as `metrics.json` lists it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstCollision {
    /// The agent.
    pub agent: usize,
    /// When.
    pub t: f64,
    /// Where.
    pub x: f64,
    /// Where.
    pub y: f64,
}

/// Reads a run's `metrics.json` (`Err`: the file cannot be read, or is not
/// a JSON object; the message names it).
pub fn read_metrics(path: &Path) -> Result<RunMetrics, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: not JSON: {e}", path.display()))?;
    if !json.is_object() {
        return Err(format!("{}: not a JSON object", path.display()));
    }
    let list = |key: &str| -> Vec<usize> {
        json[key]
            .as_array()
            .map(|a| a.iter().filter_map(|v| v.as_u64().map(|x| x as usize)).collect())
            .unwrap_or_default()
    };
    let first_collisions = json["first_collisions"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|c| {
                    Some(FirstCollision {
                        agent: c["agent"].as_u64()? as usize,
                        t: c["t"].as_f64().unwrap_or(f64::NAN),
                        x: c["x"].as_f64()?,
                        y: c["y"].as_f64()?,
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(RunMetrics {
        scenario: json["scenario"].as_str().map(str::to_string),
        complete: json["complete"].as_bool(),
        agents: json["agents"].as_u64().map(|a| a as usize),
        steps: json["steps"].as_u64(),
        time: json["time"].as_f64(),
        agents_collided: list("agents_collided"),
        agents_stuck: list("agents_stuck"),
        first_collisions,
        json,
    })
}

/// Streams the trajectory as Arrow IPC (Feather v2: `pandas.read_feather`,
/// `pyarrow.ipc.open_file`), columns `t, agent, x, y, vx, vy`, one record
/// batch per recorded frame; the file takes its real name only in
/// [`TrajectoryArrow::finish`].
pub struct TrajectoryArrow {
    path: PathBuf,
    tmp: PathBuf,
    writer: arrow_ipc::writer::FileWriter<std::io::BufWriter<std::fs::File>>,
    schema: std::sync::Arc<arrow_schema::Schema>,
}

impl TrajectoryArrow {
    /// Starts `path`; with `heading`, a `heading` column after `vy`.
    pub fn create(path: &Path, heading: bool) -> std::io::Result<Self> {
        use arrow_schema::{DataType, Field, Schema};
        let tmp = temp_path(path);
        let file = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        let mut fields = vec![
            Field::new("t", DataType::Float64, false),
            Field::new("agent", DataType::UInt32, false),
            Field::new("x", DataType::Float64, false),
            Field::new("y", DataType::Float64, false),
            Field::new("vx", DataType::Float64, false),
            Field::new("vy", DataType::Float64, false),
        ];
        if heading {
            fields.push(Field::new("heading", DataType::Float64, false));
        }
        let schema = std::sync::Arc::new(Schema::new(fields));
        let writer = arrow_ipc::writer::FileWriter::try_new(file, &schema).map_err(std::io::Error::other)?;
        Ok(TrajectoryArrow {
            path: path.to_path_buf(),
            tmp,
            writer,
            schema,
        })
    }

    /// Appends one frame.
    pub fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        use arrow_array::{ArrayRef, Float64Array, RecordBatch, UInt32Array};
        let n = frame.x.len();
        let mut cols: Vec<ArrayRef> = vec![
            std::sync::Arc::new(Float64Array::from(vec![frame.time; n])),
            std::sync::Arc::new(UInt32Array::from_iter_values(0..n as u32)),
            std::sync::Arc::new(Float64Array::from(frame.x.to_vec())),
            std::sync::Arc::new(Float64Array::from(frame.y.to_vec())),
            std::sync::Arc::new(Float64Array::from(frame.vx.to_vec())),
            std::sync::Arc::new(Float64Array::from(frame.vy.to_vec())),
        ];
        if self.schema.fields().len() > 6 {
            let h = frame.heading.map_or_else(|| vec![0.0; n], <[f64]>::to_vec);
            cols.push(std::sync::Arc::new(Float64Array::from(h)));
        }
        let batch = RecordBatch::try_new(self.schema.clone(), cols).map_err(std::io::Error::other)?;
        self.writer.write(&batch).map_err(std::io::Error::other)
    }

    /// Writes the footer and gives the file its real name.
    pub fn finish(mut self) -> std::io::Result<()> {
        let (tmp, path) = (self.tmp.clone(), self.path.clone());
        commit(&tmp, &path, || {
            self.writer.finish().map_err(std::io::Error::other)?;
            self.writer.into_inner().map_err(std::io::Error::other)?.flush()
        })
    }

    /// Drops the temporary file.
    pub fn abandon(self) {
        let tmp = self.tmp.clone();
        drop(self);
        std::fs::remove_file(tmp).ok();
    }
}

/// Where frames go: CSV or Arrow.
pub enum TrajectorySink {
    /// `trajectory.csv`.
    Csv(TrajectoryCsv),
    /// `trajectory.arrow`.
    Arrow(Box<TrajectoryArrow>),
}

impl TrajectorySink {
    /// Appends one frame.
    pub fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        match self {
            TrajectorySink::Csv(c) => c.write_frame(frame),
            TrajectorySink::Arrow(a) => a.write_frame(frame),
        }
    }
    /// Finishes the file.
    pub fn finish(self) -> std::io::Result<()> {
        match self {
            TrajectorySink::Csv(c) => c.finish(),
            TrajectorySink::Arrow(a) => a.finish(),
        }
    }
    /// Drops the temporary file.
    pub fn abandon(self) {
        match self {
            TrajectorySink::Csv(c) => c.abandon(),
            TrajectorySink::Arrow(a) => a.abandon(),
        }
    }
}

/// Anything that takes a run's recorded frames, one at a time.
pub trait FrameWriter {
    /// Appends one frame.
    fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()>;
}

impl FrameWriter for TrajectoryCsv {
    fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        TrajectoryCsv::write_frame(self, frame)
    }
}

impl FrameWriter for TrajectoryArrow {
    fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        TrajectoryArrow::write_frame(self, frame)
    }
}

impl FrameWriter for TrajectorySink {
    fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        TrajectorySink::write_frame(self, frame)
    }
}

impl<W: FrameWriter + ?Sized> FrameWriter for &mut W {
    fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        (**self).write_frame(frame)
    }
}

/// An observer that writes the states a run records (MODEL.md section 9:
/// step 0, every `record_every` steps and the last) to a [`FrameWriter`].
/// A failed write stops the run; [`Recorder::finish`] reports it.
pub struct Recorder<W> {
    writer: W,
    record_every: u64,
    error: Option<std::io::Error>,
}

impl<W: FrameWriter> Recorder<W> {
    /// Records every `record_every`-th state (at least 1) into `writer`.
    pub fn new(writer: W, record_every: u64) -> Self {
        Recorder {
            writer,
            record_every: record_every.max(1),
            error: None,
        }
    }

    /// The writer back, or the first write error.
    pub fn finish(self) -> std::io::Result<W> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.writer),
        }
    }
}

impl<W: FrameWriter> Observer for Recorder<W> {
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()> {
        if self.error.is_some() {
            return ControlFlow::Break(());
        }
        // A state observed again as the last was written the first time
        // if it was recorded then.
        let written = frame.repeated && frame.step.is_multiple_of(self.record_every);
        if (frame.step.is_multiple_of(self.record_every) || frame.last)
            && !written
            && let Err(e) = self.writer.write_frame(frame)
        {
            self.error = Some(e);
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}

/// The most agents whose paths a run keeps in memory for its plot.
pub const PLOT_AGENTS: usize = 400;
/// The most points kept per path for the plot.
pub const PLOT_POINTS: usize = 1500;

/// An observer that keeps, of the states a run records, what its plot and
/// summaries need: the positions of the first [`PLOT_AGENTS`] agents at
/// every `stride`-th recorded state (about [`PLOT_POINTS`] in all) and at
/// the last.
pub struct KeptFrames {
    agents: usize,
    record_every: u64,
    stride: u64,
    recorded: u64,
    /// The frames kept so far.
    pub frames: Frames,
    /// The headings of the same agents at the same frames (none for
    /// robots without one).
    pub headings: Vec<Vec<f64>>,
}

impl KeptFrames {
    /// For a run of `agents` agents and `steps` steps, recording every
    /// `record_every`-th state.
    pub fn new(agents: usize, steps: u64, record_every: u64) -> Self {
        let record_every = record_every.max(1);
        KeptFrames {
            agents: agents.min(PLOT_AGENTS),
            record_every,
            stride: (steps / record_every / PLOT_POINTS as u64).max(1),
            recorded: 0,
            frames: Vec::new(),
            headings: Vec::new(),
        }
    }
}

impl Observer for KeptFrames {
    fn observe(&mut self, f: &Frame) -> ControlFlow<()> {
        // After Ctrl-C the state observed is the run's last (`f.last`);
        // one observed again as the last is kept once.
        if f.repeated && self.frames.last().is_some_and(|k| k.0 == f.time) {
            return ControlFlow::Continue(());
        }
        if f.step.is_multiple_of(self.record_every) || f.last {
            if self.recorded.is_multiple_of(self.stride) || f.last {
                let z = (0..self.agents).map(|i| swarmflow::Complex64::new(f.x[i], f.y[i])).collect();
                self.frames.push((f.time, z));
                if let Some(h) = f.heading {
                    self.headings.push(h[..self.agents].to_vec());
                }
            }
            self.recorded += 1;
        }
        ControlFlow::Continue(())
    }
}

/// A trajectory's frames, `(t, the positions of its first agents)`.
pub type Frames = Vec<(f64, Vec<swarmflow::Complex64>)>;

/// Why a trajectory could not be read back: the line of a CSV file where
/// that is known, and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadError {
    /// The line (CSV only).
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl ReadError {
    pub(crate) fn new(line: Option<usize>, message: impl Into<String>) -> Self {
        ReadError {
            line,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{l}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// What [`FrameReader::row`] found wrong: the row, or the frame before it.
enum Fault {
    Row(String),
    FrameBefore(String),
}

/// Frames read back row by row, checked as they come: finite numbers,
/// agents counted from 0 in every frame, every frame as large as the first.
struct FrameReader {
    frames: Frames,
    /// Each frame's headings of the kept agents, where the file has them.
    headings: Vec<Vec<f64>>,
    max_agents: usize,
    /// Agents of the current frame read so far, and of the first frame.
    count: usize,
    agents: usize,
}

impl FrameReader {
    fn new(max_agents: usize) -> Self {
        FrameReader {
            frames: Vec::new(),
            headings: Vec::new(),
            max_agents,
            count: 0,
            agents: 0,
        }
    }

    /// One row; `Err` says what is wrong: with it, or with the frame that
    /// ends before it.
    fn row(&mut self, t: f64, agent: usize, x: f64, y: f64, heading: Option<f64>) -> Result<(), Fault> {
        if !(t.is_finite() && x.is_finite() && y.is_finite() && heading.is_none_or(f64::is_finite)) {
            return Err(Fault::Row("t, x, y and the heading must be finite numbers".into()));
        }
        if agent == 0 {
            if self.frames.len() == 1 {
                self.agents = self.count;
            }
            if self.frames.len() > 1 && self.count != self.agents {
                return Err(Fault::FrameBefore(format!(
                    "the frame that ends here has {} agents, the first {}",
                    self.count, self.agents
                )));
            }
            if let Some(&(prev, _)) = self.frames.last()
                && !(t > prev)
            {
                return Err(Fault::Row(format!(
                    "frame time {t} does not come after the previous frame's {prev}"
                )));
            }
            self.frames.push((t, Vec::new()));
            if heading.is_some() {
                self.headings.push(Vec::new());
            }
            self.count = 0;
        }
        let Some(f) = self.frames.last_mut() else {
            return Err(Fault::Row("the first row must be agent 0".into()));
        };
        if t != f.0 {
            return Err(Fault::Row(format!("time {t} within a frame at t = {}", f.0)));
        }
        if agent != self.count {
            return Err(Fault::Row(format!(
                "agent {agent} where agent {} comes next (agents count from 0 in every frame)",
                self.count
            )));
        }
        self.count += 1;
        if agent < self.max_agents {
            f.1.push(swarmflow::Complex64::new(x, y));
            if let (Some(h), Some(hs)) = (heading, self.headings.last_mut()) {
                hs.push(h);
            }
        }
        Ok(())
    }

    /// The trajectory, once every row is read.
    fn finish(self) -> Result<Trajectory, String> {
        if self.frames.is_empty() {
            return Err("no frame".into());
        }
        if self.frames.len() > 1 && self.count != self.agents {
            return Err(format!("the last frame has {} agents, the first {}", self.count, self.agents));
        }
        Ok(Trajectory {
            headings: (!self.headings.is_empty()).then_some(self.headings),
            frames: self.frames,
            agents: self.count,
        })
    }
}

/// A trajectory read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Its frames (the positions of the first agents).
    pub frames: Frames,
    /// The number of agents in every frame (all of them, kept or not).
    pub agents: usize,
    /// The kept agents' headings at every frame, for a run of robots
    /// with one (`heading` column).
    pub headings: Option<Vec<Vec<f64>>>,
}

/// Reads `trajectory.csv` back, keeping the positions of the first
/// `max_agents` agents of every frame; every row must have the six
/// columns, finite, and the frames must be whole. Also the number of
/// agents in every frame (all of them, kept or not).
pub fn read_trajectory_csv(path: &Path, max_agents: usize) -> Result<(Frames, usize), ReadError> {
    read_trajectory_csv_with_headings(path, max_agents).map(|t| (t.frames, t.agents))
}

/// [`read_trajectory_csv`], with the `heading` column where the file has
/// one (`t,agent,x,y,vx,vy,heading`: a run of robots with headings).
pub fn read_trajectory_csv_with_headings(path: &Path, max_agents: usize) -> Result<Trajectory, ReadError> {
    const HEADER: &str = "t,agent,x,y,vx,vy";
    const WITH_HEADING: &str = "t,agent,x,y,vx,vy,heading";
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::new(None, format!("cannot read: {e}")))?;
    let with_heading = match text.lines().next() {
        Some(HEADER) => false,
        Some(WITH_HEADING) => true,
        _ => {
            return Err(ReadError::new(
                Some(1),
                format!("not a trajectory: the header must be `{HEADER}` (or `{WITH_HEADING}`)"),
            ));
        }
    };
    let mut reader = FrameReader::new(max_agents);
    let row = if with_heading {
        "not a trajectory row `t,agent,x,y,vx,vy,heading`"
    } else {
        "not a trajectory row `t,agent,x,y,vx,vy`"
    };
    for (k, line) in text.lines().enumerate().skip(1) {
        let bad = |why: &str| ReadError::new(Some(k + 1), why);
        let fields: Vec<&str> = line.split(',').collect();
        let (numbers, heading) = match (fields.as_slice(), with_heading) {
            (&[t, a, x, y, vx, vy], false) => ([t, a, x, y, vx, vy], None),
            (&[t, a, x, y, vx, vy, h], true) => ([t, a, x, y, vx, vy], Some(h)),
            _ => return Err(bad(row)),
        };
        let [t, a, x, y, vx, vy] = numbers;
        let (Ok(t), Ok(a), Ok(x), Ok(y), Ok(vx), Ok(vy)) = (
            t.parse::<f64>(),
            a.parse::<usize>(),
            x.parse::<f64>(),
            y.parse::<f64>(),
            vx.parse::<f64>(),
            vy.parse::<f64>(),
        ) else {
            return Err(bad(row));
        };
        let heading = match heading.map(str::parse::<f64>) {
            None => None,
            Some(Ok(h)) => Some(h),
            Some(Err(_)) => return Err(bad(row)),
        };
        if ![t, x, y, vx, vy].iter().all(|v| v.is_finite()) {
            return Err(bad("t, x, y, vx and vy must be finite numbers"));
        }
        reader.row(t, a, x, y, heading).map_err(|fault| match fault {
            Fault::Row(why) => bad(&why),
            Fault::FrameBefore(why) => ReadError::new(Some(k), why),
        })?;
    }
    reader.finish().map_err(|why| ReadError::new(Some(text.lines().count()), why))
}

/// Reads `trajectory.arrow` back, with the checks of
/// [`read_trajectory_csv`].
pub fn read_trajectory_arrow(path: &Path, max_agents: usize) -> Result<(Frames, usize), ReadError> {
    read_trajectory_arrow_with_headings(path, max_agents).map(|t| (t.frames, t.agents))
}

/// [`read_trajectory_arrow`], with the `heading` column where the file
/// has one.
pub fn read_trajectory_arrow_with_headings(path: &Path, max_agents: usize) -> Result<Trajectory, ReadError> {
    // arrow-ipc trusts some of a file's footer and can panic on a damaged
    // one (an `unwrap` in its reader): such a file is refused as damaged.
    // (The process's panic hook is left alone: a library must not swap it.
    // A binary that wants the panic's message silent swaps it around the
    // call.)
    let read = std::panic::catch_unwind(|| read_arrow_frames(path, max_agents));
    read.unwrap_or_else(|_| Err(ReadError::new(None, "a damaged Arrow file: its footer or batches cannot be read")))
}

fn read_arrow_frames(path: &Path, max_agents: usize) -> Result<Trajectory, ReadError> {
    use arrow_array::{Array, Float64Array, UInt32Array};
    let file = std::fs::File::open(path).map_err(|e| ReadError::new(None, format!("cannot read: {e}")))?;
    let reader = arrow_ipc::reader::FileReader::try_new(std::io::BufReader::new(file), None).map_err(|e| {
        ReadError::new(
            None,
            format!("not a readable Arrow IPC file (its header, schema or footer is missing or damaged): {e}"),
        )
    })?;
    let bad = || ReadError::new(None, "not a swarmflow trajectory (columns t, agent, x, y, vx, vy)");
    let mut frames = FrameReader::new(max_agents);
    for batch in reader {
        let batch = batch.map_err(|e| ReadError::new(None, format!("a damaged record batch: {e}")))?;
        let col = |name: &str| batch.column_by_name(name).ok_or_else(bad);
        let t = col("t")?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone();
        let a = col("agent")?.as_any().downcast_ref::<UInt32Array>().ok_or_else(bad)?.clone();
        let x = col("x")?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone();
        let y = col("y")?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone();
        // The velocities are not drawn, but a trajectory has them.
        for v in ["vx", "vy"] {
            col(v)?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?;
        }
        let h = match batch.column_by_name("heading") {
            None => None,
            Some(c) => Some(c.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone()),
        };
        for r in 0..batch.num_rows() {
            let at = |why: String| ReadError::new(None, format!("row {r} of a batch: {why}"));
            if t.is_null(r) || a.is_null(r) || x.is_null(r) || y.is_null(r) || h.as_ref().is_some_and(|h| h.is_null(r)) {
                return Err(at("a null value".into()));
            }
            frames
                .row(
                    t.value(r),
                    a.value(r) as usize,
                    x.value(r),
                    y.value(r),
                    h.as_ref().map(|h| h.value(r)),
                )
                .map_err(|(Fault::Row(why) | Fault::FrameBefore(why))| at(why))?;
        }
    }
    frames.finish().map_err(|why| ReadError::new(None, why))
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmflow::Complex64;
    use swarmflow::flow::{Field, FieldSpec, FreeStream, Method, Uniform};
    use swarmflow::sim::{Integrator, SimConfig, Simulation, StopReason, World};

    /// Keeps the steps it is given; fails at `fail_at`.
    #[derive(Debug)]
    struct Steps {
        seen: Vec<u64>,
        fail_at: Option<u64>,
    }

    impl FrameWriter for Steps {
        fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
            if Some(frame.step) == self.fail_at {
                return Err(std::io::Error::other("disk full"));
            }
            self.seen.push(frame.step);
            Ok(())
        }
    }

    fn sim(steps: u64) -> Simulation {
        let field = Field::build(FieldSpec {
            free: FreeStream {
                uniform: Some(Uniform { speed: 1.0, angle: 0.0 }),
                sinks: vec![],
            },
            obstacles: vec![],
            method: Method::Exact,
            escape: None,
        })
        .unwrap();
        let cfg = SimConfig {
            dt: 0.1,
            steps,
            integrator: Integrator::Euler,
            seed: 0,
            record_every: 4,
            stuck_speed: 1e-3,
            stuck_window: 10,
            agent_radius: 0.0,
            contact: swarmflow::sim::Contact::Stop,
            on_arrival: swarmflow::sim::OnArrival::Stay,
        };
        Simulation::new(World::of_field(std::sync::Arc::new(field)), cfg, &[Complex64::new(0.0, 0.0)]).unwrap()
    }

    /// A frame of many agents, formatted in blocks on several threads,
    /// is the same text as one formatted agent by agent.
    #[test]
    fn a_large_frame_is_written_as_a_small_one_would_be() {
        let n = 70_001;
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() * 1e3).collect();
        let y: Vec<f64> = (0..n).map(|i| 1.0 / (i as f64 + 0.5)).collect();
        let vx: Vec<f64> = (0..n).map(|i| -(i as f64) * 1e-7).collect();
        let vy = vec![f64::NAN; n];
        let frame = Frame {
            step: 3,
            time: 0.03,
            last: false,
            x: &x,
            y: &y,
            vx: &vx,
            vy: &vy,
            heading: None,
            summary: None,
            repeated: false,
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trajectory.csv");
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        pool.install(|| {
            let mut w = TrajectoryCsv::create(&path, false).unwrap();
            w.write_frame(&frame).unwrap();
            w.finish().unwrap();
        });
        let mut want = String::from("t,agent,x,y,vx,vy\n");
        for i in 0..n {
            want += &format!("0.03,{i},{},{},{},NaN\n", x[i], y[i], vx[i]);
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), want);
    }

    /// Frames at step 0, every `record_every` steps and the last
    /// (MODEL.md section 9); a failed write stops the run and is reported.
    #[test]
    fn the_recorder_writes_the_recorded_states() {
        let mut rec = Recorder::new(
            Steps {
                seen: vec![],
                fail_at: None,
            },
            4,
        );
        let out = sim(10).run(&mut rec).unwrap();
        assert_eq!(out.stop, StopReason::Completed);
        assert_eq!(rec.finish().unwrap().seen, vec![0, 4, 8, 10]);
        let mut rec = Recorder::new(
            Steps {
                seen: vec![],
                fail_at: Some(8),
            },
            4,
        );
        let out = sim(20).run(&mut rec).unwrap();
        assert_eq!(out.stop, StopReason::Interrupted);
        assert_eq!(out.metrics.steps, 8);
        assert_eq!(rec.finish().unwrap_err().to_string(), "disk full");
    }

    /// A state observed again as the last (a pass given up, `repeated`) is
    /// written, kept and given its time-series row once: again if it was
    /// not recorded the first time, not if it was.
    #[test]
    fn a_state_observed_again_is_recorded_once() {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, Ordering};
        use swarmflow::sim::{Both, Cancel};
        struct GiveUpAfter(u64, Arc<AtomicBool>);
        impl Observer for GiveUpAfter {
            fn observe(&mut self, f: &Frame) -> ControlFlow<()> {
                if f.step == self.0 {
                    self.1.store(true, Ordering::Relaxed);
                }
                ControlFlow::Continue(())
            }
            fn cancel(&mut self) -> Cancel {
                Cancel {
                    give_up: Some(Arc::clone(&self.1)),
                    ..Cancel::default()
                }
            }
        }
        let dir = tempfile::tempdir().unwrap();
        for (after, want) in [(8, vec![0, 4, 8]), (9, vec![0, 4, 8, 9])] {
            let path = dir.path().join(format!("timeseries-{after}.csv"));
            let mut series = crate::Timeseries::create(&path, false, false).unwrap();
            let mut obs = Both(
                Both(
                    Recorder::new(
                        Steps {
                            seen: vec![],
                            fail_at: None,
                        },
                        4,
                    ),
                    crate::SeriesRecorder::new(&mut series, 4),
                ),
                Both(KeptFrames::new(1, 20, 4), GiveUpAfter(after, Arc::new(AtomicBool::new(false)))),
            );
            let out = sim(20).run(&mut obs).unwrap();
            assert_eq!((out.stop, out.metrics.steps), (StopReason::Interrupted, after));
            let Both(Both(rec, rows), Both(kept, _)) = obs;
            assert_eq!(rec.finish().unwrap().seen, want);
            rows.finish().unwrap();
            series.finish().unwrap();
            let times: Vec<f64> = kept.frames.iter().map(|f| f.0).collect();
            assert_eq!(times, want.iter().map(|&s| s as f64 * 0.1).collect::<Vec<_>>());
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(text.lines().count(), 1 + want.len(), "{text}");
        }
    }
}
