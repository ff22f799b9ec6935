//! `zenoh-pingpong`: bare Zenoh round trip between two processes, the baseline the fleet's
//! latency is compared with (`pong` echoes, `ping` measures), as Zenoh's z_ping/z_pong do:
//! express puts, CongestionControl::Block, a callback that answers at once. `--pairs K` runs
//! K publisher/subscriber pairs at once (keys `PREFIX/<i>/ping`, `PREFIX/<i>/pong`), the
//! topology of a per-robot fleet of K robots: every round sends K pings and times each one.
//!
//! With `--interval-us` the rounds are due at t0 + k·period, as a plant's ticks are, and
//! every round trip is timed twice: from its send (Zenoh's own figure), and from its round's
//! due instant (the plant's: a command is on time only if it is back by due + period, however
//! late the thread woke). `--tick-priority` puts the pinging thread under SCHED_FIFO as the
//! plant's tick thread is (80 by default there), so the two loops wake alike.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use node_runtime::zenoh_args::CommonArgs;
use zenoh::pubsub::{Publisher, Subscriber};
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
    /// Publisher/subscriber pairs (one per robot of the topology measured).
    #[arg(long, default_value_t = 1)]
    pairs: usize,
    /// Run every thread under SCHED_FIFO at this priority, as the fleet's nodes can.
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Put only Zenoh's receive and transmit threads under SCHED_FIFO at this priority, as
    /// the fleet's nodes' `--loop-priority` does (once the pair's link is up).
    #[arg(long, conflicts_with = "rt_priority")]
    loop_priority: Option<i32>,
    /// Keep every thread on these CPUs (comma-separated), as the fleet's nodes can (`--cpus`).
    #[arg(long, value_delimiter = ',')]
    cpus: Vec<usize>,
    #[command(flatten)]
    zenoh: CommonArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Echo every ping.
    Pong,
    /// Subscribe to every ping and pong and do nothing else: a passive third party on the
    /// loop's keys, as a recorder is (to measure what one costs the round trip).
    Listen,
    /// Send pings and print round-trip percentiles (µs) as one JSON line.
    Ping(PingArgs),
}

#[derive(Debug, Clone, Copy, clap::Args)]
struct PingArgs {
    /// Payload size (bytes).
    #[arg(long, default_value_t = 64)]
    size: usize,
    /// Pings to time.
    #[arg(long, default_value_t = 5000)]
    count: usize,
    /// Pings sent first and not timed.
    #[arg(long, default_value_t = 500)]
    warmup: usize,
    /// Period of the pings (µs): each round starts at t0 + k·period; 0 = back to back.
    #[arg(long, default_value_t = 0)]
    interval_us: u64,
    /// Print every round trip (µs), one per line, instead of the JSON summary.
    #[arg(long)]
    raw: bool,
    /// Put the pinging thread under SCHED_FIFO at this priority, as plant-sim's tick thread
    /// is (`--tick-priority`, 80 there); 0 leaves it at normal priority.
    #[arg(long, default_value_t = 0)]
    tick_priority: i32,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if !cli.cpus.is_empty() {
        node_runtime::affinity::pin_all_threads(&cli.cpus)?;
    }
    let session = zenoh::open(cli.zenoh.to_config()?)
        .wait()
        .map_err(|e| anyhow::anyhow!("open: {e}"))?;
    if let Some(p) = cli.rt_priority {
        node_runtime::rt_priority::set_all_threads_fifo(p)?;
    }
    let keys = PairKeys {
        prefix: &cli.prefix,
        pairs: cli.pairs.max(1),
    };
    match cli.cmd {
        Cmd::Pong => pong(&session, keys, cli.loop_priority),
        Cmd::Listen => listen(&session, keys),
        Cmd::Ping(args) => ping(&session, keys, args, cli.loop_priority),
    }
}

/// The pairs' keys: `PREFIX/<i>/ping` and `PREFIX/<i>/pong`.
#[derive(Debug, Clone, Copy)]
struct PairKeys<'a> {
    prefix: &'a str,
    pairs: usize,
}

impl PairKeys<'_> {
    fn key(&self, i: usize, leaf: &str) -> String {
        format!("{}/{i}/{leaf}", self.prefix)
    }
}

/// An express, blocking, real-time publisher on `key`, as the loop's are.
fn publisher(session: &zenoh::Session, key: String) -> anyhow::Result<Publisher<'static>> {
    session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// `pong`: echoes every pair's pings, forever (`loop_priority` applied at the first ping,
/// once the link's threads exist).
fn pong(
    session: &zenoh::Session,
    keys: PairKeys,
    loop_priority: Option<i32>,
) -> anyhow::Result<()> {
    let mut subs = Vec::new();
    let first = Arc::new(std::sync::Once::new());
    for i in 0..keys.pairs {
        let p = publisher(session, keys.key(i, "pong"))?;
        let first = first.clone();
        subs.push(
            session
                .declare_subscriber(keys.key(i, "ping"))
                .callback(move |s| {
                    if let Some(prio) = loop_priority {
                        first.call_once(|| set_loop_priority(prio));
                    }
                    let _ = p.put(s.payload().clone()).wait();
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?,
        );
    }
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

/// Zenoh's receive and transmit threads under SCHED_FIFO `prio` (`--loop-priority`); a
/// refusal is printed, and the measurement goes on without it.
fn set_loop_priority(prio: i32) {
    let prefixes = node_runtime::rt_priority::LOOP_THREADS;
    if let Err(e) = node_runtime::rt_priority::set_named_threads_fifo(&prefixes, prio) {
        eprintln!("zenoh-pingpong: {e}");
    }
}

/// `listen`: a passive subscriber on every ping and pong, forever.
fn listen(session: &zenoh::Session, keys: PairKeys) -> anyhow::Result<()> {
    let _sub = session
        .declare_subscriber(format!("{}/**", keys.prefix))
        .callback(|s| {
            std::hint::black_box(s.payload().len());
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

/// The ping side's ends of the pairs: a publisher per pair, and the pong receipts (each
/// pong callback stamps its pair's receipt and reports the pair on `rx`).
struct Pinger {
    pubs: Vec<Publisher<'static>>,
    got: Arc<Mutex<Vec<Option<Instant>>>>,
    rx: mpsc::Receiver<usize>,
    _subs: Vec<Subscriber<()>>,
}

/// `ping`: waits for every pair to answer, times the rounds, prints the round trips.
fn ping(
    session: &zenoh::Session,
    keys: PairKeys,
    args: PingArgs,
    loop_priority: Option<i32>,
) -> anyhow::Result<()> {
    let pinger = Pinger::declare(session, keys)?;
    let payload = vec![0xA5u8; args.size];
    pinger.wait_ready(&payload)?;
    if let Some(prio) = loop_priority {
        set_loop_priority(prio);
    }
    if args.tick_priority > 0 {
        node_runtime::rt_priority::set_thread_fifo(0, args.tick_priority)?;
    }
    let mut timed = pinger.time_rounds(&payload, args)?;
    if args.raw {
        for r in &timed.rtts {
            println!("{:.1}", *r as f64 / 1e3);
        }
        return Ok(());
    }
    timed.rtts.sort_unstable();
    timed.from_due.sort_unstable();
    print_summary(&timed, keys.pairs, args)
}

/// The timed round trips (ns): from each ping's send, and from its round's due instant
/// t0 + k·period (equal to the first without a period).
struct Timed {
    rtts: Vec<u64>,
    from_due: Vec<u64>,
}

impl Pinger {
    fn declare(session: &zenoh::Session, keys: PairKeys) -> anyhow::Result<Self> {
        let pairs = keys.pairs;
        let got: Arc<Mutex<Vec<Option<Instant>>>> = Arc::new(Mutex::new(vec![None; pairs]));
        let (tx, rx) = mpsc::sync_channel::<usize>(pairs.max(16));
        let mut subs = Vec::new();
        let mut pubs = Vec::new();
        for i in 0..pairs {
            let (tx, got) = (tx.clone(), got.clone());
            subs.push(
                session
                    .declare_subscriber(keys.key(i, "pong"))
                    .callback(move |_| {
                        let now = Instant::now();
                        got.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(now);
                        let _ = tx.try_send(i);
                    })
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?,
            );
            pubs.push(publisher(session, keys.key(i, "ping"))?);
        }
        Ok(Self {
            pubs,
            got,
            rx,
            _subs: subs,
        })
    }

    /// Pings every pair that has not answered yet until all have (30 s at most).
    fn wait_ready(&self, payload: &[u8]) -> anyhow::Result<()> {
        let pairs = self.pubs.len();
        let start = Instant::now();
        let mut ready = vec![false; pairs];
        while ready.iter().any(|r| !r) {
            for (i, p) in self.pubs.iter().enumerate() {
                if !ready[i] {
                    p.put(payload.to_vec())
                        .wait()
                        .map_err(|e| anyhow::anyhow!("{e}"))?;
                }
            }
            while let Ok(i) = self.rx.recv_timeout(Duration::from_millis(100)) {
                ready[i] = true;
            }
            if start.elapsed() > Duration::from_secs(30) {
                anyhow::bail!("no pong within 30 s on some of the {pairs} pairs");
            }
        }
        Ok(())
    }

    /// The warm-up and the timed rounds, at fixed instants t0 + k·interval as a plant's
    /// ticks are: the round trips of the timed ones, from send and from due.
    fn time_rounds(&self, payload: &[u8], args: PingArgs) -> anyhow::Result<Timed> {
        let pairs = self.pubs.len();
        let mut timed = Timed {
            rtts: Vec::with_capacity(args.count * pairs),
            from_due: Vec::with_capacity(args.count * pairs),
        };
        let t0 = Instant::now();
        for round in 0..args.warmup + args.count {
            let due = (args.interval_us > 0)
                .then(|| t0 + Duration::from_micros(args.interval_us * round as u64));
            if let Some(due) = due {
                node_runtime::node::sleep_until_precise(due);
            }
            let sent = self.one_round(payload)?;
            if round >= args.warmup {
                let got = self.got.lock().unwrap_or_else(|e| e.into_inner());
                for (g, t) in got.iter().zip(&sent) {
                    if let Some(g) = g {
                        let from = due.unwrap_or(*t);
                        timed.rtts.push(g.duration_since(*t).as_nanos() as u64);
                        timed
                            .from_due
                            .push(g.duration_since(from).as_nanos() as u64);
                    }
                }
            }
        }
        Ok(timed)
    }

    /// One ping per pair, then every pong (5 s at most each): when each ping was sent.
    fn one_round(&self, payload: &[u8]) -> anyhow::Result<Vec<Instant>> {
        self.got
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter_mut()
            .for_each(|g| *g = None);
        let mut sent = Vec::with_capacity(self.pubs.len());
        for p in &self.pubs {
            sent.push(Instant::now());
            p.put(payload.to_vec())
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        for _ in 0..self.pubs.len() {
            self.rx
                .recv_timeout(Duration::from_secs(5))
                .map_err(|_| anyhow::anyhow!("pong lost"))?;
        }
        Ok(sent)
    }
}

/// The quantile `q` (µs) of the sorted round trips `ns`.
fn quantile_us(ns: &[u64], q: f64) -> f64 {
    ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 / 1e3
}

/// The share of the round trips `ns` longer than the period (0 without one): what a loop
/// at this period would miss over bare Zenoh (every round trip timed, none censored).
fn miss_share(ns: &[u64], interval_us: u64) -> f64 {
    if interval_us == 0 {
        return 0.0;
    }
    ns.iter().filter(|r| **r > interval_us * 1000).count() as f64 / ns.len() as f64
}

/// The JSON summary line of the sorted round trips: percentiles from send, and the miss
/// shares from send (`miss_share`) and from the due instant (`miss_share_from_due`, the
/// plant's rule).
fn print_summary(t: &Timed, pairs: usize, args: PingArgs) -> anyhow::Result<()> {
    let PingArgs {
        size,
        count,
        interval_us,
        ..
    } = args;
    if t.rtts.is_empty() {
        anyhow::bail!("no round trip timed");
    }
    let p = |q: f64| quantile_us(&t.rtts, q);
    println!(
        "{{\"size\":{size},\"pairs\":{pairs},\"count\":{count},\"interval_us\":{interval_us},\"tick_priority\":{},\"p50_us\":{:.1},\"p99_us\":{:.1},\"p999_us\":{:.1},\"max_us\":{:.1},\"miss_share\":{},\"from_due_p50_us\":{:.1},\"from_due_p99_us\":{:.1},\"miss_share_from_due\":{}}}",
        args.tick_priority,
        p(0.5),
        p(0.99),
        p(0.999),
        p(1.0),
        miss_share(&t.rtts, interval_us),
        quantile_us(&t.from_due, 0.5),
        quantile_us(&t.from_due, 0.99),
        miss_share(&t.from_due, interval_us),
    );
    Ok(())
}
