//! Plots of a recorded run, as PNG and SVG files (drawn with `plotters`).
//!
//! * [`plot_robot`]: one figure per robot: per axis, `e_x` inside its funnel `±ρ_x`, `e_v`
//!   inside `±ρ_v` (two-stage robots only), the command `u` against its bound `±ū` and, for a
//!   robot with a scripted disturbance, d(t) against the declared `±d̄`; then the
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
//!
//! * [`plot_laws`] (`laws`): several laws' trajectories and ‖u‖ in one figure.
//!
//! Where is what: `style` (sizes, fonts, colours), `render` (a figure into PNG and SVG),
//! `data` (series prepared for drawing), `legend`, `panels` (the charts a figure is made of),
//! `figures` (the robot and comparison figures). The submodules share their items with each
//! other through this module (`use super::*`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

pub use crate::series::RobotSeries;
pub use laws::{plot_laws, LawCurves};

mod data;
mod figures;
mod laws;
mod legend;
mod panels;
mod render;
mod style;
#[cfg(test)]
mod tests;

use data::*;
use figures::*;
use legend::*;
use panels::*;
use render::*;
use style::*;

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
/// (3) u between ±ū, (4) the disturbance d against ±d̄ (omitted when d is empty); plus a task-space panel with the trajectory against its reference.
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
