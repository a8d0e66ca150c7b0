//! `--animate`: a GIF (or an MP4 through ffmpeg) of a run: the streamlines
//! and obstacles behind, each agent's trail growing frame by frame.

use crate::failure::{Failure, Result, io};
use std::io::Write;
use std::path::Path;
use swarmflow::flow::Field;
use swarmflow_plot::{RunLayer, Scene};
use swarmflow_scenario::Scenario;

/// Frames of an animation.
const FRAMES: usize = 60;

fn is_mp4(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mp4"))
}

/// Checks, before the run (once `--out` exists, as the file may go in it),
/// that the animation's folder exists: otherwise it would be found only
/// after the run.
pub fn check_folder(path: &Path) -> Result {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(Failure::Input(format!(
            "--animate {}: no such folder: {}",
            path.display(),
            folder.display()
        )));
    }
    if path.is_dir() {
        return Err(Failure::Input(format!("--animate {}: is a folder", path.display())));
    }
    // Whether the file can be written there, found now rather than after
    // the whole run (an existing file is opened without being changed; a
    // new one is made and taken away again).
    let probe = if path.exists() {
        std::fs::OpenOptions::new().append(true).open(path).map(drop)
    } else {
        std::fs::OpenOptions::new().write(true).create_new(true).open(path).and_then(|f| {
            drop(f);
            std::fs::remove_file(path)
        })
    };
    probe.map_err(|e| Failure::Input(format!("--animate {}: cannot be written: {e}", path.display())))
}

pub fn check_target(path: &Path) -> Result {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("gif") => Ok(()),
        Some("mp4") => {
            if std::process::Command::new("ffmpeg").arg("-version").output().is_ok() {
                Ok(())
            } else {
                Err(Failure::Input(format!(
                    "--animate {}: writing MP4 needs ffmpeg on the PATH (e.g. `apt-get install ffmpeg`); use a .gif instead",
                    path.display()
                )))
            }
        }
        _ => Err(Failure::Input(format!(
            "--animate {}: the file must end in .gif or .mp4",
            path.display()
        ))),
    }
}

pub fn animate(s: &Scenario, field: &Field, r: &swarmflow_run::RunResult, path: &Path) -> Result {
    let frames = &r.frames_kept;
    if frames.is_empty() {
        return Err(Failure::Run("--animate: the run recorded no frame".into()));
    }
    let region = s.region();
    let mut scene = Scene::new(field, region, s.name.clone());
    scene.goal = s.goal();
    scene.width = 560.0;
    let agents = r.metrics.agents;
    scene.colouring = swarmflow_run::figure::colouring(s, agents);
    scene.span = (
        0.0,
        s.sim.map_or(0.0, |sim| swarmflow::sim::step_count(sim.duration, sim.dt) * sim.dt),
    );
    // A steady flow: one set of streamlines for every frame; one that
    // changes (moving obstacles, the escape vortex): each frame's own.
    let unsteady = field.is_moving() || field.spec().escape.is_some();
    if !unsteady {
        scene.streamlines = Some(swarmflow_plot::trace_streamlines(field, 0.0, region, scene.density));
    }
    let count = FRAMES.min(frames.len());
    let picks: Vec<usize> = (0..count)
        .map(|k| {
            if count == 1 {
                frames.len() - 1
            } else {
                k * (frames.len() - 1) / (count - 1)
            }
        })
        .collect();
    let mut rendered = Vec::with_capacity(count);
    for &f in &picks {
        let upto = &frames[..=f];
        let kept = upto[0].1.len();
        let layer = RunLayer {
            paths: (0..kept).map(|i| upto.iter().map(|fr| fr.1[i]).collect()).collect(),
            snapshots: vec![frames[f].clone()],
            headings: r.headings_kept.get(f).map(|h| vec![h.clone()]).unwrap_or_default(),
            times: upto.iter().map(|fr| fr.0).collect(),
            agents,
            ..RunLayer::default()
        };
        scene.run = Some(layer);
        scene.title = format!("{}   t = {:.2}", s.name, frames[f].0);
        if unsteady {
            scene.time = frames[f].0;
        }
        let svg = swarmflow_plot::svg(&scene);
        rendered.push(swarmflow_plot::rgb(&svg, 1.0).map_err(|e| Failure::Run(e.to_string()))?);
    }
    let (w, h) = (rendered[0].0, rendered[0].1);
    let tmp = swarmflow_io::temp_path(path);
    if is_mp4(path) {
        let mut child = std::process::Command::new("ffmpeg")
            .args([
                "-y",
                "-loglevel",
                "error",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
                &format!("{w}x{h}"),
                "-r",
                "15",
                "-i",
                "-",
            ])
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-f", "mp4"])
            .arg(&tmp)
            .stdin(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| Failure::Run(format!("--animate: cannot start ffmpeg: {e}")))?;
        {
            let stdin = child
                .stdin
                .as_mut()
                .ok_or_else(|| Failure::Run("--animate: no pipe to ffmpeg".into()))?;
            for (_, _, px) in &rendered {
                stdin
                    .write_all(px)
                    .map_err(|e| Failure::Run(format!("--animate: ffmpeg stopped reading: {e}")))?;
            }
        }
        let status = child.wait().map_err(|e| Failure::Run(e.to_string()))?;
        if !status.success() {
            std::fs::remove_file(&tmp).ok();
            return Err(Failure::Run(format!("--animate: ffmpeg failed ({status})")));
        }
    } else {
        let file = std::fs::File::create(&tmp).map_err(|e| io(path, e))?;
        let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &[]).map_err(|e| Failure::Run(e.to_string()))?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(|e| Failure::Run(e.to_string()))?;
        for (_, _, px) in &rendered {
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, px, 20);
            frame.delay = 7;
            enc.write_frame(&frame).map_err(|e| Failure::Run(e.to_string()))?;
        }
        drop(enc);
    }
    std::fs::rename(&tmp, path).map_err(|e| io(path, e))
}
