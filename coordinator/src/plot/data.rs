//! Series prepared for drawing: per-axis points, ratios, downsampling (min and max per
//! bucket, so spikes survive), extents and labels.

use super::*;

pub(super) fn finite(p: (f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// `(t[k], f(rows[k][axis]))` for every tick present in both; a missing entry is NaN.
pub(super) fn axis_series(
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
pub(super) fn ratio_series(
    t: &[f64],
    e: &[Vec<f64>],
    rho: &[Vec<f64>],
    axis: usize,
) -> Vec<(f64, f64)> {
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
pub(super) fn task_error_series(s: &RobotSeries) -> Vec<(f64, f64)> {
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
pub(super) fn downsample(pts: &[(f64, f64)], max_points: usize) -> Vec<Vec<(f64, f64)>> {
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
pub(super) fn path_segments(pts: &[[f64; 2]], max_points: usize) -> Vec<Vec<(f64, f64)>> {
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

pub(super) fn negate(segments: &[Vec<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
    segments
        .iter()
        .map(|s| s.iter().map(|&(t, v)| (t, -v)).collect())
        .collect()
}

/// The finite extent of some values, turned into a padded, non-degenerate plot range.
#[derive(Debug, Clone, Copy)]
pub(super) struct Extent {
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Extent {
    pub(super) fn new() -> Self {
        Extent {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    pub(super) fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    pub(super) fn add_ys(&mut self, segments: &[Vec<(f64, f64)>]) {
        segments.iter().flatten().for_each(|p| self.add(p.1));
    }

    pub(super) fn add_xs(&mut self, segments: &[Vec<(f64, f64)>]) {
        segments.iter().flatten().for_each(|p| self.add(p.0));
    }

    pub(super) fn is_empty(&self) -> bool {
        self.lo > self.hi
    }

    /// `(lo, hi)` padded by `pad` of the span; `(0, 1)` when empty, widened when degenerate.
    pub(super) fn range(&self, pad: f64) -> (f64, f64) {
        self.range_padded(pad, pad)
    }

    /// Like [`Extent::range`] with separate padding below and above (room for a legend).
    pub(super) fn range_padded(&self, pad_lo: f64, pad_hi: f64) -> (f64, f64) {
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

pub(super) fn time_range(ts: &[&[f64]]) -> (f64, f64) {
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
pub(super) fn axis_count(s: &RobotSeries) -> usize {
    [&s.e_x, &s.rho_x, &s.e_v, &s.rho_v, &s.u]
        .iter()
        .flat_map(|rows| rows.iter().map(Vec::len))
        .chain(std::iter::once(s.u_bar.len()))
        .max()
        .unwrap_or(0)
}

pub(super) fn two_stage(s: &RobotSeries) -> bool {
    s.e_v.iter().any(|row| !row.is_empty())
}

/// Whether the series carries a disturbance (a robot with a scripted one).
pub(super) fn has_disturbance(s: &RobotSeries) -> bool {
    s.d.iter().any(|row| !row.is_empty())
}

pub(super) fn has_task(s: &RobotSeries) -> bool {
    s.task.iter().any(|p| finite((p[0], p[1])))
}

pub(super) fn has_task_ref(s: &RobotSeries) -> bool {
    s.task_ref.iter().any(|p| finite((p[0], p[1])))
}

/// "scara-1 (scara2)", or just the id when the kind is empty.
pub(super) fn who(s: &RobotSeries) -> String {
    if s.kind.is_empty() {
        s.robot.clone()
    } else {
        format!("{} ({})", s.robot, s.kind)
    }
}

pub(super) fn span_text(s: &RobotSeries) -> String {
    let mut e = Extent::new();
    s.t.iter().for_each(|&v| e.add(v));
    if e.is_empty() {
        format!("{} ticks", s.t.len())
    } else {
        format!("{} ticks, t = {:.3} … {:.3} s", s.t.len(), e.lo, e.hi)
    }
}

/// "events: a, b" from the distinct event kinds (shortened when long).
pub(super) fn event_label(all: &[&str]) -> String {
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
