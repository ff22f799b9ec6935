//! The recorder's memory over a long recording, without waiting for it: writes `--minutes`
//! of a synthetic fleet's traffic (`--robots` × state, command and telemetry at `--rate`
//! Hz, the demo's 5 × 3 × 1 kHz by default) through the real MCAP writer on a simulated
//! clock (`coordinator::record::clocked`), and prints the heap the process holds (a counting
//! global allocator: bytes allocated and not freed) every `--sample-minutes`.
//! `--split-duration 0` writes one file.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use coordinator::record::clocked::{write_load, Load};
use coordinator::record::writer::DEFAULT_SPLIT_DURATION;
use coordinator::record::{Compression, RecorderOptions};

/// Bytes allocated and not yet freed.
static LIVE: AtomicUsize = AtomicUsize::new(0);

struct Counting;

// SAFETY: every call is forwarded to the system allocator unchanged; only a counter moves.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LIVE.fetch_add(new, Ordering::Relaxed);
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

#[derive(Parser)]
#[command(about = "The MCAP writer's memory over simulated hours of a fleet's recording")]
struct Args {
    /// Robots (each a state, a command and a telemetry message per tick).
    #[arg(long, default_value_t = 5)]
    robots: usize,
    /// Ticks per second.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Joints per robot.
    #[arg(long, default_value_t = 2)]
    dof: usize,
    /// Simulated minutes of recording.
    #[arg(long, default_value_t = 60.0)]
    minutes: f64,
    /// Print the heap every this many simulated minutes.
    #[arg(long, default_value_t = 10.0)]
    sample_minutes: f64,
    /// Start a new file after this many simulated seconds (0: one file).
    #[arg(long, default_value_t = DEFAULT_SPLIT_DURATION.as_secs_f64())]
    split_duration: f64,
    /// Where the files go (a temporary directory by default; removed afterwards unless given).
    #[arg(long)]
    dir: Option<PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let keep = a.dir.is_some();
    let dir = a
        .dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("ppc-recmem-{}", std::process::id())));
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    let load = Load {
        fleet: "demo".into(),
        robots: a.robots,
        rate_hz: a.rate,
        dof: a.dof,
    };
    let opts = RecorderOptions {
        compression: Compression::Zstd,
        split_duration: (a.split_duration > 0.0).then(|| Duration::from_secs_f64(a.split_duration)),
        ..RecorderOptions::default()
    };
    let base = LIVE.load(Ordering::Relaxed);
    let started = Instant::now();
    println!("minute  heap_mib  files_finished  wall_s");
    let stats = write_load(
        &dir.join("run.mcap"),
        &load,
        Duration::from_secs_f64(a.minutes * 60.0),
        opts,
        Duration::from_secs_f64(a.sample_minutes * 60.0),
        |now, files| {
            let heap = LIVE.load(Ordering::Relaxed).saturating_sub(base) as f64 / 1048576.0;
            let (m, w) = (now.as_secs_f64() / 60.0, started.elapsed().as_secs_f64());
            println!("{m:>6.1}  {heap:>8.2}  {files:>14}  {w:>6.1}");
        },
    )?;
    let t = stats.total();
    println!(
        "files {} written {} received {}",
        stats.files.len(),
        t.written,
        t.received
    );
    if !keep {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(())
}
