//! The per-robot summary table `coordinator run` prints.

use std::fmt::Write as _;

use super::RobotStats;

/// The per-robot summary table.
pub fn table(stats: &[RobotStats]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>7} {:>22} {:>10} {:>10} {:>10} {:>9} {:>9} {:>7} {:>9}",
        "robot",
        "ticks",
        "RMS e_x",
        "max|e|/rx",
        "max|e|/rv",
        "max|u|/u",
        "out x(s)",
        "out v(s)",
        "misses",
        "rtt p99"
    );
    for r in stats {
        let rms: Vec<String> = r.rms_e_x.iter().map(|e| format!("{e:.2e}")).collect();
        let _ = writeln!(
            s,
            "{:<12} {:>7} {:>22} {:>10.4} {:>10.4} {:>10.4} {:>9.3} {:>9.3} {:>7} {:>9}",
            r.robot,
            r.ticks_seen,
            rms.join(","),
            r.worst_ex_ratio,
            r.worst_ev_ratio,
            r.worst_u_ratio,
            r.time_outside_x,
            r.time_outside_v,
            r.deadline_misses,
            r.rtt_p99_us
                .map(|v| format!("{v:.0}us"))
                .unwrap_or_else(|| "-".into())
        );
    }
    s
}
