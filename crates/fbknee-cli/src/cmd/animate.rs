//! `fbknee animate`: a stick-figure animation of a gait from a result file (`fbknee
//! optimize`'s, or `fbknee evaluate --out`'s): ground, trunk, thighs, shins, feet and, for a
//! four-bar knee, the linkage (with a magnified view of each knee). Several steps repeat the
//! recorded step, the legs swapping names at every impact (SPEC §4) and the world advancing
//! by the step length, so the walker walks. `--forces` draws the ground reaction(s) as
//! arrows, `--zmp` marks the ZMP.
//!
//! The output follows the extension: `.svg` an animated SVG (one `<g>` per frame, shown in
//! turn by SMIL `<animate>` of its `visibility`; it plays in a browser), `.gif` an animated
//! GIF, and with `--frame K` one frame as `.png` or `.svg`. The frames are the step's
//! samples interpolated linearly at `--fps` frames per second of the gait's own time, so
//! the animation runs in real time.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use fbknee_core::dynamics::Biped;
use fbknee_core::gait::Sample;
use fbknee_core::model::write_atomic;
use fbknee_core::report::record::{result_from_json, GaitResult};
use fbknee_core::report::zmp::double_support_zmp;
use fbknee_core::KneeKind;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{check_output_file, model_error, InputError};
use crate::plot::colors::{BLUE, DARK, GREEN, GREY, ORANGE, RED};
use crate::plot::{equal_aspect, register_fonts, render_to_file, text, Drawn, Figure};

/// Flags of `fbknee animate`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The output type follows --out: .svg (animated SVG, plays in a \
    browser), .gif (animated GIF); with --frame K also .png or .svg (one still frame). \
    Exit code 0 on success, 2 for bad input (a missing or wrong result file, a bad flag).\n\n\
    Examples:\n  fbknee optimize --gait 2 --out g2.json\n  fbknee animate --result g2.json \
    --out g2.svg --steps 3 --forces --zmp\n  fbknee animate --result g2.json --out g2.gif\n  \
    fbknee animate --result g2.json --frame 5 --out frame5.png"
)]
pub struct AnimateArgs {
    /// Result file: `fbknee optimize`'s, or `fbknee evaluate --out`'s (JSON).
    #[arg(long, value_name = "FILE")]
    pub result: PathBuf,

    /// Output image: .svg or .gif (an animation), or .png / .svg with --frame.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,

    /// Number of steps to walk (the recorded step repeated, legs swapping names).
    #[arg(long, value_name = "N", default_value_t = 2,
          value_parser = clap::value_parser!(u32).range(1..=4))]
    pub steps: u32,

    /// Frames per second of the gait's time (the animation runs in real time; a GIF's
    /// frames last whole hundredths of a second, at least 0.02 s).
    #[arg(long, value_name = "FPS", default_value_t = 25,
          value_parser = clap::value_parser!(u32).range(1..=100))]
    pub fps: u32,

    /// Draw the ground reaction(s) as arrows at the centre(s) of pressure.
    #[arg(long)]
    pub forces: bool,

    /// Mark the ZMP (the centre of pressure of all the contacts) on the ground.
    #[arg(long)]
    pub zmp: bool,

    /// Write only frame K (counted from 0) as a still image (.png or .svg).
    #[arg(long, value_name = "K")]
    pub frame: Option<usize>,
}

/// What an animation's output file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// An animated SVG.
    Svg,
    /// An animated GIF.
    Gif,
    /// A still PNG (one frame).
    Png,
}

impl OutputKind {
    /// The kind a path's extension names; a `.png` only for a single frame.
    pub fn from_path(path: &Path, single_frame: bool) -> Result<OutputKind, InputError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match (ext.as_deref(), single_frame) {
            (Some("svg"), _) => Ok(OutputKind::Svg),
            (Some("gif"), false) => Ok(OutputKind::Gif),
            (Some("png"), true) => Ok(OutputKind::Png),
            (Some("png"), false) => Err(InputError::new(format!(
                "--out {}: a PNG holds one frame: pass --frame K, or write .svg or .gif",
                path.display()
            ))),
            (Some("gif"), true) => Err(InputError::new(format!(
                "--out {}: --frame writes one still frame: use .png or .svg",
                path.display()
            ))),
            _ => Err(InputError::new(format!(
                "--out {}: unsupported type (the file name must end in .svg or .gif, or \
                 .png or .svg with --frame)",
                path.display()
            ))),
        }
    }
}

impl AnimateArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let kind = OutputKind::from_path(&self.out, self.frame.is_some())?;
        check_output_file("--out", &self.out)?;
        let result = read_result(&self.result)?;
        let options = Options {
            steps: self.steps as usize,
            fps: f64::from(self.fps),
            forces: self.forces,
            zmp: self.zmp,
        };
        match self.frame {
            Some(k) => {
                let anim = Animation::single(&result, &options, k)?;
                anim.write_frame(&self.out, k)?;
                writeln!(
                    out,
                    "frame {k} of {} (t = {:.3} s) written to {}",
                    anim.count,
                    anim.frame(k).map_or(f64::NAN, |f| f.time),
                    self.out.display()
                )?;
            }
            None => {
                let anim = Animation::new(&result, &options)?;
                match kind {
                    OutputKind::Svg => anim.write_svg(&self.out)?,
                    OutputKind::Gif => anim.write_gif(&self.out)?,
                    OutputKind::Png => unreachable!("a PNG needs --frame"),
                }
                writeln!(
                    out,
                    "{} frames ({} step{}, {:.3} s at {} fps) written to {}",
                    anim.frames.len(),
                    options.steps,
                    if options.steps == 1 { "" } else { "s" },
                    anim.total_time(),
                    self.fps,
                    self.out.display()
                )?;
            }
        }
        Ok(())
    }
}

/// A tick label: at most two decimals, no trailing zeros, no `-0`.
fn tick(v: f64) -> String {
    let s = trim(v, 2);
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// A label for figures and titles, e.g. `"gait 2, crossed knee, 2.2 km/h"`.
pub fn label(result: &GaitResult) -> String {
    format!(
        "gait {}, {} knee, {} km/h",
        result.gait,
        result.knee,
        trim(result.speed_kmh, 2)
    )
}

/// `v` with at most `digits` decimals, trailing zeros removed.
fn trim(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Reads a result file of `fbknee optimize` (the record in `result.record`) or of `fbknee
/// evaluate --out` (the record in `record`), with its model, checked against each other
/// (the core's [`fbknee_core::report::record::result_from_json`]). Every failure is an
/// [`InputError`] that starts with the file's name.
pub fn read_result(path: &Path) -> anyhow::Result<GaitResult> {
    let name = path.display().to_string();
    let text = super::read_input_file(path)?;
    result_from_json(&name, &text).map_err(|e| match e {
        fbknee_core::Error::BadFile { .. } => InputError::new(e.to_string()).into(),
        e => model_error(&format!("{name}: model"), &e).into(),
    })
}

/// How to animate.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Steps to walk (1 or more).
    pub steps: usize,
    /// Frames per second of the gait's time.
    pub fps: f64,
    /// Draw the ground reactions.
    pub forces: bool,
    /// Mark the ZMP.
    pub zmp: bool,
}

/// A point in the world (m).
type P = (f64, f64);

/// One frame: the pose's named points (world, shifted by the steps walked) and what the
/// ground does.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Time since the start of the animation (s).
    pub time: f64,
    /// Time in the step (s).
    pub t_step: f64,
    /// Which step (from 0).
    pub step: usize,
    /// `ss` or `ds`.
    pub phase: &'static str,
    /// Named points (`Biped::points` names), world coordinates.
    points: HashMap<String, P>,
    /// Ground reaction arrows: (point of application, force in N).
    forces: Vec<(P, P)>,
    /// The ZMP on the ground, if any.
    zmp: Option<f64>,
}

impl Frame {
    /// A named point (the origin if the name is unknown, which cannot happen for the
    /// names `Biped::points` gives).
    fn p(&self, name: &str) -> P {
        self.points.get(name).copied().unwrap_or((0.0, 0.0))
    }

    /// Point `name` of the physical leg `leg` (0 or 1): the record's leg 1 in even steps
    /// is physical leg 0, and the names swap every step.
    fn leg(&self, name: &str, leg: usize) -> P {
        let record_leg = if self.step.is_multiple_of(2) {
            leg
        } else {
            1 - leg
        };
        self.p(&format!("{name}{}", record_leg + 1))
    }
}

/// Most frames an animation may have (a bound on its memory and time; a walking step at
/// the largest `--fps` and `--steps` takes a few hundred).
pub const MAX_FRAMES: usize = 100_000;

/// A duration (or count) for a message: fixed-point when moderate, else in exponent form.
fn seconds(v: f64) -> String {
    if (1e-3..1e6).contains(&v.abs()) {
        trim(v, 3)
    } else {
        format!("{v:e}")
    }
}

/// A drawn pose: the named points, the ground reaction arrows (point of application,
/// force) and the ZMP on the ground.
type Pose = (HashMap<String, P>, Vec<(P, P)>, Option<f64>);

/// The pose of a sample, its points shifted by `shift` along x.
fn pose(biped: &Biped, s: &Sample, shift: f64) -> Pose {
    let points: HashMap<String, P> = biped
        .points(&s.x)
        .into_iter()
        .map(|(k, p)| (k, (p.x + shift, p.y)))
        .collect();
    let get = |k: &str| points.get(k).copied().unwrap_or((0.0, 0.0));
    let mut forces = Vec::new();
    let mut zmp = None;
    match (s.phase, s.reaction.as_slice()) {
        ("ss", &[fx, fy, _m, ..]) => {
            let ankle = get("ankle1");
            let x = ankle.0 + s.zmp_x.unwrap_or(0.0);
            forces.push(((x, 0.0), (fx, fy)));
            zmp = s.zmp_x.map(|_| x);
        }
        ("ds", &[fxh, fyh, fxt, fyt, ..]) => {
            let heel = get("heel1");
            let toe = get("toe2");
            forces.push(((heel.0, 0.0), (fxh, fyh)));
            forces.push(((toe.0, 0.0), (fxt, fyt)));
            zmp = double_support_zmp(heel.0, fyh, toe.0, fyt);
        }
        _ => {}
    }
    (points, forces, zmp)
}

/// A walking animation, ready to draw.
pub struct Animation {
    /// The frames built, evenly spaced in time: every frame ([`Animation::new`]), or one
    /// ([`Animation::single`]).
    pub frames: Vec<Frame>,
    /// The index of `frames[0]` in the whole animation.
    pub first_frame: usize,
    /// The number of frames of the whole animation.
    pub count: usize,
    /// Time between frames (s).
    pub dt: f64,
    knee: KneeKind,
    options: Options,
    /// World box of every frame (m).
    world: ((f64, f64), (f64, f64)),
    /// Image size (px).
    size: (u32, u32),
    title: String,
    /// Metres of arrow per newton.
    force_scale: f64,
    weight: f64,
    duration: f64,
}

/// Colours of the two physical legs.
const LEG_COLORS: [RGBColor; 2] = [BLUE, ORANGE];
/// Colours of the moving bars of a four-bar knee: the `b` bar at B and the `d` bar at A.
const BAR_COLORS: [RGBColor; 2] = [RGBColor(148, 103, 189), GREEN];
/// Heights of the title and footer strips (px).
const TITLE_H: u32 = 44;
const FOOTER_H: u32 = 52;
/// Width of the column of knee close-ups (px), when the knee has bars.
const ZOOM_W: u32 = 300;
/// Half the side of a knee close-up (m).
const ZOOM_HALF: f64 = 0.045;
/// Chart margins and label areas (px).
const MARGIN: u32 = 12;
const X_LABELS: u32 = 44;
const Y_LABELS: u32 = 60;

impl Animation {
    /// The frames of `options.steps` steps of a result's gait (at most [`MAX_FRAMES`]).
    pub fn new(result: &GaitResult, options: &Options) -> anyhow::Result<Animation> {
        Animation::build(result, options, None)
    }

    /// Only frame `k` of the animation [`Animation::new`] would build (the others are
    /// counted, not built): for [`Animation::write_frame`]`(path, k)`. A `k` past the last
    /// frame is an [`InputError`].
    pub fn single(result: &GaitResult, options: &Options, k: usize) -> anyhow::Result<Animation> {
        Animation::build(result, options, Some(k))
    }

    /// Every frame, or only frame `only`.
    fn build(
        result: &GaitResult,
        options: &Options,
        only: Option<usize>,
    ) -> anyhow::Result<Animation> {
        if options.steps == 0 || !(options.fps.is_finite() && options.fps > 0.0) {
            return Err(
                InputError::new("the animation needs at least one step and fps > 0").into(),
            );
        }
        let biped = Biped::new(&result.model).map_err(|e| model_error("the result's model", &e))?;
        let r = &result.record;
        let samples = &r.samples;
        let first = samples.first().map_or(0.0, |s| s.t);
        let last = samples.last().map_or(0.0, |s| s.t);
        let duration = last - first;
        if duration.is_nan() || duration <= 0.0 {
            return Err(InputError::new("the record's samples span no time").into());
        }
        let total = duration * options.steps as f64;
        // Counted before anything is allocated: a record spanning a huge time would
        // otherwise ask for frames without end.
        let wanted = (total * options.fps).round();
        if !(wanted.is_finite() && wanted < MAX_FRAMES as f64) {
            return Err(InputError::new(format!(
                "the record's samples span {} s: {} step{} at {} fps would take {:.0} frames, \
                 more than {MAX_FRAMES} (a step of a walking gait lasts about a second)",
                seconds(duration),
                options.steps,
                if options.steps == 1 { "" } else { "s" },
                options.fps,
                wanted + 1.0
            ))
            .into());
        }
        let n = (wanted as usize).max(1);
        let count = n + 1;
        let dt = total / n as f64;
        let indices = match only {
            Some(k) if k >= count => {
                return Err(InputError::new(format!(
                    "--frame {k}: the animation has {count} frames (0 to {n})"
                ))
                .into())
            }
            Some(k) => k..=k,
            None => 0..=n,
        };
        let first_frame = *indices.start();
        let mut frames = Vec::with_capacity(indices.end() - indices.start() + 1);
        for j in indices {
            let time = j as f64 * dt;
            let step = ((time / duration).floor() as usize).min(options.steps - 1);
            let t_step = (time - step as f64 * duration).clamp(0.0, duration) + first;
            let s = interpolate(samples, t_step);
            let (points, forces, zmp) = pose(&biped, &s, step as f64 * r.step_length);
            frames.push(Frame {
                time,
                t_step: t_step - first,
                step,
                phase: s.phase,
                points,
                forces,
                zmp,
            });
        }
        let model = biped.model();
        let weight = biped.total_mass() * model.gravity;
        let force_scale = 0.3 / weight.max(1e-9);
        let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
        let mut ys = (0.0f64, f64::NEG_INFINITY);
        let mut grow = |(x, y): P| {
            if x.is_finite() && y.is_finite() {
                xs = (xs.0.min(x), xs.1.max(x));
                ys = (ys.0.min(y), ys.1.max(y));
            }
        };
        // The world box of every sample of every step, so that a single frame is drawn
        // in the same box as in the whole animation (the frames interpolate the samples).
        for step in 0..options.steps {
            for s in samples {
                let (points, forces, _) = pose(&biped, s, step as f64 * r.step_length);
                for p in points.values() {
                    grow(*p);
                }
                if options.forces {
                    for (at, force) in &forces {
                        grow((at.0 + force_scale * force.0, at.1 + force_scale * force.1));
                    }
                }
            }
        }
        let world = ((xs.0 - 0.08, xs.1 + 0.08), (ys.0 - 0.05, ys.1 + 0.06));
        let (wx, wy) = (world.0 .1 - world.0 .0, world.1 .1 - world.1 .0);
        // A plotting area near 1100 px wide at equal scale, not too flat nor too tall.
        // The whole image at least 1000 px wide, for the title and the key.
        let zoom = if result.model.knee.kind.is_four_bar() {
            ZOOM_W
        } else {
            0
        };
        let min_w = f64::from(1000 - zoom - Y_LABELS - 2 * MARGIN);
        let plot_h = (1100.0 * wy / wx).clamp(420.0, 640.0);
        let plot_w = (plot_h * wx / wy).clamp(min_w, 1100.0);
        let size = (
            plot_w as u32 + Y_LABELS + 2 * MARGIN + zoom,
            plot_h as u32 + X_LABELS + 2 * MARGIN + TITLE_H + FOOTER_H,
        );
        let mut title = format!(
            "{}: step {} m in {} s, C_W = {} (N m)² s / m",
            label(result),
            trim(r.step_length, 3),
            trim(duration, 3),
            trim(r.criterion, 2),
        );
        if let Some(c) = title.get_mut(0..1) {
            c.make_ascii_uppercase();
        }
        Ok(Animation {
            frames,
            first_frame,
            count,
            dt,
            knee: result.model.knee.kind,
            options: *options,
            world,
            size,
            title,
            force_scale,
            weight,
            duration,
        })
    }

    /// Length of the animation (s).
    pub fn total_time(&self) -> f64 {
        self.dt * (self.count.saturating_sub(1)) as f64
    }

    /// Frame `k` of the whole animation, if it was built.
    pub fn frame(&self, k: usize) -> Option<&Frame> {
        self.frames.get(k.checked_sub(self.first_frame)?)
    }

    /// Writes frame `k` (of the whole animation, counted from 0) as a still PNG or SVG.
    pub fn write_frame(&self, path: &Path, k: usize) -> anyhow::Result<()> {
        if k >= self.count {
            return Err(InputError::new(format!(
                "--frame {k}: the animation has {} frames (0 to {})",
                self.count,
                self.count - 1
            ))
            .into());
        }
        if self.frame(k).is_none() {
            return Err(anyhow!("frame {k} was not built"));
        }
        render_to_file(
            path,
            "--out",
            &Still {
                anim: self,
                k: k - self.first_frame,
            },
        )
    }

    /// Writes the animated SVG: the still parts once, then one `<g>` per frame whose
    /// `visibility` SMIL switches on for its slot of the loop.
    pub fn write_svg(&self, path: &Path) -> anyhow::Result<()> {
        register_fonts()?;
        let (w, h) = self.size;
        let n = self.frames.len();
        let period = self.dt * n as f64;
        let mut svg = format!(
            "<svg width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             xmlns=\"http://www.w3.org/2000/svg\">\n<title>{}</title>\n",
            xml_escape(&self.title)
        );
        svg.push_str(&self.svg_layer(None)?);
        for k in 0..n {
            let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            let (visible, animate) = if k == 0 {
                (
                    "visible",
                    format!("values=\"visible;hidden\" keyTimes=\"0;{b:.6}\""),
                )
            } else {
                (
                    "hidden",
                    format!("values=\"hidden;visible;hidden\" keyTimes=\"0;{a:.6};{b:.6}\""),
                )
            };
            svg.push_str(&format!(
                "<g id=\"frame{k}\" visibility=\"{visible}\">\n<animate \
                 attributeName=\"visibility\" calcMode=\"discrete\" {animate} \
                 dur=\"{period:.4}s\" repeatCount=\"indefinite\"/>\n"
            ));
            svg.push_str(&self.svg_layer(Some(k))?);
            svg.push_str("</g>\n");
        }
        svg.push_str("</svg>\n");
        write_atomic(path, svg.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// The inside of an SVG drawing of the still parts (`None`) or of frame `k`'s moving
    /// parts.
    fn svg_layer(&self, k: Option<usize>) -> anyhow::Result<String> {
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, self.size).into_drawing_area();
            match k {
                None => {
                    root.fill(&WHITE).drawn()?;
                    self.draw(&root, None, true)?;
                }
                Some(k) => self.draw(&root, Some(k), false)?,
            }
            root.present().drawn()?;
        }
        let start = s
            .find("<svg")
            .and_then(|i| s[i..].find('>').map(|j| i + j + 1));
        let end = s.rfind("</svg>");
        match (start, end) {
            (Some(a), Some(b)) if a <= b => Ok(s[a..b].to_string()),
            _ => Err(anyhow!("the SVG backend wrote no <svg> element")),
        }
    }

    /// Writes the animated GIF (looping; each frame's delay the frame time in 1/100 s).
    pub fn write_gif(&self, path: &Path) -> anyhow::Result<()> {
        let bytes = self.gif_bytes()?;
        write_atomic(path, &bytes).with_context(|| format!("cannot write {}", path.display()))
    }

    /// The animated GIF as bytes.
    pub fn gif_bytes(&self) -> anyhow::Result<Vec<u8>> {
        register_fonts()?;
        let (w, h) = self.size;
        let (gw, gh) = (
            u16::try_from(w).map_err(|_| anyhow!("image too wide for a GIF"))?,
            u16::try_from(h).map_err(|_| anyhow!("image too tall for a GIF"))?,
        );
        let delay = ((self.dt * 100.0).round() as u16).max(2);
        let mut buf = vec![0u8; w as usize * h as usize * 3];
        let mut prev: Option<Vec<u8>> = None;
        let mut bytes = Vec::new();
        {
            let gif_err = |e: gif::EncodingError| anyhow!("GIF encoding failed: {e}");
            let mut encoder = gif::Encoder::new(&mut bytes, gw, gh, &[]).map_err(gif_err)?;
            encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
            for k in 0..self.frames.len() {
                {
                    let root = BitMapBackend::with_buffer(&mut buf, self.size).into_drawing_area();
                    root.fill(&WHITE).drawn()?;
                    self.draw(&root, None, true)?;
                    self.draw(&root, Some(k), false)?;
                    root.present().drawn()?;
                }
                let mut frame = gif_frame(gw, gh, &buf, prev.as_deref());
                frame.delay = delay;
                encoder.write_frame(&frame).map_err(gif_err)?;
                prev = Some(buf.clone());
            }
            encoder.into_inner().map_err(gif_err)?;
        }
        Ok(bytes)
    }

    /// Draws on `root` the still parts (title, axes, ground, key) when `still`, and frame
    /// `k`'s moving parts when `Some(k)`. The layout is the same either way, so the layers
    /// can be drawn apart (SVG) or together (bitmaps).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        k: Option<usize>,
        still: bool,
    ) -> anyhow::Result<()> {
        let (w, h) = self.size;
        let (top, rest) = root.split_vertically(TITLE_H);
        let (body, footer) = rest.split_vertically(h - TITLE_H - FOOTER_H);
        let zoom_w = if self.knee.is_four_bar() { ZOOM_W } else { 0 };
        let (main, side) = body.split_horizontally(w - zoom_w);
        if still {
            let centre = Pos::new(HPos::Center, VPos::Center);
            top.draw_text(
                &self.title,
                &text(22.0).pos(centre),
                (w as i32 / 2, TITLE_H as i32 / 2 + 2),
            )
            .drawn()?;
            for (i, line) in self.key().iter().enumerate() {
                footer
                    .draw_text(line, &text(15.0), (MARGIN as i32, 6 + 22 * i as i32))
                    .drawn()?;
            }
        }
        let plot = (
            w - zoom_w - Y_LABELS - 2 * MARGIN,
            h - TITLE_H - FOOTER_H - X_LABELS - 2 * MARGIN,
        );
        let (x, y) = equal_aspect(self.world.0, self.world.1, 0.0, plot.0, plot.1);
        let mut chart = ChartBuilder::on(&main)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(x.clone(), y.clone())
            .drawn()?;
        if still {
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .label_style(text(14.0))
                .axis_desc_style(text(16.0))
                .bold_line_style(RGBColor(228, 228, 228))
                .light_line_style(RGBColor(246, 246, 246))
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .draw()
                .drawn()?;
            // The ground: shaded below y = 0, the step's footprints marked.
            chart
                .draw_series([Rectangle::new(
                    [(x.start, y.start), (x.end, 0.0)],
                    RGBColor(232, 226, 214).filled(),
                )])
                .drawn()?;
            chart
                .draw_series([PathElement::new(
                    vec![(x.start, 0.0), (x.end, 0.0)],
                    RGBColor(120, 105, 80).stroke_width(2),
                )])
                .drawn()?;
        }
        let Some(k) = k else {
            if zoom_w > 0 && still {
                self.draw_zoom_frames(&side)?;
            }
            return Ok(());
        };
        let f = &self.frames[k];
        // The far leg first: the swing leg (record leg 2) behind the stance leg.
        let stance_physical = if f.step.is_multiple_of(2) { 0 } else { 1 };
        for leg in [1 - stance_physical, stance_physical] {
            self.draw_leg(&mut chart, f, leg, 5, 3)?;
        }
        let (hip, top_pt, com) = (f.p("hip"), f.p("trunk_top"), f.p("com"));
        chart
            .draw_series([PathElement::new(vec![hip, top_pt], DARK.stroke_width(7))])
            .drawn()?;
        chart
            .draw_series([
                EmptyElement::at(hip) + Circle::new((0, 0), 5, DARK.filled()),
                EmptyElement::at(top_pt) + Circle::new((0, 0), 9, DARK.filled()),
            ])
            .drawn()?;
        // The CoM: a quartered circle.
        chart
            .draw_series([EmptyElement::at(com)
                + Circle::new((0, 0), 7, WHITE.filled())
                + Circle::new((0, 0), 7, BLACK.stroke_width(2))
                + PathElement::new(vec![(-7, 0), (7, 0)], BLACK.stroke_width(1))
                + PathElement::new(vec![(0, -7), (0, 7)], BLACK.stroke_width(1))])
            .drawn()?;
        if self.options.forces {
            for (at, force) in &f.forces {
                let tip = (
                    at.0 + self.force_scale * force.0,
                    at.1 + self.force_scale * force.1,
                );
                draw_arrow(&mut chart, *at, tip, RED)?;
            }
        }
        if self.options.zmp {
            if let Some(z) = f.zmp {
                chart
                    .draw_series([EmptyElement::at((z, 0.0))
                        + Polygon::new(vec![(0, -8), (8, 0), (0, 8), (-8, 0)], GREEN.filled())
                        + Text::new("ZMP", (-12, 12), text(14.0).color(&GREEN))])
                    .drawn()?;
            }
        }
        let phase = match f.phase {
            "ds" => "double support",
            _ => "single support",
        };
        let stance = if f.step.is_multiple_of(2) {
            "blue"
        } else {
            "orange"
        };
        let caption = format!(
            "step {} of {}   t = {:.3} s of {:.3} s   {phase} (leg 1 = {stance})",
            f.step + 1,
            self.options.steps,
            f.t_step,
            self.duration
        );
        chart
            .plotting_area()
            .strip_coord_spec()
            .draw_text(&caption, &text(16.0), (10, 8))
            .drawn()?;
        if zoom_w > 0 {
            self.draw_zooms(&side, f)?;
        }
        Ok(())
    }

    /// The footer's key, two lines.
    fn key(&self) -> Vec<String> {
        let mut first =
            "blue: leg 1 of step 1, orange: the other (legs swap names at each impact)".to_string();
        if self.knee.is_four_bar() {
            first.push_str(";  knee bars: purple at B, green at A");
        }
        let mut parts = vec!["⊕: centre of mass".to_string()];
        if self.options.forces {
            parts.push(format!(
                "red: ground reaction (m g = {:.0} N drawn {:.2} m long)",
                self.weight,
                self.force_scale * self.weight
            ));
        }
        if self.options.zmp {
            parts.push("green ◆: ZMP".into());
        }
        vec![first, parts.join(";  ")]
    }

    /// Draws physical leg `leg` of frame `f`: thigh, knee (linkage or joint), shin, foot.
    fn draw_leg<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        f: &Frame,
        leg: usize,
        segment_w: u32,
        bar_w: u32,
    ) -> anyhow::Result<()> {
        let color = LEG_COLORS[leg];
        let p = |n: &str| f.leg(n, leg);
        let hip = f.p("hip");
        let seg = |a: P, b: P, c: RGBColor, w: u32| PathElement::new(vec![a, b], c.stroke_width(w));
        // Foot: heel–toe–ankle triangle.
        chart
            .draw_series([Polygon::new(
                vec![p("heel"), p("toe"), p("ankle")],
                color.mix(0.35).filled(),
            )])
            .drawn()?;
        chart
            .draw_series([PathElement::new(
                vec![p("heel"), p("toe"), p("ankle"), p("heel")],
                color.stroke_width(2),
            )])
            .drawn()?;
        chart
            .draw_series([
                seg(hip, p("K_t"), color, segment_w),
                seg(p("K_s"), p("ankle"), color, segment_w),
            ])
            .drawn()?;
        if self.knee.is_four_bar() {
            for (a, b, c) in self.linkage(f, leg) {
                chart.draw_series([seg(a, b, c, bar_w)]).drawn()?;
            }
        } else {
            chart
                .draw_series([EmptyElement::at(p("K_s")) + Circle::new((0, 0), 4, color.filled())])
                .drawn()?;
        }
        chart
            .draw_series([EmptyElement::at(p("ankle")) + Circle::new((0, 0), 3, DARK.filled())])
            .drawn()?;
        Ok(())
    }

    /// The four bars of a leg's knee with their colours: AB (shin), CD (thigh), the `b` bar
    /// at B and the `d` bar at A (crossed: B–C and A–D; open: B–D and A–C).
    fn linkage(&self, f: &Frame, leg: usize) -> [(P, P, RGBColor); 4] {
        let p = |n: &str| f.leg(n, leg);
        let color = LEG_COLORS[leg];
        let dark = RGBColor(color.0 / 2, color.1 / 2, color.2 / 2);
        let (at_b, at_a) = match self.knee {
            KneeKind::Open => (p("D"), p("C")),
            _ => (p("C"), p("D")),
        };
        [
            (p("A"), p("B"), dark),
            (p("C"), p("D"), dark),
            (p("B"), at_b, BAR_COLORS[0]),
            (p("A"), at_a, BAR_COLORS[1]),
        ]
    }

    /// The still parts of the knee close-ups: their titles and frames.
    fn draw_zoom_frames<DB: DrawingBackend>(
        &self,
        side: &DrawingArea<DB, Shift>,
    ) -> anyhow::Result<()> {
        for (leg, area) in side.split_evenly((2, 1)).iter().enumerate() {
            let (w, h) = area.dim_in_pixel();
            let name = if leg == 0 { "blue" } else { "orange" };
            area.draw_text(
                &format!("{name} knee, ×{:.0}", self.zoom_factor(area)),
                &text(15.0),
                (10, 10),
            )
            .drawn()?;
            let (x0, y0, x1, y1) = zoom_box(w, h);
            area.draw(&Rectangle::new([(x0, y0), (x1, y1)], GREY.stroke_width(1)))
                .drawn()?;
        }
        Ok(())
    }

    /// The magnification of the close-ups against the main view.
    fn zoom_factor<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> f64 {
        let (w, h) = area.dim_in_pixel();
        let (x0, _, x1, _) = zoom_box(w, h);
        let zoom_px_per_m = f64::from(x1 - x0) / (2.0 * ZOOM_HALF);
        let (wm, hm) = (
            self.size.0 - ZOOM_W - Y_LABELS - 2 * MARGIN,
            self.size.1 - TITLE_H - FOOTER_H - X_LABELS - 2 * MARGIN,
        );
        let (x, _) = equal_aspect(self.world.0, self.world.1, 0.0, wm, hm);
        let main_px_per_m = f64::from(wm) / (x.end - x.start);
        zoom_px_per_m / main_px_per_m
    }

    /// Frame `f`'s knee close-ups: each leg's knee centred, its bars, thigh and shin.
    fn draw_zooms<DB: DrawingBackend>(
        &self,
        side: &DrawingArea<DB, Shift>,
        f: &Frame,
    ) -> anyhow::Result<()> {
        for (leg, area) in side.split_evenly((2, 1)).iter().enumerate() {
            let (w, h) = area.dim_in_pixel();
            let (x0, y0, x1, y1) = zoom_box(w, h);
            let p = |n: &str| f.leg(n, leg);
            let (ks, kt) = (p("K_s"), p("K_t"));
            let c = ((ks.0 + kt.0) / 2.0, (ks.1 + kt.1) / 2.0);
            let scale = f64::from(x1 - x0) / (2.0 * ZOOM_HALF);
            let to_px = |q: P| {
                (
                    f64::from(x0 + x1) / 2.0 + (q.0 - c.0) * scale,
                    f64::from(y0 + y1) / 2.0 - (q.1 - c.1) * scale,
                )
            };
            let bx = (f64::from(x0), f64::from(y0), f64::from(x1), f64::from(y1));
            let color = LEG_COLORS[leg];
            let hip = f.p("hip");
            let mut segments = vec![
                (hip, kt, color.mix(0.55), 12),
                (ks, p("ankle"), color.mix(0.55), 12),
            ];
            for (a, b, col) in self.linkage(f, leg) {
                segments.push((a, b, col.to_rgba(), 5));
            }
            for (a, b, col, width) in segments {
                if let Some((u, v)) = clip(to_px(a), to_px(b), bx) {
                    let (u, v) = (
                        (u.0.round() as i32, u.1.round() as i32),
                        (v.0.round() as i32, v.1.round() as i32),
                    );
                    area.draw(&PathElement::new(vec![u, v], col.stroke_width(width)))
                        .drawn()?;
                }
            }
            let letters = [("A", p("A")), ("B", p("B")), ("C", p("C")), ("D", p("D"))];
            let centre = Pos::new(HPos::Center, VPos::Center);
            for (name, q) in letters {
                let (u, v) = to_px(q);
                if u < bx.0 || u > bx.2 || v < bx.1 || v > bx.3 {
                    continue;
                }
                let at = (u.round() as i32, v.round() as i32);
                area.draw(
                    &(EmptyElement::at(at)
                        + Circle::new((0, 0), 5, WHITE.filled())
                        + Circle::new((0, 0), 5, BLACK.stroke_width(1))),
                )
                .drawn()?;
                // The letter away from the knee's centre.
                let (cx, cy) = to_px(c);
                let (dx, dy) = (u - cx, v - cy);
                let n = dx.hypot(dy).max(1e-9);
                let off = (
                    (u + 16.0 * dx / n).round() as i32,
                    (v + 16.0 * dy / n).round() as i32,
                );
                area.draw(&Text::new(name, off, text(15.0).pos(centre)))
                    .drawn()?;
            }
        }
        Ok(())
    }
}

/// The square of a knee close-up in a panel of `w` × `h` pixels: `(x0, y0, x1, y1)`.
fn zoom_box(w: u32, h: u32) -> (i32, i32, i32, i32) {
    let side = (w.saturating_sub(30)).min(h.saturating_sub(44)) as i32;
    let x0 = (w as i32 - side) / 2;
    let y0 = 34;
    (x0, y0, x0 + side, y0 + side)
}

/// The part of segment `a`–`b` inside the box `(x0, y0, x1, y1)` (Liang–Barsky).
fn clip(
    a: (f64, f64),
    b: (f64, f64),
    bx: (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - bx.0),
        (dx, bx.2 - a.0),
        (-dy, a.1 - bx.1),
        (dy, bx.3 - a.1),
    ] {
        if p.abs() < 1e-12 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// An arrow from `from` to `to` (data coordinates) with a head of fixed pixel size.
fn draw_arrow<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    from: P,
    to: P,
    color: RGBColor,
) -> anyhow::Result<()> {
    let area = chart.plotting_area();
    let (a, b) = (area.map_coordinate(&from), area.map_coordinate(&to));
    let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
    let len = dx.hypot(dy);
    if len < 2.0 {
        return Ok(());
    }
    chart
        .draw_series([
            PathElement::new(vec![from, to], WHITE.mix(0.8).stroke_width(7)),
            PathElement::new(vec![from, to], color.stroke_width(3)),
        ])
        .drawn()?;
    let (ux, uy) = (dx / len, dy / len);
    let head = 12.0f64.min(0.5 * len);
    let side = |s: f64| {
        (
            (-head * ux + s * 0.45 * head * -uy).round() as i32,
            (-head * uy + s * 0.45 * head * ux).round() as i32,
        )
    };
    chart
        .draw_series([EmptyElement::at(to)
            + Polygon::new(vec![(0, 0), side(1.0), side(-1.0)], color.filled())])
        .drawn()?;
    Ok(())
}

/// The GIF frame that turns image `prev` (RGB, `w` × `h`, `None` for the first frame)
/// into `rgb`: the smallest rectangle holding every changed pixel (the rest stays on screen,
/// GIF's "keep" disposal), in indexed colour.
fn gif_frame(w: u16, h: u16, rgb: &[u8], prev: Option<&[u8]>) -> gif::Frame<'static> {
    let (wu, hu) = (usize::from(w), usize::from(h));
    let (mut x0, mut y0, mut x1, mut y1) = (0, 0, wu, hu);
    if let Some(prev) = prev {
        let changed = |x: usize, y: usize| {
            let i = 3 * (y * wu + x);
            rgb[i..i + 3] != prev[i..i + 3]
        };
        let rows: Vec<usize> = (0..hu)
            .filter(|&y| (0..wu).any(|x| changed(x, y)))
            .collect();
        match (rows.first(), rows.last()) {
            (Some(&a), Some(&b)) => {
                y0 = a;
                y1 = b + 1;
                x0 = (0..wu)
                    .find(|&x| (y0..y1).any(|y| changed(x, y)))
                    .unwrap_or(0);
                x1 = (0..wu)
                    .rev()
                    .find(|&x| (y0..y1).any(|y| changed(x, y)))
                    .map_or(wu, |x| x + 1);
            }
            _ => (x0, y0, x1, y1) = (0, 0, 1, 1),
        }
    }
    let mut sub = Vec::with_capacity(3 * (x1 - x0) * (y1 - y0));
    let mut same = Vec::with_capacity((x1 - x0) * (y1 - y0));
    for y in y0..y1 {
        let row = 3 * (y * wu + x0)..3 * (y * wu + x1);
        sub.extend_from_slice(&rgb[row.clone()]);
        match prev {
            Some(p) => same.extend(
                rgb[row.clone()]
                    .chunks_exact(3)
                    .zip(p[row].chunks_exact(3))
                    .map(|(a, b)| a == b),
            ),
            None => same.extend(std::iter::repeat_n(false, x1 - x0)),
        }
    }
    let mut frame = indexed_frame((x1 - x0) as u16, (y1 - y0) as u16, &sub, &same);
    frame.left = x0 as u16;
    frame.top = y0 as u16;
    frame.dispose = gif::DisposalMethod::Keep;
    frame
}

/// An indexed GIF image of an RGB buffer, the pixels marked `same` transparent (they
/// keep the previous frame's colour): the 255 most frequent colours exactly (flat fills
/// and lines: nearly every pixel), the rarer ones (edges smoothed by the font renderer)
/// mapped to the nearest of those; index 255 is transparent.
fn indexed_frame(w: u16, h: u16, rgb: &[u8], same: &[bool]) -> gif::Frame<'static> {
    const CLEAR: u8 = 255;
    let mut counts: HashMap<[u8; 3], usize> = HashMap::new();
    for (px, &s) in rgb.chunks_exact(3).zip(same) {
        if !s {
            *counts.entry([px[0], px[1], px[2]]).or_insert(0) += 1;
        }
    }
    let mut by_count: Vec<([u8; 3], usize)> = counts.into_iter().collect();
    by_count.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let palette: Vec<[u8; 3]> = by_count.iter().take(255).map(|(c, _)| *c).collect();
    let mut index: HashMap<[u8; 3], u8> = palette
        .iter()
        .enumerate()
        .map(|(i, c)| (*c, i as u8))
        .collect();
    let nearest = |c: [u8; 3]| -> u8 {
        let d = |p: &[u8; 3]| {
            (0..3)
                .map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2))
                .sum::<i32>()
        };
        (0..palette.len())
            .min_by_key(|&i| d(&palette[i]))
            .unwrap_or(0) as u8
    };
    let pixels: Vec<u8> = rgb
        .chunks_exact(3)
        .zip(same)
        .map(|(px, &s)| {
            if s {
                return CLEAR;
            }
            let c = [px[0], px[1], px[2]];
            *index.entry(c).or_insert_with(|| nearest(c))
        })
        .collect();
    let mut flat: Vec<u8> = palette.into_iter().flatten().collect();
    flat.resize(3 * 256, 0);
    gif::Frame::from_palette_pixels(w, h, pixels, flat, Some(CLEAR))
}

/// `s` with XML's special characters escaped.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A sample at time `t` (in the record's time): the state and the reactions interpolated
/// linearly between the neighbouring samples of one phase; at an impact (two samples at one
/// time) the later one.
fn interpolate(samples: &[Sample], t: f64) -> Sample {
    let i = samples.partition_point(|s| s.t <= t);
    if i == 0 {
        return samples[0].clone();
    }
    if i >= samples.len() {
        return samples[samples.len() - 1].clone();
    }
    let (a, b) = (&samples[i - 1], &samples[i]);
    let span = b.t - a.t;
    if span <= 1e-12 || a.phase != b.phase {
        return if t - a.t < b.t - t { a } else { b }.clone();
    }
    let w = (t - a.t) / span;
    let lerp = |u: &[f64], v: &[f64]| -> Vec<f64> {
        if u.len() == v.len() {
            u.iter().zip(v).map(|(p, q)| p + w * (q - p)).collect()
        } else if w < 0.5 {
            u.to_vec()
        } else {
            v.to_vec()
        }
    };
    let mut s = a.clone();
    s.t = t;
    s.x = lerp(&a.x, &b.x);
    s.reaction = lerp(&a.reaction, &b.reaction);
    s.zmp_x = match (a.zmp_x, b.zmp_x) {
        (Some(p), Some(q)) => Some(p + w * (q - p)),
        (p, q) => {
            if w < 0.5 {
                p
            } else {
                q
            }
        }
    };
    s
}

/// One frame as a still figure.
struct Still<'a> {
    anim: &'a Animation,
    k: usize,
}

impl Figure for Still<'_> {
    fn size(&self) -> (u32, u32) {
        self.anim.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        self.anim.draw(root, None, true)?;
        self.anim.draw(root, Some(self.k), false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::evaluate::EvaluationFile;
    use fbknee_core::gait::{initial::initial_guess, Gait, GaitKind};
    use fbknee_core::Model;

    /// A scratch folder for one test.
    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("fbknee-animate-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Writes the built-in start of a gait as `evaluate --out` would, and, when
    /// `optimize_style`, with the record under `result` as `optimize` writes it.
    fn result_file(dir: &Path, kind: GaitKind, knee: KneeKind, optimize_style: bool) -> PathBuf {
        let model = Model::with_knee(knee);
        let gait = Gait::new(&model, kind, 2.2 / 3.6).unwrap();
        let p = initial_guess(&gait).unwrap();
        let record = gait.evaluate(&p, true).unwrap().record.unwrap();
        let file = EvaluationFile {
            fbknee_version: "test",
            gait: kind.number(),
            knee: knee.name(),
            speed_kmh: 2.2,
            params: &record.params,
            param_names: &record.param_names,
            chart: None,
            model: &model,
            record: &record,
        };
        let mut value = serde_json::to_value(&file).unwrap();
        if optimize_style {
            let record = value.as_object_mut().unwrap().remove("record").unwrap();
            value["result"] = serde_json::json!({ "record": record, "status": "converged" });
        }
        let path = dir.join(format!(
            "g{}-{}-{}.json",
            kind.number(),
            knee.name(),
            if optimize_style { "opt" } else { "eval" }
        ));
        std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
        path
    }

    fn options(steps: usize, fps: f64) -> Options {
        Options {
            steps,
            fps,
            forces: true,
            zmp: true,
        }
    }

    #[test]
    fn a_single_frame_is_the_animations_own_and_is_built_alone() {
        let dir = scratch("single");
        let path = result_file(&dir, GaitKind::Two, KneeKind::Crossed, true);
        let r = read_result(&path).unwrap();
        let o = options(2, 25.0);
        let all = Animation::new(&r, &o).unwrap();
        assert_eq!(all.frames.len(), all.count);
        let k = all.count / 2;
        let one = Animation::single(&r, &o, k).unwrap();
        assert_eq!(one.frames.len(), 1);
        assert_eq!(one.count, all.count);
        assert_eq!((one.world, one.size), (all.world, all.size));
        let (a, b) = (all.frame(k).unwrap(), one.frame(k).unwrap());
        assert_eq!((a.time, a.step, a.phase), (b.time, b.step, b.phase));
        assert_eq!(a.points, b.points);
        assert!(one.frame(k + 1).is_none() && one.frame(k - 1).is_none());
        let e = Animation::single(&r, &o, all.count).err().unwrap();
        assert!(e.downcast_ref::<InputError>().is_some(), "{e}");
        let png = dir.join("k.png");
        one.write_frame(&png, k).unwrap();
        assert!(one.write_frame(&png, all.count).is_err());
        // Every frame's points lie in the world box (taken from the samples).
        let ((x0, x1), (y0, y1)) = all.world;
        for f in &all.frames {
            for &(x, y) in f.points.values() {
                assert!(
                    x > x0 && x < x1 && y > y0 && y < y1,
                    "{x} {y} at {}",
                    f.time
                );
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_frame_png_is_written() {
        let dir = scratch("png");
        for (kind, knee) in [
            (GaitKind::One, KneeKind::Crossed),
            (GaitKind::Two, KneeKind::Revolute),
        ] {
            let path = result_file(&dir, kind, knee, true);
            let r = read_result(&path).unwrap();
            assert_eq!(r.gait, kind.number());
            assert_eq!(r.knee, knee.name());
            let anim = Animation::new(&r, &options(2, 25.0)).unwrap();
            let out = dir.join(format!("frame-{}.png", knee.name()));
            anim.write_frame(&out, 3).unwrap();
            let bytes = std::fs::read(&out).unwrap();
            assert!(bytes.len() > 5000);
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_svg_animation_has_one_group_per_frame() {
        let dir = scratch("svg");
        let path = result_file(&dir, GaitKind::Two, KneeKind::Crossed, false);
        let r = read_result(&path).unwrap();
        let anim = Animation::new(&r, &options(2, 10.0)).unwrap();
        let n = anim.frames.len();
        assert!(n > 2);
        let out = dir.join("gait.svg");
        anim.write_svg(&out).unwrap();
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<g id=\"frame").count(), n);
        assert_eq!(svg.matches("<animate ").count(), n);
        assert_eq!(
            svg.matches("<svg").count(),
            1,
            "the frames' own <svg> are unwrapped"
        );
        // Only the first frame shows without SMIL; the others switch on in turn.
        assert_eq!(svg.matches("visibility=\"visible\"").count(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_gif_is_animated() {
        let dir = scratch("gif");
        let path = result_file(&dir, GaitKind::One, KneeKind::Crossed, true);
        let r = read_result(&path).unwrap();
        let anim = Animation::new(&r, &options(2, 4.0)).unwrap();
        let out = dir.join("gait.gif");
        anim.write_gif(&out).unwrap();
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut decoder = opts.read_info(bytes.as_slice()).unwrap();
        let (w, h) = (decoder.width(), decoder.height());
        let mut frames = 0;
        while let Some(f) = decoder.read_next_frame().unwrap() {
            assert!(f.left + f.width <= w && f.top + f.height <= h);
            assert!(f.delay > 0);
            frames += 1;
        }
        assert_eq!(frames, anim.frames.len());
        assert!(frames > 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn frames_walk_forwards_and_swap_legs() {
        let dir = scratch("walk");
        let path = result_file(&dir, GaitKind::One, KneeKind::Crossed, false);
        let r = read_result(&path).unwrap();
        let d = r.record.step_length;
        let anim = Animation::new(&r, &options(3, 25.0)).unwrap();
        let first = &anim.frames[0];
        let last = anim.frames.last().unwrap();
        assert_eq!(last.step, 2);
        assert!((last.time - 3.0 * r.record.duration).abs() < 1e-9);
        // The hip advances by three step lengths.
        assert!((last.p("hip").0 - first.p("hip").0 - 3.0 * d).abs() < 1e-6);
        // In step 2 the physical leg 0 is the record's leg 2: the swing leg of step 1
        // lands where step 2's stance ankle is.
        let start2 = anim.frames.iter().find(|f| f.step == 1).unwrap();
        let stance2 = start2.leg("ankle", 1);
        assert!((stance2.0 - start2.p("ankle1").0).abs() < 1e-12);
        assert!((stance2.0 - d).abs() < 1e-3, "{} vs {d}", stance2.0);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let dir = scratch("bad");
        let is_input = |e: anyhow::Error| {
            assert!(e.downcast_ref::<InputError>().is_some(), "{e:#}");
            e.to_string()
        };
        let missing = dir.join("missing.json");
        let m = is_input(read_result(&missing).unwrap_err());
        assert!(m.starts_with(&missing.display().to_string()));
        let junk = dir.join("junk.json");
        std::fs::write(&junk, "not json").unwrap();
        assert!(is_input(read_result(&junk).unwrap_err()).contains("not valid JSON"));
        let model_only = dir.join("model.json");
        std::fs::write(
            &model_only,
            serde_json::to_string(&Model::default()).unwrap(),
        )
        .unwrap();
        assert!(is_input(read_result(&model_only).unwrap_err()).contains("not a result file"));
        // A record whose states do not fit the model (revolute record, four-bar model).
        let path = result_file(&dir, GaitKind::One, KneeKind::Revolute, false);
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        v["model"] = serde_json::to_value(Model::default()).unwrap();
        let mismatched = dir.join("mismatched.json");
        std::fs::write(&mismatched, v.to_string()).unwrap();
        assert!(is_input(read_result(&mismatched).unwrap_err()).contains("knee"));
        // Output types.
        assert!(OutputKind::from_path(Path::new("a.pdf"), false).is_err());
        assert!(OutputKind::from_path(Path::new("a.png"), false).is_err());
        assert!(OutputKind::from_path(Path::new("a.gif"), true).is_err());
        assert_eq!(
            OutputKind::from_path(Path::new("a.GIF"), false).unwrap(),
            OutputKind::Gif
        );
        // The command itself.
        let good = result_file(&dir, GaitKind::One, KneeKind::Crossed, true);
        let args = |result: &Path, out: &str, frame: Option<usize>| AnimateArgs {
            result: result.to_path_buf(),
            out: dir.join(out),
            steps: 1,
            fps: 5,
            forces: false,
            zmp: false,
            frame,
        };
        let mut sink = Vec::new();
        is_input(args(&missing, "a.svg", None).run(&mut sink).unwrap_err());
        is_input(args(&good, "a.pdf", None).run(&mut sink).unwrap_err());
        is_input(
            args(&good, "a.png", Some(10_000))
                .run(&mut sink)
                .unwrap_err(),
        );
        args(&good, "a.png", Some(0)).run(&mut sink).unwrap();
        assert!(String::from_utf8(sink).unwrap().contains("frame 0 of"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn interpolation_and_clipping() {
        let model = Model::default();
        let gait = Gait::new(&model, GaitKind::Two, 2.2 / 3.6).unwrap();
        let p = initial_guess(&gait).unwrap();
        let r = gait.evaluate(&p, true).unwrap().record.unwrap();
        let (a, b) = (&r.samples[1], &r.samples[2]);
        let s = interpolate(&r.samples, 0.5 * (a.t + b.t));
        assert!((s.x[0] - 0.5 * (a.x[0] + b.x[0])).abs() < 1e-12);
        // At the toe impact (two samples at one time) the later, single-support one.
        let i = r.samples.iter().position(|s| s.phase == "ss").unwrap();
        assert_eq!(interpolate(&r.samples, r.samples[i].t).phase, "ss");
        let c = clip((-1.0, 0.5), (2.0, 0.5), (0.0, 0.0, 1.0, 1.0)).unwrap();
        assert!((c.0 .0 - 0.0).abs() < 1e-12 && (c.1 .0 - 1.0).abs() < 1e-12);
        assert!(clip((-1.0, 2.0), (2.0, 2.0), (0.0, 0.0, 1.0, 1.0)).is_none());
    }
}
