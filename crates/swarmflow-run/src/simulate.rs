//! A scenario run to its end with its recorders.

use crate::figure::layer_from;
use crate::{Error, RunFiles};
use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;
use swarmflow::Complex64;
use swarmflow::flow::Field;
use swarmflow::sim::{Both, Cancel, Frame, Metrics, Observer, StopReason};
use swarmflow_io::{KeptFrames, Recorder, SeriesRecorder};
use swarmflow_plot::RunLayer;
use swarmflow_scenario::Scenario;

/// What a run leaves for its outputs, plots and summaries.
pub struct RunResult {
    /// Its metrics.
    pub metrics: Metrics,
    /// What its figure draws (paths, snapshots, collisions, stuck agents).
    pub layer: RunLayer,
    /// The frames kept for the figure and the animation: time and the
    /// positions of the first agents.
    pub frames_kept: Vec<(f64, Vec<Complex64>)>,
    /// The same agents' headings at the same frames (robots with one).
    pub headings_kept: Vec<Vec<f64>>,
    /// The seconds its stepping took (with the streaming of its files).
    pub wall_seconds: f64,
    /// Whether it was stopped before its end.
    pub interrupted: bool,
    /// Interrupted with a pass under way given up: the run ends at the
    /// state before it.
    pub gave_up_pass: bool,
    /// The stuck speed it used (absolute: the default from the speed
    /// scale), for the resolved scenario.
    pub stuck_speed: f64,
}

/// An observer that may be absent.
struct Maybe<O>(Option<O>);

impl<O: Observer> Observer for Maybe<O> {
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()> {
        self.0.as_mut().map_or(ControlFlow::Continue(()), |o| o.observe(frame))
    }
    fn stop_requested(&mut self) -> bool {
        self.0.as_mut().is_some_and(|o| o.stop_requested())
    }
    fn wants_summary(&mut self, step: u64, last: bool) -> bool {
        self.0.as_mut().is_some_and(|o| o.wants_summary(step, last))
    }
    fn cancel(&mut self) -> Cancel {
        self.0.as_mut().map_or_else(Cancel::default, |o| o.cancel())
    }
}

/// The caller's observer, first (it sees each state before it is
/// written), noting whether a state was observed again.
struct Watch<'a> {
    watch: &'a mut dyn Observer,
    repeated: bool,
}

impl Observer for Watch<'_> {
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()> {
        self.repeated |= frame.repeated;
        self.watch.observe(frame)
    }
    fn stop_requested(&mut self) -> bool {
        self.watch.stop_requested()
    }
    fn wants_summary(&mut self, step: u64, last: bool) -> bool {
        self.watch.wants_summary(step, last)
    }
    fn cancel(&mut self) -> Cancel {
        self.watch.cancel()
    }
}

/// Runs scenario `s` in `field` to its end, or until an observer stops
/// it: `watch` (the caller's: progress, interrupts, a recorder of its own)
/// sees each state first, then the trajectory and time-series recorders
/// of `files` (finished when the run succeeds, their temporary files
/// removed when not), and the frames kept for the figure.
pub fn simulate(s: &Scenario, field: &Arc<Field>, files: Option<RunFiles>, watch: &mut dyn Observer) -> Result<RunResult, Error> {
    let mut files = files;
    let result = run(s, field, files.as_mut(), watch);
    match (result, files) {
        (Ok(r), Some(f)) => f.finish().map(|()| r),
        (Ok(r), None) => Ok(r),
        (Err(e), Some(f)) => {
            f.abandon();
            Err(e)
        }
        (Err(e), None) => Err(e),
    }
}

fn run(s: &Scenario, field: &Arc<Field>, files: Option<&mut RunFiles>, watch: &mut dyn Observer) -> Result<RunResult, Error> {
    let prepared = s.prepare(Some(Arc::clone(field)))?;
    let config = prepared.config;
    let mut sim = prepared.simulation().map_err(|e| Error::Input(format!("{}: {e}", s.source)))?;
    let agents = prepared.starts.len();
    // The simulation holds what it needs: the starts (16 bytes an agent)
    // are not kept through the run.
    drop(prepared);
    let started = Instant::now();
    let kept = KeptFrames::new(agents, config.steps, config.record_every);
    let (trajectory, series) = match files {
        Some(f) => (
            Some(Recorder::new(&mut f.trajectory, config.record_every)),
            Some(SeriesRecorder::new(&mut f.series, config.record_every)),
        ),
        None => (None, None),
    };
    let mut observer = Both(Watch { watch, repeated: false }, Both(Both(Maybe(trajectory), Maybe(series)), kept));
    let outcome = sim.run(&mut observer).map_err(|e| Error::Run(format!("{}: {e}", s.source)))?;
    // What is left to do needs neither the simulation nor the final
    // positions (the recorders have them): their memory goes first.
    drop(sim);
    let swarmflow::sim::Outcome { stop, metrics, .. } = outcome;
    let Both(watched, Both(Both(trajectory, series), kept)) = observer;
    if let Some(r) = trajectory.0 {
        r.finish().map_err(|e| Error::Run(format!("cannot write the trajectory: {e}")))?;
    }
    if let Some(r) = series.0 {
        r.finish().map_err(|e| Error::Run(format!("cannot write the time series: {e}")))?;
    }
    let wall_seconds = started.elapsed().as_secs_f64();
    let frames_kept = kept.frames;
    let headings_kept = kept.headings;
    let layer = layer_from(&frames_kept, &headings_kept, &metrics, metrics.agents);
    Ok(RunResult {
        interrupted: stop == StopReason::Interrupted,
        gave_up_pass: watched.repeated,
        metrics,
        layer,
        frames_kept,
        headings_kept,
        wall_seconds,
        stuck_speed: config.stuck_speed,
    })
}
