//! Evaluating a manifest's disturbance scenario ([`Disturbance`], declared in `protocol`):
//! d_i(t), the vector d(t), and the bound on |d_i| a manifest's d̄ is compared with. The
//! noise is a seeded counter-based generator, so d(t) is a pure function of t and the seed.

use protocol::Disturbance;

/// The evaluation of a disturbance scenario at time t.
pub trait DisturbanceEval {
    /// d_i(t).
    fn axis_at(&self, t: f64, i: usize) -> f64;

    /// Writes d(t) into `out`.
    fn eval(&self, t: f64, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.axis_at(t, i);
        }
    }

    /// An upper bound on |d_i(t)| over all t (for comparing with a manifest's d̄).
    fn bound(&self, i: usize) -> f64;
}

fn axis(v: &[f64], i: usize) -> f64 {
    match v.len() {
        0 => 0.0,
        1 => v[0],
        _ => v.get(i).copied().unwrap_or(0.0),
    }
}

/// SplitMix64 finaliser: a well-mixed 64-bit hash.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl DisturbanceEval for Disturbance {
    fn axis_at(&self, t: f64, i: usize) -> f64 {
        match self {
            Disturbance::None => 0.0,
            Disturbance::Sinusoid {
                amplitude,
                omega,
                phase,
            } => axis(amplitude, i) * (axis(omega, i) * t + axis(phase, i)).sin(),
            Disturbance::Step { magnitude, start } => {
                if t >= *start {
                    axis(magnitude, i)
                } else {
                    0.0
                }
            }
            Disturbance::Impulse {
                magnitude,
                start,
                duration,
            } => {
                if t >= *start && t < start + duration {
                    axis(magnitude, i)
                } else {
                    0.0
                }
            }
            Disturbance::Noise { bound, seed, hold } => {
                let k = (t / hold).floor() as i64 as u64;
                let h = splitmix(seed ^ splitmix(k ^ splitmix(i as u64 + 1)));
                let u = (h >> 11) as f64 / (1u64 << 53) as f64; // [0, 1)
                axis(bound, i) * (2.0 * u - 1.0)
            }
            Disturbance::Sum { terms } => terms.iter().map(|d| d.axis_at(t, i)).sum(),
        }
    }

    fn bound(&self, i: usize) -> f64 {
        match self {
            Disturbance::None => 0.0,
            Disturbance::Sinusoid { amplitude, .. } => axis(amplitude, i).abs(),
            Disturbance::Step { magnitude, .. } | Disturbance::Impulse { magnitude, .. } => {
                axis(magnitude, i).abs()
            }
            Disturbance::Noise { bound, .. } => axis(bound, i).abs(),
            Disturbance::Sum { terms } => terms.iter().map(|d| d.bound(i)).sum(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenarios_evaluate_as_documented() {
        let s = Disturbance::Sinusoid {
            amplitude: vec![2.0],
            omega: vec![1.0],
            phase: vec![],
        };
        assert!((s.axis_at(std::f64::consts::FRAC_PI_2, 1) - 2.0).abs() < 1e-12);
        let j = Disturbance::Impulse {
            magnitude: vec![30.0, -10.0],
            start: 5.0,
            duration: 0.2,
        };
        assert_eq!(j.axis_at(4.999, 0), 0.0);
        assert_eq!(j.axis_at(5.0, 0), 30.0);
        assert_eq!(j.axis_at(5.1, 1), -10.0);
        assert_eq!(j.axis_at(5.2, 0), 0.0);
        let sum = Disturbance::Sum {
            terms: vec![s.clone(), j.clone()],
        };
        assert!((sum.axis_at(5.1, 0) - (30.0 + 2.0 * 5.1f64.sin())).abs() < 1e-12);
        assert_eq!(sum.bound(0), 32.0);
    }

    #[test]
    fn noise_is_bounded_seeded_and_held() {
        let n = Disturbance::Noise {
            bound: vec![0.5],
            seed: 7,
            hold: 0.01,
        };
        let mut sum = 0.0;
        for k in 0..10_000 {
            let t = k as f64 * 0.001;
            let d = n.axis_at(t, 0);
            assert!(d.abs() <= 0.5);
            sum += d;
        }
        assert!((sum / 10_000.0).abs() < 0.05, "mean {sum}");
        assert_eq!(n.axis_at(0.0101, 0), n.axis_at(0.0199, 0));
        assert_ne!(n.axis_at(0.0101, 0), n.axis_at(0.0201, 0));
        assert_ne!(n.axis_at(0.5, 0), n.axis_at(0.5, 1));
        let other = Disturbance::Noise {
            bound: vec![0.5],
            seed: 8,
            hold: 0.01,
        };
        assert_ne!(n.axis_at(0.5, 0), other.axis_at(0.5, 0));
    }
}
