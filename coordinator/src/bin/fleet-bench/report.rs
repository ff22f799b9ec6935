//! The bench's figures, as one JSON object or a Markdown table.

use coordinator::bench::Usage;
use coordinator::hops::Hop;
use coordinator::record::{ChannelCounts, Completeness};
use coordinator::run_summary::RunSummary;
use coordinator::summary::RobotStats;

use crate::args::Args;
use crate::fleet_run::UsageByProcess;

/// The bench's figures, from its three runs.
pub struct Figures {
    n: usize,
    size: usize,
    pairs: usize,
    cores: usize,
    steps: f64,
    rt50: f64,
    rt99: f64,
    rt999: f64,
    rtmax: f64,
    z50: f64,
    z99: f64,
    bare_miss: f64,
    bare_miss_from_due: f64,
    late99: f64,
    late_max: f64,
    late_cmds: u64,
    miss_share: f64,
    worst_robot_share: f64,
    lock_rec: ChannelCounts,
    rt_rec: ChannelCounts,
    rt_completeness: Option<Completeness>,
    lock_msgs_per_s: f64,
    rt_msgs_per_s: f64,
    rt_robot_msgs_per_s: f64,
    tracker_lost: u64,
    realtime_wall_s: f64,
}

impl Figures {
    /// The figures of a lockstep run, a realtime run and bare Zenoh's ping-pong (`n` robots,
    /// payloads of `size` bytes on `pairs` pairs).
    pub fn of(
        lock: &RunSummary,
        rt: &RunSummary,
        bare: &serde_json::Value,
        n: usize,
        size: usize,
        pairs: usize,
    ) -> Figures {
        let f = |k: &str| bare[k].as_f64().unwrap_or(f64::NAN);
        let (rt50, rt99, rt999, rtmax) = rt
            .fleet_rtt
            .map_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN), |p| {
                (p.p50_us, p.p99_us, p.p999_us, p.max_us)
            });
        let robots_max = |k: fn(&RobotStats) -> Option<f64>| -> f64 {
            rt.robots.iter().filter_map(k).fold(f64::NAN, f64::max)
        };
        let ticks = rt.ticks.max(1);
        let per_robot: Vec<u64> = rt.robots.iter().map(|r| r.deadline_misses).collect();
        let misses: u64 = per_robot.iter().sum();
        let total = |v: &RunSummary| v.recording.as_ref().map(|r| r.total()).unwrap_or_default();
        let (lock_rec, rt_rec) = (total(lock), total(rt));
        // per-robot states and commands the coordinator saw (a batch carries many)
        let robot_msgs: u64 = rt.robots.iter().map(|r| r.ticks_seen + r.cmds_seen).sum();
        Figures {
            n,
            size,
            pairs,
            cores: std::thread::available_parallelism()
                .map(|c| c.get())
                .unwrap_or(0),
            steps: lock.robot_steps_per_s,
            rt50,
            rt99,
            rt999,
            rtmax,
            z50: f("p50_us"),
            z99: f("p99_us"),
            bare_miss: f("miss_share"),
            bare_miss_from_due: f("miss_share_from_due"),
            late99: robots_max(|r| r.tick_late_p99_us),
            late_max: robots_max(|r| r.tick_late_max_us),
            late_cmds: rt.robots.iter().map(|r| r.late_cmds).sum(),
            miss_share: misses as f64 / (ticks * n as u64) as f64,
            worst_robot_share: per_robot.iter().copied().max().unwrap_or(0) as f64 / ticks as f64,
            lock_msgs_per_s: lock_rec.received as f64 / lock.wall_time_s,
            rt_msgs_per_s: rt_rec.received as f64 / rt.wall_time_s,
            rt_robot_msgs_per_s: robot_msgs as f64 / rt.wall_time_s,
            lock_rec,
            rt_rec,
            // recorded = published: the nodes' own counts against the file, on the keys they count
            rt_completeness: rt.recording.as_ref().and_then(|r| r.completeness.clone()),
            tracker_lost: rt.tracker_lost,
            realtime_wall_s: rt.wall_time_s,
        }
    }

    /// Recorded against published, in words.
    pub fn completeness(&self) -> String {
        let Some(c) = &self.rt_completeness else {
            return "not checked".into();
        };
        let mut s = if c.published == c.written {
            format!("= {}", c.published)
        } else {
            format!("{} of {}", c.written, c.published)
        };
        if !c.unreported_robots.is_empty() {
            s += &format!(" ({} robots unreported)", c.unreported_robots.len());
        }
        s
    }
}

/// The bench as one JSON object.
pub fn json_report(
    a: &Args,
    f: &Figures,
    usage: &UsageByProcess,
    hops: &[Hop],
) -> serde_json::Value {
    let per = |g: &dyn Fn(&Usage) -> serde_json::Value| {
        usage
            .iter()
            .map(|(k, u)| (k.clone(), g(u)))
            .collect::<serde_json::Map<_, _>>()
    };
    let (lock_rec, rt_rec) = (&f.lock_rec, &f.rt_rec);
    serde_json::json!({
        "robots": f.n, "scara": a.scara, "omni": a.omni, "panda": a.panda, "batch": a.batch,
        "telemetry_every": a.telemetry_every, "dt": a.dt, "cores": f.cores, "payload_bytes": f.size,
        "lockstep_robot_steps_per_s": f.steps,
        "realtime_rtt_p50_us": f.rt50, "realtime_rtt_p99_us": f.rt99,
        "realtime_rtt_p999_us": f.rt999, "realtime_rtt_max_us": f.rtmax,
        "bare_zenoh_rtt_p50_us": f.z50, "bare_zenoh_rtt_p99_us": f.z99,
        "ratio_p50": f.rt50 / f.z50, "ratio_p99": f.rt99 / f.z99,
        "in_plant": a.in_plant, "bare_zenoh_miss_share": f.bare_miss,
        "bare_zenoh_miss_share_from_due": f.bare_miss_from_due,
        "deadline_miss_share": f.miss_share, "worst_robot_miss_share": f.worst_robot_share,
        "late_cmds": f.late_cmds, "tick_late_p99_us": f.late99, "tick_late_max_us": f.late_max,
        "threads": per(&|u| serde_json::json!(u.threads)),
        "realtime_messages_per_s": f.rt_msgs_per_s,
        "realtime_robot_messages_per_s": f.rt_robot_msgs_per_s, "bare_zenoh_pairs": f.pairs,
        "rt_priority": a.rt_priority, "node_priority_args": a.rt_args(),
        "pin": a.pin,
        "lockstep_mcap": {"received": lock_rec.received, "written": lock_rec.written, "dropped": lock_rec.dropped, "messages_per_s": f.lock_msgs_per_s},
        "realtime_mcap": {"received": rt_rec.received, "written": rt_rec.written, "dropped": rt_rec.dropped, "completeness": f.rt_completeness},
        "tracker_lost": f.tracker_lost,
        "processes": per(&|u| serde_json::json!({"cpu_s": u.cpu_s, "peak_rss_mib": u.peak_rss_kib as f64 / 1024.0})),
        "rss_growth_after_first_minute": per(&|u| serde_json::json!(u.growth_after_first_minute())),
        "rss_mib_each_minute": per(&|u| serde_json::json!(u.rss_mib_each_minute())),
        "realtime_wall_s": f.realtime_wall_s,
        "hops": hops,
    })
}

/// `CPU s / peak MiB / threads` of process `k`.
pub fn usage_cell(usage: &UsageByProcess, k: &str) -> String {
    usage
        .get(k)
        .map(|u| {
            format!(
                "{:.1} s / {:.0} MiB / {}",
                u.cpu_s,
                u.peak_rss_kib as f64 / 1024.0,
                u.threads
            )
        })
        .unwrap_or_else(|| "-".into())
}

/// The bench as a Markdown table (and the hops' table with `--hops`).
pub fn print_table(a: &Args, f: &Figures, usage: &UsageByProcess, hops: &[Hop]) {
    let Figures {
        n,
        size,
        pairs,
        cores,
        steps,
        rt50,
        rt99,
        rt999,
        rtmax,
        z50,
        z99,
        ..
    } = *f;
    let (late_cmds, late99, late_max) = (f.late_cmds, f.late99, f.late_max);
    let (rt_msgs_per_s, rt_robot_msgs_per_s) = (f.rt_msgs_per_s, f.rt_robot_msgs_per_s);
    println!("| robots | batch | law | cores | lockstep robot-steps/s | rtt p50 / p99 / p99.9 / max (µs) | bare Zenoh p50 / p99 (µs, {size} B, {pairs} pair(s)) | ratio p50 / p99 | misses fleet / worst robot (late cmds) | bare Zenoh misses from send / from due | tick lateness p99 / max (µs) | msg/s wire / robot | MCAP recv / written / dropped | recorded vs published | CPU / peak RSS / threads: plant, controller, coordinator |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {n} | {} | {} | {cores} | {steps:.0} | {rt50:.0} / {rt99:.0} / {rt999:.0} / {rtmax:.0} | {z50:.0} / {z99:.0} | {:.2} / {:.2} | {:.2} % / {:.2} % ({late_cmds}) | {:.2} % / {:.2} % | {late99:.0} / {late_max:.0} | {rt_msgs_per_s:.0} / {rt_robot_msgs_per_s:.0} | {} / {} / {} | {} | {}, {}, {} |",
        if a.batch { "yes" } else { "no" },
        if a.in_plant { "in plant" } else { "separate" },
        rt50 / z50,
        rt99 / z99,
        100.0 * f.miss_share,
        100.0 * f.worst_robot_share,
        100.0 * f.bare_miss,
        100.0 * f.bare_miss_from_due,
        f.rt_rec.received,
        f.rt_rec.written,
        f.rt_rec.dropped,
        f.completeness(),
        usage_cell(usage, "plant-sim"),
        usage_cell(usage, "controller"),
        usage_cell(usage, "coordinator"),
    );
    if !hops.is_empty() {
        print_hops(hops, usage);
    }
}

/// The hops' table and the threads of each process.
pub fn print_hops(hops: &[Hop], usage: &UsageByProcess) {
    println!("\n| hop | p50 (µs) | p99 (µs) | max (µs) | samples |\n|---|---|---|---|---|");
    for h in hops {
        let p = &h.percentiles;
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {} |",
            h.name, p.p50_us, p.p99_us, p.max_us, p.count
        );
    }
    let threads: Vec<String> = usage
        .iter()
        .map(|(k, u)| format!("{k} {}", u.threads))
        .collect();
    println!("\nthreads (most at once): {}", threads.join(", "));
}
