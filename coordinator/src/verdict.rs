//! A run's verdict per robot: did it keep what the run promised?
//!
//! * **Funnels** — |e_x| < ρ_x (and |e_v| < ρ_v for two-stage laws) at every tick seen —
//!   are promised only for a robot running the paper's bounded law whose feasibility report
//!   holds (feas1 and feas2) and whose run kept the report's assumptions (no
//!   `disturbance-exceeded` or `a_r-exceeded` monitor interval): the paper guarantees
//!   nothing otherwise, so a robot leaving its funnels after a jerk beyond d̄ (by design) is
//!   reported, not failed.
//! * **Input bound** — |u_i| ≤ ū_i for every command — is promised for the bounded law
//!   (it holds by construction; a violation would be a bug).
//! * **Deadlines** — misses ≤ `run.miss_budget` of the ticks (default 1 %), and no safe stop
//!   (a watchdog trip) — are the runtime's promise, for every robot and law.
//!
//! `coordinator run` exits with [`EXIT_GUARANTEE_BROKEN`] when some robot broke a promise.

use serde::{Deserialize, Serialize};

use crate::feasibility::RobotFeasibility;
use crate::monitor::kinds;
use crate::summary::RobotStats;
use protocol::RobotConfig;

/// `coordinator run`'s exit status when a robot broke its guarantee (0–4 and 130 are taken).
pub const EXIT_GUARANTEE_BROKEN: u8 = 5;

/// One robot's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotVerdict {
    /// Robot id.
    pub robot: String,
    /// Whether the funnels were promised (bounded law, feasibility report holds, its
    /// assumptions held during the run).
    pub funnels_promised: bool,
    /// Why not, when they were not.
    pub not_promised_because: Option<String>,
    /// Whether the robot stayed inside both funnels at every tick seen.
    pub funnels_kept: bool,
    /// Whether every command respected ū (always promised for the bounded law).
    pub input_bound_kept: bool,
    /// Deadline misses as a share of the run's ticks.
    pub miss_share: f64,
    /// The budget it was held to.
    pub miss_budget: f64,
    /// Safe stops the plant entered.
    pub safe_stops: u64,
    /// Whether every promise held.
    pub kept: bool,
    /// What broke, in words (empty when kept).
    pub broken: Vec<String>,
}

/// The verdict of every robot.
pub fn verdicts(
    stats: &[RobotStats],
    configs: &[RobotConfig],
    feas: &[RobotFeasibility],
    ticks: u64,
) -> Vec<RobotVerdict> {
    stats
        .iter()
        .map(|st| {
            let cfg = configs.iter().find(|c| c.id == st.robot);
            let bounded = cfg.is_some_and(|c| c.law.is_paper_law());
            let feasible = feas
                .iter()
                .find(|f| f.robot == st.robot)
                .is_some_and(|f| f.report.feasible);
            let budget = cfg.map(|c| c.run.miss_budget).unwrap_or(0.01);
            let violated: Vec<&str> = [
                kinds::DISTURBANCE,
                kinds::A_R_EXCEEDED,
                kinds::SAMPLED_X,
                kinds::SAMPLED_V,
            ]
            .into_iter()
            .filter(|k| st.events.get(*k).copied().unwrap_or(0) > 0)
            .collect();
            let because = if !bounded {
                Some("not the bounded law".to_string())
            } else if !feasible {
                Some("feasibility report fails".to_string())
            } else if !violated.is_empty() {
                Some(format!(
                    "assumption broken during the run: {}",
                    violated.join(", ")
                ))
            } else {
                None
            };
            let mut v = judge(st, because.is_none(), bounded, budget, ticks);
            v.not_promised_because = because;
            v
        })
        .collect()
}

/// One robot's verdict from its statistics.
pub fn judge(
    st: &RobotStats,
    funnels_promised: bool,
    input_promised: bool,
    miss_budget: f64,
    ticks: u64,
) -> RobotVerdict {
    let funnels_kept = st.worst_ex_ratio < 1.0 && st.worst_ev_ratio < 1.0;
    let input_bound_kept = st.worst_u_ratio <= 1.0 + 1e-9;
    let miss_share = st.deadline_misses as f64 / ticks.max(1) as f64;
    let safe_stops = st
        .events
        .get(protocol::SAFE_STOP_EVENT)
        .copied()
        .unwrap_or(0);
    let mut broken = Vec::new();
    if funnels_promised && !funnels_kept {
        broken.push(format!(
            "left its funnels (worst |e_x|/ρ_x {:.3}, |e_v|/ρ_v {:.3}) though its feasibility report holds",
            st.worst_ex_ratio, st.worst_ev_ratio
        ));
    }
    if input_promised && !input_bound_kept {
        broken.push(format!("commanded |u|/ū = {:.4} > 1", st.worst_u_ratio));
    }
    if miss_share > miss_budget {
        broken.push(format!(
            "missed {:.2} % of its deadlines (budget {:.2} %)",
            100.0 * miss_share,
            100.0 * miss_budget
        ));
    }
    if safe_stops > 0 {
        broken.push(format!("entered its safe stop ({safe_stops} event(s))"));
    }
    if st.ticks_seen == 0 {
        broken.push("no state was seen".into());
    }
    RobotVerdict {
        robot: st.robot.clone(),
        funnels_promised,
        not_promised_because: None,
        funnels_kept,
        input_bound_kept,
        miss_share,
        miss_budget,
        safe_stops,
        kept: broken.is_empty(),
        broken,
    }
}

/// The verdict table printed at the end of a run.
pub fn table(vs: &[RobotVerdict]) -> String {
    let mut s = String::from("verdict:\n");
    for v in vs {
        let what = if v.kept {
            let why = v.not_promised_because.as_deref().unwrap_or("-");
            let funnels = if v.funnels_promised {
                "funnels kept".to_string()
            } else if v.funnels_kept {
                format!("inside its funnels (not promised: {why})")
            } else {
                format!("left its funnels (not promised: {why})")
            };
            format!(
                "kept: {funnels}, {:.2} % misses (budget {:.2} %)",
                100.0 * v.miss_share,
                100.0 * v.miss_budget
            )
        } else {
            format!("BROKEN: {}", v.broken.join("; "))
        };
        s += &format!("  {:<12} {what}\n", v.robot);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats() -> RobotStats {
        let fleet = crate::fleet::Fleet::default_fleet().expect("embedded fleet");
        crate::summary::RobotTracker::new(&fleet.robots[0])
            .expect("tracker")
            .stats
    }

    #[test]
    fn each_promise_breaks_the_verdict_on_its_own() {
        let mut st = stats();
        st.ticks_seen = 1001;
        st.worst_ex_ratio = 0.5;
        st.worst_ev_ratio = 0.5;
        st.worst_u_ratio = 1.0;
        assert!(judge(&st, true, true, 0.01, 1000).kept);
        st.deadline_misses = 10; // exactly 1 %: within
        assert!(judge(&st, true, true, 0.01, 1000).kept);
        st.deadline_misses = 11;
        let v = judge(&st, true, true, 0.01, 1000);
        assert!(!v.kept && v.broken[0].contains("missed 1.10 %"), "{v:?}");
        st.deadline_misses = 0;
        st.worst_ev_ratio = 1.2;
        assert!(!judge(&st, true, true, 0.01, 1000).kept);
        // not promised (infeasible): reported, not broken
        let v = judge(&st, false, true, 0.01, 1000);
        assert!(v.kept && !v.funnels_kept);
        st.worst_ev_ratio = 0.5;
        st.worst_u_ratio = 1.01;
        assert!(!judge(&st, true, true, 0.01, 1000).kept);
        assert!(judge(&st, true, false, 0.01, 1000).kept);
        st.worst_u_ratio = 1.0;
        st.events.insert(protocol::SAFE_STOP_EVENT.into(), 2);
        let v = judge(&st, true, true, 0.01, 1000);
        assert!(!v.kept && v.safe_stops == 2);
    }
}
