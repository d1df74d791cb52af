//! The figures of `fbknee fourbar`: [`KinematicsFigure`] (three panels, the counterparts
//! of paper Figs. 4, 6 and 8) and [`PosturesFigure`] (six postures, paper Fig. 7).
//!
//! Every drawing of the linkage is in the shin frame (shin axis vertical, AB horizontal,
//! B anterior, to the right) with A at the origin, in millimetres, at equal axis scale.

use std::f64::consts::PI;
use std::ops::Range;

use fbknee_core::kinematics::fourbar::FourBarPose;
use fbknee_core::math::{u, v, wrap_angle, Vec2};
use fbknee_core::{FourBar, SingularityKind};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{grid, nearest_turn, sample, sample_near, sweep, Analysis, Sample};
use crate::plot::colors::{BLUE, DARK, GREEN, GREY, ORANGE, RED};
use crate::plot::{bounds, equal_aspect, legend_place, legend_size, text, Drawn, Figure};

/// A chart with `f64` axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Margin of every chart inside its panel (px).
const MARGIN: u32 = 14;
/// Height of the x label area (px).
const X_LABELS: u32 = 50;
/// Width of the y label area (px).
const Y_LABELS: u32 = 66;
/// Length of the shin and thigh axis stubs drawn above and below the knee (m).
const STUB: f64 = 0.018;

/// Paper Figs. 4, 6 and 8 side by side for one knee.
pub struct KinematicsFigure {
    /// The knee.
    analysis: Analysis,
    /// The whole turn, every 0.25°, split where the knee does not assemble.
    full: Vec<Vec<Sample>>,
    /// The joint range, every 0.5°.
    joint: Vec<Vec<Sample>>,
    /// The numbered postures of [`PosturesFigure`], marked on the theta(alpha) panel.
    postures: Vec<Posture>,
}

/// Six postures of the linkage along theta(alpha) (paper Fig. 7).
pub struct PosturesFigure {
    /// The knee.
    analysis: Analysis,
    /// The six postures, in order along the theta(alpha) loop.
    postures: Vec<Posture>,
}

/// One posture to draw: the solved knee and what is special about it.
#[derive(Debug, Clone)]
struct Posture {
    /// The solved knee.
    sample: Sample,
    /// `motor dead point` or `assembly limit` when the posture is singular.
    note: Option<&'static str>,
}

impl KinematicsFigure {
    /// The figure of an analysed knee.
    pub fn new(analysis: &Analysis) -> Self {
        let fb = &analysis.fb;
        let (j0, j1) = analysis.joint;
        KinematicsFigure {
            analysis: analysis.clone(),
            full: sweep(fb, &grid(-PI, PI, 0.25, false)),
            joint: sweep(fb, &grid(j0, j1, 0.5, false)),
            postures: postures(analysis),
        }
    }

    /// Paper Fig. 4: the ICR path over the joint range, relative to A, with the linkage at
    /// both ends of the range and the bar lines meeting at the ICR.
    fn icr_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let an = &self.analysis;
        let fb = &an.fb;
        let (j0, j1) = (an.joint.0.to_degrees(), an.joint.1.to_degrees());
        let area = area
            .titled(
                "ICR relative to A, shin frame (cf. paper Fig. 4)",
                text(18.0),
            )
            .drawn()?;
        let reach = 3.0 * (fb.a + fb.b + fb.c + fb.d);
        let near = |p: &Vec2| p.norm() < reach;
        let first = self.joint.first().and_then(|r| r.first());
        let last = self.joint.last().and_then(|r| r.last());
        let shown: Vec<&Sample> = [first, last].into_iter().flatten().collect();
        let mut pts: Vec<(f64, f64)> = self
            .joint
            .iter()
            .flatten()
            .filter_map(|s| s.icr.filter(near).map(mm))
            .collect();
        for s in &shown {
            pts.extend(
                linkage_points(fb, &s.pose)
                    .into_iter()
                    .map(|p| mm(rel_a(&s.pose, p))),
            );
        }
        let (bx, by) = bounds(pts.iter().copied());
        let (x, y) = equal_aspect(bx, by, 0.08, plot_px(&area).0, plot_px(&area).1);
        // What the legend must not hide: the path and every bar, densely.
        for s in &shown {
            pts.extend(linkage_outline(fb, &s.pose));
        }
        let mut names: Vec<String> = Vec::new();
        let mut chart = chart_on(&area, x, y)?;
        mesh(&mut chart, "x along AB (mm)", "y along the shin axis (mm)")?;

        let styles = [
            (1.0, format!("linkage at θ = {j0:.0}°")),
            (0.4, format!("linkage at θ = {j1:.0}°")),
        ];
        for (s, (alpha, label)) in shown.iter().zip(styles) {
            draw_linkage(&mut chart, fb, &s.pose, alpha, alpha >= 1.0)?;
            if let Some(icr) = s.icr.filter(near) {
                // The bars' lines meet at the ICR.
                let guide = GREY.mix(0.8 * alpha).stroke_width(1);
                for (base, end) in bar_ends(fb, &s.pose) {
                    let (from, to) = (mm(rel_a(&s.pose, base)), mm(icr));
                    if (icr - rel_a(&s.pose, end)).norm() > 1e-6 {
                        chart
                            .draw_series(DashedLineSeries::new([from, to], 4, 4, guide))
                            .drawn()?;
                    }
                }
                chart
                    .draw_series([Circle::new(mm(icr), 5, RED.mix(alpha).filled())])
                    .drawn()?
                    .label(named(&mut names, label))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], DARK.mix(alpha).stroke_width(3))
                    });
                chart
                    .draw_series([EmptyElement::at(mm(icr))
                        + Text::new(
                            format!("ICR at {:.0}°", s.theta.to_degrees()),
                            if alpha >= 1.0 { (8, -20) } else { (-30, 10) },
                            text(14.0).color(&RED.mix(alpha.max(0.7))),
                        )])
                    .drawn()?;
            }
        }
        let path_style = BLUE.stroke_width(2);
        let mut labelled = false;
        for run in &self.joint {
            for piece in split_where(run, |s| s.icr.filter(near).is_none()) {
                let line = piece.iter().filter_map(|s| s.icr.map(mm));
                let series = chart
                    .draw_series(LineSeries::new(line, path_style))
                    .drawn()?;
                if !labelled {
                    series
                        .label(named(
                            &mut names,
                            format!("ICR path, θ = {j0:.0}…{j1:.0}° (run.limits)"),
                        ))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 22, y)], path_style)
                        });
                    labelled = true;
                }
            }
        }
        // Dots every 10° of flexion along the path.
        let dots = self.joint.iter().flatten().filter(|s| {
            let d = s.theta.to_degrees();
            (d / 10.0 - (d / 10.0).round()).abs() < 1e-6
        });
        chart
            .draw_series(
                dots.filter_map(|s| s.icr.filter(near))
                    .map(|p| Circle::new(mm(p), 3, BLUE.filled())),
            )
            .drawn()?
            .label(named(&mut names, "ICR every 10° of flexion".into()))
            .legend(|(x, y)| Circle::new((x + 11, y), 3, BLUE.filled()));
        legend(&mut chart, &pts, &names)
    }

    /// Paper Fig. 6: theta against the motor angle over the whole turn, the usable range
    /// thicker, singular points and the numbered postures marked.
    fn io_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let an = &self.analysis;
        let area = area
            .titled("Input–output function θ(α) (cf. paper Fig. 6)", text(18.0))
            .drawn()?;
        let all: Vec<&Sample> = self.full.iter().flatten().collect();
        let (ax, _) = bounds(all.iter().map(|s| (s.alpha.to_degrees(), 0.0)));
        let pad = 0.06 * (ax.1 - ax.0).max(1.0);
        let mut chart = chart_on(&area, ax.0 - pad..ax.1 + pad, -190.0..190.0)?;
        mesh(
            &mut chart,
            &format!("motor angle α (deg), {}", motor_symbol(&an.fb)),
            "flexion θ (deg)",
        )?;
        let thin = GREY.stroke_width(1);
        let thick = BLUE.stroke_width(2);
        let mut labels = [false; 2];
        let mut names: Vec<String> = Vec::new();
        let mut pts: Vec<(f64, f64)> = all
            .iter()
            .map(|s| (s.alpha.to_degrees(), s.theta.to_degrees()))
            .collect();
        for run in &self.full {
            let line = run
                .iter()
                .map(|s| (s.alpha.to_degrees(), s.theta.to_degrees()));
            let series = chart.draw_series(LineSeries::new(line, thin)).drawn()?;
            if !labels[0] {
                series
                    .label(named(&mut names, "whole turn, where it assembles".into()))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], thin));
                labels[0] = true;
            }
            let (lo, hi) = an.usable;
            for piece in split_where(run, |s| s.theta <= lo || s.theta >= hi) {
                let line = piece
                    .iter()
                    .map(|s| (s.alpha.to_degrees(), s.theta.to_degrees()));
                let series = chart.draw_series(LineSeries::new(line, thick)).drawn()?;
                if !labels[1] {
                    series
                        .label(named(
                            &mut names,
                            format!(
                                "usable range {:.1}°…{:.1}°",
                                lo.to_degrees(),
                                hi.to_degrees()
                            ),
                        ))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], thick));
                    labels[1] = true;
                }
            }
        }
        self.singular_markers(&mut chart, &mut names, |s| {
            (s.alpha.to_degrees(), s.theta.to_degrees())
        })?;
        for (i, p) in self.postures.iter().enumerate() {
            let alpha = self.aligned_alpha(&p.sample);
            let at = (alpha.to_degrees(), p.sample.theta.to_degrees());
            pts.push(at);
            let series = chart
                .draw_series([EmptyElement::at(at)
                    + Circle::new((0, 0), 6, GREEN.stroke_width(2))
                    + Text::new(format!("{}", i + 1), (9, -4), text(14.0).color(&GREEN))])
                .drawn()?;
            if i == 0 {
                series
                    .label(named(&mut names, "postures 1–6 (--postures)".into()))
                    .legend(|(x, y)| Circle::new((x + 11, y), 5, GREEN.stroke_width(2)));
            }
        }
        legend(&mut chart, &pts, &names)
    }

    /// Paper Fig. 8: mu against theta over the whole turn, the `mu_min` limit dashed, the
    /// joint range shaded, singular points marked.
    fn mu_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let an = &self.analysis;
        let area = area
            .titled(
                "Transmission factor μ = |sin β| (cf. paper Fig. 8)",
                text(18.0),
            )
            .drawn()?;
        let mut chart = chart_on(&area, -180.0..180.0, 0.0..1.2)?;
        let mut names: Vec<String> = Vec::new();
        let mut pts: Vec<(f64, f64)> = self
            .full
            .iter()
            .flatten()
            .map(|s| (s.theta.to_degrees(), s.mu))
            .collect();
        pts.extend((-36..=36).map(|i| (5.0 * f64::from(i), an.mu_min)));
        mesh(&mut chart, "flexion θ (deg)", "transmission factor μ")?;
        let (j0, j1) = (an.joint.0.to_degrees(), an.joint.1.to_degrees());
        let band = GREY.mix(0.18).filled();
        chart
            .draw_series([Rectangle::new([(j0, 0.0), (j1, 1.2)], band)])
            .drawn()?
            .label(named(
                &mut names,
                format!("joint range {j0:.0}…{j1:.0}° (run.limits)"),
            ))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 22, y + 6)], band));
        let line = BLUE.stroke_width(2);
        let mut labelled = false;
        for run in &self.full {
            let pts = run.iter().map(|s| (s.theta.to_degrees(), s.mu));
            let series = chart.draw_series(LineSeries::new(pts, line)).drawn()?;
            if !labelled {
                series
                    .label(named(&mut names, "μ(θ)".into()))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], line));
                labelled = true;
            }
        }
        let limit = RED.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(-180.0, an.mu_min), (180.0, an.mu_min)],
                8,
                5,
                limit,
            ))
            .drawn()?
            .label(named(
                &mut names,
                format!("μ_min = {} (run.mu_min)", an.mu_min),
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], limit));
        self.singular_markers(&mut chart, &mut names, |s| (s.theta.to_degrees(), s.mu))?;
        legend(&mut chart, &pts, &names)
    }

    /// Marks the singular configurations at `at(sample)`, with a legend entry per kind.
    fn singular_markers<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        names: &mut Vec<String>,
        at: impl Fn(&Sample) -> (f64, f64),
    ) -> anyhow::Result<()> {
        let mut seen = [false; 2];
        for (s, near) in &self.analysis.singular {
            let Some(mut n) = *near else { continue };
            n.alpha = self.aligned_alpha(&n);
            let p = at(&n);
            let label = Text::new(
                format!("{:.1}°", s.theta.to_degrees()),
                (8, -20),
                text(14.0).color(&RED),
            );
            let (k, name) = match s.kind {
                SingularityKind::MotorDeadPoint => (0, "motor dead point"),
                SingularityKind::AssemblyLimit => (1, "assembly limit"),
            };
            let series = if k == 0 {
                chart
                    .draw_series([EmptyElement::at(p)
                        + Circle::new((0, 0), 6, RED.filled())
                        + label])
                    .drawn()?
            } else {
                chart
                    .draw_series([EmptyElement::at(p)
                        + Cross::new((0, 0), 6, RED.stroke_width(3))
                        + label])
                    .drawn()?
            };
            if !seen[k] {
                seen[k] = true;
                if k == 0 {
                    series
                        .label(named(names, name.into()))
                        .legend(|(x, y)| Circle::new((x + 11, y), 5, RED.filled()));
                } else {
                    series
                        .label(named(names, name.into()))
                        .legend(|(x, y)| Cross::new((x + 11, y), 5, RED.stroke_width(3)));
                }
            }
        }
        Ok(())
    }

    /// The sample's motor angle shifted by whole turns onto the plotted curve.
    fn aligned_alpha(&self, s: &Sample) -> f64 {
        self.full
            .iter()
            .flatten()
            .min_by(|a, b| {
                (a.theta - s.theta)
                    .abs()
                    .total_cmp(&(b.theta - s.theta).abs())
            })
            .map_or(s.alpha, |c| nearest_turn(s.alpha, c.alpha))
    }
}

impl Figure for KinematicsFigure {
    fn size(&self) -> (u32, u32) {
        (1950, 680)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let area = root
            .titled(&figure_title(&self.analysis), text(24.0))
            .drawn()?;
        let panels = area.split_evenly((1, 3));
        self.icr_panel(&panels[0])?;
        self.io_panel(&panels[1])?;
        self.mu_panel(&panels[2])
    }
}

impl PosturesFigure {
    /// The figure of an analysed knee.
    pub fn new(analysis: &Analysis) -> Self {
        PosturesFigure {
            analysis: analysis.clone(),
            postures: postures(analysis),
        }
    }
}

impl Figure for PosturesFigure {
    fn size(&self) -> (u32, u32) {
        (1500, 1060)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let fb = &self.analysis.fb;
        let title = format!(
            "{} — six postures along θ(α) (cf. paper Fig. 7)",
            figure_title(&self.analysis)
        );
        let area = root.titled(&title, text(24.0)).drawn()?;
        let (h, _) = (area.dim_in_pixel().1, ());
        let (area, footer) = area.split_vertically(h.saturating_sub(34));
        let key = format!(
            "black: shin (bar AB, axis below K_s);  blue: thigh (bar CD, axis above K_t);  \
             orange: {:.0} mm bar at B;  green: {:.0} mm bar at A;  \
             red arc: flexion θ from the shin's direction (dotted)",
            1e3 * fb.b,
            1e3 * fb.d
        );
        footer
            .draw_text(&key, &text(16.0), (MARGIN as i32, 8))
            .drawn()?;
        let panels = area.split_evenly((2, 3));
        let titled: Vec<_> = panels
            .iter()
            .zip(&self.postures)
            .enumerate()
            .map(|(i, (panel, p))| {
                let s = &p.sample;
                let note = p.note.map(|n| format!(" ({n})")).unwrap_or_default();
                let t = format!(
                    "{}: θ = {:.1}°, α = {:.1}°, μ = {:.2}{note}",
                    i + 1,
                    s.theta.to_degrees(),
                    s.alpha.to_degrees(),
                    s.mu
                );
                panel.titled(&t, text(18.0)).drawn()
            })
            .collect::<anyhow::Result<_>>()?;
        // One scale for all six panels.
        let pts = self.postures.iter().flat_map(|p| {
            linkage_points(fb, &p.sample.pose)
                .into_iter()
                .map(|q| mm(rel_a(&p.sample.pose, q)))
                .collect::<Vec<_>>()
        });
        let (bx, by) = bounds(pts);
        let Some(first) = titled.first() else {
            return Ok(());
        };
        let (w, h) = plot_px(first);
        let (x, y) = equal_aspect(bx, by, 0.06, w, h);
        for (area, p) in titled.iter().zip(&self.postures) {
            let mut chart = chart_on(area, x.clone(), y.clone())?;
            mesh(&mut chart, "x along AB (mm)", "y along the shin axis (mm)")?;
            draw_linkage(&mut chart, fb, &p.sample.pose, 1.0, true)?;
        }
        Ok(())
    }
}

/// `"Crossed four-bar knee (a, b, c, d = ...), motor shin_b"`.
fn figure_title(an: &Analysis) -> String {
    let fb = &an.fb;
    let kind = an.kind.name();
    let mut k = kind.to_string();
    if let Some(c) = k.get_mut(0..1) {
        c.make_ascii_uppercase();
    }
    format!(
        "{k} four-bar knee: a = {:.1}, b = {:.1}, c = {:.1}, d = {:.1} mm; motor {}",
        1e3 * fb.a,
        1e3 * fb.b,
        1e3 * fb.c,
        1e3 * fb.d,
        fb.motor.name()
    )
}

/// The motor angle in symbols, for an axis label.
fn motor_symbol(fb: &FourBar) -> &'static str {
    use fbknee_core::MotorPlace as M;
    match fb.motor {
        M::ShinB => "q_bc − q_shin",
        M::ShinA => "q_ad − q_shin",
        M::ThighC => "bar at C − q_thigh",
        M::ThighD => "bar at D − q_thigh",
        M::Flexion => "= θ",
    }
}

/// Six postures following the theta(alpha) loop: the lower end of the usable range, its
/// middle below and above full extension, full extension, the upper end, and the middle of
/// the rest of the turn. Ends at singular angles are the singular postures themselves (at
/// an assembly limit, as close as the knee assembles). Postures where the knee does not
/// assemble are left out.
fn postures(an: &Analysis) -> Vec<Posture> {
    let (lo, hi) = an.usable;
    let thetas = if lo <= -PI + 1e-9 && hi >= PI - 1e-9 {
        [-120.0f64, -60.0, 0.0, 60.0, 120.0, 180.0].map(f64::to_radians)
    } else {
        [
            lo,
            0.5 * lo,
            0.0,
            0.5 * hi,
            hi,
            wrap_angle(0.5 * (lo + hi) + PI),
        ]
    };
    thetas
        .into_iter()
        .filter_map(|t| {
            let note = an
                .singular
                .iter()
                .find(|(s, _)| (s.theta - t).abs() < 1e-9)
                .map(|(s, _)| match s.kind {
                    SingularityKind::MotorDeadPoint => "motor dead point",
                    SingularityKind::AssemblyLimit => "assembly limit",
                });
            let s = if note.is_some() {
                sample_near(&an.fb, t)
            } else {
                sample(&an.fb, t)
            };
            s.map(|sample| Posture { sample, note })
        })
        .collect()
}

/// Splits a run into maximal pieces of consecutive samples for which `gap` is false.
fn split_where(run: &[Sample], gap: impl Fn(&Sample) -> bool) -> Vec<&[Sample]> {
    run.split(|s| gap(s)).filter(|p| p.len() > 1).collect()
}

/// A point relative to A (shin frame).
fn rel_a(p: &FourBarPose, q: Vec2) -> Vec2 {
    q - p.a_point
}

/// A point in metres as plot coordinates in millimetres.
fn mm(p: Vec2) -> (f64, f64) {
    (1e3 * p.x, 1e3 * p.y)
}

/// `(base, free end)` of the two moving bars: the `b` bar at B and the `d` bar at A.
fn bar_ends(fb: &FourBar, p: &FourBarPose) -> [(Vec2, Vec2); 2] {
    [
        (p.b_point, p.b_point + v(p.phi_b) * fb.b),
        (p.a_point, p.a_point + v(p.phi_d) * fb.d),
    ]
}

/// K_s, the midpoint of AB.
fn k_s(p: &FourBarPose) -> Vec2 {
    0.5 * (p.a_point + p.b_point)
}

/// Every point a drawing of the linkage touches (shin frame, metres).
fn linkage_points(fb: &FourBar, p: &FourBarPose) -> Vec<Vec2> {
    let [(_, xb), (_, xd)] = bar_ends(fb, p);
    vec![
        p.a_point,
        p.b_point,
        p.c_point,
        p.d_point,
        xb,
        xd,
        k_s(p) - v(0.0) * STUB,
        p.k_t + v(p.theta) * STUB,
    ]
}

/// Draws the linkage at a pose, relative to A: the shin (bar AB and a stub of its axis),
/// the thigh (bar CD and a stub of its axis), the `b` bar (orange) and the `d` bar
/// (green), the joints, and, with `labels`, the letters A B C D. `alpha` fades it.
fn draw_linkage<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    fb: &FourBar,
    p: &FourBarPose,
    alpha: f64,
    labels: bool,
) -> anyhow::Result<()> {
    let at = |q: Vec2| mm(rel_a(p, q));
    let shin = DARK.mix(alpha);
    let thigh = BLUE.mix(alpha);
    let seg = |a: Vec2, b: Vec2, c: ShapeStyle| PathElement::new(vec![at(a), at(b)], c);
    let ks = k_s(p);
    let axis_style = |c: RGBAColor| c.stroke_width(2);
    chart
        .draw_series([
            seg(ks, ks - v(0.0) * STUB, axis_style(shin)),
            seg(p.k_t, p.k_t + v(p.theta) * STUB, axis_style(thigh)),
            seg(p.a_point, p.b_point, shin.stroke_width(5)),
            seg(p.c_point, p.d_point, thigh.stroke_width(5)),
        ])
        .drawn()?;
    let [(b0, b1), (d0, d1)] = bar_ends(fb, p);
    chart
        .draw_series([
            seg(b0, b1, ORANGE.mix(alpha).stroke_width(3)),
            seg(d0, d1, GREEN.mix(alpha).stroke_width(3)),
        ])
        .drawn()?;
    if labels && p.theta.abs() > 2f64.to_radians() {
        // The flexion: from the shin's direction (dotted, at K_t) to the thigh axis.
        let reference = GREY.mix(alpha).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                [at(p.k_t), at(p.k_t + v(0.0) * STUB)],
                3,
                3,
                reference,
            ))
            .drawn()?;
        let r = 0.6 * STUB;
        let arc = (0..=24).map(|i| at(p.k_t + v(p.theta * f64::from(i) / 24.0) * r));
        chart
            .draw_series(LineSeries::new(arc, RED.mix(alpha).stroke_width(2)))
            .drawn()?;
        let mid = p.k_t + v(0.5 * p.theta) * (0.6 * STUB);
        let red = RED.mix(alpha);
        let style = text(16.0)
            .color(&red)
            .pos(Pos::new(HPos::Center, VPos::Center));
        let d = v(0.5 * p.theta) * 14.0;
        chart
            .draw_series([
                EmptyElement::at(at(mid)) + Text::new("θ", (d.x as i32, -d.y as i32), style)
            ])
            .drawn()?;
    }
    let joints = [p.a_point, p.b_point, p.c_point, p.d_point];
    chart
        .draw_series(joints.iter().map(|&q| {
            EmptyElement::at(at(q))
                + Circle::new((0, 0), 4, WHITE.mix(alpha).filled())
                + Circle::new((0, 0), 4, BLACK.mix(alpha).stroke_width(1))
        }))
        .drawn()?;
    if labels {
        // Each letter sits outside its bar: below/above and beyond the bar's end.
        let out = [
            (p.a_point, -u(0.0) - v(0.0), "A"),
            (p.b_point, u(0.0) - v(0.0), "B"),
            (p.c_point, -u(p.theta) + v(p.theta), "C"),
            (p.d_point, u(p.theta) + v(p.theta), "D"),
        ];
        let style = text(16.0).pos(Pos::new(HPos::Center, VPos::Center));
        chart
            .draw_series(out.iter().map(|(q, dir, name)| {
                let d = dir.normalize() * 15.0;
                EmptyElement::at(at(*q))
                    + Text::new(*name, (d.x as i32, -d.y as i32), style.clone())
            }))
            .drawn()?;
    }
    Ok(())
}

/// The plotting area's size in pixels for a chart built by [`chart_on`] on `area`.
fn plot_px<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> (u32, u32) {
    let (w, h) = area.dim_in_pixel();
    (
        w.saturating_sub(2 * MARGIN + Y_LABELS),
        h.saturating_sub(2 * MARGIN + X_LABELS),
    )
}

/// A chart with the figures' margins and label areas.
fn chart_on<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    x: Range<f64>,
    y: Range<f64>,
) -> anyhow::Result<Chart<'a, DB>> {
    ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(x, y)
        .drawn()
}

/// Grid, ticks and axis labels.
fn mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    x: &str,
    y: &str,
) -> anyhow::Result<()> {
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .label_style(text(14.0))
        .axis_desc_style(text(16.0))
        .bold_line_style(RGBColor(220, 220, 220))
        .light_line_style(RGBColor(242, 242, 242))
        .x_label_formatter(&|v| trim_number(*v))
        .y_label_formatter(&|v| trim_number(*v))
        .draw()
        .drawn()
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

/// Records a legend label (for [`legend`] to size its box) and returns it.
fn named(names: &mut Vec<String>, label: String) -> String {
    names.push(label.clone());
    label
}

/// The legend box, placed where it hides the fewest of `points` (data coordinates).
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64)],
    names: &[String],
) -> anyhow::Result<()> {
    let labels: Vec<&str> = names.iter().map(String::as_str).collect();
    let area = chart.plotting_area();
    let size = legend_size(area, &labels, &text(14.0));
    let pos = legend_place(
        points,
        &chart.x_range(),
        &chart.y_range(),
        area.dim_in_pixel(),
        size,
    );
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(GREY)
        .label_font(text(14.0))
        .margin(8)
        .draw()
        .drawn()
}

/// Points along every drawn segment of the linkage (plot coordinates, mm from A).
fn linkage_outline(fb: &FourBar, p: &FourBarPose) -> Vec<(f64, f64)> {
    let [(b0, b1), (d0, d1)] = bar_ends(fb, p);
    let ks = k_s(p);
    let segments = [
        (p.a_point, p.b_point),
        (p.c_point, p.d_point),
        (b0, b1),
        (d0, d1),
        (ks, ks - v(0.0) * STUB),
        (p.k_t, p.k_t + v(p.theta) * STUB),
    ];
    segments
        .iter()
        .flat_map(|&(a, b)| {
            (0..=20).map(move |i| mm(rel_a(p, a + (b - a) * (f64::from(i) / 20.0))))
        })
        .collect()
}

/// Linkages side by side at one scale (`fbknee codesign`: Table 1's and the winner's),
/// each drawn at a few flexions (the first opaque and lettered, the others fading) with
/// its ICR path over a flexion range, relative to A in the shin frame.
pub struct LinkagePairFigure {
    /// The figure's title.
    pub title: String,
    /// `(panel title, linkage)`.
    pub linkages: Vec<(String, FourBar)>,
    /// Flexions (rad) at which each linkage is drawn.
    pub flexions: Vec<f64>,
    /// The ICR path's range (rad).
    pub range: (f64, f64),
}

impl LinkagePairFigure {
    /// The ICR path of `fb` over the range, in millimetres (points far beyond the
    /// linkage, near parallel bars, left out).
    fn icr_path(&self, fb: &FourBar) -> Vec<(f64, f64)> {
        let reach = 3.0 * (fb.a + fb.b + fb.c + fb.d);
        sweep(fb, &grid(self.range.0, self.range.1, 0.5, false))
            .into_iter()
            .flatten()
            .filter_map(|s| s.icr.filter(|p| p.norm() < reach).map(mm))
            .collect()
    }
}

impl Figure for LinkagePairFigure {
    fn size(&self) -> (u32, u32) {
        (750 * self.linkages.len().max(1) as u32, 780)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let area = root.titled(&self.title, text(22.0)).drawn()?;
        let panels = area.split_evenly((1, self.linkages.len().max(1)));
        let mut pts: Vec<(f64, f64)> = Vec::new();
        let mut drawn = Vec::new();
        for (name, fb) in &self.linkages {
            let poses: Vec<Sample> = self
                .flexions
                .iter()
                .filter_map(|t| super::sample(fb, *t))
                .collect();
            for s in &poses {
                pts.extend(
                    linkage_points(fb, &s.pose)
                        .into_iter()
                        .map(|p| mm(rel_a(&s.pose, p))),
                );
            }
            let icr = self.icr_path(fb);
            pts.extend(icr.iter().copied());
            drawn.push((name, fb, poses, icr));
        }
        let titled: Vec<_> = panels
            .iter()
            .zip(&drawn)
            .map(|(p, (name, _, _, _))| p.titled(name, text(18.0)).drawn())
            .collect::<anyhow::Result<_>>()?;
        let Some(first) = titled.first() else {
            return Ok(());
        };
        let (bx, by) = bounds(pts.iter().copied());
        let (w, h) = plot_px(first);
        let (x, y) = equal_aspect(bx, by, 0.08, w, h);
        for (area, (_, fb, poses, icr)) in titled.iter().zip(&drawn) {
            let mut chart = chart_on(area, x.clone(), y.clone())?;
            mesh(&mut chart, "x along AB (mm)", "y along the shin axis (mm)")?;
            chart
                .draw_series(LineSeries::new(icr.iter().copied(), RED.stroke_width(2)))
                .drawn()?
                .label(format!(
                    "ICR, θ = {:.0}°–{:.0}°",
                    self.range.0.to_degrees(),
                    self.range.1.to_degrees()
                ))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(2)));
            for (i, s) in poses.iter().enumerate() {
                let alpha = 1.0 - 0.6 * i as f64 / poses.len().max(2).saturating_sub(1) as f64;
                draw_linkage(&mut chart, fb, &s.pose, alpha, i == 0)?;
            }
            let note: Vec<String> = poses
                .iter()
                .map(|s| format!("{:.0}°", s.theta.to_degrees()))
                .collect();
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(GREY)
                .label_font(text(15.0))
                .position(SeriesLabelPosition::LowerRight)
                .draw()
                .drawn()?;
            area.draw_text(
                &format!("drawn at θ = {} (fading)", note.join(", ")),
                &text(15.0),
                (Y_LABELS as i32 + 10, 30),
            )
            .drawn()?;
        }
        Ok(())
    }
}
