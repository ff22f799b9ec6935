//! MCAP recording of everything a fleet publishes: one channel per key expression, JSON
//! messages with a JSON Schema derived from the Rust types, the manifest and feasibility
//! report as metadata records; and the 3D view's `foxglove.*` channels, encoded by
//! [`crate::foxglove`] (protobuf) and written as given ([`RecorderInput::offer_encoded`]).
//!
//! * [`schema`]: key → message type → JSON Schema and JSON conversion.
//! * [`writer`]: the recorder (bounded queue + writer thread, flush ≤ 1 s, split, counts).
//! * [`clocked`]: the same writer on a caller's clock (hours written without waiting).
//! * [`reader`]: lenient reading and `recover`.
//! * [`duplicates`]: the ticks a file holds more than once, reported by its readers.
//! * [`published`]: recorded = published, the nodes' end-of-run counts against the file's.

pub mod clocked;
pub mod duplicates;
pub mod published;
pub mod reader;
pub mod schema;
pub mod writer;

pub use duplicates::Duplicate;
pub use published::Completeness;
pub use reader::{read_recording, recover, RecordedMessage, Recording};
pub use writer::{
    ChannelCounts, Compression, EncodedSchema, RecordError, RecordStats, Recorder, RecorderInput,
    RecorderOptions,
};
