//! Evaluating a manifest's disturbance scenario ([`Disturbance`], declared in `protocol`):
//! d_i(t), the vector d(t), and the bound on |d_i| a manifest's d̄ is compared with (per
//! term and over time: [`term_bounds`], [`envelope_peak`], [`first_excess`]). The noise is a
//! seeded counter-based generator, so d(t) is a pure function of t and the seed.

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

    /// An upper bound on |d_i(t)| over all t ≥ 0 (for comparing with a manifest's d̄): the
    /// peak of [`envelope_peak`]'s envelope, the sum of the bounds of the terms acting at once.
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
        envelope_peak(self, i, f64::INFINITY).0
    }
}

/// One scripted term's share of the bound on |d_i(t)|: |d_i| ≤ `bound` while the term acts,
/// on `from ≤ t < until`, and it contributes nothing outside that window.
#[derive(Debug, Clone, PartialEq)]
pub struct TermBound {
    /// The term as the manifest names it: `disturbance`, `disturbance.terms[1]`, ….
    pub path: String,
    /// Its `type` as the manifest spells it (`sinusoid`, `step`, `impulse`, `noise`).
    pub kind: &'static str,
    /// The bound on its |d_i(t)|: |A_i| (sinusoid; |A_i sin φ_i| when ω_i = 0), |D_i| (step,
    /// impulse), |B_i| (noise: B_i(2u − 1) with u ∈ [0, 1)).
    pub bound: f64,
    /// When it starts acting (0 for the sinusoid and the noise; a step's or impulse's start,
    /// not before 0).
    pub from: f64,
    /// When it stops acting (∞ but for the impulse: start + duration).
    pub until: f64,
}

impl TermBound {
    /// `disturbance.terms[1] (impulse)`.
    pub fn name(&self) -> String {
        format!("{} ({})", self.path, self.kind)
    }

    fn acts_at(&self, t: f64) -> bool {
        self.from <= t && t < self.until
    }
}

/// Every leaf term of `d` with its bound on axis `i` and the window it acts in over t ≥ 0
/// (terms that never act at t ≥ 0, or with a zero bound on axis `i`, left out). Nested sums
/// are flattened; each term keeps its manifest path.
pub fn term_bounds(d: &Disturbance, i: usize) -> Vec<TermBound> {
    let mut out = Vec::new();
    collect_terms(d, i, "disturbance".to_string(), &mut out);
    out.retain(|b| b.bound > 0.0 && b.from < b.until);
    out
}

fn collect_terms(d: &Disturbance, i: usize, path: String, out: &mut Vec<TermBound>) {
    let always = |kind, bound| TermBound {
        path: path.clone(),
        kind,
        bound,
        from: 0.0,
        until: f64::INFINITY,
    };
    match d {
        Disturbance::None => {}
        Disturbance::Sinusoid {
            amplitude,
            omega,
            phase,
        } => {
            let a = axis(amplitude, i).abs();
            let b = if axis(omega, i) == 0.0 {
                (a * axis(phase, i).sin()).abs()
            } else {
                a
            };
            out.push(always("sinusoid", b));
        }
        Disturbance::Noise { bound, .. } => out.push(always("noise", axis(bound, i).abs())),
        Disturbance::Step { magnitude, start } => out.push(TermBound {
            from: start.max(0.0),
            ..always("step", axis(magnitude, i).abs())
        }),
        Disturbance::Impulse {
            magnitude,
            start,
            duration,
        } => out.push(TermBound {
            from: start.max(0.0),
            until: start + duration,
            ..always("impulse", axis(magnitude, i).abs())
        }),
        Disturbance::Sum { terms } => {
            for (k, term) in terms.iter().enumerate() {
                collect_terms(term, i, format!("{path}.terms[{k}]"), out);
            }
        }
    }
}

/// The envelope E_i(t) = Σ of the bounds of the terms acting at t, which bounds |d_i(t)| by
/// the triangle inequality. It is piecewise constant and changes only where a term starts or
/// stops, and is right-continuous, so its supremum over [0, horizon] is attained at t = 0 or
/// at a term's start. Returns (sup E_i, the first t where it is attained).
pub fn envelope_peak(d: &Disturbance, i: usize, horizon: f64) -> (f64, f64) {
    let terms = term_bounds(d, i);
    let mut peak = (0.0, 0.0);
    for t in starts(&terms, horizon) {
        let e = envelope_at(&terms, t);
        if e > peak.0 {
            peak = (e, t);
        }
    }
    peak
}

/// t = 0 and every term's start within [0, horizon], in increasing order.
fn starts(terms: &[TermBound], horizon: f64) -> Vec<f64> {
    let mut ts: Vec<f64> = std::iter::once(0.0)
        .chain(terms.iter().map(|b| b.from))
        .filter(|t| *t <= horizon)
        .collect();
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    ts
}

fn envelope_at(terms: &[TermBound], t: f64) -> f64 {
    terms.iter().filter(|b| b.acts_at(t)).map(|b| b.bound).sum()
}

/// Where a scripted disturbance's bound first exceeds a declared d̄_i.
#[derive(Debug, Clone, PartialEq)]
pub struct Excess {
    /// The first time in [0, horizon] at which the envelope exceeds d̄_i.
    pub t: f64,
    /// The envelope there.
    pub bound: f64,
    /// The terms that start acting at `t` (at t = 0: every term acting from the start).
    pub terms: Vec<TermBound>,
}

/// The first time in [0, horizon] at which the envelope of |d_i| exceeds `d_bar` (by more
/// than a relative 1e-9, the runtime monitor's tolerance, so a bound equal to d̄ is within
/// it), or `None` when it never does.
pub fn first_excess(d: &Disturbance, i: usize, d_bar: f64, horizon: f64) -> Option<Excess> {
    let terms = term_bounds(d, i);
    let t = starts(&terms, horizon)
        .into_iter()
        .find(|t| envelope_at(&terms, *t) > d_bar * (1.0 + 1e-9))?;
    Some(Excess {
        t,
        bound: envelope_at(&terms, t),
        terms: terms.iter().filter(|b| b.from == t).cloned().collect(),
    })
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

    /// max |d_i(t)| over a dense grid of [0, t_end].
    fn sampled_peak(d: &Disturbance, i: usize, t_end: f64) -> f64 {
        (0..=200_000)
            .map(|k| d.axis_at(k as f64 * t_end / 200_000.0, i).abs())
            .fold(0.0, f64::max)
    }

    /// For every variant the bound is never exceeded by d(t), and is approached by it
    /// (so it is the variant's supremum, not just some larger number).
    #[test]
    fn each_variant_is_bounded_by_its_bound_and_reaches_it() {
        let cases = [
            Disturbance::None,
            Disturbance::Sinusoid {
                amplitude: vec![2.0, -3.0],
                omega: vec![1.0, 7.0],
                phase: vec![0.0, std::f64::consts::FRAC_PI_2],
            },
            Disturbance::Step {
                magnitude: vec![-4.0, 1.5],
                start: 2.0,
            },
            Disturbance::Impulse {
                magnitude: vec![15.0, -15.0],
                start: 5.0,
                duration: 0.2,
            },
            Disturbance::Noise {
                bound: vec![0.5, 2.0],
                seed: 11,
                hold: 0.001,
            },
        ];
        for d in &cases {
            for i in 0..2 {
                let (b, peak) = (d.bound(i), sampled_peak(d, i, 20.0));
                assert!(peak <= b, "{d:?} axis {i}: |d| reached {peak} > bound {b}");
                assert!(
                    peak >= 0.999 * b,
                    "{d:?} axis {i}: bound {b}, |d| only {peak}"
                );
            }
        }
        // a constant sinusoid (ω = 0) is bounded by |A sin φ|
        let still = Disturbance::Sinusoid {
            amplitude: vec![2.0],
            omega: vec![0.0],
            phase: vec![0.5],
        };
        assert!((still.bound(0) - 2.0 * 0.5f64.sin()).abs() < 1e-15);
        assert_eq!(still.axis_at(3.0, 0).abs(), still.bound(0));
    }

    /// A sum is bounded by the terms acting together: two pulses that never overlap give the
    /// larger of them, an overlapping one adds; d(t) of the sum stays below it.
    #[test]
    fn a_sum_is_bounded_by_the_terms_acting_together() {
        let pulse = |m: f64, start: f64| Disturbance::Impulse {
            magnitude: vec![m],
            start,
            duration: 1.0,
        };
        let apart = Disturbance::Sum {
            terms: vec![pulse(3.0, 1.0), pulse(-5.0, 4.0)],
        };
        assert_eq!(apart.bound(0), 5.0);
        assert_eq!(envelope_peak(&apart, 0, f64::INFINITY), (5.0, 4.0));
        assert_eq!(envelope_peak(&apart, 0, 3.0), (3.0, 1.0), "horizon");
        let together = Disturbance::Sum {
            terms: vec![
                pulse(3.0, 1.0),
                pulse(-5.0, 1.5),
                Disturbance::Noise {
                    bound: vec![0.25],
                    seed: 2,
                    hold: 0.01,
                },
            ],
        };
        assert_eq!(together.bound(0), 8.25);
        assert!(sampled_peak(&together, 0, 10.0) <= 8.25);
        assert!(sampled_peak(&apart, 0, 10.0) <= 5.0);
    }

    /// The paper-jerk manifest's disturbance: within d̄ = 2 until the jerk starts at 5 s,
    /// which is named with its manifest path; nested sums keep their paths.
    #[test]
    fn first_excess_names_the_term_and_when_it_starts() {
        let sine = Disturbance::Sinusoid {
            amplitude: vec![2.0],
            omega: vec![1.0],
            phase: vec![0.0, std::f64::consts::FRAC_PI_2],
        };
        let jerk = Disturbance::Impulse {
            magnitude: vec![15.0, -15.0],
            start: 5.0,
            duration: 0.2,
        };
        let d = Disturbance::Sum {
            terms: vec![sine.clone(), jerk.clone()],
        };
        for i in 0..2 {
            let e = first_excess(&d, i, 2.0, 20.0).expect("the jerk exceeds d̄ = 2");
            assert_eq!((e.t, e.bound), (5.0, 17.0));
            let names: Vec<String> = e.terms.iter().map(TermBound::name).collect();
            assert_eq!(names, ["disturbance.terms[1] (impulse)"]);
        }
        assert_eq!(first_excess(&d, 0, 17.0, 20.0), None, "equal is within");
        assert_eq!(
            first_excess(&d, 0, 2.0, 4.0),
            None,
            "the run ends before it"
        );
        assert_eq!(
            first_excess(&sine, 0, 2.0, 20.0),
            None,
            "the demo's 2 sin t, d̄ = 2"
        );
        let e = first_excess(&sine, 0, 1.5, 20.0).expect("acts from the start");
        assert_eq!(e.t, 0.0);
        assert_eq!(e.terms[0].name(), "disturbance (sinusoid)");
        let nested = Disturbance::Sum {
            terms: vec![Disturbance::Sum {
                terms: vec![Disturbance::None, jerk],
            }],
        };
        let e = first_excess(&nested, 1, 2.0, 20.0).unwrap();
        assert_eq!(e.terms[0].path, "disturbance.terms[0].terms[1]");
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
