//! Terminal widgets shared by `ppc top` and the coordinator's live view (both on ratatui):
//!
//! * [`table`]: the per-robot table (worst |e|/ρ, saturation share, misses, events, t), as a
//!   ratatui [`ratatui::widgets::Table`] and as plain text for `ppc status`;
//! * [`scroll`]: which rows a table too long for its area shows (scrolled or the worst N).

pub mod scroll;
pub mod table;

pub use scroll::{Nav, Scroll};
pub use table::{robot_table, text_table, worst_first, RobotRow};
