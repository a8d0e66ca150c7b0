//! Charts of numbers against one variable: a grid of panels, each with its
//! own y axis (a run's time series, a sweep's metrics against a varied
//! value).

use crate::svg::{document, escape, fmt_tick, nice_step};
use std::fmt::Write;

/// One line (or set of marked points) in a panel.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Its name in the panel's legend (none drawn when empty, or when the
    /// panel has one series).
    pub label: String,
    /// `(x, y)`; a `None` y is a gap in the line.
    pub points: Vec<(f64, Option<f64>)>,
    /// `(x, low, high)`: intervals drawn as error bars.
    pub intervals: Vec<(f64, f64, f64)>,
    /// Mark each point (and draw no line between points) instead of a line.
    pub markers: bool,
}

/// One panel: a title and its series.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Above the panel.
    pub title: String,
    /// What it shows.
    pub series: Vec<Series>,
}

/// The charts' colours (Tableau 10), one per series of a panel.
const COLOURS: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
];

/// Draws `panels` in a grid of `columns`, with a title, a subtitle (empty:
/// none) and the x axis's label under each panel.
pub fn panels_svg(title: &str, subtitle: &str, x_label: &str, panels: &[Panel], columns: usize) -> String {
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    let (pw, ph) = (380.0, 200.0);
    // Legends go under the panels: room for the longest.
    let legend = panels
        .iter()
        .map(|p| if p.series.len() > 1 { p.series.len() } else { 0 })
        .max()
        .unwrap_or(0);
    let (ml, mr, mt, mb) = (62.0, 16.0, 26.0, 40.0 + 13.0 * legend as f64 + if legend > 0 { 8.0 } else { 0.0 });
    let top = if subtitle.is_empty() { 40.0 } else { 58.0 };
    let (w, h) = (columns as f64 * (pw + ml + mr), top + rows as f64 * (ph + mt + mb));
    let mut s = document(w, h, title, w / 2.0, 16.0);
    if !subtitle.is_empty() {
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="44" font-size="12" fill="#444" text-anchor="middle">{}</text>"##,
            w / 2.0,
            escape(subtitle)
        );
    }
    for (k, panel) in panels.iter().enumerate() {
        let (c, r) = (k % columns, k / columns);
        let x0 = c as f64 * (pw + ml + mr) + ml;
        let y0 = top + r as f64 * (ph + mt + mb) + mt;
        draw_panel(&mut s, panel, x_label, (x0, y0, pw, ph));
    }
    s.push_str("</svg>\n");
    s
}

/// The range of `values` (finite ones), widened where it is one value.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo <= hi) {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * (lo.abs() + hi.abs()).max(1e-300) {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - pad, hi + pad);
    }
    (lo, hi)
}

fn draw_panel(s: &mut String, panel: &Panel, x_label: &str, (x0, y0, pw, ph): (f64, f64, f64, f64)) {
    let xs = panel
        .series
        .iter()
        .flat_map(|se| se.points.iter().map(|p| p.0).chain(se.intervals.iter().map(|i| i.0)));
    let (mut xl, mut xh) = range(xs);
    let marked = panel.series.iter().any(|se| se.markers);
    if marked {
        // Room at the sides for the end points and their bars.
        let pad = 0.06 * (xh - xl);
        xl -= pad;
        xh += pad;
    }
    // Marked series side by side at one x (a small dodge each).
    let count = panel.series.len();
    let dodge = |k: usize| {
        if marked && count > 1 {
            (k as f64 - (count - 1) as f64 / 2.0) * 0.012 * (xh - xl)
        } else {
            0.0
        }
    };
    let ys = panel.series.iter().flat_map(|se| {
        se.points
            .iter()
            .filter_map(|p| p.1)
            .chain(se.intervals.iter().flat_map(|i| [i.1, i.2]))
    });
    let (mut yl, mut yh) = range(ys);
    // A little room above and below the data.
    let pad = 0.04 * (yh - yl);
    yl -= pad;
    yh += pad;
    let px = |x: f64| x0 + (x - xl) / (xh - xl) * pw;
    let py = |y: f64| y0 + ph - (y - yl) / (yh - yl) * ph;
    let _ = writeln!(
        s,
        r##"<text x="{x0:.1}" y="{:.1}" font-size="13">{}</text>"##,
        y0 - 8.0,
        escape(&panel.title)
    );
    let _ = writeln!(
        s,
        r##"<rect x="{x0:.1}" y="{y0:.1}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="#999"/>"##
    );
    // Ticks.
    let xs = nice_step(xh - xl, 5);
    let mut t = (xl / xs).ceil() * xs;
    while t <= xh + 1e-9 * xs {
        let x = px(t);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#999"/><text x="{x:.1}" y="{:.1}" font-size="10" text-anchor="middle">{}</text>"##,
            y0 + ph,
            y0 + ph + 4.0,
            y0 + ph + 15.0,
            fmt_tick(t, xs)
        );
        t += xs;
    }
    let ys = nice_step(yh - yl, 4);
    let mut t = (yl / ys).ceil() * ys;
    while t <= yh + 1e-9 * ys {
        let y = py(t);
        let _ = writeln!(
            s,
            r##"<line x1="{:.1}" y1="{y:.1}" x2="{x0:.1}" y2="{y:.1}" stroke="#999"/><line x1="{x0:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end">{}</text>"##,
            x0 - 4.0,
            x0 + pw,
            x0 - 6.0,
            y + 3.5,
            fmt_tick(t, ys)
        );
        t += ys;
    }
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
        x0 + pw / 2.0,
        y0 + ph + 30.0,
        escape(x_label)
    );
    let empty = panel
        .series
        .iter()
        .all(|se| se.points.iter().all(|p| !p.1.is_some_and(f64::is_finite)) && se.intervals.is_empty());
    if empty {
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" font-size="12" fill="#777" text-anchor="middle">no value at any state</text>"##,
            x0 + pw / 2.0,
            y0 + ph / 2.0
        );
    }
    for (k, se) in panel.series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let shift = dodge(k);
        for &(x, lo, hi) in &se.intervals {
            if [x, lo, hi].iter().all(|v| v.is_finite()) {
                let (x, a, b) = (px(x + shift), py(lo), py(hi));
                let _ = writeln!(
                    s,
                    r#"<path d="M{x:.1} {a:.1}V{b:.1}M{:.1} {a:.1}H{:.1}M{:.1} {b:.1}H{:.1}" stroke="{colour}" fill="none"/>"#,
                    x - 3.0,
                    x + 3.0,
                    x - 3.0,
                    x + 3.0
                );
            }
        }
        if se.markers {
            for &(x, y) in &se.points {
                if let Some(y) = y.filter(|y| y.is_finite() && x.is_finite()) {
                    let _ = writeln!(s, r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{colour}"/>"#, px(x + shift), py(y));
                }
            }
        } else {
            let mut d = String::new();
            let mut pen = false;
            for &(x, y) in &se.points {
                match y.filter(|y| y.is_finite() && x.is_finite()) {
                    Some(y) => {
                        let _ = write!(d, "{}{:.2} {:.2}", if pen { "L" } else { "M" }, px(x), py(y));
                        pen = true;
                    }
                    None => pen = false,
                }
            }
            if !d.is_empty() {
                let _ = writeln!(s, r#"<path d="{d}" stroke="{colour}" stroke-width="1.5" fill="none"/>"#);
            }
        }
        if panel.series.len() > 1 && !se.label.is_empty() {
            // Under the plot area, one line per series.
            let y = y0 + ph + 44.0 + 13.0 * k as f64;
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="10" height="3" fill="{colour}"/><text x="{:.1}" y="{:.1}" font-size="10">{}</text>"#,
                x0,
                y - 4.0,
                x0 + 14.0,
                y,
                escape(&se.label)
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chart parses as SVG, draws one line per series and leaves a gap
    /// where a value is missing.
    #[test]
    fn a_line_with_a_gap_is_two_pieces() {
        let panel = Panel {
            title: "min_clearance".into(),
            series: vec![Series {
                points: vec![(0.0, Some(1.0)), (1.0, Some(0.5)), (2.0, None), (3.0, Some(0.2)), (4.0, Some(0.1))],
                ..Series::default()
            }],
        };
        let svg = panels_svg("t & <x>", "sub", "t", &[panel.clone(), panel], 2);
        assert!(crate::png(&svg, 1.0).is_ok());
        assert!(svg.contains("t &amp; &lt;x&gt;"));
        let line = svg.lines().find(|l| l.contains("stroke-width=\"1.5\"")).unwrap();
        assert_eq!(line.matches('M').count(), 2, "{line}");
        assert_eq!(line.matches('L').count(), 2, "{line}");
    }
}

/// The numeric value of attribute `name` in an SVG root tag.
fn attribute(tag: &str, name: &str) -> Option<f64> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = start + tag[start..].find('"')?;
    tag[start..end].parse().ok()
}

/// Several figures (SVG documents as [`crate::svg`] and [`panels_svg`]
/// write them) in one, in a grid of `columns`, under a title: each keeps
/// its own drawing, placed as a nested `<svg>`, its ids made its own.
/// `None` if a document is not one of ours (no root tag with a width and
/// a height).
pub fn compose(title: &str, figures: &[String], columns: usize) -> Option<String> {
    let columns = columns.clamp(1, figures.len().max(1));
    let mut parts = Vec::new();
    for (k, doc) in figures.iter().enumerate() {
        let open = doc.find("<svg ")?;
        let close = open + doc[open..].find('>')?;
        let tag = &doc[open..=close];
        let (w, h) = (attribute(tag, "width")?, attribute(tag, "height")?);
        let end = doc.rfind("</svg>")?;
        // Ids (the clip path of the drawing) are the document's own.
        let body = doc[close + 1..end]
            .replace("id=\"plot\"", &format!("id=\"plot{k}\""))
            .replace("url(#plot)", &format!("url(#plot{k})"));
        parts.push((tag.to_string(), body, w, h));
    }
    let rows = parts.len().div_ceil(columns);
    let col_w: Vec<f64> = (0..columns)
        .map(|c| parts.iter().skip(c).step_by(columns).map(|p| p.2).fold(0.0, f64::max))
        .collect();
    let row_h: Vec<f64> = (0..rows)
        .map(|r| parts.iter().skip(r * columns).take(columns).map(|p| p.3).fold(0.0, f64::max))
        .collect();
    let top = 34.0;
    let (w, h) = (col_w.iter().sum::<f64>(), top + row_h.iter().sum::<f64>());
    let mut s = document(w, h, title, w / 2.0, 17.0);
    for (k, (tag, body, _, _)) in parts.iter().enumerate() {
        let (c, r) = (k % columns, k / columns);
        let x: f64 = col_w[..c].iter().sum();
        let y: f64 = top + row_h[..r].iter().sum::<f64>();
        let tag = tag.replacen("<svg ", &format!("<svg x=\"{x:.1}\" y=\"{y:.1}\" "), 1);
        let _ = writeln!(s, "{tag}{body}</svg>");
    }
    s.push_str("</svg>\n");
    Some(s)
}

#[cfg(test)]
mod compose_tests {
    use super::*;

    /// Figures side by side: the whole is as wide as the two, renders, and
    /// each keeps a clip path of its own.
    #[test]
    fn two_figures_side_by_side() {
        let one = |t: &str| {
            format!(
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"100\" height=\"50\" viewBox=\"0 0 100 50\"><defs><clipPath id=\"plot\"><rect width=\"10\" height=\"10\"/></clipPath></defs><g clip-path=\"url(#plot)\"><text>{t}</text></g></svg>\n"
            )
        };
        let s = compose("both", &[one("a"), one("b")], 2).unwrap();
        assert!(s.contains("width=\"200\" height=\"84\""), "{s}");
        assert!(s.contains("id=\"plot0\"") && s.contains("url(#plot1)") && !s.contains("url(#plot)"));
        assert!(s.contains("<svg x=\"100.0\" y=\"34.0\""));
        assert!(crate::png(&s, 1.0).is_ok());
        assert!(crate::pdf(&s).is_ok_and(|p| p.starts_with(b"%PDF")));
        assert_eq!(compose("x", &["not svg".into()], 1), None);
    }
}
