//! The panels a figure is made of: a chart with its axes, lines, bounds, shaded event
//! intervals, a funnel panel (e inside ±ρ), a bound panel (u inside ±ū, d against ±d̄), the task-space
//! trajectory and its error.

use super::*;

/// One labelled, coloured time series of a run: `(label, (t, value) points, colour)`.
pub(super) type TimeRun<'a> = (&'a str, &'a [(f64, f64)], RGBColor);

pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

pub(super) fn build_chart<'a, DB: DrawingBackend>(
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

/// Draws `segments` as lines in one series; labels it when `label` is given and there is data.
pub(super) fn draw_lines<'a, DB: DrawingBackend + 'a>(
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
pub(super) fn draw_hline<'a, DB: DrawingBackend + 'a>(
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
pub(super) fn shade_events<'a, DB: DrawingBackend + 'a>(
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
pub(super) fn funnel_panel<DB: DrawingBackend>(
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

/// A signal (the command `u`, the disturbance `d`) against its constant bound (`±ū`, `±d̄`;
/// dashed), with events shaded; `labels` = (signal, bound).
pub(super) fn bound_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    u: &[(f64, f64)],
    u_bar: Option<f64>,
    events: &[(f64, f64, String)],
    labels: (&str, &str),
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
    let mut chart = build_chart(area, caption, x, y, "t (s)", labels.0)?;

    let mut legend = Legend::default();
    shade_events(&mut chart, events, x, y, &mut legend)?;
    if let Some(b) = bound {
        let style = BOUND.stroke_width(2);
        draw_hline(&mut chart, x, b, style, Some(labels.1), &mut legend)?;
        draw_hline(&mut chart, x, -b, style, None, &mut legend)?;
    }
    let style = SIGNAL.stroke_width(1);
    draw_lines(&mut chart, &sig, style, Some(labels.0), &mut legend)?;
    draw_legend(&mut chart, &legend)
}

/// Ratio series `|e|/ρ` of two runs, with the funnel boundary at 1.
pub(super) fn ratio_panel<DB: DrawingBackend>(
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
pub(super) fn task_error_panel<DB: DrawingBackend>(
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
pub(super) fn task_panel<DB: DrawingBackend>(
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

pub(super) fn no_data<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Result<(), String> {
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
