//! The SVG writer: axes, streamlines, obstacles, sinks, stagnation points,
//! goal line, and a run's trajectories, snapshots and events.

use crate::streamlines::trace_streamlines;
use std::fmt::Write;
use swarmflow::Complex64;
use swarmflow::flow::Field;
use swarmflow::geometry::Region;
use swarmflow::sim::Goal;

/// A run drawn over the field.
#[derive(Debug, Clone, Default)]
pub struct RunLayer {
    /// One path per agent (recorded frames).
    pub paths: Vec<Vec<Complex64>>,
    /// `(time, positions)` of the frames to mark as snapshots.
    pub snapshots: Vec<(f64, Vec<Complex64>)>,
    /// `(agent, where)` of each agent's first collision with a body.
    pub collisions: Vec<(usize, Complex64)>,
    /// `(agent, where)` of agents stuck at the end.
    pub stuck: Vec<(usize, Complex64)>,
    /// The time of each point of the paths (empty: unknown; needed to
    /// colour by time or speed).
    pub times: Vec<f64>,
    /// How many agents the run had (the paths may be the first few).
    pub agents: usize,
    /// The agents' headings at each snapshot, for robots with one (empty:
    /// points, drawn as dots; robots are drawn as small oriented bodies).
    pub headings: Vec<Vec<f64>>,
}

/// How a run's agents are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Colouring {
    /// Each agent its own colour (ten, cycling), named in the legend.
    #[default]
    Agent,
    /// One colour for the whole swarm.
    Group,
    /// Each path coloured by time along it, with a colour bar.
    Time,
    /// Each path coloured by the agent's speed between two recorded
    /// points, with a colour bar.
    Speed,
}

impl Colouring {
    /// The scenario-file name (`[plot] color`), or `None`.
    pub fn from_name(name: &str) -> Option<Colouring> {
        match name {
            "agent" => Some(Colouring::Agent),
            "group" => Some(Colouring::Group),
            "time" => Some(Colouring::Time),
            "speed" => Some(Colouring::Speed),
            _ => None,
        }
    }

    /// Per agent up to ten agents, as a group above.
    pub fn default_for(agents: usize) -> Colouring {
        if agents <= 10 { Colouring::Agent } else { Colouring::Group }
    }
}

/// The colour of the swarm drawn as a group.
const GROUP: &str = "#1f4e9c";

/// Viridis at `u` in `[0, 1]` (eleven stops, interpolated).
fn viridis(u: f64) -> String {
    const STOPS: [(f64, f64, f64); 11] = [
        (68.0, 1.0, 84.0),
        (72.0, 35.0, 116.0),
        (64.0, 67.0, 135.0),
        (52.0, 94.0, 141.0),
        (41.0, 120.0, 142.0),
        (32.0, 144.0, 140.0),
        (34.0, 167.0, 132.0),
        (68.0, 190.0, 112.0),
        (121.0, 209.0, 81.0),
        (189.0, 223.0, 38.0),
        (253.0, 231.0, 37.0),
    ];
    let u = if u.is_finite() { u.clamp(0.0, 1.0) } else { 0.0 };
    let x = u * 10.0;
    let k = (x.floor() as usize).min(9);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let c = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    format!("#{:02x}{:02x}{:02x}", c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

/// Colour bins of a path coloured by a quantity.
const BINS: usize = 24;

/// What to draw.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    /// The flow field (streamlines, obstacles, sinks).
    pub field: &'a Field,
    /// The time at which to draw the streamlines.
    pub time: f64,
    /// The visible region.
    pub region: Region,
    /// A title (a caption).
    pub title: String,
    /// A line under the title (empty: none), e.g. the `--set` overrides.
    pub subtitle: String,
    /// How the run's agents are coloured.
    pub colouring: Colouring,
    /// Stagnation points to mark.
    pub stagnation: Vec<Complex64>,
    /// Whether they were searched for (`false`: the legend says the
    /// drawing has none because none was looked for).
    pub stagnation_searched: bool,
    /// A goal line to draw.
    pub goal: Option<Goal>,
    /// A run to draw over the field.
    pub run: Option<RunLayer>,
    /// Streamlines across the larger side.
    pub density: usize,
    /// Width of the plot area in px.
    pub width: f64,
    /// Streamlines traced beforehand (animations reuse them); `None`: trace.
    pub streamlines: Option<Vec<crate::Streamline>>,
    /// The times `(from, to)` over which moving bodies' paths are drawn
    /// (a run's span); bodies themselves are drawn where they are at `time`.
    pub span: (f64, f64),
}

impl<'a> Scene<'a> {
    /// A scene of `field` over `region` with the defaults.
    pub fn new(field: &'a Field, region: Region, title: impl Into<String>) -> Self {
        Scene {
            field,
            time: 0.0,
            region,
            title: title.into(),
            subtitle: String::new(),
            colouring: Colouring::Agent,
            stagnation: Vec::new(),
            stagnation_searched: true,
            goal: None,
            run: None,
            density: 34,
            width: 720.0,
            streamlines: None,
            span: (0.0, 0.0),
        }
    }
}

/// The tab10 palette: one colour per agent, cycling.
pub const PALETTE: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
];

const LEFT: f64 = 64.0;
const RIGHT_PLAIN: f64 = 24.0;
const RIGHT_LEGEND: f64 = 170.0;
const TOP: f64 = 40.0;
/// How far a subtitle moves the drawing down.
const SUBTITLE: f64 = 18.0;
const BOTTOM: f64 = 52.0;

struct Map {
    region: Region,
    scale: f64,
    height: f64,
    /// The drawing's box, in pixels, with a margin of its own size on
    /// every side: geometry is cut to it before it is written (a
    /// trajectory flung 10^6 units away would otherwise reach the
    /// rasteriser, which fails on coordinates that large).
    bounds: (f64, f64, f64, f64),
}

impl Map {
    fn new(region: Region, scale: f64, height: f64, width: f64) -> Map {
        let bounds = (LEFT - width, TOP - height, LEFT + 2.0 * width, TOP + 2.0 * height);
        Map {
            region,
            scale,
            height,
            bounds,
        }
    }
    /// Whether a disk of radius `r` pixels at `(x, y)` reaches the box.
    fn reaches(&self, (x, y): (f64, f64), r: f64) -> bool {
        let (x0, y0, x1, y1) = self.bounds;
        x + r >= x0 && x - r <= x1 && y + r >= y0 && y - r <= y1
    }
    /// Whether a disk of radius `r` pixels at `(x, y)` holds the whole box
    /// (its edge is then not in the drawing).
    /// Whether a point is inside the drawing itself (not its margin).
    fn visible(&self, (x, y): (f64, f64)) -> bool {
        let w = self.region.width() * self.scale;
        (LEFT..=LEFT + w).contains(&x) && (TOP..=TOP + self.height).contains(&y)
    }

    fn covers(&self, (x, y): (f64, f64), r: f64) -> bool {
        let (x0, y0, x1, y1) = self.bounds;
        let (fx, fy) = ((x - x0).abs().max((x - x1).abs()), (y - y0).abs().max((y - y1).abs()));
        fx.hypot(fy) <= r
    }
    /// The part of the segment from `a` to `b` inside the box, or `None`
    /// (Liang-Barsky). Each end comes with whether it is the segment's own
    /// end; a cut end is the crossing of the box's edge, computed from the
    /// segment's end nearer that edge, so that a far end does not cost the
    /// crossing its digits.
    fn clip(&self, a: (f64, f64), b: (f64, f64)) -> Option<[((f64, f64), bool); 2]> {
        let (x0, y0, x1, y1) = self.bounds;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let (mut e0, mut e1) = (None, None);
        for (k, (p, q)) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)]
            .into_iter()
            .enumerate()
        {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    if r > t0 {
                        (t0, e0) = (r, Some(k));
                    }
                } else if r < t1 {
                    (t1, e1) = (r, Some(k));
                }
            }
        }
        if t0 > t1 {
            return None;
        }
        let cross = |k: usize| {
            let edge = [x0, x1, y0, y1][k];
            if k < 2 {
                let p = if (edge - a.0).abs() <= (edge - b.0).abs() { a } else { b };
                (edge, (p.1 + (edge - p.0) * (dy / dx)).clamp(y0, y1))
            } else {
                let p = if (edge - a.1).abs() <= (edge - b.1).abs() { a } else { b };
                ((p.0 + (edge - p.1) * (dx / dy)).clamp(x0, x1), edge)
            }
        };
        Some([(e0.map_or(a, cross), e0.is_none()), (e1.map_or(b, cross), e1.is_none())])
    }
    fn x(&self, x: f64) -> f64 {
        LEFT + (x - self.region.min.re) * self.scale
    }
    fn y(&self, y: f64) -> f64 {
        TOP + self.height - (y - self.region.min.im) * self.scale
    }
    fn p(&self, z: Complex64) -> (f64, f64) {
        (self.x(z.re), self.y(z.im))
    }
}

pub(crate) fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm < 1.5 {
        1.0
    } else if norm < 3.5 {
        2.0
    } else if norm < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

pub(crate) fn fmt_tick(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    // A tick within round-off of zero is zero, not "-0.0".
    let v = if v.abs() < 1e-9 * step { 0.0 } else { v };
    format!("{v:.decimals$}")
}

/// The start of a figure `w` by `h` px: the root element, a white
/// background, and `title` centred on `title_x` at the top.
pub(crate) fn document(w: f64, h: f64, title: &str, title_x: f64, size: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.3} {h:.3}" font-family="DejaVu Sans, sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{title_x:.1}" y="24" font-size="{size}" text-anchor="middle">{}</text>"#,
        escape(title)
    );
    s
}

/// Text for an XML element: markup characters escaped, and characters that
/// XML 1.0 does not allow at all (control characters other than tab and
/// line ends, U+FFFE, U+FFFF) replaced by U+FFFD.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '\t' | '\n' | '\r' => out.push(ch),
            c if c < ' ' || c == '\u{fffe}' || c == '\u{ffff}' => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// The path through `pts`, cut to the map's box: a stretch outside it is
/// left out and the path starts again where it comes back.
fn path_d(map: &Map, pts: &[Complex64]) -> String {
    let mut d = String::with_capacity(pts.len() * 16);
    let mut put = |cmd: &str, (x, y): (f64, f64)| {
        let _ = write!(d, "{}{cmd}{x:.3} {y:.3}", if d.is_empty() { "" } else { " " });
    };
    if let [z] = pts {
        let p = map.p(*z);
        if map.reaches(p, 0.0) {
            put("M", p);
        }
        return d;
    }
    // Whether the pen is at the start of the next segment.
    let mut pen = false;
    for w in pts.windows(2) {
        match map.clip(map.p(w[0]), map.p(w[1])) {
            Some([(start, own_start), (end, own_end)]) => {
                if !(pen && own_start) {
                    put("M", start);
                }
                put("L", end);
                pen = own_end;
            }
            None => pen = false,
        }
    }
    d
}

/// The value a path's segment `k` (from point `k` to `k + 1`) is coloured
/// by: its middle time, or its speed.
fn segment_value(run: &RunLayer, p: &[Complex64], k: usize, colouring: Colouring) -> f64 {
    let (t0, t1) = (run.times[k], run.times[k + 1]);
    match colouring {
        Colouring::Time => 0.5 * (t0 + t1),
        _ => {
            let dt = t1 - t0;
            if dt > 0.0 { (p[k + 1] - p[k]).norm() / dt } else { 0.0 }
        }
    }
}

/// The range a run's colour bar spans (`None`: colouring by agent or as a
/// group, or nothing to span): the run's times, or 0 to the 99th
/// percentile of the segments' speeds (one flung agent does not wash the
/// rest out; faster ones take the top colour).
fn colour_range(run: &RunLayer, colouring: Colouring) -> Option<(f64, f64)> {
    let n = run.times.len();
    if n < 2 || run.paths.iter().any(|p| p.len() != n) {
        return None;
    }
    let (lo, hi) = match colouring {
        Colouring::Agent | Colouring::Group => return None,
        Colouring::Time => (run.times[0], run.times[n - 1]),
        Colouring::Speed => {
            let mut v: Vec<f64> = run
                .paths
                .iter()
                .flat_map(|p| (0..n - 1).map(move |k| segment_value(run, p, k, colouring)))
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                return None;
            }
            v.sort_by(f64::total_cmp);
            (0.0, v[((v.len() - 1) as f64 * 0.99).round() as usize])
        }
    };
    (hi > lo && (hi - lo).is_finite()).then_some((lo, hi))
}

/// A time for a label: four significant digits, no trailing zeros.
fn short_time(t: f64) -> String {
    let text = format!("{t:.4}");
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    if text == "-0" { "0".into() } else { text }
}

/// Draws `scene` as an SVG document.
pub fn svg(scene: &Scene) -> String {
    let r = scene.region;
    let scale = scene.width / r.width();
    let height = r.height() * scale;
    let map = Map::new(r, scale, height, scene.width);
    let has_legend = scene.run.is_some() || !scene.stagnation.is_empty() || !scene.stagnation_searched;
    let right = if has_legend { RIGHT_LEGEND } else { RIGHT_PLAIN };
    let shift = if scene.subtitle.is_empty() { 0.0 } else { SUBTITLE };
    let (w, h) = (LEFT + scene.width + right, TOP + height + BOTTOM + shift);
    let mut s = document(w, h, &scene.title, LEFT + scene.width / 2.0, 15.0);
    if shift > 0.0 {
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="42" font-size="11" fill="#444" text-anchor="middle">{}</text>"##,
            LEFT + scene.width / 2.0,
            escape(&scene.subtitle)
        );
    }
    // Below the title lines, everything in the drawing's own coordinates.
    let _ = writeln!(s, r#"<g transform="translate(0 {shift})">"#);
    let _ = writeln!(
        s,
        r#"<defs><clipPath id="plot"><rect x="{LEFT}" y="{TOP}" width="{:.3}" height="{height:.3}"/></clipPath></defs>"#,
        scene.width
    );
    let _ = writeln!(s, r#"<g clip-path="url(#plot)">"#);
    // Moving bodies: the field frozen at the scene's time (the streamlines
    // of that instant, the bodies where they are).
    let frozen;
    let field = if scene.field.is_moving() {
        match scene.field.frozen_at(scene.time) {
            Ok(f) => {
                frozen = f;
                &frozen
            }
            Err(_) => scene.field,
        }
    } else {
        scene.field
    };
    streamlines(&mut s, scene, &map, field);
    bodies(&mut s, scene, &map, field, scale);
    let colour_range = scene.run.as_ref().and_then(|run| colour_range(run, scene.colouring));
    run_layer(&mut s, scene, &map, colour_range);
    stagnation_marks(&mut s, scene, &map);
    let _ = writeln!(s, "</g>");
    frame(&mut s, scene, &map, height);
    legend(&mut s, scene, field, has_legend, colour_range, height);
    let _ = writeln!(s, "</g>");
    s.push_str("</svg>\n");
    s
}

/// The streamlines (traced here unless the scene has them), with arrowheads at the middle of the longer ones.
fn streamlines(s: &mut String, scene: &Scene, map: &Map, field: &Field) {
    let r = scene.region;
    let traced;
    let lines = match &scene.streamlines {
        Some(l) => l,
        None => {
            traced = trace_streamlines(field, scene.time, r, scene.density);
            &traced
        }
    };
    let _ = writeln!(
        s,
        r##"<g fill="none" stroke="#7fa7d9" stroke-width="0.9" stroke-linejoin="round" stroke-linecap="round">"##
    );
    for l in lines {
        let _ = writeln!(s, r#"<path d="{}"/>"#, path_d(map, &l.points));
    }
    let _ = writeln!(s, "</g>");
    // Arrowheads at the middle of the longer lines.
    let _ = writeln!(s, r##"<g fill="#7fa7d9">"##);
    for l in lines.iter().filter(|l| l.points.len() > 40) {
        let m = l.points.len() / 2;
        let (a, b) = (l.points[m - 1], l.points[m + 1]);
        let d = b - a;
        if d.norm() == 0.0 {
            continue;
        }
        let dir = Complex64::new(d.re, -d.im) / d.norm(); // screen coordinates flip y
        let (x, y) = map.p(l.points[m]);
        let tip = Complex64::new(x, y) + dir * 4.0;
        let n = Complex64::new(-dir.im, dir.re);
        let b1 = Complex64::new(x, y) - dir * 3.0 + n * 3.0;
        let b2 = Complex64::new(x, y) - dir * 3.0 - n * 3.0;
        let _ = writeln!(
            s,
            r#"<path d="M{:.2} {:.2} L{:.2} {:.2} L{:.2} {:.2} Z"/>"#,
            tip.re, tip.im, b1.re, b1.im, b2.re, b2.im
        );
    }
    let _ = writeln!(s, "</g>");
}

/// The goal line, the moving bodies' paths and snapshots, every obstacle (flow cylinder dashed, body filled) and the sinks.
fn bodies(s: &mut String, scene: &Scene, map: &Map, field: &Field, scale: f64) {
    let r = scene.region;
    // Goal line.
    if let Some(g) = scene.goal {
        let d = g.direction;
        let n = Complex64::new(-d.im, d.re);
        let p = d * g.x;
        let reach = r.diagonal() * 2.0;
        let d = path_d(map, &[p - n * reach, p + n * reach]);
        if !d.is_empty() {
            let _ = writeln!(s, r##"<path d="{d}" stroke="#2ca02c" stroke-width="1.5" stroke-dasharray="6 4"/>"##);
        }
    }
    // Moving bodies: the centre's path over the span (dotted), and the
    // body's outline at each snapshot's time.
    for o in scene.field.obstacles().iter().filter(|o| o.moves()) {
        let (t0, t1) = scene.span;
        let mut times = vec![t0, t1];
        if let Some(swarmflow::flow::Motion::Path(p)) = &o.motion {
            times.extend(p.iter().map(|q| q.t).filter(|&t| t > t0 && t < t1));
        }
        times.sort_by(f64::total_cmp);
        let pts: Vec<Complex64> = times.iter().map(|&t| o.center_at(t)).collect();
        let d = path_d(map, &pts);
        if !d.is_empty() && t1 > t0 {
            let _ = writeln!(
                s,
                r##"<path d="{d}" fill="none" stroke="#808080" stroke-width="1.1" stroke-dasharray="2 3"/>"##
            );
        }
        if let Some(run) = &scene.run {
            for (t, _) in &run.snapshots {
                let (cx, cy) = map.p(o.center_at(*t));
                if map.reaches((cx, cy), o.body * scale) && !map.covers((cx, cy), o.body * scale) {
                    let _ = writeln!(
                        s,
                        r##"<circle cx="{cx:.3}" cy="{cy:.3}" r="{:.3}" fill="none" stroke="#808080" stroke-width="0.8"/>"##,
                        o.body * scale
                    );
                }
            }
        }
    }
    // Obstacles: flow cylinder (dashed) and body (filled).
    for o in field.obstacles() {
        let (cx, cy) = map.p(o.center);
        if !map.reaches((cx, cy), o.radius.max(o.body) * scale) {
            continue;
        }
        if map.covers((cx, cy), o.body * scale) {
            // The body fills the whole drawing: a rectangle, not a circle
            // too large for the rasteriser.
            let (x0, y0, x1, y1) = map.bounds;
            let _ = writeln!(
                s,
                r##"<rect x="{x0:.3}" y="{y0:.3}" width="{:.3}" height="{:.3}" fill="#d9d9d9"/>"##,
                x1 - x0,
                y1 - y0
            );
            continue;
        }
        let _ = writeln!(
            s,
            r##"<circle cx="{cx:.3}" cy="{cy:.3}" r="{:.3}" fill="#d9d9d9" stroke="#404040" stroke-width="1.2"/>"##,
            o.body * scale
        );
        if o.body < o.radius && !map.covers((cx, cy), o.radius * scale) {
            let _ = writeln!(
                s,
                r##"<circle cx="{cx:.3}" cy="{cy:.3}" r="{:.3}" fill="none" stroke="#404040" stroke-width="0.9" stroke-dasharray="4 3"/>"##,
                o.radius * scale
            );
        }
    }
    // Sinks.
    for k in &scene.field.free_stream().sinks {
        let (x, y) = map.p(k.at);
        if !map.reaches((x, y), (k.capture * scale).max(8.0)) {
            continue;
        }
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.3}" cy="{y:.3}" r="4.5" fill="#000"/><circle cx="{x:.3}" cy="{y:.3}" r="8" fill="none" stroke="#000" stroke-width="1"/>"##
        );
        if k.capture > 0.0 && !map.covers((x, y), k.capture * scale) {
            let _ = writeln!(
                s,
                r##"<circle cx="{x:.3}" cy="{y:.3}" r="{:.3}" fill="none" stroke="#000" stroke-width="0.7" stroke-dasharray="2 2"/>"##,
                k.capture * scale
            );
        }
    }
}

/// The run: each agent's path (coloured by agent, group or a measure), its start and end, the robots' bodies.
fn run_layer(s: &mut String, scene: &Scene, map: &Map, colour_range: Option<(f64, f64)>) {
    if let Some(run) = &scene.run {
        let agent_colour = |i: usize| match scene.colouring {
            Colouring::Agent => PALETTE[i % 10],
            _ => GROUP,
        };
        for (i, p) in run.paths.iter().enumerate() {
            match colour_range.filter(|_| run.times.len() == p.len()) {
                Some((lo, hi)) => {
                    // The path in pieces, one per run of segments in one
                    // colour bin (each piece ends where the next starts).
                    let value = |k: usize| segment_value(run, p, k, scene.colouring);
                    let bin = |v: f64| (((v - lo) / (hi - lo) * BINS as f64).floor().max(0.0) as usize).min(BINS - 1);
                    let mut k = 0;
                    while k + 1 < p.len() {
                        let b = bin(value(k));
                        let mut e = k + 1;
                        while e + 1 < p.len() && bin(value(e)) == b {
                            e += 1;
                        }
                        let d = path_d(map, &p[k..=e]);
                        if !d.is_empty() {
                            let _ = writeln!(
                                s,
                                r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.6" stroke-linejoin="round" stroke-linecap="round"/>"#,
                                viridis((b as f64 + 0.5) / BINS as f64)
                            );
                        }
                        k = e;
                    }
                }
                None => {
                    let _ = writeln!(
                        s,
                        r#"<path d="{}" fill="none" stroke="{}" stroke-width="{}" stroke-linejoin="round"/>"#,
                        path_d(map, p),
                        agent_colour(i),
                        if scene.colouring == Colouring::Agent { "1.6" } else { "1.1" }
                    );
                }
            }
        }
        // Where snapshot labels went: a later one that would overlap moves up.
        let mut labels: Vec<(f64, f64)> = Vec::new();
        for (k, (t, pts)) in run.snapshots.iter().enumerate() {
            let last = k + 1 == run.snapshots.len();
            for (i, &z) in pts.iter().enumerate() {
                let (x, y) = map.p(z);
                if !map.reaches((x, y), 8.0) {
                    continue;
                }
                let stroke = if matches!(scene.colouring, Colouring::Agent | Colouring::Group) {
                    agent_colour(i)
                } else {
                    "#333"
                };
                let fill = if last { stroke } else { "white" };
                match run.headings.get(k).and_then(|h| h.get(i)) {
                    // A robot: a small body pointing along its heading (y up).
                    Some(&h) => {
                        let (dx, dy) = (h.cos(), -h.sin());
                        let (nx, ny) = (-dy, dx);
                        let tip = (x + 6.5 * dx, y + 6.5 * dy);
                        let l = (x - 4.0 * dx + 4.2 * nx, y - 4.0 * dy + 4.2 * ny);
                        let r = (x - 4.0 * dx - 4.2 * nx, y - 4.0 * dy - 4.2 * ny);
                        let _ = writeln!(
                            s,
                            r#"<path d="M{:.3} {:.3} L{:.3} {:.3} L{:.3} {:.3} Z" fill="{fill}" stroke="{stroke}" stroke-width="1.3" stroke-linejoin="round"/>"#,
                            tip.0, tip.1, l.0, l.1, r.0, r.1
                        );
                    }
                    None => {
                        let _ = writeln!(
                            s,
                            r#"<circle cx="{x:.3}" cy="{y:.3}" r="3.6" fill="{fill}" stroke="{stroke}" stroke-width="1.3"/>"#
                        );
                    }
                }
            }
            // The snapshot's time, above its agents.
            let shown: Vec<(f64, f64)> = pts.iter().map(|&z| map.p(z)).filter(|&p| map.visible(p)).collect();
            if !shown.is_empty() {
                let cx = shown.iter().map(|p| p.0).sum::<f64>() / shown.len() as f64;
                let top = shown.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
                let mut y = (top - 8.0).max(TOP + 12.0);
                while labels.iter().any(|&(lx, ly)| (lx - cx).abs() < 48.0 && (ly - y).abs() < 13.0) {
                    y -= 13.0;
                }
                labels.push((cx, y));
                let _ = writeln!(
                    s,
                    r##"<text x="{cx:.1}" y="{y:.1}" font-size="11" text-anchor="middle" fill="#222" stroke="white" stroke-width="3" paint-order="stroke">t = {}</text>"##,
                    short_time(*t)
                );
            }
        }
        for &(_, z) in &run.collisions {
            let (x, y) = map.p(z);
            if !map.reaches((x, y), 8.0) {
                continue;
            }
            let _ = writeln!(
                s,
                r##"<path d="M{:.2} {:.2} L{:.2} {:.2} M{:.2} {:.2} L{:.2} {:.2}" stroke="#d00" stroke-width="2.4"/>"##,
                x - 6.0,
                y - 6.0,
                x + 6.0,
                y + 6.0,
                x - 6.0,
                y + 6.0,
                x + 6.0,
                y - 6.0
            );
        }
        for &(_, z) in &run.stuck {
            let (x, y) = map.p(z);
            if !map.reaches((x, y), 8.0) {
                continue;
            }
            let _ = writeln!(
                s,
                r##"<rect x="{:.2}" y="{:.2}" width="12" height="12" fill="none" stroke="#000" stroke-width="1.6"/>"##,
                x - 6.0,
                y - 6.0
            );
        }
    }
}

/// The stagnation points, as diamonds.
fn stagnation_marks(s: &mut String, scene: &Scene, map: &Map) {
    for &z in &scene.stagnation {
        let (x, y) = map.p(z);
        if !map.reaches((x, y), 8.0) {
            continue;
        }
        let _ = writeln!(
            s,
            r##"<path d="M{:.2} {:.2} L{:.2} {:.2} L{:.2} {:.2} L{:.2} {:.2} Z" fill="#ff7f0e" stroke="#7a3b00" stroke-width="0.8"/>"##,
            x,
            y - 5.5,
            x + 5.5,
            y,
            x,
            y + 5.5,
            x - 5.5,
            y
        );
    }
}

/// The frame and its ticks.
fn frame(s: &mut String, scene: &Scene, map: &Map, height: f64) {
    let r = scene.region;
    let _ = writeln!(
        s,
        r##"<rect x="{LEFT}" y="{TOP}" width="{:.3}" height="{height:.3}" fill="none" stroke="#000" stroke-width="1"/>"##,
        scene.width
    );
    let _ = writeln!(s, r##"<g font-size="12" fill="#000">"##);
    let step = nice_step(r.width().max(r.height()), 8);
    let mut v = (r.min.re / step).ceil() * step;
    while v <= r.max.re + 1e-9 * step {
        let x = map.x(v);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.3}" y1="{:.3}" x2="{x:.3}" y2="{:.3}" stroke="#000"/><text x="{x:.3}" y="{:.3}" text-anchor="middle">{}</text>"##,
            TOP + height,
            TOP + height + 5.0,
            TOP + height + 19.0,
            fmt_tick(v, step)
        );
        v += step;
    }
    let mut v = (r.min.im / step).ceil() * step;
    while v <= r.max.im + 1e-9 * step {
        let y = map.y(v);
        let _ = writeln!(
            s,
            r##"<line x1="{:.3}" y1="{y:.3}" x2="{LEFT}" y2="{y:.3}" stroke="#000"/><text x="{:.3}" y="{:.3}" text-anchor="end">{}</text>"##,
            LEFT - 5.0,
            LEFT - 8.0,
            y + 4.0,
            fmt_tick(v, step)
        );
        v += step;
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13">x</text>"#,
        LEFT + scene.width / 2.0,
        TOP + height + 40.0
    );
    let _ = writeln!(
        s,
        r#"<text x="18" y="{:.1}" text-anchor="middle" font-size="13" transform="rotate(-90 18 {:.1})">y</text>"#,
        TOP + height / 2.0,
        TOP + height / 2.0
    );
    let _ = writeln!(s, "</g>");
}

/// The legend's entries, each a symbol and its words, in order.
fn legend_items(scene: &Scene, field: &Field, has_legend: bool, colour_range: Option<(f64, f64)>) -> Vec<String> {
    let mut items: Vec<String> = Vec::new();
    let item = |sym: &str, text: &str| format!(r#"{sym}<text x="20" y="4">{}</text>"#, escape(text));
    if let Some(run) = &scene.run {
        let n = run.agents.max(run.paths.len());
        match (scene.colouring, colour_range) {
            (Colouring::Agent, _) => {
                let shown = run.paths.len().min(10);
                for i in 0..shown {
                    items.push(item(
                        &format!(r#"<line x1="0" y1="0" x2="16" y2="0" stroke="{}" stroke-width="2"/>"#, PALETTE[i]),
                        &format!("agent {i}"),
                    ));
                }
                if n > shown {
                    items.push(format!(r#"<text x="0" y="4">... {n} agents in all</text>"#));
                }
            }
            (Colouring::Group, _) | (_, None) => items.push(item(
                &format!(r#"<line x1="0" y1="0" x2="16" y2="0" stroke="{GROUP}" stroke-width="2"/>"#),
                &format!("{n} agent{}", if n == 1 { "" } else { "s" }),
            )),
            (c, Some(_)) => items.push(item(
                &format!(r#"<line x1="0" y1="0" x2="16" y2="0" stroke="{}" stroke-width="2"/>"#, viridis(0.6)),
                &format!("{n} agents, by {}", if c == Colouring::Time { "time" } else { "speed" }),
            )),
        }
        if !run.snapshots.is_empty() && !run.headings.is_empty() {
            // Robots with a heading: the bodies the snapshots draw.
            items.push(item(
                r##"<path d="M7 0 L1.5 2.8 L1.5 -2.8 Z" fill="white" stroke="#333" stroke-width="1.1" stroke-linejoin="round"/><path d="M15.5 0 L10 2.8 L10 -2.8 Z" fill="#333" stroke="#333" stroke-width="1.1" stroke-linejoin="round"/>"##,
                "robots (t =), last",
            ));
        } else if !run.snapshots.is_empty() {
            items.push(item(
                r##"<circle cx="5" cy="0" r="3.6" fill="white" stroke="#333" stroke-width="1.3"/><circle cx="13" cy="0" r="3.6" fill="#333" stroke="#333" stroke-width="1.3"/>"##,
                "snapshots (t =), last",
            ));
        }
        if !run.collisions.is_empty() {
            items.push(item(
                r##"<path d="M2 -5 L12 5 M2 5 L12 -5" stroke="#d00" stroke-width="2.2"/>"##,
                "collision",
            ));
        }
        if !run.stuck.is_empty() {
            items.push(item(
                r##"<rect x="2" y="-5" width="10" height="10" fill="none" stroke="#000" stroke-width="1.5"/>"##,
                "stuck",
            ));
        }
    }
    if !scene.stagnation.is_empty() {
        items.push(item(
            r##"<path d="M7 -5 L12 0 L7 5 L2 0 Z" fill="#ff7f0e" stroke="#7a3b00" stroke-width="0.8"/>"##,
            "stagnation point",
        ));
    }
    if !scene.stagnation_searched {
        items.push(item(
            r##"<path d="M7 -5 L12 0 L7 5 L2 0 Z" fill="none" stroke="#7a3b00" stroke-width="0.8"/>"##,
            "no stagnation search",
        ));
    }
    if has_legend {
        let obstacles = field.obstacles();
        if !obstacles.is_empty() {
            items.push(item(
                r##"<circle cx="8" cy="0" r="5.5" fill="#d9d9d9" stroke="#404040" stroke-width="1.2"/>"##,
                "obstacle (body)",
            ));
        }
        if obstacles.iter().any(|o| o.body < o.radius) {
            items.push(item(
                r##"<circle cx="8" cy="0" r="5.5" fill="none" stroke="#404040" stroke-width="0.9" stroke-dasharray="3 2"/>"##,
                "flow cylinder",
            ));
        }
        if obstacles.iter().any(|o| o.moves()) {
            items.push(item(
                r##"<line x1="0" y1="0" x2="16" y2="0" stroke="#808080" stroke-width="1.1" stroke-dasharray="2 3"/>"##,
                "moving body's path",
            ));
        }
        if !scene.field.free_stream().sinks.is_empty() {
            items.push(item(
                r##"<circle cx="8" cy="0" r="3" fill="#000"/><circle cx="8" cy="0" r="5.5" fill="none" stroke="#000" stroke-width="1"/>"##,
                "sink",
            ));
        }
        if scene.goal.is_some() {
            items.push(item(
                r##"<line x1="0" y1="0" x2="16" y2="0" stroke="#2ca02c" stroke-width="1.5" stroke-dasharray="6 4"/>"##,
                "goal line",
            ));
        }
    }
    items
}

/// The legend (and the colour bar of a measure).
fn legend(s: &mut String, scene: &Scene, field: &Field, has_legend: bool, colour_range: Option<(f64, f64)>, height: f64) {
    let items = legend_items(scene, field, has_legend, colour_range);
    if !items.is_empty() {
        let lh = 17.0;
        let bw = 150.0;
        let bh = lh * items.len() as f64 + 8.0;
        let x0 = LEFT + scene.width + 10.0;
        let y0 = TOP;
        let _ = writeln!(
            s,
            r##"<g font-size="11"><rect x="{x0:.1}" y="{y0:.1}" width="{bw}" height="{bh:.1}" fill="white" stroke="#888"/>"##
        );
        for (k, it) in items.iter().enumerate() {
            let _ = writeln!(
                s,
                r#"<g transform="translate({:.1} {:.1})">{it}</g>"#,
                x0 + 8.0,
                y0 + 12.0 + lh * k as f64
            );
        }
        let _ = writeln!(s, "</g>");
        // The colour bar, under the legend.
        if let Some((lo, hi)) = colour_range.filter(|_| matches!(scene.colouring, Colouring::Time | Colouring::Speed)) {
            let (bx, by, bwid) = (x0 + 8.0, y0 + bh + 22.0, 14.0);
            let bhgt = (height - bh - 40.0).clamp(40.0, 200.0);
            let label = if scene.colouring == Colouring::Time { "t" } else { "speed" };
            let _ = writeln!(s, r#"<g font-size="11"><text x="{bx:.1}" y="{:.1}">{label}</text>"#, by - 6.0);
            for b in 0..BINS {
                let y = by + bhgt * (1.0 - (b + 1) as f64 / BINS as f64);
                let _ = writeln!(
                    s,
                    r#"<rect x="{bx:.1}" y="{y:.2}" width="{bwid}" height="{:.2}" fill="{}"/>"#,
                    bhgt / BINS as f64 + 0.3,
                    viridis((b as f64 + 0.5) / BINS as f64)
                );
            }
            let step = nice_step(hi - lo, 4);
            let mut v = (lo / step).ceil() * step;
            while v <= hi + 1e-9 * step {
                let y = by + bhgt * (1.0 - (v - lo) / (hi - lo));
                let _ = writeln!(
                    s,
                    r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#000"/><text x="{:.1}" y="{:.1}">{}</text>"##,
                    bx + bwid,
                    bx + bwid + 4.0,
                    bx + bwid + 7.0,
                    y + 4.0,
                    fmt_tick(v, step)
                );
                v += step;
            }
            let _ = writeln!(
                s,
                r##"<rect x="{bx:.1}" y="{by:.1}" width="{bwid}" height="{bhgt:.1}" fill="none" stroke="#444"/></g>"##
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Map, escape, fmt_tick, path_d};
    use swarmflow::Complex64;
    use swarmflow::geometry::Region;

    fn numbers(d: &str) -> Vec<f64> {
        d.split(['M', 'L', ' ']).filter_map(|w| w.parse().ok()).collect()
    }

    #[test]
    fn ticks_near_zero_read_zero() {
        assert_eq!(fmt_tick(-1e-17, 0.2), "0.0");
        assert_eq!(fmt_tick(-0.0, 1.0), "0");
        assert_eq!(fmt_tick(-0.2, 0.2), "-0.2");
        assert_eq!(fmt_tick(4.0, 2.0), "4");
    }

    /// Paths are cut to the box around the drawing: far points never reach
    /// the SVG, a segment that leaves and comes back restarts with a move,
    /// and one wholly inside is written as it is.
    #[test]
    fn paths_are_cut_to_the_drawing() {
        let region = Region {
            min: Complex64::new(0.0, 0.0),
            max: Complex64::new(10.0, 10.0),
        };
        let map = Map::new(region, 10.0, 100.0, 100.0);
        let inside = [Complex64::new(1.0, 1.0), Complex64::new(2.0, 3.0), Complex64::new(4.0, 4.0)];
        let d = path_d(&map, &inside);
        assert_eq!(d.matches('M').count(), 1, "{d}");
        assert_eq!(d.matches('L').count(), 2, "{d}");
        let out_and_back = [Complex64::new(5.0, 5.0), Complex64::new(1e9, 5.0), Complex64::new(5.0, 6.0)];
        let d = path_d(&map, &out_and_back);
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert!(numbers(&d).iter().all(|v| v.abs() <= 400.0), "{d}");
        // The cut point lies on the box's edge, on the segment's line.
        let first_l: Vec<f64> = numbers(&d)[2..4].to_vec();
        let (x0, _, x1, _) = map.bounds;
        assert!((first_l[0] - x1).abs() < 1e-9 && x0 < first_l[0], "{d}");
        assert!(path_d(&map, &[Complex64::new(1e9, 1e9), Complex64::new(2e9, 1e9)]).is_empty());
        // Ends far beyond f64's digits of the box: the crossings are still
        // on the segment's line, from the nearer end.
        let (x0, y0, x1, y1) = map.bounds;
        let across = path_d(&map, &[Complex64::new(-1e100, 5.0), Complex64::new(1e100, 5.0)]);
        let y = map.y(5.0);
        assert_eq!(numbers(&across), vec![x0, y, x1, y], "{across}");
        let back = path_d(
            &map,
            &[Complex64::new(3.0, 5.0), Complex64::new(1e100, 5.0), Complex64::new(4.0, 5.0)],
        );
        assert_eq!(numbers(&back), vec![map.x(3.0), y, x1, y, x1, y, map.x(4.0), y], "{back}");
        let diagonal = path_d(&map, &[Complex64::new(5.0, 5.0), Complex64::new(5.0 + 1e90, 5.0 + 1e90)]);
        let n = numbers(&diagonal);
        assert!(
            (n[2] - n[0] + (n[3] - n[1])).abs() < 1e-2 && n[2] <= x1 && n[3] >= y0 && n[3] <= y1,
            "{diagonal}"
        );
        assert!(path_d(&map, &[Complex64::new(1e9, 0.0)]).is_empty());
    }

    #[test]
    fn titles_are_well_formed_xml_text() {
        assert_eq!(escape("a < b & c > d"), "a &lt; b &amp; c &gt; d");
        assert_eq!(escape("tab\there\nline"), "tab\there\nline");
        assert_eq!(escape("bell\u{7}nul\u{0}esc\u{1b}"), "bell\u{fffd}nul\u{fffd}esc\u{fffd}");
        assert_eq!(escape("\u{fffe}\u{ffff}ü→"), "\u{fffd}\u{fffd}ü→");
    }
}
