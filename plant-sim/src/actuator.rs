//! The actuator: clamps the commanded input to the hardware limit and counts every clamp.

/// Applies |u_i| ≤ ū_i, the plant's own hardware limit, independent of what the law promised.
#[derive(Debug, Clone)]
pub struct Actuator {
    limit: Vec<f64>,
    applied: Vec<f64>,
    clamps: u64,
    rejected: u64,
}

impl Actuator {
    /// An actuator with limit ū.
    pub fn new(limit: &[f64]) -> Self {
        Self {
            limit: limit.to_vec(),
            applied: vec![0.0; limit.len()],
            clamps: 0,
            rejected: 0,
        }
    }

    /// Clamps `u` into the applied input. A non-finite component is applied as 0 and counted
    /// as rejected; a component beyond the limit is clamped and counted.
    pub fn apply(&mut self, u: &[f64]) -> &[f64] {
        for i in 0..self.limit.len() {
            let ui = u.get(i).copied().unwrap_or(0.0);
            self.applied[i] = if !ui.is_finite() {
                self.rejected += 1;
                0.0
            } else if ui.abs() > self.limit[i] {
                self.clamps += 1;
                ui.clamp(-self.limit[i], self.limit[i])
            } else {
                ui
            };
        }
        &self.applied
    }

    /// The input applied in the last period.
    pub fn applied(&self) -> &[f64] {
        &self.applied
    }

    /// The hardware limit ū.
    pub fn limit(&self) -> &[f64] {
        &self.limit
    }

    /// Components clamped so far.
    pub fn clamp_count(&self) -> u64 {
        self.clamps
    }

    /// Non-finite components replaced by 0 so far.
    pub fn rejected_count(&self) -> u64 {
        self.rejected
    }
}
