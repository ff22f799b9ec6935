//! Legends: what a panel lists, where the box goes so that it covers no data, and the
//! symbols drawn in it.

use super::*;

/// What a panel's legend lists, and the data points it should not cover.
#[derive(Default)]
pub(super) struct Legend {
    pub(super) labels: Vec<String>,
    /// Points in data coordinates that the legend box should avoid.
    pub(super) avoid: Vec<(f64, f64)>,
}

impl Legend {
    pub(super) fn label(&mut self, label: &str) {
        self.labels.push(label.to_string());
    }

    pub(super) fn avoid_lines(&mut self, segments: &[Vec<(f64, f64)>]) {
        self.avoid.extend(segments.iter().flatten().copied());
    }

    /// A horizontal line at `v` across `x`, sampled densely enough to be seen by the box test.
    pub(super) fn avoid_hline(&mut self, x: (f64, f64), v: f64) {
        const N: u32 = 200;
        self.avoid
            .extend((0..=N).map(|k| (x.0 + (x.1 - x.0) * f64::from(k) / f64::from(N), v)));
    }
}

pub(super) const LEGEND_MARGIN: u32 = 6;

/// Whether any event interval overlaps the time range `x` (and will be shaded).
pub(super) fn has_events(events: &[(f64, f64, String)], x: (f64, f64)) -> bool {
    events
        .iter()
        .any(|&(a, b, _)| a.is_finite() && b.is_finite() && a.min(b) <= x.1 && a.max(b) >= x.0)
}

/// The y range of `ext` (padded by `pad_lo` below) with enough room above the data for a
/// legend of `lines` entries: for panels whose extreme values are horizontal lines across the
/// whole width (bounds), where no corner would otherwise be free.
pub(super) fn with_legend_room<DB: DrawingBackend>(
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
pub(super) const LEGEND_SYMBOL: u32 = 26;

/// Draws the legend in the corner (or edge middle) where it covers the fewest data points.
/// Tick labels: plotters' float printer (scientific for very small or large magnitudes), with
/// rounding residue like `-1e-17` shown as `0`.
pub(super) fn tick_formatter(range: (f64, f64)) -> impl Fn(&f64) -> String {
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

pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(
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
pub(super) fn legend_position<DB: DrawingBackend>(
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

pub(super) fn line_legend(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style)
}

pub(super) type LegendDash = DashedPathElement<std::vec::IntoIter<(i32, i32)>, i32>;

pub(super) fn dash_legend(style: ShapeStyle) -> impl Fn((i32, i32)) -> LegendDash {
    move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 21, y)], 5, 3, style)
}

pub(super) fn box_legend(style: ShapeStyle) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], style)
}
