//! Before a realtime run: can this machine keep the manifest's period?
//!
//! Two probes of about a second each, on the machine the coordinator runs on (where it
//! spawns the nodes):
//!
//! * **tick**: a thread woken at t0 + k·dt as a plant's tick thread is (same precise sleep,
//!   SCHED_FIFO where allowed): the share of wake-ups later than the period is what a law in
//!   the plant's process (`controller = "in-plant"`) can expect to miss;
//! * **loop**: round trips through Zenoh between two processes (`zenoh-pingpong`, pinged at
//!   t0 + k·dt) — the floor under a loop through a controller process: the share over the
//!   period is what such robots can expect to miss.
//!
//! From each it gives the expected miss share and the shortest period whose expected share
//! stays within the run's miss budget.

use std::time::{Duration, Instant};

use serde::Serialize;

/// What a probe found.
#[derive(Debug, Clone, Serialize)]
pub struct Probe {
    /// What was probed.
    pub what: &'static str,
    /// Samples (µs), sorted.
    #[serde(skip)]
    pub samples_us: Vec<f64>,
    /// p50 / p99 / max (µs).
    pub p50_us: f64,
    /// p99 (µs).
    pub p99_us: f64,
    /// max (µs).
    pub max_us: f64,
    /// The share of samples over the period: the expected miss share.
    pub expected_miss_share: f64,
    /// The shortest period (s) whose expected miss share is within the budget.
    pub period_that_holds_s: f64,
}

impl Probe {
    /// Figures of `samples_us` (the time each period needs, µs) against `dt` and `budget`.
    /// `floor_us` is what a period needs beyond the sample (the tick's own work).
    pub fn of(what: &'static str, mut samples_us: Vec<f64>, dt: f64, budget: f64) -> Option<Probe> {
        if samples_us.is_empty() {
            return None;
        }
        samples_us.sort_by(f64::total_cmp);
        let q = |p: f64| samples_us[((samples_us.len() - 1) as f64 * p).round() as usize];
        let over = samples_us.iter().filter(|s| **s > dt * 1e6).count();
        // the period that holds: the (1 − budget) quantile, rounded up to 0.1 ms
        let need_us = q((1.0 - budget).clamp(0.0, 1.0));
        let period = ((need_us / 100.0).ceil() * 100.0 * 1e-6).max(1e-4);
        Some(Probe {
            what,
            p50_us: q(0.5),
            p99_us: q(0.99),
            max_us: q(1.0),
            expected_miss_share: over as f64 / samples_us.len() as f64,
            period_that_holds_s: period,
            samples_us,
        })
    }

    /// One line for the terminal.
    pub fn line(&self, dt: f64, budget: f64) -> String {
        let verdict = if self.expected_miss_share <= budget {
            "holds".to_string()
        } else {
            format!(
                "DOES NOT HOLD: expect about {:.1} % missed deadlines (budget {:.1} %); a period of {:.1} ms would hold",
                100.0 * self.expected_miss_share,
                100.0 * budget,
                1e3 * self.period_that_holds_s
            )
        };
        format!(
            "preflight {}: p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs, {:.2} % over the {:.1} ms period: {verdict}",
            self.what,
            self.p50_us,
            self.p99_us,
            self.max_us,
            100.0 * self.expected_miss_share,
            1e3 * dt
        )
    }
}

/// Wakes at t0 + k·dt for `duration` the way a plant's tick thread does; returns how late
/// each wake-up was plus `work_us` (the tick's own work), in µs.
pub fn probe_ticks(dt: f64, duration: f64, work_us: f64) -> Vec<f64> {
    let h = std::thread::Builder::new()
        .name("preflight".into())
        .spawn(move || {
            let _ = node_runtime::rt_priority::set_thread_fifo(0, 80);
            let n = (duration / dt).ceil() as u64;
            let t0 = Instant::now() + Duration::from_millis(5);
            let mut late = Vec::with_capacity(n as usize);
            for k in 0..n {
                let due = t0 + Duration::from_secs_f64(k as f64 * dt);
                node_runtime::node::sleep_until_precise(due);
                late.push(
                    Instant::now().saturating_duration_since(due).as_secs_f64() * 1e6 + work_us,
                );
            }
            late
        });
    match h {
        Ok(h) => h.join().unwrap_or_default(),
        Err(_) => Vec::new(),
    }
}

/// Round trips (µs) of `zenoh-pingpong` from `bin_dir`, pinged every `dt` for `duration`:
/// empty when the binary is missing or fails.
pub fn probe_zenoh(bin_dir: &std::path::Path, dt: f64, duration: f64) -> Vec<f64> {
    let bin = bin_dir.join("zenoh-pingpong");
    let Ok(port) = node_runtime::ports::free_local_port() else {
        return Vec::new();
    };
    let ep = format!("tcp/127.0.0.1:{port}");
    let Ok(mut pong) = std::process::Command::new(&bin)
        .args(["--no-multicast-scouting", "-l", &ep, "pong"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
    else {
        return Vec::new();
    };
    std::thread::sleep(Duration::from_millis(300));
    let count = ((duration / dt) as usize).max(100).to_string();
    let interval = ((dt * 1e6) as u64).to_string();
    let out = std::process::Command::new(&bin)
        .args([
            "--no-multicast-scouting",
            "-e",
            &ep,
            "ping",
            "--raw",
            "--size",
            "100",
        ])
        .args(["--count", &count, "--interval-us", &interval])
        .output();
    let _ = pong.kill();
    let _ = pong.wait();
    let Ok(out) = out else { return Vec::new() };
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().parse::<f64>().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_misses_and_the_period_that_holds_follow_the_samples() {
        // 98 % at 300 µs, 2 % at 1 500 µs, against a 1 ms period and a 1 % budget
        let mut s = vec![300.0; 980];
        s.extend(vec![1500.0; 20]);
        let p = Probe::of("loop", s, 1e-3, 0.01).unwrap();
        assert!((p.expected_miss_share - 0.02).abs() < 1e-12);
        assert!(
            (p.period_that_holds_s - 1.5e-3).abs() < 1e-12,
            "{}",
            p.period_that_holds_s
        );
        assert!(p.line(1e-3, 0.01).contains("DOES NOT HOLD"));
        // within the budget
        let p = Probe::of("loop", vec![300.0; 1000], 1e-3, 0.01).unwrap();
        assert_eq!(p.expected_miss_share, 0.0);
        assert!(p.line(1e-3, 0.01).ends_with("holds"));
        assert!(Probe::of("loop", Vec::new(), 1e-3, 0.01).is_none());
    }
}
