//! The paper's gait figures (Figs. 13–21) drawn from plain data: gait records with a label
//! each (e.g. `"crossed 2.2 km/h"`), or `(speed, C_W)` tables. Every function writes one
//! image, SVG or PNG by the file's extension, atomically (see [`crate::plot`]).
//!
//! Line styles follow the paper's convention: the knee of a record decides the dash (a
//! four-bar knee solid, the open four-bar dotted, the revolute knee dashed) and the colour
//! tells the gait and speed apart (when every record has the same gait and speed, the colour
//! tells the series apart instead). For the `(speed, C_W)` tables the dash follows the
//! series' label (`revolute` dashed, `open` dotted, anything else solid).
//!
//! Time in a step is normalised, `t / T` with `T` the record's step duration, except in the
//! potential-energy figure (Fig. 19), whose time is in seconds so that the steps' durations
//! can be compared, as in the paper.

use std::ops::Range;
use std::path::Path;

use fbknee_core::gait::GaitRecord;
use fbknee_core::model::Foot;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::CoordTranslate;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::cmd::InputError;
use crate::plot::colors::{BLUE, GREEN, GREY, ORANGE, RED};
use crate::plot::{bounds, render_to_file, text, Drawn, Figure};

/// A labelled gait record: the series of a time-series figure.
#[allow(dead_code)] // called by `fbknee reproduce`
pub type Labelled<'a> = (&'a str, &'a GaitRecord);

/// A labelled table of `(speed in km/h, C_W)`: a series of [`cost_vs_speed`].
#[allow(dead_code)] // called by `fbknee reproduce`
pub type CostSeries<'a> = (&'a str, Vec<(f64, f64)>);

/// A labelled table of `(speed in km/h, C_W in double support, C_W in single support)`: a
/// series of [`ds_vs_ss`].
#[allow(dead_code)] // called by `fbknee reproduce`
pub type PartsSeries<'a> = (&'a str, Vec<(f64, f64, f64)>);

/// A chart with `f64` axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Colours of the series, in order ("tab10").
#[allow(dead_code)] // called by `fbknee reproduce`
pub const PALETTE: [RGBColor; 10] = [
    BLUE,
    ORANGE,
    GREEN,
    RED,
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    GREY,
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Margin of every chart inside its panel (px).
const MARGIN: u32 = 16;
/// Height of the x label area (px).
const X_LABELS: u32 = 52;
/// Width of the y label area (px).
const Y_LABELS: u32 = 80;
/// Width of a single-panel figure (px).
const WIDTH: u32 = 1100;
/// Height of one panel (px).
const PANEL_HEIGHT: u32 = 620;

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dash {
    /// Continuous.
    Solid,
    /// Long dashes.
    Dashed,
    /// Dots.
    Dotted,
}

/// A marker drawn at each point of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Marker {
    /// A filled circle.
    Circle,
    /// A `+`.
    Plus,
    /// An open diamond.
    Diamond,
}

/// How a series looks (also its legend swatch).
#[derive(Debug, Clone, Copy)]
struct Look {
    color: RGBColor,
    dash: Option<Dash>,
    width: u32,
    marker: Option<Marker>,
}

/// One series of a panel: pieces of polyline (gaps between them) in one look.
#[derive(Debug, Clone)]
struct Line {
    label: Option<String>,
    pieces: Vec<Vec<(f64, f64)>>,
    look: Look,
}

/// A vertical guide at `x` spanning the panel.
#[derive(Debug, Clone)]
struct VLine {
    x: f64,
    label: Option<String>,
    look: Look,
}

/// A horizontal guide at `y` spanning the panel.
#[derive(Debug, Clone)]
struct HLine {
    y: f64,
    label: Option<String>,
    /// A note written on the line, at its right end, above it (or below, if `below`).
    note: Option<String>,
    below: bool,
    look: Look,
}

/// One chart.
#[derive(Debug, Clone, Default)]
struct Panel {
    title: String,
    x_desc: String,
    y_desc: String,
    /// A fixed x range (else the data's, padded).
    x_range: Option<Range<f64>>,
    lines: Vec<Line>,
    vlines: Vec<VLine>,
    hlines: Vec<HLine>,
}

/// Panels stacked vertically, under an overall title when there are several.
struct SeriesFigure {
    title: String,
    panels: Vec<Panel>,
}

impl Figure for SeriesFigure {
    fn size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as u32;
        let title = if n > 1 { 40 } else { 0 };
        (WIDTH, n * PANEL_HEIGHT * 4 / (3 + n) + title)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        if self.panels.len() == 1 {
            return draw_panel(root, &self.panels[0]);
        }
        let area = root.titled(&self.title, text(24.0)).drawn()?;
        for (panel, area) in self
            .panels
            .iter()
            .zip(area.split_evenly((self.panels.len(), 1)))
        {
            draw_panel(&area, panel)?;
        }
        Ok(())
    }
}

/// Draws one panel on `area`: title, axes, guides, lines, legend.
fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> anyhow::Result<()> {
    let area = area.titled(&p.title, text(22.0)).drawn()?;
    let data: Vec<(f64, f64)> = p
        .lines
        .iter()
        .flat_map(|l| l.pieces.iter().flatten().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let (mut bx, mut by) = bounds(data.iter().copied());
    if data.is_empty() {
        by = (f64::INFINITY, f64::NEG_INFINITY);
        bx = (f64::INFINITY, f64::NEG_INFINITY);
    }
    for h in &p.hlines {
        by = (by.0.min(h.y), by.1.max(h.y));
    }
    for v in &p.vlines {
        bx = (bx.0.min(v.x), bx.1.max(v.x));
    }
    if by.0.is_nan() || by.1.is_nan() || by.0 > by.1 {
        by = (0.0, 1.0);
    }
    if bx.0.is_nan() || bx.1.is_nan() || bx.0 > bx.1 {
        bx = (0.0, 1.0);
    }
    let x = match &p.x_range {
        Some(r) => r.clone(),
        None => padded(bx, 0.04),
    };
    let mut y = padded(by, 0.08);

    // The legend's entries (one per label), then where it goes.
    let mut entries: Vec<(String, Look)> = Vec::new();
    let labelled = p
        .hlines
        .iter()
        .map(|h| (&h.label, h.look))
        .chain(p.vlines.iter().map(|v| (&v.label, v.look)))
        .chain(p.lines.iter().map(|l| (&l.label, l.look)));
    for (label, look) in labelled {
        if let Some(l) = label {
            if !entries.iter().any(|(m, _)| m == l) {
                entries.push((l.clone(), look));
            }
        }
    }
    let legend = Legend::measure(&area, entries);
    let (w, h) = area.dim_in_pixel();
    let plot = (
        w.saturating_sub(2 * MARGIN + Y_LABELS).max(1),
        h.saturating_sub(2 * MARGIN + X_LABELS).max(1),
    );
    // What the legend should not hide: the lines (densely) and the guides.
    let mut avoid: Vec<(f64, f64)> = Vec::new();
    for l in &p.lines {
        for piece in &l.pieces {
            for pair in piece.windows(2) {
                let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
                avoid.extend((0..8).map(|i| {
                    let t = f64::from(i) / 8.0;
                    (x0 + t * (x1 - x0), y0 + t * (y1 - y0))
                }));
            }
            avoid.extend(piece.last().copied());
        }
    }
    for hl in &p.hlines {
        avoid.extend((0..=60).map(|i| (x.start + (x.end - x.start) * f64::from(i) / 60.0, hl.y)));
    }
    for v in &p.vlines {
        avoid.extend((0..=60).map(|i| (v.x, by.0 + (by.1 - by.0) * f64::from(i) / 60.0)));
    }
    let mut place = legend.place(&avoid, &x, &y, plot);
    if place.1 > 0 && !legend.entries.is_empty() {
        // No free corner: make room above the data for the legend.
        let f = (f64::from(legend.size.1) + 24.0) / f64::from(plot.1);
        if f < 0.6 {
            y.end = y.start + (y.end - y.start) / (1.0 - f);
            place = legend.place(&avoid, &x, &y, plot);
        }
    }
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(x.clone(), y.clone())
        .drawn()?;
    chart
        .configure_mesh()
        .x_desc(p.x_desc.as_str())
        .y_desc(p.y_desc.as_str())
        .label_style(text(15.0))
        .axis_desc_style(text(17.0))
        .bold_line_style(RGBColor(220, 220, 220))
        .light_line_style(RGBColor(244, 244, 244))
        .x_label_formatter(&|v| trim_number(*v))
        .y_label_formatter(&|v| trim_number(*v))
        .draw()
        .drawn()?;
    for hl in &p.hlines {
        draw_polyline(&mut chart, &[(x.start, hl.y), (x.end, hl.y)], hl.look)?;
        if let Some(note) = &hl.note {
            let (v, dy) = if hl.below {
                (VPos::Top, 5)
            } else {
                (VPos::Bottom, -5)
            };
            let style = text(14.0)
                .color(&hl.look.color)
                .pos(Pos::new(HPos::Right, v));
            chart
                .draw_series([
                    EmptyElement::at((x.end, hl.y)) + Text::new(note.clone(), (-8, dy), style)
                ])
                .drawn()?;
        }
    }
    for v in &p.vlines {
        draw_polyline(&mut chart, &[(v.x, y.start), (v.x, y.end)], v.look)?;
    }
    for l in &p.lines {
        for piece in &l.pieces {
            draw_polyline(&mut chart, piece, l.look)?;
        }
    }
    legend.draw(&chart.plotting_area().strip_coord_spec(), place.0)
}

/// A legend: its entries and its size in pixels.
struct Legend {
    entries: Vec<(String, Look)>,
    /// Width and height of the box (px).
    size: (u32, u32),
    /// Height of one entry (px).
    line: u32,
}

/// Width of a legend swatch (px).
const SWATCH: i32 = 34;

impl Legend {
    /// Measures the entries' text on `area`.
    fn measure<DB: DrawingBackend, CT: CoordTranslate>(
        area: &DrawingArea<DB, CT>,
        entries: Vec<(String, Look)>,
    ) -> Legend {
        let style = text(15.0);
        let mut w = 0;
        let mut line = 18;
        for (label, _) in &entries {
            if let Ok((lw, lh)) = area.estimate_text_size(label, &style) {
                w = w.max(lw);
                line = line.max(lh + 6);
            }
        }
        let size = (w + SWATCH as u32 + 28, line * entries.len() as u32 + 14);
        Legend {
            entries,
            size,
            line,
        }
    }

    /// The top-left corners (px, in a plotting area of `plot` pixels) the legend may take:
    /// the corners first, then the middles of the sides.
    fn candidates(&self, plot: (u32, u32)) -> [(i32, i32); 8] {
        let (pw, ph) = (plot.0 as i32, plot.1 as i32);
        let (bw, bh) = (self.size.0 as i32, self.size.1 as i32);
        let (left, right, centre) = (10, pw - bw - 10, (pw - bw) / 2);
        let (top, bottom, middle) = (10, ph - bh - 10, (ph - bh) / 2);
        [
            (right, top),
            (left, top),
            (right, bottom),
            (left, bottom),
            (centre, top),
            (centre, bottom),
            (right, middle),
            (left, middle),
        ]
    }

    /// The candidate corner hiding the fewest of `points` (data coordinates shown as `x` ×
    /// `y` on `plot` pixels) and how many it hides.
    fn place(
        &self,
        points: &[(f64, f64)],
        x: &Range<f64>,
        y: &Range<f64>,
        plot: (u32, u32),
    ) -> ((i32, i32), usize) {
        let (w, h) = (f64::from(plot.0), f64::from(plot.1));
        let px: Vec<(f64, f64)> = points
            .iter()
            .map(|&(u, v)| {
                (
                    (u - x.start) / (x.end - x.start) * w,
                    (y.end - v) / (y.end - y.start) * h,
                )
            })
            .collect();
        let (bw, bh) = (f64::from(self.size.0), f64::from(self.size.1));
        let mut best = ((0, 0), usize::MAX);
        for (cx, cy) in self.candidates(plot) {
            let (x0, y0) = (f64::from(cx) - 6.0, f64::from(cy) - 6.0);
            let n = px
                .iter()
                .filter(|&&(u, v)| u >= x0 && u <= x0 + bw + 12.0 && v >= y0 && v <= y0 + bh + 12.0)
                .count();
            if n < best.1 {
                best = ((cx, cy), n);
            }
        }
        best
    }

    /// Draws the legend with its top-left corner at `at` (pixels of `area`).
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        (x0, y0): (i32, i32),
    ) -> anyhow::Result<()> {
        if self.entries.is_empty() {
            return Ok(());
        }
        let (bw, bh) = (self.size.0 as i32, self.size.1 as i32);
        let line = self.line as i32;
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + bw, y0 + bh)],
            WHITE.mix(0.9).filled(),
        ))
        .drawn()?;
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + bw, y0 + bh)],
            GREY.stroke_width(1),
        ))
        .drawn()?;
        let style = text(15.0).pos(Pos::new(HPos::Left, VPos::Center));
        for (i, (label, look)) in self.entries.iter().enumerate() {
            let cy = y0 + 7 + line * i as i32 + line / 2;
            let (sx0, sx1) = (x0 + 10, x0 + 10 + SWATCH);
            let stroke = look.color.stroke_width(look.width);
            let ends = vec![(sx0, cy), (sx1, cy)];
            match look.dash {
                Some(Dash::Solid) => area.draw(&PathElement::new(ends, stroke)).drawn()?,
                Some(Dash::Dashed) => area
                    .draw(&DashedPathElement::new(ends, 10, 6, stroke))
                    .drawn()?,
                Some(Dash::Dotted) => area
                    .draw(&DashedPathElement::new(ends, 2, 5, stroke))
                    .drawn()?,
                None => {}
            }
            if let Some(m) = look.marker {
                draw_marker(area, ((sx0 + sx1) / 2, cy), m, look.color)?;
            }
            area.draw(&Text::new(label.clone(), (sx1 + 10, cy), style.clone()))
                .drawn()?;
        }
        Ok(())
    }
}

/// `(lo, hi)` widened by `pad` of its span on each side (a unit span if it is empty).
fn padded((lo, hi): (f64, f64), pad: f64) -> Range<f64> {
    let span = hi - lo;
    if !span.is_finite() || span <= 1e-12 * lo.abs().max(1.0) {
        let c = if lo.is_finite() { lo } else { 0.0 };
        let h = 0.05 * c.abs().max(1.0);
        return c - h..c + h;
    }
    lo - pad * span..hi + pad * span
}

/// Strokes a polyline in a look (its dash, width and markers).
fn draw_polyline<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    pts: &[(f64, f64)],
    look: Look,
) -> anyhow::Result<()> {
    let pts: Vec<(f64, f64)> = pts
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let style = look.color.stroke_width(look.width);
    match look.dash {
        Some(Dash::Solid) => {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .drawn()?;
        }
        Some(Dash::Dashed) => {
            chart
                .draw_series(DashedLineSeries::new(pts.iter().copied(), 10, 6, style))
                .drawn()?;
        }
        Some(Dash::Dotted) => {
            chart
                .draw_series(DashedLineSeries::new(pts.iter().copied(), 2, 5, style))
                .drawn()?;
        }
        None => {}
    }
    if let Some(m) = look.marker {
        for &p in &pts {
            draw_marker(chart.plotting_area(), p, m, look.color)?;
        }
    }
    Ok(())
}

/// Draws a marker at `at` on `area` (data or pixel coordinates).
fn draw_marker<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    marker: Marker,
    c: RGBColor,
) -> anyhow::Result<()> {
    match marker {
        Marker::Circle => area
            .draw(&(EmptyElement::at(at) + Circle::new((0, 0), 4, c.filled())))
            .drawn(),
        Marker::Plus => area
            .draw(
                &(EmptyElement::at(at)
                    + PathElement::new(vec![(-7, 0), (7, 0)], c.stroke_width(3))
                    + PathElement::new(vec![(0, -7), (0, 7)], c.stroke_width(3))),
            )
            .drawn(),
        Marker::Diamond => area
            .draw(
                &(EmptyElement::at(at)
                    + PathElement::new(
                        vec![(0, -6), (6, 0), (0, 6), (-6, 0), (0, -6)],
                        c.stroke_width(2),
                    )),
            )
            .drawn(),
    }
}

/// A tick label without trailing zeros.
fn trim_number(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// The dash of a knee kind's name: four-bar (crossed) solid, open dotted, revolute dashed
/// (paper: solid four-bar, dashed revolute).
fn knee_dash(knee: &str) -> Dash {
    let k = knee.to_ascii_lowercase();
    if k.contains("revolute") {
        Dash::Dashed
    } else if k.contains("open") {
        Dash::Dotted
    } else {
        Dash::Solid
    }
}

/// The looks of labelled records: dash by knee, colour by (gait, speed), or by series when
/// they all share one gait and speed.
fn record_looks(series: &[Labelled]) -> Vec<Look> {
    let key = |r: &GaitRecord| (r.gait, (r.speed * 1e4).round() as i64);
    let mut groups: Vec<(u8, i64)> = Vec::new();
    for (_, r) in series {
        if !groups.contains(&key(r)) {
            groups.push(key(r));
        }
    }
    series
        .iter()
        .enumerate()
        .map(|(i, (_, r))| {
            let c = if groups.len() > 1 {
                groups.iter().position(|g| *g == key(r)).unwrap_or(0)
            } else {
                i
            };
            Look {
                color: PALETTE[c % PALETTE.len()],
                dash: Some(knee_dash(&r.knee)),
                width: 2,
                marker: None,
            }
        })
        .collect()
}

/// The pieces of a record's series `f(sample)` against `t / T` (or `t` when `normalised`
/// is false): a new piece at every phase change (an impact); samples where `f` is `None`
/// are gaps.
fn pieces(
    r: &GaitRecord,
    normalised: bool,
    f: impl Fn(&fbknee_core::gait::Sample) -> Option<f64>,
) -> Vec<Vec<(f64, f64)>> {
    let scale = if normalised && r.duration > 0.0 {
        1.0 / r.duration
    } else {
        1.0
    };
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let mut phase = None;
    for s in &r.samples {
        let value = f(s).filter(|v| v.is_finite());
        if phase != Some(s.phase) || value.is_none() {
            if current.len() > 1 {
                out.push(std::mem::take(&mut current));
            }
            current.clear();
        }
        phase = Some(s.phase);
        if let Some(v) = value {
            current.push((s.t * scale, v));
        }
    }
    if current.len() > 1 {
        out.push(current);
    }
    out
}

/// The gaits in the records, for a title: `"gait 1"`, `"gaits 1 and 2"`.
fn gaits_of(series: &[Labelled]) -> String {
    let mut g: Vec<u8> = series.iter().map(|(_, r)| r.gait).collect();
    g.sort_unstable();
    g.dedup();
    match g.as_slice() {
        [one] => format!("gait {one}"),
        _ => format!(
            "gaits {}",
            g.iter()
                .map(u8::to_string)
                .collect::<Vec<_>>()
                .join(" and ")
        ),
    }
}

/// Refuses an empty list of series.
fn non_empty<T>(series: &[T], what: &str) -> anyhow::Result<()> {
    if series.is_empty() {
        return Err(InputError::new(format!("{what}: no series to draw")).into());
    }
    Ok(())
}

/// A time-series figure of one panel: `f(sample)` of every record against `t / T`.
fn time_series(
    series: &[Labelled],
    title: String,
    y_desc: &str,
    f: impl Fn(&fbknee_core::gait::Sample) -> Option<f64>,
) -> anyhow::Result<Panel> {
    non_empty(series, &title)?;
    let looks = record_looks(series);
    let lines = series
        .iter()
        .zip(looks)
        .map(|((label, r), look)| Line {
            label: Some(label.to_string()),
            pieces: pieces(r, true, &f),
            look,
        })
        .collect();
    Ok(Panel {
        title,
        x_desc: "normalised time in the step t / T".into(),
        y_desc: y_desc.into(),
        x_range: Some(-0.02..1.02),
        lines,
        ..Panel::default()
    })
}

/// Writes one panel to `path`.
fn write_panel(path: &Path, panel: Panel) -> anyhow::Result<()> {
    let figure = SeriesFigure {
        title: panel.title.clone(),
        panels: vec![panel],
    };
    render_to_file(path, "--out", &figure)
}

/// The vertical ground reaction of a double-support sample or a single-support one: the sum
/// over the contacts.
fn vertical_force(s: &fbknee_core::gait::Sample) -> Option<f64> {
    match s.reaction.len() {
        3 => Some(s.reaction[1]),
        4 => Some(s.reaction[1] + s.reaction[3]),
        _ => None,
    }
}

/// Paper Fig. 14: the vertical ground reaction (the sum over the contacts in double
/// support) against `t / T`.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn vertical_reaction(path: &Path, series: &[Labelled]) -> anyhow::Result<()> {
    let title = format!(
        "Vertical ground reaction, {} (cf. paper Fig. 14)",
        gaits_of_or_empty(series)
    );
    let panel = time_series(
        series,
        title,
        "vertical ground reaction F_y (N)",
        vertical_force,
    )?;
    write_panel(path, panel)
}

/// `gaits_of`, or nothing for no series (the error is raised later).
fn gaits_of_or_empty(series: &[Labelled]) -> String {
    if series.is_empty() {
        String::new()
    } else {
        gaits_of(series)
    }
}

/// Paper Fig. 15: the ZMP of the flat stance foot, relative to its ankle, against `t / T`
/// (single support only: in double support the feet pivot on their heel and toe), with the
/// foot's limits `-l_p` (heel) and `L_p - l_p` (toe) dashed.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn zmp(path: &Path, series: &[Labelled], foot: &Foot) -> anyhow::Result<()> {
    let title = format!(
        "ZMP of the stance foot in single support, {} (cf. paper Fig. 15)",
        gaits_of_or_empty(series)
    );
    let mut panel = time_series(series, title, "ZMP x from the stance ankle (m)", |s| {
        s.zmp_x
    })?;
    let limit = Look {
        color: RED,
        dash: Some(Dash::Dashed),
        width: 2,
        marker: None,
    };
    let heel = -foot.heel_to_ankle;
    let toe = foot.length - foot.heel_to_ankle;
    panel.hlines = vec![
        HLine {
            y: toe,
            label: Some("limits of the foot".into()),
            note: Some(format!("toe: L_p − l_p = {toe:.3} m")),
            below: false,
            look: limit,
        },
        HLine {
            y: heel,
            label: None,
            note: Some(format!("heel: −l_p = {heel:.3} m")),
            below: true,
            look: limit,
        },
    ];
    write_panel(path, panel)
}

/// Paper Fig. 16: the hip height `y_hip` against `t / T`.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn hip_height(path: &Path, series: &[Labelled]) -> anyhow::Result<()> {
    let title = format!(
        "Hip height, {} (cf. paper Fig. 16)",
        gaits_of_or_empty(series)
    );
    let panel = time_series(series, title, "hip height y_hip (m)", |s| Some(s.hip[1]))?;
    write_panel(path, panel)
}

/// Paper Fig. 17: the height of the centre of mass against `t / T`.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn com_height(path: &Path, series: &[Labelled]) -> anyhow::Result<()> {
    let title = format!(
        "Height of the centre of mass, {} (cf. paper Fig. 17)",
        gaits_of_or_empty(series)
    );
    let panel = time_series(series, title, "CoM height y_G (m)", |s| Some(s.com[1]))?;
    write_panel(path, panel)
}

/// Paper Fig. 19: the potential energy against time (s), with the end of each record's
/// double support (gait 2) marked by a vertical dotted line in its colour.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn potential_energy(path: &Path, series: &[Labelled]) -> anyhow::Result<()> {
    let title = format!(
        "Potential energy during a step, {} (cf. paper Fig. 19)",
        gaits_of_or_empty(series)
    );
    non_empty(series, &title)?;
    let looks = record_looks(series);
    let mut panel = Panel {
        title,
        x_desc: "time in the step t (s)".into(),
        y_desc: "potential energy (J)".into(),
        ..Panel::default()
    };
    for ((label, r), look) in series.iter().zip(looks) {
        panel.lines.push(Line {
            label: Some(label.to_string()),
            pieces: pieces(r, false, |s| Some(s.potential)),
            look,
        });
    }
    panel.vlines = ds_ends(series, false);
    write_panel(path, panel)
}

/// The ends of the records' double supports (gait 2), at `t_DS / T` when `normalised`
/// (else in seconds), dotted in each record's colour.
fn ds_ends(series: &[Labelled], normalised: bool) -> Vec<VLine> {
    series
        .iter()
        .zip(record_looks(series))
        .filter(|((_, r), _)| r.duration_ds > 0.0 && r.duration > 0.0)
        .map(|((_, r), look)| VLine {
            x: if normalised {
                r.duration_ds / r.duration
            } else {
                r.duration_ds
            },
            label: Some("end of double support (dotted, the series' colour)".into()),
            look: Look {
                dash: Some(Dash::Dotted),
                ..look
            },
        })
        .collect()
}

/// Paper Fig. 20: the centre of mass against `t / T`, two panels: horizontal position (in
/// the step's frame, the single-support stance ankle at `x = 0`) and height.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn com_position(path: &Path, series: &[Labelled]) -> anyhow::Result<()> {
    let gaits = gaits_of_or_empty(series);
    let title = format!("Centre of mass during a step, {gaits} (cf. paper Fig. 20)");
    non_empty(series, &title)?;
    let x = time_series(
        series,
        "Horizontal position of the CoM".into(),
        "CoM x_G from the stance ankle (m)",
        |s| Some(s.com[0]),
    )?;
    let y = time_series(
        series,
        "Height of the CoM".into(),
        "CoM height y_G (m)",
        |s| Some(s.com[1]),
    )?;
    let (mut x, mut y) = (x, y);
    x.vlines = ds_ends(series, true);
    y.vlines = ds_ends(series, true);
    let figure = SeriesFigure {
        title,
        panels: vec![x, y],
    };
    render_to_file(path, "--out", &figure)
}

/// Paper Figs. 13 and 18: `C_W` against the walking speed, one line with markers per
/// series `(label, [(speed in km/h, C_W)])`. Points that are not finite (failed runs) are
/// left out; the points are joined in speed order.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn cost_vs_speed(path: &Path, title: &str, series: &[CostSeries]) -> anyhow::Result<()> {
    non_empty(series, title)?;
    let mut panel = Panel {
        title: title.into(),
        x_desc: "walking speed (km/h)".into(),
        y_desc: "energy criterion C_W ((N m)² s / m)".into(),
        ..Panel::default()
    };
    for (i, (label, pts)) in series.iter().enumerate() {
        let mut pts: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        panel.lines.push(Line {
            label: Some(label.to_string()),
            pieces: vec![pts],
            look: Look {
                color: PALETTE[i % PALETTE.len()],
                dash: Some(knee_dash(label)),
                width: 2,
                marker: Some(Marker::Circle),
            },
        });
    }
    write_panel(path, panel)
}

/// Paper Fig. 21: the parts of `C_W` spent in double support (`+` markers) and in single
/// support (diamonds) against the walking speed, per series `(label, [(speed in km/h,
/// C_W in double support, C_W in single support)])`.
#[allow(dead_code)] // called by `fbknee reproduce`
pub fn ds_vs_ss(path: &Path, series: &[PartsSeries]) -> anyhow::Result<()> {
    let title = "Energy of double support (+) and single support (◇) (cf. paper Fig. 21)";
    non_empty(series, title)?;
    let mut panel = Panel {
        title: title.into(),
        x_desc: "walking speed (km/h)".into(),
        y_desc: "part of C_W ((N m)² s / m)".into(),
        ..Panel::default()
    };
    for (i, (label, pts)) in series.iter().enumerate() {
        let mut pts: Vec<(f64, f64, f64)> =
            pts.iter().copied().filter(|p| p.0.is_finite()).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let color = PALETTE[i % PALETTE.len()];
        for (part, marker, get) in [
            ("double support", Marker::Plus, 1usize),
            ("single support", Marker::Diamond, 2usize),
        ] {
            let line: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.0, if get == 1 { p.1 } else { p.2 }))
                .filter(|(_, y)| y.is_finite())
                .collect();
            panel.lines.push(Line {
                label: Some(format!("{label}: {part}")),
                pieces: vec![line],
                look: Look {
                    color,
                    dash: None,
                    width: 2,
                    marker: Some(marker),
                },
            });
        }
    }
    write_panel(path, panel)
}

/// `fbknee codesign`: the transmission factor of both knees over the gait (`mu_of` gives
/// `(t / T, mu_1, mu_2)` per sample, the core's rule), one colour per record, knee 1 solid
/// and knee 2 dashed, with the `mu_min` limit.
pub fn transmission(
    path: &Path,
    series: &[Labelled],
    mu_min: f64,
    mu_of: impl Fn(&GaitRecord) -> Vec<(f64, f64, f64)>,
) -> anyhow::Result<()> {
    let title = format!(
        "Transmission factor μ over the step, {}",
        gaits_of_or_empty(series)
    );
    non_empty(series, &title)?;
    let mut panel = Panel {
        title,
        x_desc: "normalised time in the step t / T".into(),
        y_desc: "transmission factor μ = |sin β|".into(),
        x_range: Some(-0.02..1.02),
        ..Panel::default()
    };
    for (i, (label, r)) in series.iter().enumerate() {
        let pts = mu_of(r);
        for (k, dash) in [(1, Dash::Solid), (2, Dash::Dashed)] {
            panel.lines.push(Line {
                label: Some(format!("{label}, knee {k}")),
                pieces: vec![pts
                    .iter()
                    .map(|p| (p.0, if k == 1 { p.1 } else { p.2 }))
                    .collect()],
                look: Look {
                    color: PALETTE[i % PALETTE.len()],
                    dash: Some(dash),
                    width: 2,
                    marker: None,
                },
            });
        }
    }
    panel.hlines = vec![HLine {
        y: mu_min,
        label: Some("μ_min".into()),
        note: Some(format!("μ_min = {mu_min}")),
        below: true,
        look: Look {
            color: RED,
            dash: Some(Dash::Dotted),
            width: 2,
            marker: None,
        },
    }];
    write_panel(path, panel)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fbknee_core::gait::{initial::initial_guess, Gait, GaitKind};
    use fbknee_core::{KneeKind, Model};

    /// The record of the built-in start of a gait (quick, not optimised).
    pub(crate) fn start_record(kind: GaitKind, knee: KneeKind) -> GaitRecord {
        let model = Model::with_knee(knee);
        let gait = Gait::new(&model, kind, 2.2 / 3.6).unwrap();
        let p = initial_guess(&gait).unwrap();
        gait.evaluate(&p, true).unwrap().record.unwrap()
    }

    fn check_written(path: &Path) {
        let len = std::fs::metadata(path).unwrap().len();
        assert!(len > 1000, "{} is only {len} bytes", path.display());
    }

    #[test]
    fn every_figure_writes_svg_and_png() {
        let dir = std::env::temp_dir().join(format!("fbknee-figures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let g1 = start_record(GaitKind::One, KneeKind::Crossed);
        let g1r = start_record(GaitKind::One, KneeKind::Revolute);
        let g2 = start_record(GaitKind::Two, KneeKind::Crossed);
        let series: Vec<Labelled> = vec![
            ("gait 1 crossed", &g1),
            ("gait 1 revolute", &g1r),
            ("gait 2 crossed", &g2),
        ];
        let foot = Model::default().foot;
        let costs = vec![
            ("crossed", vec![(1.0, 40.0), (2.2, 30.0), (3.0, f64::NAN)]),
            ("revolute", vec![(2.2, 35.0), (1.0, 45.0)]),
        ];
        let parts = vec![("crossed", vec![(1.0, 20.0, 10.0), (2.2, 25.0, 12.0)])];
        for ext in ["svg", "png"] {
            let p = |name: &str| dir.join(format!("{name}.{ext}"));
            vertical_reaction(&p("fig14"), &series).unwrap();
            zmp(&p("fig15"), &series, &foot).unwrap();
            hip_height(&p("fig16"), &series).unwrap();
            com_height(&p("fig17"), &series).unwrap();
            potential_energy(&p("fig19"), &series).unwrap();
            com_position(&p("fig20"), &series[2..]).unwrap();
            cost_vs_speed(&p("fig13"), "C_W, gait 1", &costs).unwrap();
            ds_vs_ss(&p("fig21"), &parts).unwrap();
            for name in [
                "fig13", "fig14", "fig15", "fig16", "fig17", "fig19", "fig20", "fig21",
            ] {
                check_written(&p(name));
            }
        }
        let svg = std::fs::read_to_string(dir.join("fig15.svg")).unwrap();
        assert!(svg.contains("paper Fig. 15") && svg.contains("gait 1 revolute"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn figures_refuse_no_series_and_unknown_types() {
        let dir = std::env::temp_dir();
        assert!(hip_height(&dir.join("x.svg"), &[]).is_err());
        assert!(cost_vs_speed(&dir.join("x.svg"), "t", &[]).is_err());
        let g1 = start_record(GaitKind::One, KneeKind::Crossed);
        let e = hip_height(&dir.join("x.pdf"), &[("a", &g1)]).unwrap_err();
        assert!(e.downcast_ref::<InputError>().is_some(), "{e}");
    }

    #[test]
    fn pieces_split_at_phase_changes() {
        let g2 = start_record(GaitKind::Two, KneeKind::Crossed);
        let p = pieces(&g2, true, |s| Some(s.potential));
        assert_eq!(p.len(), 2, "double support, then single support");
        let last = p[1].last().unwrap();
        assert!((last.0 - 1.0).abs() < 1e-9);
        let z = pieces(&g2, true, |s| s.zmp_x);
        assert_eq!(z.len(), 1, "no ZMP of a flat foot in double support");
    }
}
