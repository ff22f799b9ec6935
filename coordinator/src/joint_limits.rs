//! `coordinator check`: each robot's v̄ and τ̄ against its joints' velocity and torque
//! limits, per axis.
//!
//! The paper's law keeps |v_ref| ≤ v̄ and |τ| ≤ τ̄ (its Stage I and II bounds); a real arm
//! also has a velocity limit per joint (Franka's stop the robot when a joint exceeds it) and
//! a torque limit its actuators clamp to. So:
//!
//! * **v̄ above a joint's velocity limit** (the model's `qd_limit`: the Panda's FER or FR3
//!   figures, a URDF's `<limit velocity>`): flagged. The simulated plant does not enforce
//!   velocity limits, so the run and its feasibility report are unchanged; the flag says the
//!   law may ask a real arm for more than it allows. The paper's v̄ = 6 rad/s is above every
//!   FER (2.175–2.61 rad/s) and FR3 (2.62–5.26 rad/s) joint velocity limit.
//! * **τ̄ above a joint's torque limit** (`tau_limit`, what the actuators clamp to): flagged,
//!   and the robot counts as infeasible — the feasibility conditions assume the law's
//!   |τ| ≤ τ̄ reaches the joint, and the clamp breaks that premise.

use std::fmt::Write as _;

use plant_sim::PlantModel;
use protocol::RobotConfig;
use serde::Serialize;

/// Which bound is above which limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitKind {
    /// v̄ above the joint's velocity limit.
    VBarAboveVelocityLimit,
    /// τ̄ above the joint's torque limit.
    TauBarAboveTorqueLimit,
}

/// One robot axis whose bound exceeds its joint's limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LimitFlag {
    /// Robot id.
    pub robot: String,
    /// Axis, 0-based.
    pub axis: usize,
    /// The joint, as the robot's documentation numbers it (`joint 1` = axis 0).
    pub joint: String,
    /// What is flagged.
    pub kind: LimitKind,
    /// The manifest's bound (v̄ or τ̄ on this axis).
    pub bound: f64,
    /// The joint's limit.
    pub limit: f64,
}

impl LimitFlag {
    /// Whether the flag breaks the feasibility report's premise (τ̄ not deliverable).
    pub fn breaks_feasibility(&self) -> bool {
        self.kind == LimitKind::TauBarAboveTorqueLimit
    }
}

/// The flags of every robot of the fleet, robot by robot, axis by axis.
pub fn fleet_limit_flags(robots: &[RobotConfig]) -> Vec<LimitFlag> {
    robots.iter().flat_map(robot_limit_flags).collect()
}

/// One robot's flags: v̄ against the model's joint velocity limits, τ̄ against its torque
/// limits (torque-input robots; none when the plant cannot be built).
pub fn robot_limit_flags(cfg: &RobotConfig) -> Vec<LimitFlag> {
    let Ok(PlantModel::El(model)) = plant_sim::build::model_for(cfg) else {
        return Vec::new();
    };
    let flag = |axis: usize, kind, bound: f64, limit: f64| LimitFlag {
        robot: cfg.id.clone(),
        axis,
        joint: format!("joint {}", axis + 1),
        kind,
        bound,
        limit,
    };
    let mut flags = Vec::new();
    if let Some(qd) = model.qd_limit() {
        for (i, (v, l)) in cfg.v_bar.iter().zip(qd).enumerate() {
            if v > l {
                flags.push(flag(i, LimitKind::VBarAboveVelocityLimit, *v, *l));
            }
        }
    }
    if let Some(tau_bar) = &cfg.tau_bar {
        for (i, (t, l)) in tau_bar.iter().zip(model.tau_limit()).enumerate() {
            if t > l {
                flags.push(flag(i, LimitKind::TauBarAboveTorqueLimit, *t, *l));
            }
        }
    }
    flags
}

/// The flags as text lines (empty when there are none).
pub fn table(flags: &[LimitFlag]) -> String {
    let mut s = String::new();
    for f in flags {
        let what = match f.kind {
            LimitKind::VBarAboveVelocityLimit => format!(
                "v_bar = {} rad/s is above its velocity limit {} rad/s (a real arm stops; the \
                 simulation does not enforce it)",
                f.bound, f.limit
            ),
            LimitKind::TauBarAboveTorqueLimit => format!(
                "tau_bar = {} N·m is above its torque limit {} N·m (the actuator clamps: \
                 INFEASIBLE)",
                f.bound, f.limit
            ),
        };
        let _ = writeln!(
            s,
            "!!! JOINT LIMIT {} axis {} ({}): {what}",
            f.robot, f.axis, f.joint
        );
    }
    let mut broken: Vec<&str> = flags
        .iter()
        .filter(|f| f.breaks_feasibility())
        .map(|f| f.robot.as_str())
        .collect();
    broken.dedup();
    if !broken.is_empty() {
        let _ = writeln!(
            s,
            "!!! INFEASIBLE: {} — tau_bar above a joint's torque limit",
            broken.join(", ")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::Fleet;

    const PANDA: &str = r#"
[run]
name = "lim"
duration = 1.0
dt = 0.001

[references.wave]
type = "joint-sinusoid"
offset = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
amplitude = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
omega = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]

[[robots]]
id = "arm"
kind = "panda"
reference = "wave"
funnel_x = { p = 1.0, q = 0.1, mu = 0.5 }
funnel_v = { p = 2.0, q = 0.1, mu = 0.5 }
v_bar = [2.0, 2.0, 2.0, 2.0, 3.0, 2.0, 2.0]
tau_bar = [8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 13.0]
bounds = { m_lower = 1.0, m_i = 1.0, v_m = 2.0, d_bar = 0.5 }
"#;

    fn flags(text: &str) -> Vec<LimitFlag> {
        let f = Fleet::load_str("lim.toml", text).unwrap();
        fleet_limit_flags(&f.robots)
    }

    #[test]
    fn v_bar_and_tau_bar_above_a_joints_limits_are_flagged_per_axis() {
        let f = flags(PANDA);
        // FER: joint 5's velocity limit is 2.61 < 3; joint 7's torque limit 12 < 13
        assert_eq!(f.len(), 2, "{f:?}");
        assert_eq!(
            (f[0].axis, f[0].kind, f[0].limit),
            (4, LimitKind::VBarAboveVelocityLimit, 2.61)
        );
        assert_eq!(
            (f[1].axis, f[1].kind, f[1].limit),
            (6, LimitKind::TauBarAboveTorqueLimit, 12.0)
        );
        assert!(f[1].breaks_feasibility() && !f[0].breaks_feasibility());
        let t = table(&f);
        assert!(t.contains("arm axis 4 (joint 5): v_bar = 3 rad/s"), "{t}");
        // the FR3's joint 5 allows 5.26 rad/s
        let fr3 = PANDA.replace(
            "bounds =",
            "panda = { arm = \"fr3-limits-on-fer-dynamics\" }\nbounds =",
        );
        let f = flags(&fr3);
        assert_eq!(f.len(), 1, "{f:?}");
        assert_eq!(f[0].kind, LimitKind::TauBarAboveTorqueLimit);
    }

    #[test]
    fn bounds_within_the_limits_are_not_flagged() {
        let ok = PANDA
            .replace("3.0, 2.0, 2.0]", "2.0, 2.0, 2.0]")
            .replace("8.0, 13.0]", "8.0, 12.0]");
        assert!(flags(&ok).is_empty());
    }
}
