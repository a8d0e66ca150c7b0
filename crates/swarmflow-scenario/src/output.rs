//! Output files: written whole or not at all.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file in the same directory
/// and a rename, so a reader never sees a partial file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_path(path);
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all().ok();
    }
    std::fs::rename(&tmp, path).inspect_err(|_| {
        std::fs::remove_file(&tmp).ok();
    })
}

/// The temporary name used for `path` while it is written.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.partial"))
}

use swarmflow::sim::{Frame, Metrics};

/// Streams `trajectory.csv` (`t,agent,x,y,vx,vy`) to a temporary file; the
/// file takes its real name only in [`TrajectoryCsv::finish`].
pub struct TrajectoryCsv {
    path: PathBuf,
    tmp: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    line: String,
    frames: u64,
}

impl TrajectoryCsv {
    /// Starts `path` (written as a temporary file until finished).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let tmp = temp_path(path);
        let mut out = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        out.write_all(b"t,agent,x,y,vx,vy\n")?;
        Ok(TrajectoryCsv {
            path: path.to_path_buf(),
            tmp,
            out,
            line: String::with_capacity(128),
            frames: 0,
        })
    }

    /// Appends one frame, every agent in order.
    pub fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        use std::fmt::Write as _;
        let t = frame.time;
        for i in 0..frame.x.len() {
            self.line.clear();
            let _ = writeln!(self.line, "{t},{i},{},{},{},{}", frame.x[i], frame.y[i], frame.vx[i], frame.vy[i]);
            self.out.write_all(self.line.as_bytes())?;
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
        let tmp = self.tmp.clone();
        let done = self.out.flush().and_then(|()| {
            self.out.get_ref().sync_all().ok();
            std::fs::rename(&self.tmp, &self.path)
        });
        // A file that cannot take its name leaves no temporary behind.
        done.inspect_err(|_| {
            std::fs::remove_file(&tmp).ok();
        })
    }

    /// Drops the temporary file.
    pub fn abandon(self) {
        let tmp = self.tmp.clone();
        drop(self);
        std::fs::remove_file(tmp).ok();
    }
}

fn num(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

fn opt(v: Option<f64>) -> serde_json::Value {
    v.map_or(serde_json::Value::Null, num)
}

/// `metrics.json` as SCENARIO.md gives it, plus `agents_stuck` and
/// `first_collisions` (which agent, when and where).
pub fn metrics_json(scenario: &str, m: &Metrics, dt: f64, wall_seconds: f64) -> serde_json::Value {
    serde_json::json!({
        "scenario": scenario,
        "complete": m.complete,
        "agents": m.agents,
        "steps": m.steps,
        "time": num(m.time),
        "collisions": { "agent_obstacle": m.agents_collided.len(), "agent_agent": m.agent_agent_collisions },
        "agents_collided": m.agents_collided,
        "min_clearance": opt(m.min_clearance),
        "min_agent_distance": opt(m.min_agent_distance),
        "arrived": m.arrived,
        "arrived_fraction": num(m.arrived_fraction()),
        "arrival_time_mean": opt(m.arrival_time_mean),
        "stuck": m.stuck_agents.len(),
        "agents_stuck": m.stuck_agents,
        "max_swarm_radius": num(m.max_swarm_radius),
        "final_swarm_radius": num(m.final_swarm_radius),
        "final_components": m.final_components,
        "path_length_mean": num(m.path_length_mean),
        "first_collisions": m.first_collisions.iter().map(|&(a, s, x, y)| serde_json::json!({"agent": a, "t": s as f64 * dt, "x": x, "y": y})).collect::<Vec<_>>(),
        "wall_seconds": num(wall_seconds),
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
    /// Starts `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        use arrow_schema::{DataType, Field, Schema};
        let tmp = temp_path(path);
        let file = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        let schema = std::sync::Arc::new(Schema::new(vec![
            Field::new("t", DataType::Float64, false),
            Field::new("agent", DataType::UInt32, false),
            Field::new("x", DataType::Float64, false),
            Field::new("y", DataType::Float64, false),
            Field::new("vx", DataType::Float64, false),
            Field::new("vy", DataType::Float64, false),
        ]));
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
        let cols: Vec<ArrayRef> = vec![
            std::sync::Arc::new(Float64Array::from(vec![frame.time; n])),
            std::sync::Arc::new(UInt32Array::from_iter_values(0..n as u32)),
            std::sync::Arc::new(Float64Array::from(frame.x.to_vec())),
            std::sync::Arc::new(Float64Array::from(frame.y.to_vec())),
            std::sync::Arc::new(Float64Array::from(frame.vx.to_vec())),
            std::sync::Arc::new(Float64Array::from(frame.vy.to_vec())),
        ];
        let batch = RecordBatch::try_new(self.schema.clone(), cols).map_err(std::io::Error::other)?;
        self.writer.write(&batch).map_err(std::io::Error::other)
    }

    /// Writes the footer and gives the file its real name.
    pub fn finish(mut self) -> std::io::Result<()> {
        let (tmp, path) = (self.tmp.clone(), self.path.clone());
        let done = (|| {
            self.writer.finish().map_err(std::io::Error::other)?;
            let mut inner = self.writer.into_inner().map_err(std::io::Error::other)?;
            inner.flush()?;
            drop(inner);
            std::fs::rename(&tmp, &path)
        })();
        // A file that cannot take its name leaves no temporary behind.
        done.inspect_err(|_| {
            std::fs::remove_file(&tmp).ok();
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

/// Reads `trajectory.arrow` back as frames `(t, positions)`, keeping the
/// first `max_agents` agents of each frame.
pub fn read_trajectory_arrow(path: &Path, max_agents: usize) -> std::io::Result<Vec<(f64, Vec<swarmflow::Complex64>)>> {
    use arrow_array::{Array, Float64Array, UInt32Array};
    let file = std::fs::File::open(path)?;
    let reader = arrow_ipc::reader::FileReader::try_new(std::io::BufReader::new(file), None).map_err(std::io::Error::other)?;
    let bad = || std::io::Error::other("not a swarmflow trajectory (columns t, agent, x, y, vx, vy)");
    let mut frames: Vec<(f64, Vec<swarmflow::Complex64>)> = Vec::new();
    // Agents of the current frame read so far, and of the first frame.
    let (mut count, mut agents) = (0, 0);
    for batch in reader {
        let batch = batch.map_err(std::io::Error::other)?;
        let col = |name: &str| batch.column_by_name(name).ok_or_else(bad);
        let t = col("t")?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone();
        let a = col("agent")?.as_any().downcast_ref::<UInt32Array>().ok_or_else(bad)?.clone();
        let x = col("x")?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone();
        let y = col("y")?.as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?.clone();
        for r in 0..batch.num_rows() {
            if t.is_null(r) || a.is_null(r) || x.is_null(r) || y.is_null(r) {
                return Err(std::io::Error::other(format!("row {r} of a batch: a null value")));
            }
            let (tr, ar, xr, yr) = (t.value(r), a.value(r) as usize, x.value(r), y.value(r));
            if !(tr.is_finite() && xr.is_finite() && yr.is_finite()) {
                return Err(std::io::Error::other(format!(
                    "row {r} of a batch: t, x and y must be finite numbers"
                )));
            }
            if ar == 0 {
                if frames.len() == 1 {
                    agents = count;
                }
                if frames.len() > 1 && count != agents {
                    return Err(std::io::Error::other(format!("a frame has {count} agents, the first {agents}")));
                }
                frames.push((tr, Vec::new()));
                count = 0;
            }
            let f = frames.last_mut().ok_or_else(bad)?;
            if ar != count {
                return Err(std::io::Error::other(format!(
                    "row {r} of a batch: agent {ar} where agent {count} comes next (agents count from 0 in every frame)"
                )));
            }
            count += 1;
            if ar < max_agents {
                f.1.push(swarmflow::Complex64::new(xr, yr));
            }
        }
    }
    if frames.len() > 1 && count != agents {
        return Err(std::io::Error::other(format!(
            "the last frame has {count} agents, the first {agents}"
        )));
    }
    if frames.is_empty() {
        return Err(std::io::Error::other("no frame"));
    }
    Ok(frames)
}
