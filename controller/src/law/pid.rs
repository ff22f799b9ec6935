//! PID with output limits and anti-windup: the paper's "PID" baseline.

use nalgebra::DVector;

use super::output::{check_inputs, LawOutput, Measurement};
use super::Frame;
use crate::error::{check_positive, ParamError};
use crate::funnel::Funnel;

/// u_w = sat_ū(−(k_p e + k_i ∫e dt + k_d ė)), e = x − x_ref, ė = v − ẋ_ref with ẋ_ref
/// estimated from consecutive reference samples (the law sees x_ref only; 0 on the first
/// step), then rotated into the body frame where needed.
///
/// Anti-windup by conditional integration: the integral is not advanced on an axis whose
/// output is saturated in the direction the error would push it further. The funnel ρ_x is
/// only evaluated for the monitors (PID does not use it). [`LawOutput::u_demand`] holds the
/// unsaturated output, which the comparison table reports.
#[derive(Debug, Clone)]
pub struct PidLaw {
    rho_x: Funnel,
    kp: DVector<f64>,
    ki: DVector<f64>,
    kd: DVector<f64>,
    u_limit: DVector<f64>,
    frame: Frame,
    u_bound: DVector<f64>,
    integral: DVector<f64>,
    prev: Option<(f64, DVector<f64>)>,
    demand_w: DVector<f64>,
    out: LawOutput,
}

impl PidLaw {
    /// Builds the law; gains must be finite and ≥ 0 (k_p > 0), limits > 0.
    pub fn new(
        rho_x: Funnel,
        kp: &[f64],
        ki: &[f64],
        kd: &[f64],
        u_limit: &[f64],
        frame: Frame,
    ) -> Result<Self, ParamError> {
        let n = rho_x.dim();
        check_positive("pid.kp", kp, n)?;
        check_positive("pid.u_limit", u_limit, n)?;
        for (f, k) in [("pid.ki", ki), ("pid.kd", kd)] {
            if k.len() != n {
                return Err(ParamError::new(
                    f,
                    k.len() as f64,
                    format!("has {} values for {n} axes", k.len()),
                ));
            }
            if let Some((i, v)) = k
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite() || **v < 0.0)
            {
                return Err(ParamError::new(
                    format!("{f}[{i}]"),
                    *v,
                    "must be finite and >= 0",
                ));
            }
        }
        frame.check(n)?;
        let u_limit = DVector::from_column_slice(u_limit);
        Ok(Self {
            u_bound: frame.sent_bound(&u_limit),
            rho_x,
            kp: DVector::from_column_slice(kp),
            ki: DVector::from_column_slice(ki),
            kd: DVector::from_column_slice(kd),
            u_limit,
            frame,
            integral: DVector::zeros(n),
            prev: None,
            demand_w: DVector::zeros(n),
            out: LawOutput::new(n, false),
        })
    }

    /// Configuration dimension n.
    pub fn dim(&self) -> usize {
        self.kp.len()
    }

    /// The bound of the sent command.
    pub fn body_bound(&self) -> &DVector<f64> {
        &self.u_bound
    }

    /// One step; no allocation after the first.
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        let n = self.dim();
        if let Err(fault) = check_inputs(n, t, m, x_ref, true) {
            return self.out.fail(fault);
        }
        let dt = match &self.prev {
            Some((t0, _)) if t > *t0 => t - t0,
            _ => 0.0,
        };
        let o = &mut self.out;
        o.fault = None;
        for i in 0..n {
            let e = m.x[i] - x_ref[i];
            let rdot = match &self.prev {
                Some((_, r0)) if dt > 0.0 => (x_ref[i] - r0[i]) / dt,
                _ => 0.0,
            };
            let edot = m.v[i] - rdot;
            let raw_no_i = -(self.kp[i] * e + self.kd[i] * edot);
            let candidate = self.integral[i] + e * dt;
            let raw = raw_no_i - self.ki[i] * candidate;
            let lim = self.u_limit[i];
            // conditional integration: keep the new integral unless it deepens saturation
            let saturating = raw.abs() > lim && (raw > 0.0) == (-self.ki[i] * e * dt > 0.0);
            if !saturating {
                self.integral[i] = candidate;
            }
            let raw = raw_no_i - self.ki[i] * self.integral[i];
            self.demand_w[i] = raw;
            o.u[i] = raw.clamp(-lim, lim);
            o.v_r[i] = o.u[i];
            o.e_x[i] = e;
            let rho = self.rho_x.rho_axis(i, t);
            o.rho_x[i] = rho;
            o.eps_x[i] = e / rho;
        }
        match &mut self.prev {
            Some((t0, r0)) => {
                *t0 = t;
                r0.copy_from_slice(x_ref);
            }
            None => self.prev = Some((t, DVector::from_column_slice(x_ref))),
        }
        self.frame.to_sent(m.x, &mut o.u);
        o.u_demand.copy_from(&self.demand_w);
        self.frame.to_sent(m.x, &mut o.u_demand);
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pid(ki: f64) -> PidLaw {
        PidLaw::new(
            Funnel::uniform("x", 1, 1.0, 0.1, 0.1).unwrap(),
            &[2.0],
            &[ki],
            &[0.0],
            &[1.0],
            Frame::World,
        )
        .unwrap()
    }

    #[test]
    fn output_is_limited_and_demand_is_not() {
        let mut law = pid(0.0);
        let out = law.step(
            0.0,
            &Measurement {
                x: &[3.0],
                v: &[0.0],
            },
            &[0.0],
        );
        assert_eq!(out.u[0], -1.0);
        assert_eq!(out.u_demand[0], -6.0);
    }

    /// Held in saturation for 10 s, a plain integrator would wind up to −10·e; with
    /// conditional integration the integral stays put, so the output leaves saturation as
    /// soon as the error changes sign.
    #[test]
    fn anti_windup_stops_integrating_in_saturation() {
        let mut law = pid(1.0);
        for k in 0..1000 {
            law.step(
                k as f64 * 0.01,
                &Measurement {
                    x: &[3.0],
                    v: &[0.0],
                },
                &[0.0],
            );
        }
        assert!(law.integral[0].abs() < 0.02, "integral {}", law.integral[0]);
        let out = law.step(
            10.0,
            &Measurement {
                x: &[-0.2],
                v: &[0.0],
            },
            &[0.0],
        );
        assert!(out.u[0] > 0.0, "leaves saturation at once: {}", out.u[0]);
    }
}
