//! # ppc-node-runtime: what the fleet's node processes share
//!
//! The `controller`, `plant-sim` and `coordinator` binaries (and the tools next to them) are
//! Zenoh nodes; the libraries they run (the law, the plant models, the analyses) are not.
//! This crate is the node part: sessions, encodings, shutdown, pacing and placement.
//!
//! ## Layout
//!
//! * [`codec`]: the wire encodings as Zenoh's `Encoding`; decoding a sample by it.
//! * [`node`]: shutdown, config fetch, precise sleeping, the loop's congestion control, the
//!   reference subscription, process usage.
//! * [`declare`]: the loop's publishers (express, real-time, the loop's congestion control)
//!   and the liveliness tokens, as both node binaries declare them.
//! * [`zenoh_args`]: the Zenoh examples' common CLI flags and the session config they build.
//! * [`subscribe`]: typed subscriptions: decode, hand on, count what is refused; in Zenoh's
//!   callback, or pulled from a task ([`subscribe::Pulled`]).
//! * [`published`]: [`CountedPublisher`], a publisher counting its puts for the node's
//!   end-of-run report (`protocol::published`).
//! * [`paced`]: puts no loop waits for, made every few ms by a thread of their own.
//! * [`trace`]: hop-by-hop timestamps of the loop (`--trace`), for the latency budget.
//! * [`affinity`]: `--cpus`, every thread of a node on the CPUs listed.
//! * [`rt_priority`]: SCHED_FIFO for a node's threads (`--rt-priority`), or only for the
//!   threads that carry the loop's messages (`--loop-priority`).
//! * [`orphan`]: spawned nodes exit once their coordinator has been gone for a grace period.
//! * [`ports`]: free local ports for listeners, picked outside the kernel's ephemeral range.

pub mod affinity;
pub mod codec;
pub mod declare;
pub mod node;
pub mod orphan;
pub mod paced;
pub mod ports;
pub mod published;
pub mod rt_priority;
pub mod subscribe;
pub mod trace;
pub mod zenoh_args;

pub use codec::{Decoder, TapItemEncoding, ZenohCodec};
pub use published::CountedPublisher;
