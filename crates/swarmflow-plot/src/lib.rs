//! Plots of swarmflow fields and runs: SVG written with f64 coordinates
//! (smooth streamlines, no pixel rounding), and PNG rendered from that SVG
//! with resvg and an embedded DejaVu Sans, so text renders on any machine.
//!
//! A [`Scene`] says what to draw; [`svg`] draws it; [`png`] rasterises;
//! [`pdf`] converts to vector PDF.
//! [`panels_svg`] draws numbers against one variable (time series, sweeps).
#![warn(missing_docs)]

mod chart;
mod streamlines;
mod svg;

pub use chart::{Panel, Series, compose, panels_svg};
pub use streamlines::{Streamline, trace_streamlines, trace_streamlines_until};
pub use svg::{Colouring, RunLayer, Scene, svg};

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The SVG could not be parsed back (a bug).
    #[error("could not parse the generated SVG: {0}")]
    Svg(String),
    /// The image size is invalid.
    #[error("invalid image size {0} x {1}")]
    Size(u32, u32),
    /// PNG encoding failed.
    #[error("could not encode PNG: {0}")]
    Png(String),
    /// PDF conversion failed.
    #[error("could not convert to PDF: {0}")]
    Pdf(String),
}

static FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Rasterises an SVG document at `scale` times its size, on white, with
/// the embedded font.
fn render(svg_text: &str, scale: f32) -> Result<resvg::tiny_skia::Pixmap, PlotError> {
    let tree = parse(svg_text)?;
    let size = tree.size();
    let (w, h) = ((size.width() * scale).ceil() as u32, (size.height() * scale).ceil() as u32);
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h).ok_or(PlotError::Size(w, h))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::from_scale(scale, scale), &mut pixmap.as_mut());
    Ok(pixmap)
}

/// Parses an SVG document with the embedded font.
fn parse(svg_text: &str) -> Result<resvg::usvg::Tree, PlotError> {
    let mut opt = resvg::usvg::Options::default();
    opt.fontdb_mut().load_font_data(FONT.to_vec());
    opt.font_family = "DejaVu Sans".into();
    resvg::usvg::Tree::from_str(svg_text, &opt).map_err(|e| PlotError::Svg(e.to_string()))
}

/// Converts an SVG document to a one-page PDF of its size: vector
/// graphics, the embedded font's glyphs subset into the file (svg2pdf).
pub fn pdf(svg_text: &str) -> Result<Vec<u8>, PlotError> {
    let tree = parse(svg_text)?;
    svg2pdf::to_pdf(&tree, svg2pdf::ConversionOptions::default(), svg2pdf::PageOptions::default())
        .map_err(|e| PlotError::Pdf(e.to_string()))
}

/// Renders an SVG document to PNG bytes at `scale` times its size.
pub fn png(svg_text: &str, scale: f32) -> Result<Vec<u8>, PlotError> {
    render(svg_text, scale)?.encode_png().map_err(|e| PlotError::Png(e.to_string()))
}

/// Renders an SVG document to raw RGB pixels (for animations).
pub fn rgb(svg_text: &str, scale: f32) -> Result<(u32, u32, Vec<u8>), PlotError> {
    let pixmap = render(svg_text, scale)?;
    let (w, h) = (pixmap.width(), pixmap.height());
    let data = pixmap.data();
    let mut out = Vec::with_capacity((w * h * 3) as usize);
    for px in data.chunks_exact(4) {
        out.extend_from_slice(&px[..3]);
    }
    Ok((w, h, out))
}
