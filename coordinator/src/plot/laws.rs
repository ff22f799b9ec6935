//! Several laws' trajectories and demanded ‖u‖ in one figure (`coordinator compare`).

use super::*;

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
    let draw = || -> Result<(), String> {
        let root = BitMapBackend::new(file, (1400, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(de)?;
        let root = root.titled(title, (FONT_FAMILY, 22)).map_err(de)?;
        let (left, right) = root.split_horizontally(700);
        paths_panel(&left, reference, laws)?;
        u_norm_panel(&right, laws, u_bar_norm)?;
        root.present().map_err(de)
    };
    draw().map_err(|message| PlotError::Draw {
        path: file.into(),
        message,
    })
}

/// The laws' colours, in turn.
const LAW_COLORS: [RGBColor; 4] = [
    TRAJ,
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Left: every law's trajectory against the reference, with a legend.
fn paths_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    reference: &[(f64, f64)],
    laws: &[LawCurves],
) -> Result<(), String> {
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
    let mut ch = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0 - pad..x1 + pad, y0 - pad..y1 + pad)
        .map_err(de)?;
    ch.configure_mesh().draw().map_err(de)?;
    ch.draw_series(LineSeries::new(
        reference.iter().copied(),
        BLACK.stroke_width(1),
    ))
    .map_err(de)?
    .label("reference")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (l, c) in laws.iter().zip(LAW_COLORS.iter().cycle()) {
        let c = *c;
        ch.draw_series(LineSeries::new(l.path.iter().copied(), c.stroke_width(2)))
            .map_err(de)?
            .label(l.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    ch.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(de)
}

/// Right: every law's demanded ‖u‖ over time, with the bound ‖ū‖ dashed.
fn u_norm_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    laws: &[LawCurves],
    u_bar_norm: f64,
) -> Result<(), String> {
    let t1 = laws
        .iter()
        .flat_map(|l| l.u_norm.last().map(|p| p.0))
        .fold(1e-6, f64::max);
    let u1 = laws
        .iter()
        .flat_map(|l| l.u_norm.iter().map(|p| p.1))
        .fold(u_bar_norm, f64::max)
        * 1.1;
    let mut ch = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t1, 0.0..u1)
        .map_err(de)?;
    ch.configure_mesh()
        .x_desc("t (s)")
        .y_desc("‖u‖ demanded")
        .draw()
        .map_err(de)?;
    ch.draw_series(std::iter::once(DashedPathElement::new(
        vec![(0.0, u_bar_norm), (t1, u_bar_norm)],
        6,
        4,
        BLACK,
    )))
    .map_err(de)?;
    for (l, c) in laws.iter().zip(LAW_COLORS.iter().cycle()) {
        ch.draw_series(LineSeries::new(l.u_norm.iter().copied(), c.stroke_width(1)))
            .map_err(de)?;
    }
    Ok(())
}
