//! Bounded transformation functions Ψ (paper Sec. "Bounded Transformation Function").
//!
//! Every Ψ here is C¹ on ℝ, maps ℝ into [−1, 1], has Ψ(0) = 0 and Ψ(±1) = ±1 (except
//! `tanh`, see its variant), and has its derivative Ψ' in closed form.
//!
//! * **Saturation** functions (paper: Ψ = −1 on (−∞, −1], 1 on [1, ∞), non-decreasing)
//!   keep pushing with the full input once the error leaves the funnel: *error correction*.
//! * **Zeroing** functions (paper: Ψ(±1) = ±1, non-decreasing on (−1, 1), Ψ → 0 as
//!   |s| → ∞) withdraw the input once the error leaves the funnel: *error containment*.
//!
//! For any input, NaN included, Ψ returns a finite value in [−1, 1] (NaN maps to 0).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use protocol::manifest::TransformSpec;

use crate::error::ParamError;

/// The two categories of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TransformCategory {
    /// Ψ saturates at ±1 outside the funnel (error correction).
    Saturation,
    /// Ψ decays to 0 outside the funnel (error containment).
    Zeroing,
}

/// A named bounded transformation function Ψ: ℝ → [−1, 1].
///
/// Written in manifests as a string: `sat-cubic`, `sat-sine`, `tanh` (k = 5) or `tanh:K`,
/// `zero-gauss`, `zero-rational`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoundedTransform {
    /// Exact C¹ saturation: Ψ(s) = (3s − s³)/2 on [−1, 1], sign(s) outside.
    /// Ψ'(s) = 3(1 − s²)/2 inside, 0 outside; sup |Ψ'| = 3/2 at s = 0.
    SatCubic,
    /// Exact C¹ saturation: Ψ(s) = sin(πs/2) on [−1, 1], sign(s) outside.
    /// Ψ'(s) = (π/2) cos(πs/2) inside, 0 outside; sup |Ψ'| = π/2 at s = 0.
    SatSine,
    /// Ψ(s) = tanh(k s), the paper's example for ā_r = k v̄ (its text uses k = 5).
    ///
    /// It only *approaches* ±1 (Ψ(1) = tanh(k) < 1), so it meets the paper's saturation
    /// definition only approximately: at the funnel boundary the law applies tanh(k)·τ̄
    /// rather than τ̄. Ψ' = k (1 − tanh²(k s)); sup |Ψ'| = k.
    Tanh {
        /// Slope at the origin, k > 0.
        k: f64,
    },
    /// Zeroing: Ψ(s) = s · exp((1 − s²)/2). Ψ(±1) = ±1, Ψ' = (1 − s²) exp((1 − s²)/2) ≥ 0
    /// on [−1, 1], Ψ → 0 as |s| → ∞; sup |Ψ'| = e^{1/2} at s = 0.
    ZeroGauss,
    /// Zeroing: Ψ(s) = 2s / (1 + s²). Ψ(±1) = ±1, Ψ' = 2(1 − s²)/(1 + s²)² ≥ 0 on [−1, 1],
    /// Ψ → 0 as |s| → ∞ (as 2/s, slower than `zero-gauss`); sup |Ψ'| = 2 at s = 0.
    ZeroRational,
}

impl BoundedTransform {
    /// The default slope of `tanh`: the paper's tanh(5s).
    pub const DEFAULT_TANH_K: f64 = 5.0;

    /// Every named transform (with `tanh` at its default k), for tests and listings.
    pub const ALL: [BoundedTransform; 5] = [
        BoundedTransform::SatCubic,
        BoundedTransform::SatSine,
        BoundedTransform::Tanh {
            k: Self::DEFAULT_TANH_K,
        },
        BoundedTransform::ZeroGauss,
        BoundedTransform::ZeroRational,
    ];

    /// Saturation or zeroing.
    pub fn category(&self) -> TransformCategory {
        match self {
            Self::SatCubic | Self::SatSine | Self::Tanh { .. } => TransformCategory::Saturation,
            Self::ZeroGauss | Self::ZeroRational => TransformCategory::Zeroing,
        }
    }

    /// Ψ(s). Finite and in [−1, 1] for every input; NaN maps to 0.
    #[inline]
    pub fn psi(&self, s: f64) -> f64 {
        if s.is_nan() {
            return 0.0;
        }
        match *self {
            Self::SatCubic => {
                if s >= 1.0 {
                    1.0
                } else if s <= -1.0 {
                    -1.0
                } else {
                    0.5 * s * (3.0 - s * s)
                }
            }
            Self::SatSine => {
                if s >= 1.0 {
                    1.0
                } else if s <= -1.0 {
                    -1.0
                } else {
                    (std::f64::consts::FRAC_PI_2 * s).sin()
                }
            }
            Self::Tanh { k } => (k * s).tanh(),
            Self::ZeroGauss => {
                // beyond |s| = 40 the value is below 1e-300: return the limit, and avoid inf·0.
                if s.abs() > 40.0 {
                    0.0
                } else {
                    s * (0.5 * (1.0 - s * s)).exp()
                }
            }
            Self::ZeroRational => {
                if s.abs() > 1e150 {
                    0.0
                } else {
                    2.0 * s / (1.0 + s * s)
                }
            }
        }
    }

    /// Ψ'(s), in closed form. Finite for every input; NaN maps to 0.
    #[inline]
    pub fn dpsi(&self, s: f64) -> f64 {
        if s.is_nan() {
            return 0.0;
        }
        match *self {
            Self::SatCubic => {
                if s.abs() >= 1.0 {
                    0.0
                } else {
                    1.5 * (1.0 - s * s)
                }
            }
            Self::SatSine => {
                if s.abs() >= 1.0 {
                    0.0
                } else {
                    std::f64::consts::FRAC_PI_2 * (std::f64::consts::FRAC_PI_2 * s).cos()
                }
            }
            Self::Tanh { k } => {
                let th = (k * s).tanh();
                k * (1.0 - th * th)
            }
            Self::ZeroGauss => {
                if s.abs() > 40.0 {
                    0.0
                } else {
                    let w = 1.0 - s * s;
                    w * (0.5 * w).exp()
                }
            }
            Self::ZeroRational => {
                if s.abs() > 1e75 {
                    0.0
                } else {
                    let d = 1.0 + s * s;
                    2.0 * (1.0 - s * s) / (d * d)
                }
            }
        }
    }

    /// sup over s ∈ ℝ of |Ψ'(s)|, the Lipschitz constant the feasibility analysis uses.
    /// For every transform here the supremum is attained at s = 0, inside the funnel.
    pub fn sup_dpsi(&self) -> f64 {
        match *self {
            Self::SatCubic => 1.5,
            Self::SatSine => std::f64::consts::FRAC_PI_2,
            Self::Tanh { k } => k,
            Self::ZeroGauss => 0.5f64.exp(),
            Self::ZeroRational => 2.0,
        }
    }

    /// The manifest name (`tanh:K` when k is not the default).
    pub fn name(&self) -> String {
        self.to_string()
    }

    fn validate(self) -> Result<Self, ParamError> {
        if let Self::Tanh { k } = self {
            if !k.is_finite() || k <= 0.0 {
                return Err(ParamError::new(
                    "transform.k",
                    k,
                    "tanh slope must be finite and > 0",
                ));
            }
        }
        Ok(self)
    }
}

impl fmt::Display for BoundedTransform {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::SatCubic => f.write_str("sat-cubic"),
            Self::SatSine => f.write_str("sat-sine"),
            Self::Tanh { k } if *k == Self::DEFAULT_TANH_K => f.write_str("tanh"),
            Self::Tanh { k } => write!(f, "tanh:{k}"),
            Self::ZeroGauss => f.write_str("zero-gauss"),
            Self::ZeroRational => f.write_str("zero-rational"),
        }
    }
}

impl BoundedTransform {
    /// The transform a manifest names, its slope checked.
    pub fn from_spec(spec: TransformSpec) -> Result<Self, ParamError> {
        match spec {
            TransformSpec::SatCubic => Ok(Self::SatCubic),
            TransformSpec::SatSine => Ok(Self::SatSine),
            TransformSpec::Tanh(k) => Self::Tanh {
                k: k.unwrap_or(Self::DEFAULT_TANH_K),
            }
            .validate(),
            TransformSpec::ZeroGauss => Ok(Self::ZeroGauss),
            TransformSpec::ZeroRational => Ok(Self::ZeroRational),
        }
    }
}

impl FromStr for BoundedTransform {
    type Err = ParamError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let spec: TransformSpec =
            s.parse()
                .map_err(|e: protocol::manifest::UnknownTransform| ParamError {
                    field: "transform".into(),
                    value: f64::NAN,
                    reason: e.to_string(),
                })?;
        Self::from_spec(spec)
    }
}

impl Serialize for BoundedTransform {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for BoundedTransform {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let s = String::deserialize(deserializer)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn finite_s() -> impl Strategy<Value = f64> {
        prop_oneof![-3.0f64..3.0, -1e6f64..1e6, -1.0f64..1.0]
    }

    fn any_transform() -> impl Strategy<Value = BoundedTransform> {
        prop_oneof![
            Just(BoundedTransform::SatCubic),
            Just(BoundedTransform::SatSine),
            (0.1f64..20.0).prop_map(|k| BoundedTransform::Tanh { k }),
            Just(BoundedTransform::ZeroGauss),
            Just(BoundedTransform::ZeroRational),
        ]
    }

    #[test]
    fn fixed_points_of_the_definitions() {
        for t in BoundedTransform::ALL {
            assert_eq!(t.psi(0.0), 0.0, "{t}");
            assert_eq!(t.psi(f64::NAN), 0.0, "{t}");
            assert!(t.psi(f64::INFINITY).is_finite(), "{t}");
            assert!(t.psi(f64::NEG_INFINITY).is_finite(), "{t}");
            if !matches!(t, BoundedTransform::Tanh { .. }) {
                assert!(
                    (t.psi(1.0) - 1.0).abs() < 1e-15,
                    "{t}: Psi(1) = {}",
                    t.psi(1.0)
                );
                assert!((t.psi(-1.0) + 1.0).abs() < 1e-15, "{t}");
            }
        }
        // tanh only approaches 1
        let th = BoundedTransform::Tanh { k: 5.0 };
        assert!(th.psi(1.0) < 1.0 && th.psi(1.0) > 0.9999);
    }

    #[test]
    fn limits_at_infinity() {
        for t in [BoundedTransform::SatCubic, BoundedTransform::SatSine] {
            assert_eq!(t.psi(1e12), 1.0);
            assert_eq!(t.psi(-1e12), -1.0);
            assert_eq!(t.psi(f64::INFINITY), 1.0);
        }
        for t in [BoundedTransform::ZeroGauss, BoundedTransform::ZeroRational] {
            assert!(t.psi(1e6).abs() < 1e-5, "{t}");
            assert!(t.psi(-1e6).abs() < 1e-5, "{t}");
            assert_eq!(t.psi(f64::INFINITY), 0.0);
            assert_eq!(t.psi(f64::NEG_INFINITY), 0.0);
        }
        let th = BoundedTransform::Tanh { k: 5.0 };
        assert_eq!(th.psi(f64::INFINITY), 1.0);
    }

    #[test]
    fn names_round_trip() {
        for t in BoundedTransform::ALL
            .into_iter()
            .chain([BoundedTransform::Tanh { k: 2.5 }])
        {
            let back: BoundedTransform = t.to_string().parse().unwrap();
            assert_eq!(back, t);
        }
        let e = "bogus".parse::<BoundedTransform>().unwrap_err();
        assert_eq!(e.field, "transform");
        assert!(e.reason.contains("bogus"));
        let e = "tanh:-1".parse::<BoundedTransform>().unwrap_err();
        assert_eq!(e.field, "transform.k");
    }

    proptest! {
        #[test]
        fn bounded_everywhere(t in any_transform(), s in finite_s()) {
            let y = t.psi(s);
            prop_assert!(y.is_finite() && (-1.0..=1.0).contains(&y));
            prop_assert!(t.dpsi(s).abs() <= t.sup_dpsi() + 1e-12);
        }

        #[test]
        fn odd(t in any_transform(), s in finite_s()) {
            prop_assert!((t.psi(-s) + t.psi(s)).abs() < 1e-12);
        }

        #[test]
        fn non_decreasing_inside_funnel(t in any_transform(), a in -1.0f64..1.0, b in -1.0f64..1.0) {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            prop_assert!(t.psi(lo) <= t.psi(hi) + 1e-15);
            prop_assert!(t.dpsi(a) >= -1e-15);
        }

        #[test]
        fn saturation_non_decreasing_everywhere_and_pinned_outside(s in -50.0f64..50.0, w in 0.0f64..10.0) {
            for t in [BoundedTransform::SatCubic, BoundedTransform::SatSine, BoundedTransform::Tanh { k: 5.0 }] {
                prop_assert!(t.psi(s) <= t.psi(s + w) + 1e-15);
            }
            for t in [BoundedTransform::SatCubic, BoundedTransform::SatSine] {
                if s >= 1.0 { prop_assert_eq!(t.psi(s), 1.0); }
                if s <= -1.0 { prop_assert_eq!(t.psi(s), -1.0); }
            }
        }

        #[test]
        fn zeroing_decays_outside(s in 1.0f64..1e3, w in 0.0f64..10.0) {
            for t in [BoundedTransform::ZeroGauss, BoundedTransform::ZeroRational] {
                // |Ψ| is non-increasing beyond the funnel edge, so the command withdraws.
                prop_assert!(t.psi(s + w) <= t.psi(s) + 1e-15);
                prop_assert!(t.psi(-s - w) >= t.psi(-s) - 1e-15);
            }
        }

        #[test]
        fn derivative_matches_finite_difference(t in any_transform(), s in -4.0f64..4.0) {
            // avoid the kinks of the second derivative of the exact saturations
            prop_assume!((s.abs() - 1.0).abs() > 1e-4);
            let h = 1e-6;
            let fd = (t.psi(s + h) - t.psi(s - h)) / (2.0 * h);
            let scale = 1.0 + t.sup_dpsi();
            prop_assert!((t.dpsi(s) - fd).abs() < 1e-6 * scale, "{} at {}: {} vs {}", t, s, t.dpsi(s), fd);
        }

        #[test]
        fn continuously_differentiable_at_the_funnel_edge(t in any_transform(), side in prop_oneof![Just(1.0f64), Just(-1.0f64)]) {
            let h = 1e-9;
            prop_assert!((t.dpsi(side - h) - t.dpsi(side + h)).abs() < 1e-6);
            prop_assert!((t.psi(side - h) - t.psi(side + h)).abs() < 1e-6);
        }
    }
}
