//! Joint references of a two-link planar arm from a task-space path, by inverse kinematics.

pub use protocol::Elbow;

use super::{TaskPath, Trajectory};

/// Errors of building an IK reference.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// A link length is not finite and positive.
    #[error("link length {field} = {value}: must be finite and > 0")]
    BadLink {
        /// `l1` or `l2`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The path leaves the arm's workspace or comes within `margin` of a singularity.
    #[error("path point ({x:.3}, {y:.3}) at t = {t:.3} s is {reach:.3} m from the base: outside the arm's well-conditioned workspace [{min:.3}, {max:.3}] m")]
    OutOfReach {
        /// Path x.
        x: f64,
        /// Path y.
        y: f64,
        /// When.
        t: f64,
        /// Distance from the base.
        reach: f64,
        /// Inner limit.
        min: f64,
        /// Outer limit.
        max: f64,
    },
    /// The path winds around the base, so θ1 would need to wrap.
    #[error("path sweeps more than ±π/2 around the base direction of its centre (at t = {t:.3} s); θ1 would jump")]
    WindsAroundBase {
        /// When.
        t: f64,
    },
    /// A path parameter is NaN or infinite.
    #[error("path has a non-finite parameter")]
    NonFinite,
}

/// θ_ref(t) from p(t) by closed-form IK of a two-link arm with link lengths l1, l2:
///
/// c2 = (‖p‖² − l1² − l2²)/(2 l1 l2), θ2 = ±acos(c2),
/// θ1 = atan2(p_y, p_x) − atan2(l2 s2, l1 + l2 c2),
/// θ̇ = J(θ)⁻¹ ṗ with J = [[−l1 s1 − l2 s12, −l2 s12], [l1 c1 + l2 c12, l2 c12]], det J = l1 l2 s2.
///
/// Built only for paths that stay inside the workspace with a margin from the singular
/// configurations (arm straight or folded), so θ̇_ref stays bounded.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaraIk {
    path: TaskPath,
    l1: f64,
    l2: f64,
    elbow: Elbow,
    base_angle: f64,
}

impl ScaraIk {
    /// Relative margin kept from the workspace boundary: |s2| ≥ about 0.3.
    pub const REACH_MARGIN: f64 = 0.05;

    /// Checks the path over one period (or 100 s for a still one) against the workspace.
    pub fn new(path: TaskPath, l1: f64, l2: f64, elbow: Elbow) -> Result<Self, IkError> {
        for (field, value) in [("l1", l1), ("l2", l2)] {
            if !value.is_finite() || value <= 0.0 {
                return Err(IkError::BadLink { field, value });
            }
        }
        if !path.is_finite() {
            return Err(IkError::NonFinite);
        }
        let c = path.center();
        let base_angle = c[1].atan2(c[0]);
        let max = (l1 + l2) * (1.0 - Self::REACH_MARGIN);
        let min = (l1 - l2).abs() + (l1 + l2) * Self::REACH_MARGIN;
        let horizon = if path.period().is_finite() {
            path.period()
        } else {
            100.0
        };
        for k in 0..=2000 {
            let t = horizon * k as f64 / 2000.0;
            let (p, _) = path.eval2(t);
            let reach = p[0].hypot(p[1]);
            if !(min..=max).contains(&reach) {
                return Err(IkError::OutOfReach {
                    x: p[0],
                    y: p[1],
                    t,
                    reach,
                    min,
                    max,
                });
            }
            if wrap(p[1].atan2(p[0]) - base_angle).abs() > std::f64::consts::FRAC_PI_2 {
                return Err(IkError::WindsAroundBase { t });
            }
        }
        Ok(Self {
            path,
            l1,
            l2,
            elbow,
            base_angle,
        })
    }

    /// The task-space path.
    pub fn path(&self) -> &TaskPath {
        &self.path
    }

    /// Forward kinematics p(θ) of the arm.
    pub fn forward(&self, theta: &[f64]) -> [f64; 2] {
        let (s1, c1) = theta[0].sin_cos();
        let (s12, c12) = (theta[0] + theta[1]).sin_cos();
        [self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12]
    }
}

/// Wraps an angle into (−π, π].
fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut r = a % two_pi;
    if r > std::f64::consts::PI {
        r -= two_pi;
    } else if r <= -std::f64::consts::PI {
        r += two_pi;
    }
    r
}

impl Trajectory for ScaraIk {
    fn dim(&self) -> usize {
        2
    }

    fn eval(&self, t: f64, x: &mut [f64], v: &mut [f64]) {
        let (p, pd) = self.path.eval2(t);
        let (l1, l2) = (self.l1, self.l2);
        let c2 =
            ((p[0] * p[0] + p[1] * p[1] - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let mut th2 = c2.acos();
        if self.elbow == Elbow::Down {
            th2 = -th2;
        }
        let s2 = th2.sin();
        // continuous θ1 about the direction of the path centre
        let phi = self.base_angle + wrap(p[1].atan2(p[0]) - self.base_angle);
        let th1 = phi - (l2 * s2).atan2(l1 + l2 * c2);
        let (s1, c1) = th1.sin_cos();
        let (s12, c12) = (th1 + th2).sin_cos();
        let j11 = -l1 * s1 - l2 * s12;
        let j12 = -l2 * s12;
        let j21 = l1 * c1 + l2 * c12;
        let j22 = l2 * c12;
        let det = l1 * l2 * s2;
        x[0] = th1;
        x[1] = th2;
        v[0] = (j22 * pd[0] - j12 * pd[1]) / det;
        v[1] = (-j21 * pd[0] + j11 * pd[1]) / det;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle() -> TaskPath {
        TaskPath::Circle {
            center: [1.2, 0.3],
            radius: 0.3,
            omega: 0.8,
            phase: 0.0,
        }
    }

    #[test]
    fn forward_of_ik_is_the_path_and_velocity_matches_differences() {
        for elbow in [Elbow::Up, Elbow::Down] {
            let ik = ScaraIk::new(circle(), 1.0, 1.0, elbow).unwrap();
            let (mut x, mut v, mut a, mut b, mut s) =
                ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
            let h = 1e-6;
            for k in 0..300 {
                let t = 0.05 * k as f64;
                ik.eval(t, &mut x, &mut v);
                let p = ik.forward(&x);
                let (pr, _) = circle().eval2(t);
                assert!((p[0] - pr[0]).abs() < 1e-12 && (p[1] - pr[1]).abs() < 1e-12);
                assert_eq!(x[1] > 0.0, elbow == Elbow::Up);
                ik.eval(t + h, &mut a, &mut s);
                ik.eval(t - h, &mut b, &mut s);
                for i in 0..2 {
                    let fd = (a[i] - b[i]) / (2.0 * h);
                    assert!(
                        (fd - v[i]).abs() < 1e-6,
                        "{elbow:?} axis {i} t={t}: {} vs {fd}",
                        v[i]
                    );
                }
            }
        }
    }

    #[test]
    fn refuses_paths_out_of_reach_or_around_the_base() {
        let far = TaskPath::Circle {
            center: [1.9, 0.0],
            radius: 0.3,
            omega: 1.0,
            phase: 0.0,
        };
        assert!(matches!(
            ScaraIk::new(far, 1.0, 1.0, Elbow::Up),
            Err(IkError::OutOfReach { .. })
        ));
        let around = TaskPath::Circle {
            center: [0.0, 0.0],
            radius: 1.0,
            omega: 1.0,
            phase: 0.0,
        };
        assert!(matches!(
            ScaraIk::new(around, 1.0, 1.0, Elbow::Up),
            Err(IkError::WindsAroundBase { .. })
        ));
        assert!(matches!(
            ScaraIk::new(circle(), 0.0, 1.0, Elbow::Up),
            Err(IkError::BadLink { field: "l1", .. })
        ));
    }
}
