//! A simulated robot: model + state + integrator + actuator + disturbance.

use nalgebra::DVector;

use crate::actuator::Actuator;
use crate::disturbance::DisturbanceEval;
use crate::integrator::Rk4;
use crate::model::PlantModel;
use crate::{ModelError, PlantError};
use protocol::Disturbance;

/// One simulated robot, advanced one control period at a time.
#[derive(Debug)]
pub struct Plant {
    model: PlantModel,
    /// (x, v) for torque plants, x for velocity plants.
    state: Vec<f64>,
    v: DVector<f64>,
    x: DVector<f64>,
    t: f64,
    ticks: u64,
    rk4: Rk4,
    actuator: Actuator,
    disturbance: Disturbance,
    d_now: Vec<f64>,
    /// A payload to attach at a run time: (t, link, mass, com).
    payload_at: Option<(f64, usize, f64, [f64; 3])>,
    /// Joint-range violations counted (ticks with some joint outside its range).
    range_violations: u64,
    q_range: Option<(Vec<f64>, Vec<f64>)>,
    /// Per joint: outside its range after the last step.
    outside: Vec<bool>,
    /// Joints that left or re-entered their range in the last step.
    range_changes: Vec<RangeChange>,
}

/// A joint crossing its position range in the last step (reported, never clipped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeChange {
    /// Joint index.
    pub joint: usize,
    /// `true`: it left the range; `false`: it came back.
    pub left: bool,
    /// Its position after the step.
    pub q: f64,
    /// The limit it crossed (the nearer one).
    pub limit: f64,
}

impl Plant {
    /// A plant at t = 0 in state (x0, v0). For a velocity plant v0 is ignored (v starts at 0).
    pub fn new(
        model: PlantModel,
        x0: &[f64],
        v0: &[f64],
        dt: f64,
        substeps: usize,
        disturbance: Disturbance,
    ) -> Result<Self, ModelError> {
        let n = model.dof();
        if !dt.is_finite() || dt <= 0.0 {
            return Err(ModelError::new("dt", dt, "must be finite and > 0"));
        }
        if substeps == 0 {
            return Err(ModelError::new("substeps", 0.0, "must be >= 1"));
        }
        for (field, v) in [("x0", x0), ("v0", v0)] {
            if v.len() != n {
                return Err(ModelError::new(
                    field,
                    v.len() as f64,
                    format!("has {} axes, the model has {n}", v.len()),
                ));
            }
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(ModelError::new(
                    format!("{field}[{i}]"),
                    *x,
                    "must be finite",
                ));
            }
        }
        disturbance.validate(n)?;
        let (state, state_len) = match &model {
            PlantModel::El(_) => ([x0, v0].concat(), 2 * n),
            PlantModel::Velocity(_) => (x0.to_vec(), n),
        };
        let v = match &model {
            PlantModel::El(_) => DVector::from_column_slice(v0),
            PlantModel::Velocity(_) => DVector::zeros(n),
        };
        let actuator = Actuator::new(model.input_limit());
        let mut d_now = vec![0.0; n];
        disturbance.eval(0.0, &mut d_now);
        Ok(Self {
            rk4: Rk4::new(dt, substeps, state_len, n),
            x: DVector::from_column_slice(x0),
            v,
            model,
            state,
            t: 0.0,
            ticks: 0,
            actuator,
            disturbance,
            d_now,
            payload_at: None,
            range_violations: 0,
            q_range: None,
            outside: vec![false; n],
            range_changes: Vec::with_capacity(n),
        })
    }

    /// Attaches a payload (link, mass, com in the link frame) once run time reaches `at`.
    pub fn schedule_payload(&mut self, at: f64, link: usize, mass: f64, com: [f64; 3]) {
        self.payload_at = Some((at, link, mass, com));
    }

    /// Reports (never clips) joints outside `[min, max]`.
    pub fn set_joint_range(&mut self, min: Vec<f64>, max: Vec<f64>) {
        self.q_range = Some((min, max));
    }

    /// Ticks at which some joint was outside its range.
    pub fn range_violations(&self) -> u64 {
        self.range_violations
    }

    /// The joints that left or re-entered their range during the last [`Plant::step`].
    pub fn range_changes(&self) -> &[RangeChange] {
        &self.range_changes
    }

    /// Whether some joint is outside its range now.
    pub fn out_of_range(&self) -> bool {
        self.q_range.as_ref().is_some_and(|(lo, hi)| {
            self.x
                .iter()
                .enumerate()
                .any(|(i, q)| *q < lo[i] || *q > hi[i])
        })
    }

    /// Advances one period dt under command `u` (clamped by the actuator, held over the period).
    pub fn step(&mut self, u: &[f64]) -> Result<(), PlantError> {
        let n = self.model.dof();
        if let Some((at, link, mass, com)) = self.payload_at {
            if self.t >= at {
                if let PlantModel::El(m) = &mut self.model {
                    m.set_payload(Some((link, mass, com)));
                }
                self.payload_at = None;
            }
        }
        let applied = self.actuator.apply(u);
        self.rk4
            .step(
                &self.model,
                self.t,
                &mut self.state,
                applied,
                &self.disturbance,
            )
            .map_err(PlantError::Singular)?;
        self.ticks += 1;
        self.t = self.ticks as f64 * self.rk4.dt();
        if let Some(i) = self.state.iter().position(|s| !s.is_finite()) {
            return Err(PlantError::NonFiniteState {
                index: i,
                t: self.t,
            });
        }
        self.disturbance.eval(self.t, &mut self.d_now);
        self.x.copy_from_slice(&self.state[..n]);
        match &self.model {
            PlantModel::El(_) => self.v.copy_from_slice(&self.state[n..]),
            PlantModel::Velocity(m) => {
                // measured velocity: ẋ under the held input at the new state
                m.velocity(&self.state, self.actuator.applied(), self.v.as_mut_slice());
                for i in 0..n {
                    self.v[i] += self.d_now[i];
                }
            }
        }
        self.range_changes.clear();
        if let Some((lo, hi)) = &self.q_range {
            for (j, q) in self.x.iter().enumerate() {
                let out = *q < lo[j] || *q > hi[j];
                if out != self.outside[j] {
                    self.outside[j] = out;
                    let limit = if (q - lo[j]).abs() < (q - hi[j]).abs() {
                        lo[j]
                    } else {
                        hi[j]
                    };
                    self.range_changes.push(RangeChange {
                        joint: j,
                        left: out,
                        q: *q,
                        limit,
                    });
                }
            }
            if self.outside.iter().any(|o| *o) {
                self.range_violations += 1;
            }
        }
        Ok(())
    }

    /// Run time t = ticks · dt.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Periods integrated so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The actuator command of a safe stop at the current state
    /// ([`crate::watchdog::safe_stop_input`] of this plant's model, x and v).
    pub fn safe_stop_input(&self, stop: &crate::watchdog::SafeStop) -> Vec<f64> {
        crate::watchdog::safe_stop_input(&self.model, stop, self.x.as_slice(), self.v.as_slice())
    }

    /// Configuration x.
    pub fn x(&self) -> &DVector<f64> {
        &self.x
    }

    /// Velocity v = ẋ.
    pub fn v(&self) -> &DVector<f64> {
        &self.v
    }

    /// The ground-truth disturbance d(t) at the current time.
    pub fn disturbance_now(&self) -> &[f64] {
        &self.d_now
    }

    /// The model.
    pub fn model(&self) -> &PlantModel {
        &self.model
    }

    /// The actuator (applied input, clamp counts).
    pub fn actuator(&self) -> &Actuator {
        &self.actuator
    }

    /// The control period.
    pub fn dt(&self) -> f64 {
        self.rk4.dt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{OmniKinematic, OmniParams, Scara2, Scara2Params};

    #[test]
    fn free_scara_conserves_energy_and_clamps_are_counted() {
        let model = PlantModel::El(Box::new(Scara2::new(Scara2Params::default()).unwrap()));
        let mut p =
            Plant::new(model, &[0.2, 1.0], &[1.0, -0.5], 1e-3, 1, Disturbance::None).unwrap();
        let energy = |p: &Plant| {
            let PlantModel::El(m) = p.model() else {
                unreachable!()
            };
            let mut mm = nalgebra::DMatrix::zeros(2, 2);
            m.mass_matrix(p.x().as_slice(), &mut mm);
            0.5 * p.v().dot(&(&mm * p.v()))
        };
        let e0 = energy(&p);
        for _ in 0..5000 {
            p.step(&[0.0, 0.0]).unwrap();
        }
        assert!(
            (energy(&p) - e0).abs() / e0 < 1e-8,
            "{} vs {e0}",
            energy(&p)
        );
        assert!((p.t() - 5.0).abs() < 1e-12);
        p.step(&[25.0, f64::NAN]).unwrap();
        assert_eq!(p.actuator().applied(), &[10.0, 0.0]);
        assert_eq!(p.actuator().clamp_count(), 1);
        assert_eq!(p.actuator().rejected_count(), 1);
    }

    #[test]
    fn omni_moves_along_its_heading() {
        let model =
            PlantModel::Velocity(Box::new(OmniKinematic::new(OmniParams::default()).unwrap()));
        let theta = std::f64::consts::FRAC_PI_2;
        let mut p = Plant::new(
            model,
            &[0.0, 0.0, theta],
            &[0.0; 3],
            0.01,
            1,
            Disturbance::None,
        )
        .unwrap();
        for _ in 0..100 {
            p.step(&[0.1, 0.0, 0.0]).unwrap();
        }
        // forward in the body frame is +y in the world when θ = π/2
        assert!(p.x()[0].abs() < 1e-12 && (p.x()[1] - 0.1).abs() < 1e-12);
        assert!((p.v()[1] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn rk4_is_fourth_order_on_the_scara() {
        // error ratio between dt and dt/2 ≈ 16 for a smooth trajectory
        let run = |substeps: usize| {
            let model = PlantModel::El(Box::new(Scara2::new(Scara2Params::default()).unwrap()));
            let d = Disturbance::Sinusoid {
                amplitude: vec![1.0],
                omega: vec![2.0],
                phase: vec![],
            };
            let mut p = Plant::new(model, &[0.2, 1.0], &[1.0, -0.5], 0.02, substeps, d).unwrap();
            for _ in 0..50 {
                p.step(&[0.5, -0.2]).unwrap();
            }
            p.x().clone()
        };
        let reference = run(64);
        let e1 = (run(1) - &reference).norm();
        let e2 = (run(2) - &reference).norm();
        let ratio = e1 / e2;
        assert!(ratio > 12.0 && ratio < 20.0, "ratio {ratio}");
    }
}
