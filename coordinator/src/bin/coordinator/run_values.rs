//! The value flags of `coordinator run` (`--verdict`, `--time-mode`, `--pin`,
//! `--compression`), each converted into the library's own type.

use coordinator::record::Compression;
use coordinator::session;
use protocol::Mode;

/// `--verdict`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VerdictMode {
    /// Exit with status 5 when a robot broke its guarantee.
    Exit,
    /// Print the verdict only.
    Report,
}

/// The manifest's `mode`, on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TimeMode {
    Lockstep,
    Realtime,
}

/// Where a realtime run's processes go (`--pin`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Pin {
    /// `loop` when some robot has a controller process, else `off`.
    Auto,
    /// The loop's nodes on the last allowed CPU, the coordinator on the others.
    Loop,
    /// Wherever the OS puts them.
    Off,
}

/// `--compression`: the recording's chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CompressionArg {
    /// None.
    None,
    /// LZ4.
    Lz4,
    /// Zstandard.
    Zstd,
}

impl From<VerdictMode> for session::VerdictMode {
    fn from(v: VerdictMode) -> Self {
        match v {
            VerdictMode::Exit => session::VerdictMode::Exit,
            VerdictMode::Report => session::VerdictMode::Report,
        }
    }
}

impl From<TimeMode> for Mode {
    fn from(m: TimeMode) -> Self {
        match m {
            TimeMode::Lockstep => Mode::Lockstep,
            TimeMode::Realtime => Mode::Realtime,
        }
    }
}

impl From<Pin> for session::Pin {
    fn from(p: Pin) -> Self {
        match p {
            Pin::Auto => session::Pin::Auto,
            Pin::Loop => session::Pin::Loop,
            Pin::Off => session::Pin::Off,
        }
    }
}

impl From<CompressionArg> for Compression {
    fn from(c: CompressionArg) -> Self {
        match c {
            CompressionArg::None => Compression::None,
            CompressionArg::Lz4 => Compression::Lz4,
            CompressionArg::Zstd => Compression::Zstd,
        }
    }
}
