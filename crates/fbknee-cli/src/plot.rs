//! Plotting helpers on top of plotters: one [`Figure`] trait drawn on any backend, SVG or
//! PNG chosen by the file's extension, written atomically, with an embedded font.
//!
//! Text needs a font. plotters' `ttf` feature would look fonts up through fontconfig (a C
//! library needed at build time, and system fonts needed at run time); instead the
//! workspace enables plotters' `ab_glyph` feature and this module registers DejaVu Sans,
//! embedded in the binary from `assets/DejaVuSans.ttf` (licence beside it), as the
//! `sans-serif` family. A fresh machine therefore renders text with no font package.
//! SVG files name the `sans-serif` family and let the viewer pick its own font.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, Context};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

use crate::cmd::InputError;

/// DejaVu Sans 2.37 (Bitstream Vera licence, `assets/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The font family every figure uses.
pub const FONT_FAMILY: &str = "sans-serif";

/// Colours shared by the figures (the usual colour-blind-friendly "tab10" first four).
pub mod colors {
    use plotters::style::RGBColor;
    /// Main curves.
    pub const BLUE: RGBColor = RGBColor(31, 119, 180);
    /// Singular points, limits.
    pub const RED: RGBColor = RGBColor(214, 39, 40);
    /// Secondary curves, the moving bars.
    pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
    /// Tertiary curves.
    pub const GREEN: RGBColor = RGBColor(44, 160, 44);
    /// Axes stubs, shading, guides.
    pub const GREY: RGBColor = RGBColor(127, 127, 127);
    /// Body bars (shin and thigh).
    pub const DARK: RGBColor = RGBColor(40, 40, 40);
}

/// An image file type, from the extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageKind {
    /// Scalable vector graphics (`.svg`).
    Svg,
    /// Portable network graphics (`.png`).
    Png,
}

impl ImageKind {
    /// The kind a path's extension names, or an [`InputError`] naming the flag.
    pub fn from_path(flag: &str, path: &Path) -> Result<ImageKind, InputError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("svg") => Ok(ImageKind::Svg),
            Some("png") => Ok(ImageKind::Png),
            _ => Err(InputError::new(format!(
                "{flag} {}: unsupported image type (the file name must end in .svg or .png)",
                path.display()
            ))),
        }
    }
}

/// Something that draws itself on a drawing area of a fixed size in pixels.
pub trait Figure {
    /// Width and height in pixels (SVG user units).
    fn size(&self) -> (u32, u32);
    /// Draws the whole figure on `root` (already cleared to white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>;
}

/// Converts a plotters drawing error (whose backend error type is generic) to `anyhow`.
pub trait Drawn<T> {
    /// The result with the drawing error turned into a message.
    fn drawn(self) -> anyhow::Result<T>;
}

impl<T, E: std::fmt::Display> Drawn<T> for Result<T, E> {
    fn drawn(self) -> anyhow::Result<T> {
        self.map_err(|e| anyhow!("drawing failed: {e}"))
    }
}

/// Registers the embedded font once per process.
pub fn register_fonts() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if *REGISTERED.get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT).is_ok()) {
        Ok(())
    } else {
        Err(anyhow!("the embedded font cannot be read"))
    }
}

/// A text style of the figures' font, `size` pixels high, rounded to an even number:
/// plotters' `ab_glyph` renderer places glyphs at `size / 2` truncated to whole pixels, so
/// odd sizes lift the small glyphs (`.`, `…`) by a pixel against the others.
pub fn text(size: f64) -> TextStyle<'static> {
    let even = (size / 2.0).round().max(1.0) * 2.0;
    (FONT_FAMILY, even).into_font().into()
}

/// Renders `figure` to `path` (SVG or PNG by extension), atomically: the image is written
/// to a temporary file in the same folder and renamed into place.
pub fn render_to_file(path: &Path, flag: &str, figure: &impl Figure) -> anyhow::Result<()> {
    let kind = ImageKind::from_path(flag, path)?;
    register_fonts()?;
    let size = figure.size();
    let context = || format!("cannot write {}", path.display());
    match kind {
        ImageKind::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                root.fill(&WHITE).drawn()?;
                figure.draw(&root)?;
                root.present().drawn()?;
            }
            fbknee_core::model::write_atomic(path, svg.as_bytes()).with_context(context)?;
        }
        ImageKind::Png => {
            if let Some(why) = fbknee_core::model::not_replaceable(path) {
                anyhow::bail!(InputError::new(format!("{}: {why}", path.display())));
            }
            let tmp = temporary_sibling(path);
            let drawn = (|| {
                let root = BitMapBackend::new(&tmp, size).into_drawing_area();
                root.fill(&WHITE).drawn()?;
                figure.draw(&root)?;
                root.present().drawn()
            })();
            let moved = drawn.and_then(|()| Ok(std::fs::rename(&tmp, path)?));
            if moved.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            moved.with_context(context)?;
        }
    }
    Ok(())
}

/// `dir/.NAME.tmpPID.EXT` beside `path`, keeping the extension (the PNG encoder reads it).
fn temporary_sibling(path: &Path) -> PathBuf {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "figure".into());
    // As `write_atomic`'s temporary name: short enough for a 255-byte name limit.
    if stem.len() > 200 {
        let mut cut = 200;
        while !stem.is_char_boundary(cut) {
            cut -= 1;
        }
        stem.truncate(cut);
    }
    let ext = path
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{stem}.tmp{}.{ext}", std::process::id()))
}

/// Axis ranges with equal scale on both axes: the data box `x` × `y`, padded by `pad`
/// (a fraction of its size) and grown in one direction so that its aspect ratio is that
/// of a plotting area of `w` × `h` pixels.
pub fn equal_aspect(
    x: (f64, f64),
    y: (f64, f64),
    pad: f64,
    w: u32,
    h: u32,
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1) = x;
    let (mut y0, mut y1) = y;
    let span = (x1 - x0).max(y1 - y0).max(1e-12);
    x0 -= pad * span;
    x1 += pad * span;
    y0 -= pad * span;
    y1 += pad * span;
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let per_px = ((x1 - x0) / w).max((y1 - y0) / h);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hx, hy) = (0.5 * per_px * w, 0.5 * per_px * h);
    (cx - hx..cx + hx, cy - hy..cy + hy)
}

/// The bounding box `((xmin, xmax), (ymin, ymax))` of points (a unit box at the origin
/// when there are none).
pub fn bounds(points: impl IntoIterator<Item = (f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let mut b = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            b.0 .0 = b.0 .0.min(x);
            b.0 .1 = b.0 .1.max(x);
            b.1 .0 = b.1 .0.min(y);
            b.1 .1 = b.1 .1.max(y);
        }
    }
    if b.0 .0 > b.0 .1 {
        ((-1.0, 1.0), (-1.0, 1.0))
    } else {
        b
    }
}

/// Where a legend box of `legend_px` (width, height) pixels hides the fewest of `points`
/// in a plotting area of `plot_px` pixels showing `x` × `y`: the corners first, then the
/// middles of the sides (ties keep that order).
pub fn legend_place(
    points: &[(f64, f64)],
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
    plot_px: (u32, u32),
    legend_px: (u32, u32),
) -> SeriesLabelPosition {
    use SeriesLabelPosition as P;
    let (w, h) = (f64::from(plot_px.0.max(1)), f64::from(plot_px.1.max(1)));
    let (lw, lh) = (f64::from(legend_px.0) + 20.0, f64::from(legend_px.1) + 20.0);
    // Boxes in pixels from the top-left corner of the plotting area.
    let (left, centre, right) = (0.0, 0.5 * (w - lw), w - lw);
    let (top, middle, bottom) = (0.0, 0.5 * (h - lh), h - lh);
    let candidates = [
        (P::UpperRight, right, top),
        (P::UpperLeft, left, top),
        (P::LowerRight, right, bottom),
        (P::LowerLeft, left, bottom),
        (P::UpperMiddle, centre, top),
        (P::LowerMiddle, centre, bottom),
        (P::MiddleRight, right, middle),
        (P::MiddleLeft, left, middle),
    ];
    let to_px = |(px, py): (f64, f64)| {
        (
            (px - x.start) / (x.end - x.start) * w,
            (y.end - py) / (y.end - y.start) * h,
        )
    };
    let hidden = |bx: f64, by: f64| {
        points
            .iter()
            .map(|&p| to_px(p))
            .filter(|&(u, v)| u >= bx && u <= bx + lw && v >= by && v <= by + lh)
            .count()
    };
    let mut best = (P::UpperRight, usize::MAX);
    for (pos, bx, by) in candidates {
        let n = hidden(bx, by);
        if n < best.1 {
            best = (pos, n);
        }
    }
    best.0
}

/// The size in pixels of a plotters legend with these labels in `style`, measured with
/// the font on `area`: the widest label, the swatch and the margins wide, one line a label.
pub fn legend_size<DB: DrawingBackend, CT: plotters::coord::CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    labels: &[&str],
    style: &TextStyle,
) -> (u32, u32) {
    let mut w = 0;
    let mut line = style.font.get_size() as u32;
    for l in labels {
        if let Ok((lw, lh)) = area.estimate_text_size(l, style) {
            w = w.max(lw);
            line = line.max(lh);
        }
    }
    (w + 50, (line + 6) * labels.len() as u32 + 16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_gives_one_scale() {
        let (x, y) = equal_aspect((0.0, 2.0), (0.0, 1.0), 0.0, 400, 100);
        let sx = (x.end - x.start) / 400.0;
        let sy = (y.end - y.start) / 100.0;
        assert!((sx - sy).abs() < 1e-12);
        assert!(x.start <= 0.0 && x.end >= 2.0 && y.start <= 0.0 && y.end >= 1.0);
    }

    #[test]
    fn the_legend_avoids_the_data() {
        // Data in the upper right quadrant: the legend goes to the upper left.
        let pts: Vec<(f64, f64)> = (0..100).map(|i| (0.6 + 0.004 * i as f64, 0.9)).collect();
        let p = legend_place(&pts, &(0.0..1.0), &(0.0..1.0), (600, 400), (150, 80));
        assert!(matches!(p, SeriesLabelPosition::UpperLeft));
    }

    #[test]
    fn the_embedded_font_registers() {
        register_fonts().unwrap();
    }

    #[test]
    fn image_kind_follows_the_extension() {
        assert_eq!(
            ImageKind::from_path("--plot", Path::new("a.SVG")).unwrap(),
            ImageKind::Svg
        );
        assert!(ImageKind::from_path("--plot", Path::new("a.pdf")).is_err());
    }
}
