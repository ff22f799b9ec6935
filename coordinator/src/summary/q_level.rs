//! [`QLevel`]: when the error reached the funnel's steady-state width q, the "q-level"
//! |e_i| ≤ q_i on every axis (ρ(t) = e^{−μt}(p − q) + q tends to q; the paper's funnels
//! prescribe the decay, not that the error reaches q), and whether it stayed there.

use protocol::manifest::LawSpec;
use protocol::RobotConfig;
use serde::{Deserialize, Serialize};

/// The time to the q-level of one stage over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct QLevel {
    /// The first tick's t at which |e_i| ≤ q_i held on every axis.
    pub first: Option<f64>,
    /// The t from which |e_i| ≤ q_i held on every axis at every tick seen to the last one
    /// (`None` when the last tick seen was outside it).
    pub settled: Option<f64>,
}

/// Whether |e_i| ≤ q_i on every axis (`false` for a non-finite error or no axes).
pub fn within(e: &[f64], q: &[f64]) -> bool {
    !e.is_empty() && e.len() == q.len() && e.iter().zip(q).all(|(e, q)| e.abs() <= *q)
}

impl QLevel {
    /// Accounts one tick at time `t` with error `e` against the widths `q`.
    pub fn update(&mut self, t: f64, e: &[f64], q: &[f64]) {
        if within(e, q) {
            self.first.get_or_insert(t);
            self.settled.get_or_insert(t);
        } else {
            self.settled = None;
        }
    }
}

/// q_x of `cfg`, and q_v of its velocity stage when its law has one.
pub fn widths(cfg: &RobotConfig) -> (Vec<f64>, Option<Vec<f64>>) {
    let q_v = match &cfg.law {
        LawSpec::TwoStage { funnel_v } => Some(funnel_v.q.clone()),
        LawSpec::Classic(c) => c.velocity_stage.as_ref().map(|s| s.funnel_v.q.clone()),
        LawSpec::SingleStage | LawSpec::Pid(_) | LawSpec::Mpc(_) => None,
    };
    (cfg.funnel_x.q.clone(), q_v)
}

/// "1.234" for a time, "never" for none.
pub fn text(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.3}"))
        .unwrap_or_else(|| "never".into())
}

/// The time-to-q-level table: per robot, when |e_i| ≤ q_i first held on every axis and
/// from when it held to the end ("never" when it did not), for e_x and (velocity stage) e_v.
pub fn table(stats: &[super::RobotStats]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "time to q-level (s): |e_i| <= q_i on every axis first, and from then to the end\n",
    );
    let _ = writeln!(
        s,
        "{:<12} {:>9} {:>9} {:>9} {:>9}",
        "robot", "x first", "x stays", "v first", "v stays"
    );
    for r in stats {
        let v = r.q_level_v.as_ref();
        let dash = || "-".to_string();
        let _ = writeln!(
            s,
            "{:<12} {:>9} {:>9} {:>9} {:>9}",
            r.robot,
            text(r.q_level_x.first),
            text(r.q_level_x.settled),
            v.map(|l| text(l.first)).unwrap_or_else(dash),
            v.map(|l| text(l.settled)).unwrap_or_else(dash),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// e(t) = 0.1 e^{−t} on two axes (the second scaled by 2), sampled every 10 ms, against
    /// q = (0.01, 0.01): axis 0 enters at ln 10 s, axis 1 at ln 20 s.
    #[test]
    fn a_decaying_error_enters_when_its_slowest_axis_does_and_stays() {
        let q = [0.01, 0.01];
        let mut lv = QLevel::default();
        let ts: Vec<f64> = (0..1000).map(|k| k as f64 * 0.01).collect();
        for &t in &ts {
            let e = 0.1 * (-t).exp();
            lv.update(t, &[e, -2.0 * e], &q);
        }
        let enter = ts.iter().copied().find(|t| 0.2 * (-t).exp() <= 0.01);
        assert_eq!(lv.first, enter);
        assert!((lv.first.unwrap() - 20f64.ln()).abs() < 0.01, "{lv:?}");
        assert_eq!(lv.settled, lv.first);
    }

    #[test]
    fn leaving_again_moves_settled_to_the_last_entry_and_ending_outside_clears_it() {
        let q = [0.5];
        let mut lv = QLevel::default();
        // outside, inside at 1, out at 2, back at 3 to the end
        for (t, e) in [(0.0, 1.0), (1.0, 0.2), (2.0, -0.6), (3.0, 0.5), (4.0, -0.1)] {
            lv.update(t, &[e], &q);
        }
        assert_eq!(lv.first, Some(1.0));
        assert_eq!(lv.settled, Some(3.0));
        lv.update(5.0, &[0.7], &q);
        assert_eq!(
            lv,
            QLevel {
                first: Some(1.0),
                settled: None
            }
        );
    }

    #[test]
    fn a_nan_or_empty_error_is_not_within() {
        assert!(!within(&[f64::NAN], &[1.0]));
        assert!(!within(&[], &[]));
        assert!(within(&[-1.0, 0.0], &[1.0, 0.0]));
    }
}
