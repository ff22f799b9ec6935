//! # Replaying a recorded run, and recording a fleet from the wire
//!
//! `coordinator replay FILE` republishes a recording on Zenoh with its original timing, as
//! `ros2 bag play` does, so monitors, the Foxglove view and outside clients can be developed
//! against recordings; `coordinator record --fleet NAME` records a fleet this coordinator
//! does not run (such as a replay) into the same MCAP. docs/replay.md is the user's page.
//!
//! * [`timeline`]: the recording (and its split files) as wire messages on the replay
//!   fleet's keys, in log-time order; what is skipped and why.
//! * [`wire`]: a recorded JSON message back to its type's encoding and wire bytes.
//! * [`guard`]: the fleet-name rule — never the recorded fleet's own name, never a live
//!   fleet's keys.
//! * [`serve`]: the replayed fleet's config and status queryables and liveliness token.
//! * [`play`]: the replay itself ([`replay`]).
//! * [`sink`], [`record`]: `coordinator record` ([`record_fleet`]).
//! * [`error`]: what fails ([`ReplayError`]).

pub mod error;
pub mod guard;
pub mod play;
pub mod record;
pub mod serve;
pub mod sink;
pub mod timeline;
pub mod wire;

pub use error::ReplayError;
pub use play::{replay, ReplayOptions, ReplayReport};
pub use record::{record_fleet, Ended, FleetRecordOptions, FleetRecording};
