//! `zenoh-pingpong`: bare Zenoh round trip between two processes, the baseline the fleet's
//! latency is compared with (`pong` echoes, `ping` measures), as Zenoh's z_ping/z_pong do:
//! express puts, CongestionControl::Block, a callback that answers at once.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use protocol::zenoh_args::CommonArgs;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "zenoh-pingpong", about = "Bare Zenoh round-trip baseline")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
    /// Key prefix (ping on PREFIX/ping, pong on PREFIX/pong).
    #[arg(long, default_value = "ppc/bench/pingpong")]
    prefix: String,
    #[command(flatten)]
    zenoh: CommonArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Echo every ping.
    Pong,
    /// Send pings and print round-trip percentiles (µs) as one JSON line.
    Ping {
        /// Payload size (bytes).
        #[arg(long, default_value_t = 64)]
        size: usize,
        /// Pings to time.
        #[arg(long, default_value_t = 5000)]
        count: usize,
        /// Pings sent first and not timed.
        #[arg(long, default_value_t = 500)]
        warmup: usize,
        /// Pause between pings (µs); 0 = back to back.
        #[arg(long, default_value_t = 0)]
        interval_us: u64,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let session = zenoh::open(cli.zenoh.to_config()?)
        .wait()
        .map_err(|e| anyhow::anyhow!("open: {e}"))?;
    let (ping_key, pong_key) = (
        format!("{}/ping", cli.prefix),
        format!("{}/pong", cli.prefix),
    );
    match cli.cmd {
        Cmd::Pong => {
            let publisher = session
                .declare_publisher(pong_key)
                .congestion_control(CongestionControl::Block)
                .priority(Priority::RealTime)
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let _sub = session
                .declare_subscriber(ping_key)
                .callback(move |s| {
                    let _ = publisher.put(s.payload().clone()).wait();
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            loop {
                std::thread::sleep(Duration::from_secs(3600));
            }
        }
        Cmd::Ping {
            size,
            count,
            warmup,
            interval_us,
        } => {
            let (tx, rx) = mpsc::sync_channel::<()>(16);
            let _sub = session
                .declare_subscriber(pong_key)
                .callback(move |_| {
                    let _ = tx.try_send(());
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let publisher = session
                .declare_publisher(ping_key)
                .congestion_control(CongestionControl::Block)
                .priority(Priority::RealTime)
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let payload = vec![0xA5u8; size];
            // wait for the pong side
            let start = Instant::now();
            loop {
                publisher
                    .put(payload.clone())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                if rx.recv_timeout(Duration::from_millis(100)).is_ok() {
                    break;
                }
                if start.elapsed() > Duration::from_secs(30) {
                    anyhow::bail!("no pong within 30 s");
                }
            }
            let mut rtts = Vec::with_capacity(count);
            for i in 0..warmup + count {
                let t = Instant::now();
                publisher
                    .put(payload.clone())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                rx.recv_timeout(Duration::from_secs(5))
                    .map_err(|_| anyhow::anyhow!("pong lost"))?;
                if i >= warmup {
                    rtts.push(t.elapsed().as_nanos() as u64);
                }
                if interval_us > 0 {
                    std::thread::sleep(Duration::from_micros(interval_us));
                }
            }
            rtts.sort_unstable();
            let p = |q: f64| rtts[((rtts.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
            println!(
                "{{\"size\":{size},\"count\":{count},\"p50_us\":{:.1},\"p99_us\":{:.1},\"p999_us\":{:.1},\"max_us\":{:.1}}}",
                p(0.5),
                p(0.99),
                p(0.999),
                p(1.0)
            );
            Ok(())
        }
    }
}
