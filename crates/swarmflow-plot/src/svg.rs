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
}

/// What to draw.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    /// The flow field (streamlines, obstacles, sinks).
    pub field: &'a Field,
    /// The time at which to draw the streamlines.
    pub time: f64,
    /// The visible region.
    pub region: Region,
    /// A title.
    pub title: String,
    /// Stagnation points to mark.
    pub stagnation: Vec<Complex64>,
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
            stagnation: Vec::new(),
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

/// Draws `scene` as an SVG document.
pub fn svg(scene: &Scene) -> String {
    let r = scene.region;
    let scale = scene.width / r.width();
    let height = r.height() * scale;
    let map = Map::new(r, scale, height, scene.width);
    let has_legend = scene.run.is_some() || !scene.stagnation.is_empty();
    let right = if has_legend { RIGHT_LEGEND } else { RIGHT_PLAIN };
    let (w, h) = (LEFT + scene.width + right, TOP + height + BOTTOM);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.3} {h:.3}" font-family="DejaVu Sans, sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<defs><clipPath id="plot"><rect x="{LEFT}" y="{TOP}" width="{:.3}" height="{height:.3}"/></clipPath></defs>"#,
        scene.width
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="24" font-size="15" text-anchor="middle">{}</text>"#,
        LEFT + scene.width / 2.0,
        escape(&scene.title)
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
    // Streamlines.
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
        let _ = writeln!(s, r#"<path d="{}"/>"#, path_d(&map, &l.points));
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
    // Goal line.
    if let Some(g) = scene.goal {
        let d = g.direction;
        let n = Complex64::new(-d.im, d.re);
        let p = d * g.x;
        let reach = r.diagonal() * 2.0;
        let d = path_d(&map, &[p - n * reach, p + n * reach]);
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
        let d = path_d(&map, &pts);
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
    // The run.
    if let Some(run) = &scene.run {
        for (i, p) in run.paths.iter().enumerate() {
            let _ = writeln!(
                s,
                r#"<path d="{}" fill="none" stroke="{}" stroke-width="1.6" stroke-linejoin="round"/>"#,
                path_d(&map, p),
                PALETTE[i % 10]
            );
        }
        for (k, (_, pts)) in run.snapshots.iter().enumerate() {
            let last = k + 1 == run.snapshots.len();
            for (i, &z) in pts.iter().enumerate() {
                let (x, y) = map.p(z);
                if !map.reaches((x, y), 8.0) {
                    continue;
                }
                let fill = if last { PALETTE[i % 10] } else { "white" };
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.3}" cy="{y:.3}" r="3.6" fill="{fill}" stroke="{}" stroke-width="1.3"/>"#,
                    PALETTE[i % 10]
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
    // Stagnation points.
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
    let _ = writeln!(s, "</g>");
    // Frame and ticks.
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
    // Legend.
    let mut items: Vec<String> = Vec::new();
    if let Some(run) = &scene.run {
        let n = run.paths.len();
        let shown = n.min(10);
        for i in 0..shown {
            items.push(format!(
                r#"<line x1="0" y1="0" x2="16" y2="0" stroke="{}" stroke-width="2"/><text x="20" y="4">agent {i}</text>"#,
                PALETTE[i]
            ));
        }
        if n > shown {
            items.push(format!(r#"<text x="0" y="4">... {n} agents in all</text>"#));
        }
        if !run.collisions.is_empty() {
            items.push(
                r##"<path d="M2 -5 L12 5 M2 5 L12 -5" stroke="#d00" stroke-width="2.2"/><text x="20" y="4">collision</text>"##.to_string(),
            );
        }
        if !run.stuck.is_empty() {
            items.push(r##"<rect x="2" y="-5" width="10" height="10" fill="none" stroke="#000" stroke-width="1.5"/><text x="20" y="4">stuck</text>"##.to_string());
        }
    }
    if !scene.stagnation.is_empty() {
        items.push(r##"<path d="M7 -5 L12 0 L7 5 L2 0 Z" fill="#ff7f0e" stroke="#7a3b00" stroke-width="0.8"/><text x="20" y="4">stagnation point</text>"##.to_string());
    }
    if !items.is_empty() {
        let lh = 17.0;
        let bw = 150.0;
        let bh = lh * items.len() as f64 + 8.0;
        let x0 = LEFT + scene.width + 10.0;
        let y0 = TOP;
        let _ = writeln!(
            s,
            r##"<g font-size="11"><rect x="{x0:.1}" y="{y0:.1}" width="{bw}" height="{bh:.1}" fill="white" fill-opacity="0.85" stroke="#888"/>"##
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
    }
    s.push_str("</svg>\n");
    s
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
