//! The fleet in Foxglove, live and in the recording (docs/foxglove.md).
//!
//! `coordinator run --foxglove [ADDR]` serves a Foxglove WebSocket (the `foxglove` crate's
//! server) with every robot's state, command and telemetry (JSON, on their fleet keys, with
//! the recorder's JSON Schemas), the events, and the 3D view; every recorded run carries the
//! same 3D channels. One idea per file:
//!
//! * [`thread`]: the view's own thread and the bounded, never-blocking queue the pump offers
//!   to ([`Viz`], [`VizInput`]).
//! * [`worker`]: decimation, conversion, sending ([`Worker`]).
//! * [`decimate`]: one message per stream per 1/hz of run time.
//! * [`convert`]: the scene ([`crate::scene`]) as `foxglove.FrameTransforms`,
//!   `foxglove.SceneUpdate` and `foxglove.Log` (protobuf, the crate's own types and schemas).
//! * [`live`]: the WebSocket server and its channels.
//! * [`topics`]: the 3D topics, under `ppc/<fleet>/viz/…` (not fleet keys).
//!
//! The external crate is `::foxglove` here (this module shares its name).

pub mod convert;
pub mod decimate;
pub mod live;
pub mod thread;
pub mod topics;
pub mod worker;

pub use thread::{Viz, VizError, VizInput, VizOptions, VizTotals};
pub use worker::{VizItem, Worker};

/// The default address of `--foxglove`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The default viewer rate (messages per robot per run-time second).
pub const DEFAULT_HZ: f64 = 30.0;
