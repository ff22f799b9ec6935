//! `ppc hz KEY`: the rate of the messages on a key expression over a window (as
//! `ros2 topic hz`): messages per second, the gaps between them, and per robot (a batch
//! counts once for each robot it carries).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use protocol::keys::{fleet_of, parse, Key};
use protocol::FleetKeys;
use zenoh::bytes::Encoding;
use zenoh::Wait;

use super::{Client, ClientError};
use crate::batch::Traffic;

/// The messages of one window.
#[derive(Debug, Clone)]
pub struct Rates {
    start: Instant,
    last: Option<Instant>,
    msgs: u64,
    gap_min: f64,
    gap_max: f64,
    gap_sum: f64,
    gap_sq: f64,
    per_robot: BTreeMap<String, u64>,
}

impl Rates {
    /// A window starting at `start`.
    pub fn new(start: Instant) -> Rates {
        Rates {
            start,
            last: None,
            msgs: 0,
            gap_min: f64::INFINITY,
            gap_max: 0.0,
            gap_sum: 0.0,
            gap_sq: 0.0,
            per_robot: BTreeMap::new(),
        }
    }

    /// A message at `now` carrying `robots`' messages.
    pub fn add(&mut self, now: Instant, robots: impl IntoIterator<Item = String>) {
        if let Some(l) = self.last {
            let g = now.saturating_duration_since(l).as_secs_f64();
            self.gap_min = self.gap_min.min(g);
            self.gap_max = self.gap_max.max(g);
            self.gap_sum += g;
            self.gap_sq += g * g;
        }
        self.last = Some(now);
        self.msgs += 1;
        for r in robots {
            *self.per_robot.entry(r).or_default() += 1;
        }
    }

    /// Messages per second over the window up to `now`.
    pub fn rate(&self, now: Instant) -> f64 {
        self.msgs as f64
            / now
                .saturating_duration_since(self.start)
                .as_secs_f64()
                .max(1e-9)
    }

    /// Each robot's messages per second over the window up to `now`.
    pub fn robot_rates(&self, now: Instant) -> BTreeMap<String, f64> {
        let w = now
            .saturating_duration_since(self.start)
            .as_secs_f64()
            .max(1e-9);
        self.per_robot
            .iter()
            .map(|(r, n)| (r.clone(), *n as f64 / w))
            .collect()
    }

    /// The window's report: rate, gaps (ms), per-robot rates.
    pub fn report(&self, key: &str, now: Instant) -> String {
        let w = now.saturating_duration_since(self.start).as_secs_f64();
        let mut s = format!(
            "{key}: average rate {:.1} msg/s ({} in {w:.2} s)",
            self.rate(now),
            self.msgs
        );
        if self.msgs > 1 {
            let n = (self.msgs - 1) as f64;
            let mean = self.gap_sum / n;
            let sd = (self.gap_sq / n - mean * mean).max(0.0).sqrt();
            s += &format!(
                "\n  gaps: min {:.3} ms, max {:.3} ms, std dev {:.3} ms",
                1e3 * self.gap_min,
                1e3 * self.gap_max,
                1e3 * sd
            );
        }
        for (r, hz) in self.robot_rates(now) {
            s += &format!("\n  {r}: {hz:.1} msg/s");
        }
        s
    }
}

/// The robots a message on `key` carries: its key's robot, or a batch's robots.
pub fn robots_of(key: &str, encoding: &Encoding, bytes: &[u8]) -> Vec<String> {
    let Some(fleet) = fleet_of(key) else {
        return Vec::new();
    };
    match parse(fleet, key) {
        Some(Key::Robot { id, .. }) => vec![id.to_string()],
        Some(Key::BatchState(_) | Key::BatchCmd { .. } | Key::BatchTelemetry(_)) => {
            let Ok(keys) = FleetKeys::new(fleet) else {
                return Vec::new();
            };
            match crate::batch::decode(&keys, key, encoding, bytes) {
                Some(Ok(items)) => items.iter().filter_map(robot_of).collect(),
                _ => Vec::new(),
            }
        }
        _ => Vec::new(),
    }
}

fn robot_of(t: &Traffic) -> Option<String> {
    match t {
        Traffic::State(s) => Some(s.robot.clone()),
        Traffic::Cmd(c) => Some(c.robot.clone()),
        Traffic::Telemetry(t) => Some(t.robot.clone()),
        Traffic::Raw { .. } => None,
    }
}

/// Counts the messages on `key` per `window`, handing each window's report to `out`, for
/// `windows` windows (0: until interrupted).
pub fn run(
    client: &Client,
    key: &str,
    window: Duration,
    windows: u64,
    mut out: impl FnMut(&str),
) -> Result<(), ClientError> {
    let key = client.resolve(key);
    let sub = client
        .session
        .declare_subscriber(&key)
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .wait()
        .map_err(|e| ClientError::Zenoh(format!("subscribing {key}: {e}")))?;
    let mut done = 0;
    loop {
        let start = Instant::now();
        let mut rates = Rates::new(start);
        while let Some(left) = (start + window).checked_duration_since(Instant::now()) {
            match sub.recv_timeout(left) {
                Ok(Some(s)) => {
                    let bytes = s.payload().to_bytes();
                    rates.add(
                        Instant::now(),
                        robots_of(s.key_expr().as_str(), s.encoding(), &bytes),
                    );
                }
                Ok(None) => {}
                Err(_) => return Ok(()),
            }
        }
        out(&rates.report(&key, Instant::now()));
        done += 1;
        if windows > 0 && done >= windows {
            return Ok(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_count_messages_and_robots_over_the_window() {
        let t0 = Instant::now();
        let mut r = Rates::new(t0);
        for i in 1..=100u64 {
            r.add(
                t0 + Duration::from_millis(10 * i),
                ["a".to_string(), "b".to_string()],
            );
        }
        let end = t0 + Duration::from_secs(1);
        assert!((r.rate(end) - 100.0).abs() < 1e-9);
        assert!((r.robot_rates(end)["b"] - 100.0).abs() < 1e-9);
        let rep = r.report("k", end);
        assert!(
            rep.starts_with("k: average rate 100.0 msg/s (100 in 1.00 s)"),
            "{rep}"
        );
        assert!(rep.contains("min 10.000 ms, max 10.000 ms"), "{rep}");
        assert!(rep.contains("\n  a: 100.0 msg/s"), "{rep}");
    }

    #[test]
    fn a_batch_counts_for_each_robot_it_carries() {
        use node_runtime::ZenohCodec;
        use protocol::WireMessage;
        let k = FleetKeys::new("f").expect("fleet");
        let b = protocol::CmdBatchMsg {
            node: "c".into(),
            cmds: ["x", "y"]
                .map(|r| protocol::CmdMsg {
                    robot: r.into(),
                    run_id: 1,
                    seq: 1,
                    t: 0.0,
                    u: vec![0.0],
                })
                .to_vec(),
        };
        let key = k.batch_cmd("p", "c");
        assert_eq!(
            robots_of(&key, &protocol::CmdBatchMsg::encoding(), &b.encode()),
            ["x", "y"]
        );
        assert_eq!(robots_of(&k.state("z"), &Encoding::default(), &[]), ["z"]);
    }
}
