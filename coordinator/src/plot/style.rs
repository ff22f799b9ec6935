//! The figures' layout (sizes in pixels), fonts and colours; the embedded font.

use super::*;

pub(super) const FIG_W: u32 = 1400;
/// Height of the figure title strip.
pub(super) const TITLE_H: u32 = 50;
/// Height of one row of time-axis panels.
pub(super) const ROW_H: u32 = 300;
/// Height of the task-space row.
pub(super) const TASK_H: u32 = 520;
/// Height of the per-axis row in the comparison figure.
pub(super) const CMP_ROW_H: u32 = 340;
/// Width of the (roughly square) task-space panel; the rest of the row holds the error plot.
pub(super) const TASK_W: u32 = 620;

/// At most this many points per drawn line (min/max per bucket, so half as many buckets).
pub(super) const MAX_POINTS: usize = 4000;

pub(super) const FONT_FAMILY: &str = "sans-serif";
pub(super) const TITLE_PT: u32 = 24;
pub(super) const CAPTION_PT: u32 = 17;
pub(super) const LABEL_PT: u32 = 13;
pub(super) const DESC_PT: u32 = 14;
pub(super) const MARGIN: u32 = 8;
pub(super) const X_LABEL_AREA: u32 = 40;
pub(super) const Y_LABEL_AREA: u32 = 64;

pub(super) const SIGNAL: RGBColor = RGBColor(25, 25, 25);
pub(super) const FUNNEL: RGBColor = RGBColor(31, 119, 180);
pub(super) const BOUND: RGBColor = RGBColor(148, 40, 189);
pub(super) const EVENT: RGBColor = RGBColor(230, 50, 50);
pub(super) const RUN_A: RGBColor = RGBColor(31, 119, 180);
pub(super) const RUN_B: RGBColor = RGBColor(255, 127, 14);
pub(super) const REFERENCE: RGBColor = RGBColor(0, 0, 0);
pub(super) const TRAJ: RGBColor = RGBColor(31, 119, 180);

pub(super) static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the embedded font as plotters' "sans-serif" once per process.
pub(super) fn ensure_font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()
    })
}
