//! Plots of a recorded run, as PNG and SVG files (drawn with `plotters`).
//!
//! * [`plot_robot`]: one figure per robot: per axis, `e_x` inside its funnel `±ρ_x`, `e_v`
//!   inside `±ρ_v` (two-stage robots only) and the command `u` against its bound `±ū`; then the
//!   task-space trajectory against its reference and the task-space tracking error. Event
//!   intervals are shaded light red on every time axis.
//! * [`plot_compare`]: the same robot in two runs: per axis `|e_x|/ρ_x` of both runs on the same
//!   axes (the funnel boundary is the line at 1), and both task-space trajectories with the
//!   reference.
//!
//! Text is rendered with an embedded DejaVu Sans (`assets/DejaVuSans.ttf`, see
//! `assets/FONT-LICENSE.md`) through plotters' `ab_glyph` feature, so no system font or
//! fontconfig is needed. Long series are downsampled for drawing (min and max per bucket, so
//! spikes survive); non-finite samples are skipped and break the line they belong to.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// One robot's recorded time series, ready to plot.
#[derive(Debug, Clone, Default)]
pub struct RobotSeries {
    pub robot: String,
    /// e.g. "scara2" or "omni"; used in titles.
    pub kind: String,
    pub t: Vec<f64>,
    /// e_x per tick, each of length n (axes).
    pub e_x: Vec<Vec<f64>>,
    pub rho_x: Vec<Vec<f64>>,
    /// e_v / rho_v per tick; inner vectors are EMPTY for single-stage (velocity-input) robots: then skip those panels.
    pub e_v: Vec<Vec<f64>>,
    pub rho_v: Vec<Vec<f64>>,
    /// the command u per tick (length n), and its bound ū (length n)
    pub u: Vec<Vec<f64>>,
    pub u_bar: Vec<f64>,
    /// the trajectory and its reference in task space (planar x-y, metres), one point per tick
    pub task: Vec<[f64; 2]>,
    pub task_ref: Vec<[f64; 2]>,
    /// event intervals to shade: (t_start, t_end, kind)
    pub events: Vec<(f64, f64, String)>,
}

/// What went wrong while plotting, and on which file or directory.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output directory could not be created.
    #[error("cannot create plot directory {}: {source}", path.display())]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The embedded font could not be registered with plotters (so no text could be drawn).
    #[error("cannot draw {}: the embedded font (DejaVu Sans) could not be registered", path.display())]
    Font { path: PathBuf },
    /// Drawing or encoding the figure failed (for PNG this includes saving the file).
    #[error("cannot draw {}: {message}", path.display())]
    Draw { path: PathBuf, message: String },
    /// Writing the finished file failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Draws `dir/<robot>.png` and `dir/<robot>.svg` (same content): one column per axis with rows
/// (1) e_x between −ρ_x and +ρ_x, (2) e_v between ±ρ_v (omitted when e_v is empty),
/// (3) u between ±ū; plus a task-space panel with the trajectory against its reference.
/// Event intervals are shaded (light red) on the time-axis panels. Returns the paths written.
///
/// The directory is created if missing. The task-space row (trajectory, and the tracking error
/// `‖p − p_ref‖` over time when a reference is present) is omitted when `task` is empty.
pub fn plot_robot(s: &RobotSeries, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    render(dir, &file_stem(&s.robot, ""), &RobotFigure { s })
}

/// Side-by-side comparison of the same robot in two runs: `dir/<robot>-compare.png` and `.svg`:
/// per axis, |e_x|/ρ_x of run A and of run B on the same axes (labels `label_a`, `label_b`),
/// and the two task-space trajectories with the reference. Returns the paths written.
///
/// The file name and the reference come from `a` (the reference from `b` if `a` has none).
/// Next to the task-space panel, `‖p − p_ref‖` of both runs is drawn over time when available.
pub fn plot_compare(
    a: &RobotSeries,
    b: &RobotSeries,
    label_a: &str,
    label_b: &str,
    dir: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let fig = CompareFigure {
        a,
        b,
        label_a,
        label_b,
    };
    render(dir, &file_stem(&a.robot, "-compare"), &fig)
}

// ---------------------------------------------------------------------------------------------
// Layout and style constants
// ---------------------------------------------------------------------------------------------

const FIG_W: u32 = 1400;
/// Height of the figure title strip.
const TITLE_H: u32 = 50;
/// Height of one row of time-axis panels.
const ROW_H: u32 = 300;
/// Height of the task-space row.
const TASK_H: u32 = 520;
/// Height of the per-axis row in the comparison figure.
const CMP_ROW_H: u32 = 340;
/// Width of the (roughly square) task-space panel; the rest of the row holds the error plot.
const TASK_W: u32 = 620;

/// At most this many points per drawn line (min/max per bucket, so half as many buckets).
const MAX_POINTS: usize = 4000;

const FONT_FAMILY: &str = "sans-serif";
const TITLE_PT: u32 = 24;
const CAPTION_PT: u32 = 17;
const LABEL_PT: u32 = 13;
const DESC_PT: u32 = 14;
const MARGIN: u32 = 8;
const X_LABEL_AREA: u32 = 40;
const Y_LABEL_AREA: u32 = 64;

const SIGNAL: RGBColor = RGBColor(25, 25, 25);
const FUNNEL: RGBColor = RGBColor(31, 119, 180);
const BOUND: RGBColor = RGBColor(148, 40, 189);
const EVENT: RGBColor = RGBColor(230, 50, 50);
const RUN_A: RGBColor = RGBColor(31, 119, 180);
const RUN_B: RGBColor = RGBColor(255, 127, 14);
const REFERENCE: RGBColor = RGBColor(0, 0, 0);
const TRAJ: RGBColor = RGBColor(31, 119, 180);

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font as plotters' "sans-serif" once per process.
fn ensure_font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()
    })
}

// ---------------------------------------------------------------------------------------------
// Rendering to files
// ---------------------------------------------------------------------------------------------

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

fn de<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Draws `fig` into `dir/<stem>.png` and `dir/<stem>.svg`.
fn render<F: Figure>(dir: &Path, stem: &str, fig: &F) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    if !ensure_font() {
        return Err(PlotError::Font { path: png });
    }
    let size = fig.size();

    let drawn = {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        fig.draw(&root).and_then(|()| root.present().map_err(de))
    };
    if let Err(message) = drawn {
        // The backend may have saved a partial image on drop: do not leave it behind.
        let _ = std::fs::remove_file(&png);
        return Err(PlotError::Draw { path: png, message });
    }

    let mut text = String::new();
    let drawn = {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        fig.draw(&root).and_then(|()| root.present().map_err(de))
    };
    if let Err(message) = drawn {
        return Err(PlotError::Draw { path: svg, message });
    }
    std::fs::write(&svg, text).map_err(|source| PlotError::Write {
        path: svg.clone(),
        source,
    })?;
    Ok(vec![png, svg])
}

/// `robot` reduced to `[A-Za-z0-9_-]` (others become `_`), never empty, plus `suffix`.
fn file_stem(robot: &str, suffix: &str) -> String {
    let mut stem: String = robot
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() {
        stem.push_str("robot");
    }
    stem.push_str(suffix);
    stem
}

// ---------------------------------------------------------------------------------------------
// Data preparation
// ---------------------------------------------------------------------------------------------

fn finite(p: (f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// `(t[k], f(rows[k][axis]))` for every tick present in both; a missing entry is NaN.
fn axis_series(
    t: &[f64],
    rows: &[Vec<f64>],
    axis: usize,
    f: impl Fn(f64) -> f64,
) -> Vec<(f64, f64)> {
    t.iter()
        .zip(rows)
        .map(|(&tk, row)| (tk, f(row.get(axis).copied().unwrap_or(f64::NAN))))
        .collect()
}

/// `(t[k], |e[k][axis]| / ρ[k][axis])`, NaN where ρ is not positive.
fn ratio_series(t: &[f64], e: &[Vec<f64>], rho: &[Vec<f64>], axis: usize) -> Vec<(f64, f64)> {
    t.iter()
        .zip(e.iter().zip(rho))
        .map(|(&tk, (ek, rk))| {
            let ev = ek.get(axis).copied().unwrap_or(f64::NAN);
            let rv = rk.get(axis).copied().unwrap_or(f64::NAN);
            let r = if rv > 0.0 { ev.abs() / rv } else { f64::NAN };
            (tk, r)
        })
        .collect()
}

/// `(t[k], ‖task[k] − task_ref[k]‖)`.
fn task_error_series(s: &RobotSeries) -> Vec<(f64, f64)> {
    s.t.iter()
        .zip(s.task.iter().zip(&s.task_ref))
        .map(|(&tk, (p, r))| (tk, (p[0] - r[0]).hypot(p[1] - r[1])))
        .collect()
}

/// Splits `pts` into drawable line segments of at most about `max_points` points in total.
///
/// The series is cut into `max_points / 2` buckets of consecutive samples; each bucket keeps its
/// finite minimum and maximum (in their original order), so spikes are never lost. A bucket
/// without any finite sample breaks the line (with one sample per bucket, every non-finite
/// sample does).
fn downsample(pts: &[(f64, f64)], max_points: usize) -> Vec<Vec<(f64, f64)>> {
    let buckets = (max_points / 2).max(1);
    let per = pts.len().div_ceil(buckets).max(1);
    let mut segments = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for chunk in pts.chunks(per) {
        let mut lo: Option<(usize, (f64, f64))> = None;
        let mut hi: Option<(usize, (f64, f64))> = None;
        for (i, &p) in chunk.iter().enumerate() {
            if !finite(p) {
                continue;
            }
            if lo.is_none_or(|(_, q)| p.1 < q.1) {
                lo = Some((i, p));
            }
            if hi.is_none_or(|(_, q)| p.1 > q.1) {
                hi = Some((i, p));
            }
        }
        match (lo, hi) {
            (Some((il, pl)), Some((ih, ph))) => {
                if il == ih {
                    current.push(pl);
                } else if il < ih {
                    current.extend([pl, ph]);
                } else {
                    current.extend([ph, pl]);
                }
            }
            _ => {
                if !current.is_empty() {
                    segments.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        segments.push(current);
    }
    segments
}

/// A planar path decimated to at most about `max_points` points (the last point is kept);
/// non-finite points break it.
fn path_segments(pts: &[[f64; 2]], max_points: usize) -> Vec<Vec<(f64, f64)>> {
    let stride = pts.len().div_ceil(max_points.max(1)).max(1);
    let mut segments = Vec::new();
    let mut current = Vec::new();
    let last = pts.len().saturating_sub(1);
    for (i, p) in pts.iter().enumerate() {
        if i % stride != 0 && i != last {
            continue;
        }
        let p = (p[0], p[1]);
        if finite(p) {
            current.push(p);
        } else if !current.is_empty() {
            segments.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        segments.push(current);
    }
    segments
}

fn negate(segments: &[Vec<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
    segments
        .iter()
        .map(|s| s.iter().map(|&(t, v)| (t, -v)).collect())
        .collect()
}

/// The finite extent of some values, turned into a padded, non-degenerate plot range.
#[derive(Debug, Clone, Copy)]
struct Extent {
    lo: f64,
    hi: f64,
}

impl Extent {
    fn new() -> Self {
        Extent {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    fn add_ys(&mut self, segments: &[Vec<(f64, f64)>]) {
        segments.iter().flatten().for_each(|p| self.add(p.1));
    }

    fn add_xs(&mut self, segments: &[Vec<(f64, f64)>]) {
        segments.iter().flatten().for_each(|p| self.add(p.0));
    }

    fn is_empty(&self) -> bool {
        self.lo > self.hi
    }

    /// `(lo, hi)` padded by `pad` of the span; `(0, 1)` when empty, widened when degenerate.
    fn range(&self, pad: f64) -> (f64, f64) {
        self.range_padded(pad, pad)
    }

    /// Like [`Extent::range`] with separate padding below and above (room for a legend).
    fn range_padded(&self, pad_lo: f64, pad_hi: f64) -> (f64, f64) {
        if self.is_empty() {
            return (0.0, 1.0);
        }
        let span = self.hi - self.lo;
        let (lo, hi) = if span > 1e-12 * self.lo.abs().max(self.hi.abs()) && span.is_finite() {
            (self.lo - pad_lo * span, self.hi + pad_hi * span)
        } else {
            // A constant: centre it in a unit-ish window.
            let half = 0.5 * self.lo.abs().max(1.0);
            (self.lo - half, self.hi + half)
        };
        if lo.is_finite() && hi.is_finite() && lo < hi {
            (lo, hi)
        } else {
            // Values near f64::MAX: fall back to something drawable.
            (
                self.lo.max(-f64::MAX / 4.0),
                self.hi.min(f64::MAX / 4.0).max(self.lo + 1.0),
            )
        }
    }
}

fn time_range(ts: &[&[f64]]) -> (f64, f64) {
    let mut e = Extent::new();
    ts.iter().flat_map(|t| t.iter()).for_each(|&v| e.add(v));
    if e.is_empty() {
        return (0.0, 1.0);
    }
    if e.hi - e.lo > 0.0 {
        (e.lo, e.hi)
    } else {
        (e.lo - 0.5, e.hi + 0.5)
    }
}

/// Number of axes: the longest row of any per-axis series.
fn axis_count(s: &RobotSeries) -> usize {
    [&s.e_x, &s.rho_x, &s.e_v, &s.rho_v, &s.u]
        .iter()
        .flat_map(|rows| rows.iter().map(Vec::len))
        .chain(std::iter::once(s.u_bar.len()))
        .max()
        .unwrap_or(0)
}

fn two_stage(s: &RobotSeries) -> bool {
    s.e_v.iter().any(|row| !row.is_empty())
}

fn has_task(s: &RobotSeries) -> bool {
    s.task.iter().any(|p| finite((p[0], p[1])))
}

fn has_task_ref(s: &RobotSeries) -> bool {
    s.task_ref.iter().any(|p| finite((p[0], p[1])))
}

/// "scara-1 (scara2)", or just the id when the kind is empty.
fn who(s: &RobotSeries) -> String {
    if s.kind.is_empty() {
        s.robot.clone()
    } else {
        format!("{} ({})", s.robot, s.kind)
    }
}

fn span_text(s: &RobotSeries) -> String {
    let mut e = Extent::new();
    s.t.iter().for_each(|&v| e.add(v));
    if e.is_empty() {
        format!("{} ticks", s.t.len())
    } else {
        format!("{} ticks, t = {:.3} … {:.3} s", s.t.len(), e.lo, e.hi)
    }
}

/// "events: a, b" from the distinct event kinds (shortened when long).
fn event_label(all: &[&str]) -> String {
    let mut kinds: Vec<&str> = Vec::new();
    for &k in all {
        if !k.is_empty() && !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    let mut label = if kinds.is_empty() {
        "events".to_string()
    } else {
        format!("events: {}", kinds.join(", "))
    };
    if label.chars().count() > 48 {
        label = label.chars().take(47).collect::<String>() + "…";
    }
    label
}

// ---------------------------------------------------------------------------------------------
// Panels
// ---------------------------------------------------------------------------------------------

/// One labelled, coloured time series of a run: `(label, (t, value) points, colour)`.
type TimeRun<'a> = (&'a str, &'a [(f64, f64)], RGBColor);

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn build_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT_FAMILY, CAPTION_PT))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(de)?;
    let x_fmt = tick_formatter(x);
    let y_fmt = tick_formatter(y);
    chart
        .configure_mesh()
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(8)
        .y_labels(8)
        .label_style((FONT_FAMILY, LABEL_PT))
        .axis_desc_style((FONT_FAMILY, DESC_PT))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .draw()
        .map_err(de)?;
    Ok(chart)
}

/// What a panel's legend lists, and the data points it should not cover.
#[derive(Default)]
struct Legend {
    labels: Vec<String>,
    /// Points in data coordinates that the legend box should avoid.
    avoid: Vec<(f64, f64)>,
}

impl Legend {
    fn label(&mut self, label: &str) {
        self.labels.push(label.to_string());
    }

    fn avoid_lines(&mut self, segments: &[Vec<(f64, f64)>]) {
        self.avoid.extend(segments.iter().flatten().copied());
    }

    /// A horizontal line at `v` across `x`, sampled densely enough to be seen by the box test.
    fn avoid_hline(&mut self, x: (f64, f64), v: f64) {
        const N: u32 = 200;
        self.avoid
            .extend((0..=N).map(|k| (x.0 + (x.1 - x.0) * f64::from(k) / f64::from(N), v)));
    }
}

const LEGEND_MARGIN: u32 = 6;

/// Whether any event interval overlaps the time range `x` (and will be shaded).
fn has_events(events: &[(f64, f64, String)], x: (f64, f64)) -> bool {
    events
        .iter()
        .any(|&(a, b, _)| a.is_finite() && b.is_finite() && a.min(b) <= x.1 && a.max(b) >= x.0)
}

/// The y range of `ext` (padded by `pad_lo` below) with enough room above the data for a
/// legend of `lines` entries: for panels whose extreme values are horizontal lines across the
/// whole width (bounds), where no corner would otherwise be free.
fn with_legend_room<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    ext: Extent,
    pad_lo: f64,
    lines: usize,
) -> (f64, f64) {
    let (lo, hi) = ext.range_padded(pad_lo, 0.04);
    let text = |t: &str, pt: u32| {
        area.estimate_text_size(t, &(FONT_FAMILY, pt).into_font().into())
            .map(|(_, h)| f64::from(h))
            .unwrap_or(f64::from(pt))
    };
    let legend_h = (lines.max(1) - 1) as f64 * f64::from(LABEL_PT) * 1.25
        + text("Ag", LABEL_PT)
        + f64::from(2 * LEGEND_MARGIN)
        + 12.0;
    let (_, h) = area.dim_in_pixel();
    let plot_h =
        f64::from(h) - text(caption, CAPTION_PT) - f64::from(X_LABEL_AREA + 2 * MARGIN) - 10.0;
    if plot_h <= 2.0 * legend_h {
        return (lo, hi);
    }
    // The data keeps (plot_h − legend_h) pixels; the rest of the range is headroom.
    let top = lo + (hi - lo) * plot_h / (plot_h - legend_h);
    if top.is_finite() {
        (lo, top)
    } else {
        (lo, hi)
    }
}
const LEGEND_SYMBOL: u32 = 26;

/// Draws the legend in the corner (or edge middle) where it covers the fewest data points.
/// Tick labels: plotters' float printer (scientific for very small or large magnitudes), with
/// rounding residue like `-1e-17` shown as `0`.
fn tick_formatter(range: (f64, f64)) -> impl Fn(&f64) -> String {
    let snap = 1e-9 * (range.1 - range.0).abs();
    move |v: &f64| {
        let v = if v.abs() <= snap { 0.0 } else { *v };
        plotters::data::float::FloatPrettyPrinter {
            // (The scientific printer writes zero as "0", unlike "0.5" or "1.0" next to it.)
            allow_scientific: v != 0.0,
            min_decimal: 1,
            max_decimal: 9,
        }
        .print(v)
    }
}

fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    legend: &Legend,
) -> Result<(), String> {
    if legend.labels.is_empty() {
        return Ok(());
    }
    let position = legend_position(chart, legend);
    chart
        .configure_series_labels()
        .position(position)
        .margin(LEGEND_MARGIN)
        .legend_area_size(LEGEND_SYMBOL)
        .label_font((FONT_FAMILY, LABEL_PT))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.35))
        .draw()
        .map_err(de)
}

/// Like matplotlib's `loc="best"`: estimate the legend box (mirroring plotters' layout) at
/// each candidate position and pick the first one covering the fewest `legend.avoid` points.
fn legend_position<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    legend: &Legend,
) -> SeriesLabelPosition {
    use SeriesLabelPosition::*;
    let area = chart.plotting_area();
    let style: TextStyle = (FONT_FAMILY, LABEL_PT).into_font().into();
    let mut text_w = 0i32;
    let mut text_h = 0i32;
    let line_h = f64::from(LABEL_PT) * 1.25;
    for (i, l) in legend.labels.iter().enumerate() {
        let (w, h) = area.estimate_text_size(l, &style).unwrap_or((0, LABEL_PT));
        text_w = text_w.max(i32::try_from(w).unwrap_or(0));
        let top = (i as f64 * line_h).round() as i32;
        text_h = text_h.max(top + i32::try_from(h).unwrap_or(0));
    }
    let m = LEGEND_MARGIN as i32;
    let (w, h) = (text_w + LEGEND_SYMBOL as i32 + 2 * m, text_h + 2 * m);
    let (xr, yr) = area.get_pixel_range();
    let (aw, ah) = (xr.end - xr.start, yr.end - yr.start);
    let pixels: Vec<(i32, i32)> = legend
        .avoid
        .iter()
        .filter(|p| finite(**p))
        .map(|p| chart.backend_coord(p))
        .collect();
    let candidates = [
        (UpperRight, aw - w - 5, 5),
        (UpperLeft, 5, 5),
        (LowerRight, aw - w - 5, ah - h - 5),
        (LowerLeft, 5, ah - h - 5),
        (UpperMiddle, (aw - w) / 2, 5),
        (LowerMiddle, (aw - w) / 2, ah - h - 5),
        (MiddleRight, aw - w - 5, (ah - h) / 2),
        (MiddleLeft, 5, (ah - h) / 2),
    ];
    let pad = 3;
    let mut best = (UpperRight, usize::MAX);
    for (pos, lx, ly) in candidates {
        let (x0, y0) = (xr.start + lx - pad, yr.start + ly - pad);
        let (x1, y1) = (x0 + w + 2 * pad, y0 + h + 2 * pad);
        let covered = pixels
            .iter()
            .filter(|&&(px, py)| px >= x0 && px <= x1 && py >= y0 && py <= y1)
            .count();
        if covered < best.1 {
            best = (pos, covered);
            if covered == 0 {
                break;
            }
        }
    }
    best.0
}

fn line_legend(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style)
}

type LegendDash = DashedPathElement<std::vec::IntoIter<(i32, i32)>, i32>;

fn dash_legend(style: ShapeStyle) -> impl Fn((i32, i32)) -> LegendDash {
    move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 21, y)], 5, 3, style)
}

fn box_legend(style: ShapeStyle) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], style)
}

/// Draws `segments` as lines in one series; labels it when `label` is given and there is data.
fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    segments: &[Vec<(f64, f64)>],
    style: ShapeStyle,
    label: Option<&str>,
    legend: &mut Legend,
) -> Result<(), String> {
    let anno = chart
        .draw_series(
            segments
                .iter()
                .filter(|s| s.len() >= 2)
                .map(|s| PathElement::new(s.clone(), style)),
        )
        .map_err(de)?;
    legend.avoid_lines(segments);
    if let Some(l) = label.filter(|_| !segments.is_empty()) {
        anno.label(l).legend(line_legend(style));
        legend.label(l);
    }
    Ok(())
}

/// A dashed horizontal line at `v` across the panel.
fn draw_hline<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    x: (f64, f64),
    v: f64,
    style: ShapeStyle,
    label: Option<&str>,
    legend: &mut Legend,
) -> Result<(), String> {
    let anno = chart
        .draw_series(DashedLineSeries::new(
            vec![(x.0, v), (x.1, v)],
            10,
            6,
            style,
        ))
        .map_err(de)?;
    legend.avoid_hline(x, v);
    if let Some(l) = label {
        anno.label(l).legend(dash_legend(style));
        legend.label(l);
    }
    Ok(())
}

/// Shades each event interval over the full height of the panel.
fn shade_events<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    events: &[(f64, f64, String)],
    x: (f64, f64),
    y: (f64, f64),
    legend: &mut Legend,
) -> Result<(), String> {
    let min_w = (x.1 - x.0) * 0.002;
    let mut kinds = Vec::new();
    let rects: Vec<[(f64, f64); 2]> = events
        .iter()
        .filter(|(a, b, _)| a.is_finite() && b.is_finite())
        .filter_map(|(a, b, kind)| {
            let (a, b) = if a <= b { (*a, *b) } else { (*b, *a) };
            let (a, b) = if b - a < min_w {
                let mid = 0.5 * (a + b);
                (mid - 0.5 * min_w, mid + 0.5 * min_w)
            } else {
                (a, b)
            };
            let (a, b) = (a.max(x.0), b.min(x.1));
            (a < b).then(|| {
                kinds.push(kind.as_str());
                [(a, y.0), (b, y.1)]
            })
        })
        .collect();
    if rects.is_empty() {
        return Ok(());
    }
    let style = EVENT.mix(0.16).filled();
    let label = event_label(&kinds);
    chart
        .draw_series(rects.into_iter().map(|r| Rectangle::new(r, style)))
        .map_err(de)?
        .label(label.as_str())
        .legend(box_legend(style));
    legend.label(&label);
    Ok(())
}

/// Signal `pts` between `−ρ` and `+ρ` (the band lightly filled), with events shaded.
#[allow(clippy::too_many_arguments)]
fn funnel_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    signal: &[(f64, f64)],
    rho: &[(f64, f64)],
    events: &[(f64, f64, String)],
    signal_label: &str,
    rho_label: &str,
) -> Result<(), String> {
    let sig = downsample(signal, MAX_POINTS);
    let upper = downsample(rho, MAX_POINTS);
    let lower = negate(&upper);
    let mut ext = Extent::new();
    ext.add_ys(&sig);
    ext.add_ys(&upper);
    ext.add_ys(&lower);
    let y = ext.range(0.06);
    let mut chart = build_chart(area, caption, x, y, "t (s)", signal_label)?;

    let mut legend = Legend::default();
    shade_events(&mut chart, events, x, y, &mut legend)?;
    let band = FUNNEL.mix(0.10).filled();
    chart
        .draw_series(upper.iter().filter(|s| s.len() >= 2).map(|s| {
            let mut poly = s.clone();
            poly.extend(s.iter().rev().map(|&(t, r)| (t, -r)));
            Polygon::new(poly, band)
        }))
        .map_err(de)?;
    let edge = FUNNEL.stroke_width(2);
    draw_lines(&mut chart, &upper, edge, Some(rho_label), &mut legend)?;
    draw_lines(&mut chart, &lower, edge, None, &mut legend)?;
    let style = SIGNAL.stroke_width(1);
    draw_lines(&mut chart, &sig, style, Some(signal_label), &mut legend)?;
    draw_legend(&mut chart, &legend)
}

/// Command `u` against the constant bound `±ū` (dashed), with events shaded.
fn bound_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    u: &[(f64, f64)],
    u_bar: Option<f64>,
    events: &[(f64, f64, String)],
) -> Result<(), String> {
    let sig = downsample(u, MAX_POINTS);
    let bound = u_bar.filter(|b| b.is_finite()).map(f64::abs);
    let mut ext = Extent::new();
    ext.add_ys(&sig);
    if let Some(b) = bound {
        ext.add(b);
        ext.add(-b);
    }
    let lines = 1 + usize::from(bound.is_some()) + usize::from(has_events(events, x));
    let y = with_legend_room(area, caption, ext, 0.08, lines);
    let mut chart = build_chart(area, caption, x, y, "t (s)", "u")?;

    let mut legend = Legend::default();
    shade_events(&mut chart, events, x, y, &mut legend)?;
    if let Some(b) = bound {
        let style = BOUND.stroke_width(2);
        draw_hline(&mut chart, x, b, style, Some("±ū"), &mut legend)?;
        draw_hline(&mut chart, x, -b, style, None, &mut legend)?;
    }
    let style = SIGNAL.stroke_width(1);
    draw_lines(&mut chart, &sig, style, Some("u"), &mut legend)?;
    draw_legend(&mut chart, &legend)
}

/// Ratio series `|e|/ρ` of two runs, with the funnel boundary at 1.
fn ratio_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    runs: &[TimeRun<'_>],
) -> Result<(), String> {
    let segs: Vec<_> = runs
        .iter()
        .map(|(_, pts, _)| downsample(pts, MAX_POINTS))
        .collect();
    let mut ext = Extent::new();
    ext.add(0.0);
    ext.add(1.0);
    segs.iter().for_each(|s| ext.add_ys(s));
    let (_, hi) = with_legend_room(area, caption, ext, 0.0, 1 + runs.len());
    let mut chart = build_chart(area, caption, x, (0.0, hi), "t (s)", "|e_x| / ρ_x")?;

    let mut legend = Legend::default();
    let bound = BOUND.stroke_width(2);
    draw_hline(
        &mut chart,
        x,
        1.0,
        bound,
        Some("funnel boundary"),
        &mut legend,
    )?;
    for ((label, _, color), s) in runs.iter().zip(&segs) {
        draw_lines(
            &mut chart,
            s,
            color.stroke_width(1),
            Some(label),
            &mut legend,
        )?;
    }
    draw_legend(&mut chart, &legend)
}

/// Task-space error `‖p − p_ref‖` of one or more runs over time, with optional events.
fn task_error_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    runs: &[TimeRun<'_>],
    events: &[(f64, f64, String)],
) -> Result<(), String> {
    let segs: Vec<_> = runs
        .iter()
        .map(|(_, pts, _)| downsample(pts, MAX_POINTS))
        .collect();
    let mut ext = Extent::new();
    ext.add(0.0);
    segs.iter().for_each(|s| ext.add_ys(s));
    let (_, hi) = ext.range(0.06);
    let y = (0.0, hi);
    let mut chart = build_chart(area, caption, x, y, "t (s)", "‖p − p_ref‖ (m)")?;
    let mut legend = Legend::default();
    shade_events(&mut chart, events, x, y, &mut legend)?;
    for ((label, _, color), s) in runs.iter().zip(&segs) {
        draw_lines(
            &mut chart,
            s,
            color.stroke_width(1),
            Some(label),
            &mut legend,
        )?;
    }
    draw_legend(&mut chart, &legend)
}

/// Trajectories in the plane against a (dashed) reference, with equal scales on both axes.
fn task_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    runs: &[(&str, &[[f64; 2]], RGBColor)],
    reference: &[[f64; 2]],
) -> Result<(), String> {
    let paths: Vec<_> = runs
        .iter()
        .map(|(_, pts, _)| path_segments(pts, MAX_POINTS))
        .collect();
    let ref_path = path_segments(reference, MAX_POINTS);
    let (mut ex, mut ey) = (Extent::new(), Extent::new());
    for s in paths.iter().chain(std::iter::once(&ref_path)) {
        ex.add_xs(s);
        ey.add_ys(s);
    }
    let (mut x, mut y) = (ex.range(0.08), ey.range(0.08));

    // Equal metres per pixel on both axes: widen the range that is relatively too narrow.
    let (w, h) = area.dim_in_pixel();
    let caption_h = area
        .estimate_text_size(caption, &(FONT_FAMILY, CAPTION_PT).into_font().into())
        .map(|(_, h)| h)
        .unwrap_or(CAPTION_PT);
    let pw = f64::from(w.saturating_sub(2 * MARGIN + Y_LABEL_AREA).max(1));
    let ph = f64::from(
        h.saturating_sub(2 * MARGIN + X_LABEL_AREA + caption_h + 10)
            .max(1),
    );
    let scale = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
    if scale.is_finite() && scale > 0.0 {
        let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
        let (hx, hy) = (0.5 * scale * pw, 0.5 * scale * ph);
        if (cx - hx).is_finite() && (cx + hx).is_finite() && (cy - hy).is_finite() {
            x = (cx - hx, cx + hx);
            y = (cy - hy, cy + hy);
        }
    }
    let mut chart = build_chart(area, caption, x, y, "x (m)", "y (m)")?;

    let mut legend = Legend::default();
    let style = REFERENCE.stroke_width(1);
    let mut first = true;
    for seg in ref_path.iter().filter(|s| s.len() >= 2) {
        let anno = chart
            .draw_series(DashedLineSeries::new(seg.clone(), 7, 5, style))
            .map_err(de)?;
        if first {
            anno.label("reference").legend(dash_legend(style));
            legend.label("reference");
            first = false;
        }
    }
    legend.avoid_lines(&ref_path);
    for ((label, _, color), segs) in runs.iter().zip(&paths) {
        draw_lines(
            &mut chart,
            segs,
            color.stroke_width(2),
            Some(label),
            &mut legend,
        )?;
        if let Some(&start) = segs.first().and_then(|s| s.first()) {
            chart
                .draw_series(std::iter::once(Circle::new(start, 5, color.filled())))
                .map_err(de)?;
        }
    }
    draw_legend(&mut chart, &legend)
}

fn no_data<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let style = TextStyle::from((FONT_FAMILY, CAPTION_PT).into_font()).color(&BLACK);
    area.draw_text(
        "no data to plot",
        &style,
        (
            i32::try_from(w / 2).unwrap_or(0) - 60,
            i32::try_from(h / 2).unwrap_or(0),
        ),
    )
    .map_err(de)
}

// ---------------------------------------------------------------------------------------------
// Figures
// ---------------------------------------------------------------------------------------------

struct RobotFigure<'a> {
    s: &'a RobotSeries,
}

impl RobotFigure<'_> {
    fn time_rows(&self) -> u32 {
        match (axis_count(self.s), two_stage(self.s)) {
            (0, _) => 0,
            (_, true) => 3,
            (_, false) => 2,
        }
    }
}

impl Figure for RobotFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let task = if has_task(self.s) { TASK_H } else { 0 };
        let body = (self.time_rows() * ROW_H + task).max(ROW_H);
        (FIG_W, TITLE_H + body)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let s = self.s;
        root.fill(&WHITE).map_err(de)?;
        let (header, body) = root.split_vertically(TITLE_H);
        header
            .titled(
                &format!("{} — {}", who(s), span_text(s)),
                (FONT_FAMILY, TITLE_PT),
            )
            .map_err(de)?;

        let n = axis_count(s);
        let rows = self.time_rows();
        if rows == 0 && !has_task(s) {
            return no_data(&body);
        }
        let (time_area, task_area) = if rows == 0 {
            (None, Some(body))
        } else if has_task(s) {
            let (a, b) = body.split_vertically(rows * ROW_H);
            (Some(a), Some(b))
        } else {
            (Some(body), None)
        };

        let x = time_range(&[&s.t]);
        let name = who(s);
        if let Some(area) = time_area {
            let panels = area.split_evenly((rows as usize, n));
            for axis in 0..n {
                let mut row = 0;
                let panel = |r: usize| panels.get(r * n + axis);
                if let Some(p) = panel(row) {
                    funnel_panel(
                        p,
                        &format!("{name} — axis {axis}: e_x within ±ρ_x"),
                        x,
                        &axis_series(&s.t, &s.e_x, axis, |v| v),
                        &axis_series(&s.t, &s.rho_x, axis, |v| v),
                        &s.events,
                        "e_x",
                        "±ρ_x",
                    )?;
                }
                row += 1;
                if two_stage(s) {
                    if let Some(p) = panel(row) {
                        funnel_panel(
                            p,
                            &format!("{name} — axis {axis}: e_v within ±ρ_v"),
                            x,
                            &axis_series(&s.t, &s.e_v, axis, |v| v),
                            &axis_series(&s.t, &s.rho_v, axis, |v| v),
                            &s.events,
                            "e_v",
                            "±ρ_v",
                        )?;
                    }
                    row += 1;
                }
                if let Some(p) = panel(row) {
                    bound_panel(
                        p,
                        &format!("{name} — axis {axis}: u within ±ū"),
                        x,
                        &axis_series(&s.t, &s.u, axis, |v| v),
                        s.u_bar.get(axis).copied(),
                        &s.events,
                    )?;
                }
            }
        }

        if let Some(area) = task_area {
            let with_err = has_task_ref(s);
            let (left, right) = if with_err {
                let (l, r) = area.split_horizontally(TASK_W);
                (l, Some(r))
            } else {
                (area, None)
            };
            task_panel(
                &left,
                &format!("{name} — task space: trajectory vs reference"),
                &[("trajectory", &s.task, TRAJ)],
                &s.task_ref,
            )?;
            if let Some(right) = right {
                task_error_panel(
                    &right,
                    &format!("{name} — task-space tracking error"),
                    x,
                    &[("‖p − p_ref‖", &task_error_series(s), SIGNAL)],
                    &s.events,
                )?;
            }
        }
        Ok(())
    }
}

struct CompareFigure<'a> {
    a: &'a RobotSeries,
    b: &'a RobotSeries,
    label_a: &'a str,
    label_b: &'a str,
}

impl CompareFigure<'_> {
    fn axes(&self) -> usize {
        axis_count(self.a).max(axis_count(self.b))
    }

    fn has_task(&self) -> bool {
        has_task(self.a) || has_task(self.b)
    }
}

impl Figure for CompareFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = if self.axes() > 0 { CMP_ROW_H } else { 0 };
        let task = if self.has_task() { TASK_H } else { 0 };
        (FIG_W, TITLE_H + (rows + task).max(ROW_H))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (a, b) = (self.a, self.b);
        root.fill(&WHITE).map_err(de)?;
        let (header, body) = root.split_vertically(TITLE_H);
        let mut title = who(a);
        if b.robot != a.robot {
            title = format!("{title} / {}", who(b));
        }
        header
            .titled(
                &format!("{title} — {} vs {}", self.label_a, self.label_b),
                (FONT_FAMILY, TITLE_PT),
            )
            .map_err(de)?;

        let n = self.axes();
        if n == 0 && !self.has_task() {
            return no_data(&body);
        }
        let (axes_area, task_area) = match (n > 0, self.has_task()) {
            (true, true) => {
                let (x, y) = body.split_vertically(CMP_ROW_H);
                (Some(x), Some(y))
            }
            (true, false) => (Some(body), None),
            (false, _) => (None, Some(body)),
        };

        let x = time_range(&[&a.t, &b.t]);
        let name = &a.robot;
        if let Some(area) = axes_area {
            let panels = area.split_evenly((1, n));
            for (axis, p) in panels.iter().enumerate() {
                let ra = ratio_series(&a.t, &a.e_x, &a.rho_x, axis);
                let rb = ratio_series(&b.t, &b.e_x, &b.rho_x, axis);
                ratio_panel(
                    p,
                    &format!("{name} — axis {axis}: |e_x|/ρ_x"),
                    x,
                    &[(self.label_a, &ra, RUN_A), (self.label_b, &rb, RUN_B)],
                )?;
            }
        }

        if let Some(area) = task_area {
            let reference = if has_task_ref(a) {
                &a.task_ref
            } else {
                &b.task_ref
            };
            let with_err = has_task_ref(a) || has_task_ref(b);
            let (left, right) = if with_err {
                let (l, r) = area.split_horizontally(TASK_W);
                (l, Some(r))
            } else {
                (area, None)
            };
            task_panel(
                &left,
                &format!("{name} — task space: trajectories vs reference"),
                &[
                    (self.label_a, &a.task, RUN_A),
                    (self.label_b, &b.task, RUN_B),
                ],
                reference,
            )?;
            if let Some(right) = right {
                let (ea, eb) = (task_error_series(a), task_error_series(b));
                task_error_panel(
                    &right,
                    &format!("{name} — task-space tracking error"),
                    x,
                    &[(self.label_a, &ea, RUN_A), (self.label_b, &eb, RUN_B)],
                    &[],
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory under the system temp dir, removed on drop (unless
    /// `PPC_PLOT_KEEP` is set, for looking at the output).
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0);
            let dir = std::env::temp_dir()
                .join(format!("ppc-plot-{name}-{}-{nanos}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            if std::env::var_os("PPC_PLOT_KEEP").is_some() {
                eprintln!("keeping plot output in {}", self.0.display());
            } else {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    /// n axes, `ticks` ticks at 1 kHz: sinusoidal errors inside a decaying funnel, one event.
    fn synthetic(robot: &str, ticks: usize, two_stage: bool, phase: f64) -> RobotSeries {
        let n = 2;
        let dt = 0.001;
        let mut s = RobotSeries {
            robot: robot.into(),
            kind: if two_stage { "scara2" } else { "omni" }.into(),
            u_bar: vec![4.0, 3.0],
            events: vec![(1.5, 2.0, "disturbance".into())],
            ..Default::default()
        };
        for k in 0..ticks {
            let t = k as f64 * dt;
            let rho: Vec<f64> = (0..n)
                .map(|i| (1.0 - 0.05) * (-1.5 * t).exp() + 0.05 + 0.02 * i as f64)
                .collect();
            let e: Vec<f64> = (0..n)
                .map(|i| 0.8 * rho[i] * (6.0 * t + phase + i as f64).sin())
                .collect();
            let u: Vec<f64> = (0..n)
                .map(|i| (3.5 * (-t).exp() * (9.0 * t + i as f64).cos()).clamp(-4.0, 4.0))
                .collect();
            s.t.push(t);
            s.e_x.push(e.clone());
            s.rho_x.push(rho.clone());
            if two_stage {
                s.e_v.push(e.iter().map(|v| 2.0 * v).collect());
                s.rho_v.push(rho.iter().map(|v| 3.0 * v).collect());
            } else {
                s.e_v.push(Vec::new());
                s.rho_v.push(Vec::new());
            }
            s.u.push(u);
            let r = [0.3 + 0.1 * (0.5 * t).cos(), 0.1 * (0.5 * t).sin()];
            s.task_ref.push(r);
            s.task
                .push([r[0] + 0.5 * e[0] * 0.05, r[1] + 0.5 * e[1] * 0.05]);
        }
        s
    }

    /// (width, height) from the PNG's IHDR chunk, after checking the signature.
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        assert!(bytes.len() > 24, "PNG too short: {} bytes", bytes.len());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR", "first chunk is not IHDR");
        let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
        let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
        (w, h)
    }

    fn check_pair(paths: &[PathBuf], stem: &str, size: (u32, u32), texts: &[&str]) {
        assert_eq!(paths.len(), 2, "{paths:?}");
        assert_eq!(
            paths[0].file_name().unwrap(),
            format!("{stem}.png").as_str()
        );
        assert_eq!(
            paths[1].file_name().unwrap(),
            format!("{stem}.svg").as_str()
        );
        let png = std::fs::read(&paths[0]).unwrap();
        assert!(
            png.len() > 20_000,
            "PNG suspiciously small: {} bytes",
            png.len()
        );
        assert_eq!(png_size(&png), size);
        let svg = std::fs::read_to_string(&paths[1]).unwrap();
        assert!(svg.contains("<svg"), "no <svg> element");
        assert!(svg.trim_end().ends_with("</svg>"), "SVG not closed");
        for t in texts {
            assert!(svg.contains(t), "SVG lacks the text {t:?}");
        }
    }

    #[test]
    fn plot_robot_two_stage_writes_png_and_svg() {
        let dir = TempDir::new("two-stage");
        let s = synthetic("scara-1", 5000, true, 0.0);
        let paths = plot_robot(&s, &dir.0).unwrap();
        check_pair(
            &paths,
            "scara-1",
            (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
            &[
                "scara-1 (scara2)",
                "axis 1: e_v within ±ρ_v",
                "axis 0: u within ±ū",
                "events: disturbance",
                "task space",
                "t (s)",
            ],
        );
    }

    #[test]
    fn plot_robot_single_stage_omits_velocity_row() {
        let dir = TempDir::new("single-stage");
        let s = synthetic("omni-2", 5000, false, 0.3);
        let paths = plot_robot(&s, &dir.0).unwrap();
        check_pair(
            &paths,
            "omni-2",
            (FIG_W, TITLE_H + 2 * ROW_H + TASK_H),
            &["omni-2 (omni)", "axis 1: e_x within ±ρ_x"],
        );
        let svg = std::fs::read_to_string(&paths[1]).unwrap();
        assert!(
            !svg.contains("e_v within"),
            "velocity panel drawn for a single-stage robot"
        );
    }

    #[test]
    fn plot_compare_writes_both_runs() {
        let dir = TempDir::new("compare");
        let a = synthetic("scara-1", 5000, true, 0.0);
        let mut b = synthetic("scara-1", 4000, true, 1.0);
        b.e_x.iter_mut().flatten().for_each(|v| *v *= 1.2);
        let paths = plot_compare(&a, &b, "baseline", "tuned", &dir.0).unwrap();
        check_pair(
            &paths,
            "scara-1-compare",
            (FIG_W, TITLE_H + CMP_ROW_H + TASK_H),
            &[
                "baseline vs tuned",
                "axis 1: |e_x|/ρ_x",
                "tuned",
                "reference",
            ],
        );
    }

    #[test]
    fn non_finite_values_do_not_break_plotting() {
        let dir = TempDir::new("nan");
        let mut s = synthetic("scara-9", 3000, true, 0.0);
        for k in (0..3000).step_by(7) {
            s.e_x[k][0] = f64::NAN;
            s.rho_x[k][1] = f64::INFINITY;
            s.u[k][1] = f64::NEG_INFINITY;
            s.e_v[k][0] = f64::NAN;
            s.task[k] = [f64::NAN, 0.0];
        }
        s.t[10] = f64::NAN;
        s.u_bar[0] = f64::INFINITY;
        s.events.push((f64::NAN, 1.0, "bad".into()));
        s.events.push((2.5, 2.5, "instant".into()));
        // Ragged rows and a whole axis of NaN.
        s.e_x[20].truncate(1);
        s.rho_v.iter_mut().for_each(|r| r[1] = f64::NAN);
        let paths = plot_robot(&s, &dir.0).unwrap();
        check_pair(
            &paths,
            "scara-9",
            (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
            &["scara-9"],
        );
        let mut all_nan = s.clone();
        all_nan.robot = "all-nan".into();
        all_nan.e_x.iter_mut().flatten().for_each(|v| *v = f64::NAN);
        all_nan.t.iter_mut().for_each(|v| *v = f64::NAN);
        plot_robot(&all_nan, &dir.0).unwrap();
        plot_compare(&s, &all_nan, "a", "b", &dir.0).unwrap();
    }

    #[test]
    fn empty_series_and_odd_names_still_plot() {
        let dir = TempDir::new("empty");
        let s = RobotSeries {
            robot: "../we ird/".into(),
            ..Default::default()
        };
        let paths = plot_robot(&s, &dir.0).unwrap();
        assert_eq!(paths[0], dir.0.join("___we_ird_.png"));
        assert!(paths.iter().all(|p| p.exists()));
        let paths = plot_compare(&s, &s, "a", "b", &dir.0).unwrap();
        assert!(paths.iter().all(|p| p.exists()));
    }

    #[test]
    fn unwritable_directory_is_reported_with_its_path() {
        let dir = TempDir::new("unwritable");
        let file = dir.0.join("regular-file");
        std::fs::write(&file, b"not a directory").unwrap();
        let target = file.join("plots");
        let s = synthetic("scara-1", 100, true, 0.0);
        let err = plot_robot(&s, &target).unwrap_err();
        assert!(matches!(err, PlotError::CreateDir { .. }), "{err:?}");
        assert!(
            err.to_string().contains(&target.display().to_string()),
            "error does not name the path: {err}"
        );
        let err = plot_compare(&s, &s, "a", "b", &target).unwrap_err();
        assert!(err.to_string().contains(&target.display().to_string()));
    }

    #[test]
    fn downsampling_bounds_points_and_keeps_spikes() {
        let mut pts: Vec<(f64, f64)> = (0..100_000)
            .map(|k| (k as f64 * 1e-3, (k as f64 * 1e-3).sin()))
            .collect();
        pts[77_777].1 = 50.0;
        pts[12_345].1 = -40.0;
        let segs = downsample(&pts, MAX_POINTS);
        let total: usize = segs.iter().map(Vec::len).sum();
        assert!(total <= MAX_POINTS, "{total} points");
        assert_eq!(segs.len(), 1);
        let ys: Vec<f64> = segs[0].iter().map(|p| p.1).collect();
        assert!(ys.contains(&50.0) && ys.contains(&-40.0), "spike lost");
        assert!(
            segs[0].windows(2).all(|w| w[0].0 <= w[1].0),
            "time order lost"
        );

        // Short series: untouched, and each non-finite sample breaks the line.
        let short = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
        assert_eq!(
            downsample(&short, MAX_POINTS),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
        assert!(downsample(&[], MAX_POINTS).is_empty());
    }

    #[test]
    fn long_runs_are_downsampled_for_drawing() {
        let dir = TempDir::new("long");
        let s = synthetic("scara-long", 100_000, true, 0.0);
        let started = std::time::Instant::now();
        let paths = plot_robot(&s, &dir.0).unwrap();
        let elapsed = started.elapsed();
        check_pair(
            &paths,
            "scara-long",
            (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
            &["scara-long (scara2)", "100000 ticks"],
        );
        // Every drawn line is capped at MAX_POINTS points, so the SVG stays about the size of
        // the 5000-tick one instead of growing 20-fold.
        let svg = std::fs::metadata(&paths[1]).unwrap().len();
        assert!(svg < 3_000_000, "SVG is {svg} bytes: not downsampled?");
        eprintln!("100k ticks plotted in {elapsed:?}, SVG {svg} bytes");
    }

    #[test]
    fn embedded_font_rasterizes_text() {
        assert!(ensure_font());
        let (w, h) = (240u32, 60u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let style = TextStyle::from((FONT_FAMILY, 32).into_font()).color(&BLACK);
            root.draw_text("e_x ±ρ", &style, (10, 10)).unwrap();
            root.present().unwrap();
        }
        let dark = buf
            .chunks(3)
            .filter(|px| px.iter().all(|&c| c < 100))
            .count();
        assert!(dark > 150, "only {dark} dark pixels: glyphs not rendered");
    }

    #[test]
    fn file_stems_are_sanitized() {
        assert_eq!(file_stem("scara-1_a", ""), "scara-1_a");
        assert_eq!(file_stem("a/b c.d", "-compare"), "a_b_c_d-compare");
        assert_eq!(file_stem("", ""), "robot");
    }
}

/// One law's curves for [`plot_laws`].
#[derive(Debug, Clone, Default)]
pub struct LawCurves {
    /// Legend name.
    pub name: String,
    /// Task-space (or joint 1–2) trajectory.
    pub path: Vec<(f64, f64)>,
    /// (t, ‖u demanded‖).
    pub u_norm: Vec<(f64, f64)>,
}

/// Draws `file` (PNG): left, the trajectories of several laws against the reference; right,
/// ‖u‖ demanded over time with the bound ‖ū‖ dashed. Used by `coordinator compare`.
pub fn plot_laws(
    file: &Path,
    title: &str,
    reference: &[(f64, f64)],
    laws: &[LawCurves],
    u_bar_norm: f64,
) -> Result<(), PlotError> {
    if !ensure_font() {
        return Err(PlotError::Font { path: file.into() });
    }
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
            path: dir.into(),
            source,
        })?;
    }
    let err = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: file.into(),
        message: e.to_string(),
    };
    let colors = [
        TRAJ,
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ];
    let root = BitMapBackend::new(file, (1400, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root.titled(title, (FONT_FAMILY, 22)).map_err(|e| err(&e))?;
    let (left, right) = root.split_horizontally(700);
    let pts = || {
        laws.iter()
            .flat_map(|l| l.path.iter())
            .chain(reference.iter())
    };
    let (x0, x1, y0, y1) = pts().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), (x, y)| (a.min(*x), b.max(*x), c.min(*y), d.max(*y)),
    );
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1e-6);
    let mut ch = ChartBuilder::on(&left)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0 - pad..x1 + pad, y0 - pad..y1 + pad)
        .map_err(|e| err(&e))?;
    ch.configure_mesh().draw().map_err(|e| err(&e))?;
    ch.draw_series(LineSeries::new(
        reference.iter().copied(),
        BLACK.stroke_width(1),
    ))
    .map_err(|e| err(&e))?
    .label("reference")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (l, c) in laws.iter().zip(colors.iter().cycle()) {
        let c = *c;
        ch.draw_series(LineSeries::new(l.path.iter().copied(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(l.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    ch.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    let t1 = laws
        .iter()
        .flat_map(|l| l.u_norm.last().map(|p| p.0))
        .fold(1e-6, f64::max);
    let u1 = laws
        .iter()
        .flat_map(|l| l.u_norm.iter().map(|p| p.1))
        .fold(u_bar_norm, f64::max)
        * 1.1;
    let mut ch = ChartBuilder::on(&right)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t1, 0.0..u1)
        .map_err(|e| err(&e))?;
    ch.configure_mesh()
        .x_desc("t (s)")
        .y_desc("‖u‖ demanded")
        .draw()
        .map_err(|e| err(&e))?;
    ch.draw_series(std::iter::once(DashedPathElement::new(
        vec![(0.0, u_bar_norm), (t1, u_bar_norm)],
        6,
        4,
        BLACK,
    )))
    .map_err(|e| err(&e))?;
    for (l, c) in laws.iter().zip(colors.iter().cycle()) {
        ch.draw_series(LineSeries::new(l.u_norm.iter().copied(), c.stroke_width(1)))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
