//! Rigid-body dynamics of serial chains (revolute and prismatic joints), on nalgebra, f64:
//!
//! * recursive Newton–Euler ([`SerialChain::rnea`]) for τ = M q̈ + V + G + τ_f,
//!   and for V + G with q̈ = 0;
//! * M(q) by the composite-rigid-body algorithm ([`SerialChain::crba`], O(n²)); the
//!   Newton–Euler "unit vector" method ([`SerialChain::mass_matrix_by_rnea`], O(n³)) is kept as
//!   an independent check;
//! * forward dynamics through the crate's in-place Cholesky solve (via [`crate::ElModel`]);
//! * motor inertia (armature): the reflected rotor inertia I_a,i of each joint's motor and
//!   gearbox, added to M(q)'s diagonal — M(q) = M_links(q) + diag(I_a) — in both CRBA and
//!   Newton–Euler (τ_i gains I_a,i q̈_i), so every consumer of M (forward dynamics, bounds
//!   estimation, energy) sees it ([`SerialChain::set_armature`]). This is the rotor model
//!   MuJoCo's `armature` uses: the rotor's gyroscopic coupling with the links is neglected.
//!
//! * forward kinematics: each joint frame's pose at q ([`SerialChain::link_poses`], `poses`).
//!
//! Fixed-size stack buffers (at most [`MAX_DOF`] joints): no heap allocation per evaluation.

mod panda;
mod poses;
mod urdf;

pub use panda::{
    panda, panda_with_limits, ArmLimits, FER_LIMITS, FR3_LIMITS, FR3_QD_MAX, FR3_Q_MAX, FR3_Q_MIN,
    FR3_TAU_MAX, PANDA_QD_MAX, PANDA_Q_MAX, PANDA_Q_MIN, PANDA_TAU_MAX,
};
pub use urdf::{chain_from_urdf, UrdfError};

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

use crate::model::ElModel;

/// The largest chain supported.
pub const MAX_DOF: usize = 16;

/// A joint's kind; its axis is z of its own frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation θ about z.
    Revolute,
    /// Translation d along z.
    Prismatic,
}

/// Inertial parameters of a link, in its own frame: mass, centre of mass, inertia about the
/// centre of mass with axes parallel to the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// kg.
    pub mass: f64,
    /// m.
    pub com: Vector3<f64>,
    /// kg·m², about the centre of mass.
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// This body plus a point mass `m` at `p` (same frame): the combined mass, centre of mass
    /// and inertia about the new centre (parallel-axis theorem).
    pub fn with_point_mass(&self, m: f64, p: Vector3<f64>) -> Inertial {
        let total = self.mass + m;
        if total <= 0.0 {
            return *self;
        }
        let com = (self.com * self.mass + p * m) / total;
        let shift = |mass: f64, r: Vector3<f64>| {
            mass * (Matrix3::identity() * r.dot(&r) - r * r.transpose())
        };
        let inertia = self.inertia + shift(self.mass, self.com - com) + shift(m, p - com);
        Inertial {
            mass: total,
            com,
            inertia,
        }
    }
}

/// Joint friction τ_f(q̇) = φ1/(1 + e^{−φ2(q̇+φ3)}) − φ1/(1 + e^{−φ2 φ3}) + b q̇ (Gaz et al. 2019
/// sigmoid, zero at rest, plus viscous b).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Friction {
    /// φ1 (N·m).
    pub phi1: f64,
    /// φ2 (s/rad).
    pub phi2: f64,
    /// φ3 (rad/s).
    pub phi3: f64,
    /// Viscous coefficient b (N·m·s/rad).
    pub viscous: f64,
}

impl Friction {
    /// τ_f(q̇).
    pub fn torque(&self, qd: f64) -> f64 {
        if self.phi1 == 0.0 && self.viscous == 0.0 {
            return 0.0;
        }
        let s = |x: f64| 1.0 / (1.0 + (-x).exp());
        self.phi1 * s(self.phi2 * (qd + self.phi3)) - self.phi1 * s(self.phi2 * self.phi3)
            + self.viscous * qd
    }
}

/// One joint + the link it moves. The joint frame is reached from the previous one by the
/// fixed `origin` (rotation, translation), then the joint motion about/along its z.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Name (for errors and URDF round trips).
    pub name: String,
    /// Joint kind.
    pub kind: JointKind,
    /// Fixed rotation from the parent frame (applied before the joint motion).
    pub rot: Rotation3<f64>,
    /// Fixed translation from the parent frame, in the parent frame.
    pub trans: Vector3<f64>,
    /// The link's inertial parameters (in the joint frame).
    pub inertial: Inertial,
    /// Joint friction.
    pub friction: Friction,
}

impl Link {
    /// A link from modified DH parameters (Craig): T = RotX(α) · TransX(a) · RotZ(θ) · TransZ(d).
    pub fn mdh(name: &str, a: f64, d: f64, alpha: f64, inertial: Inertial) -> Link {
        // RotX(α)TransX(a) then RotZ(θ)TransZ(d): the fixed part is RotX(α) with origin at
        // (a, 0, 0), and d along the new z is a fixed offset folded into the translation
        // (d·z_new = d · RotX(α)·e_z in the parent frame).
        let rot = Rotation3::from_axis_angle(&Vector3::x_axis(), alpha);
        let trans = Vector3::new(a, 0.0, 0.0) + rot * Vector3::new(0.0, 0.0, d);
        Link {
            name: name.into(),
            kind: JointKind::Revolute,
            rot,
            trans,
            inertial,
            friction: Friction::default(),
        }
    }
}

/// A serial chain with gravity, an optional payload, joint limits and friction.
#[derive(Debug, Clone)]
pub struct SerialChain {
    links: Vec<Link>,
    /// Effective inertials (with the payload, if attached).
    effective: Vec<Inertial>,
    gravity: Vector3<f64>,
    tau_max: Vec<f64>,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
    compensate_gravity: bool,
    payload: Option<(usize, f64, Vector3<f64>)>,
    /// Reflected motor inertia per joint (kg·m², or kg for a prismatic joint), ≥ 0.
    armature: Vec<f64>,
    /// Joint velocity limits (rad/s or m/s), when known; reported, never enforced.
    qd_max: Option<Vec<f64>>,
}

/// Why a chain cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChainError {
    /// Zero or more than MAX_DOF joints.
    #[error("a chain has 1 to {MAX_DOF} joints, not {0}")]
    Size(usize),
    /// A limit vector of the wrong length or non-positive torque limit.
    #[error("{field}: {message}")]
    Limits {
        /// Which limit.
        field: &'static str,
        /// Why.
        message: String,
    },
    /// A link with a negative mass or non-finite parameter.
    #[error("link {link}: {message}")]
    BadLink {
        /// Link name.
        link: String,
        /// Why.
        message: String,
    },
}

impl SerialChain {
    /// A chain of `links` under `gravity` (base frame, m/s²).
    pub fn new(
        links: Vec<Link>,
        gravity: Vector3<f64>,
        tau_max: Vec<f64>,
        q_min: Vec<f64>,
        q_max: Vec<f64>,
    ) -> Result<Self, ChainError> {
        let n = links.len();
        if n == 0 || n > MAX_DOF {
            return Err(ChainError::Size(n));
        }
        for (field, v) in [("tau_max", &tau_max), ("q_min", &q_min), ("q_max", &q_max)] {
            if v.len() != n {
                return Err(ChainError::Limits {
                    field,
                    message: format!("has {} values for {n} joints", v.len()),
                });
            }
        }
        if tau_max.iter().any(|t| !t.is_finite() || *t <= 0.0) {
            return Err(ChainError::Limits {
                field: "tau_max",
                message: "must be finite and > 0".into(),
            });
        }
        for l in &links {
            let i = &l.inertial;
            if !(i.mass.is_finite()
                && i.mass >= 0.0
                && i.com.iter().chain(i.inertia.iter()).all(|x| x.is_finite()))
            {
                return Err(ChainError::BadLink {
                    link: l.name.clone(),
                    message: "mass must be >= 0 and every parameter finite".into(),
                });
            }
        }
        let effective = links.iter().map(|l| l.inertial).collect();
        Ok(Self {
            links,
            effective,
            gravity,
            tau_max,
            q_min,
            q_max,
            compensate_gravity: false,
            payload: None,
            armature: vec![0.0; n],
            qd_max: None,
        })
    }

    /// Sets the reflected motor inertia I_a of each joint (kg·m² for a revolute joint, kg for
    /// a prismatic one): M(q) becomes M_links(q) + diag(I_a). One value per joint, finite
    /// and ≥ 0; the default is 0 on every joint (link inertias only).
    pub fn set_armature(&mut self, armature: &[f64]) -> Result<(), ChainError> {
        let n = self.links.len();
        if armature.len() != n {
            return Err(ChainError::Limits {
                field: "armature",
                message: format!("has {} values for {n} joints", armature.len()),
            });
        }
        if let Some(i) = armature.iter().position(|a| !(a.is_finite() && *a >= 0.0)) {
            return Err(ChainError::Limits {
                field: "armature",
                message: format!(
                    "joint {} ({}): {} must be finite and >= 0",
                    i, self.links[i].name, armature[i]
                ),
            });
        }
        self.armature = armature.to_vec();
        Ok(())
    }

    /// The reflected motor inertia per joint.
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// Sets (or clears) the joint velocity limits: one value per joint, > 0 (∞ where a joint
    /// has none). Reported (`coordinator check` compares v̄ with them), never enforced.
    pub fn set_velocity_limit(&mut self, qd_max: Option<Vec<f64>>) -> Result<(), ChainError> {
        if let Some(v) = &qd_max {
            if v.len() != self.links.len() || v.iter().any(|x| x.is_nan() || *x <= 0.0) {
                return Err(ChainError::Limits {
                    field: "qd_max",
                    message: format!(
                        "{} values for {} joints, each must be > 0",
                        v.len(),
                        self.links.len()
                    ),
                });
            }
        }
        self.qd_max = qd_max;
        Ok(())
    }

    /// Replaces the gravity vector (base frame).
    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
    }

    /// The links.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// When set, the actuators add G(q) on top of the command (as libfranka's torque
    /// interface does): the law then sees M q̈ + V + τ_f = τ + d.
    pub fn set_gravity_compensation(&mut self, on: bool) {
        self.compensate_gravity = on;
    }

    /// Attaches a point mass `mass` at `com` (frame of link `link`), or removes it with `None`.
    pub fn set_payload(&mut self, payload: Option<(usize, f64, Vector3<f64>)>) {
        self.effective = self.links.iter().map(|l| l.inertial).collect();
        if let Some((k, m, p)) = payload {
            if k < self.effective.len() {
                self.effective[k] = self.effective[k].with_point_mass(m, p);
            }
        }
        self.payload = payload;
    }

    /// Joint position limits (min, max).
    pub fn q_limits(&self) -> (&[f64], &[f64]) {
        (&self.q_min, &self.q_max)
    }

    fn joint_transform(&self, i: usize, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let l = &self.links[i];
        match l.kind {
            JointKind::Revolute => {
                let r = l.rot * Rotation3::from_axis_angle(&Vector3::z_axis(), q);
                (*r.matrix(), l.trans)
            }
            JointKind::Prismatic => (*l.rot.matrix(), l.trans + l.rot * Vector3::new(0.0, 0.0, q)),
        }
    }

    /// Recursive Newton–Euler: τ = M(q) q̈ + V(q, q̇) + (G(q) if `gravity`) — friction not
    /// included; M includes the armature (τ_i += I_a,i q̈_i). Writes τ into `tau`.
    pub fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], gravity: bool, tau: &mut [f64]) {
        let n = self.links.len();
        let z = Vector3::z();
        let mut rots = [Matrix3::zeros(); MAX_DOF];
        let mut ps = [Vector3::zeros(); MAX_DOF];
        let mut w = [Vector3::zeros(); MAX_DOF];
        let mut wd = [Vector3::zeros(); MAX_DOF];
        let mut f_in = [Vector3::zeros(); MAX_DOF];
        let mut n_in = [Vector3::zeros(); MAX_DOF];
        let (mut w_p, mut wd_p) = (Vector3::zeros(), Vector3::zeros());
        let mut vd_p = if gravity {
            -self.gravity
        } else {
            Vector3::zeros()
        };
        for i in 0..n {
            let (r, p) = self.joint_transform(i, q[i]);
            rots[i] = r;
            ps[i] = p;
            let rt = r.transpose();
            let (wi, wdi, mut vdi);
            vdi = rt * (vd_p + wd_p.cross(&p) + w_p.cross(&w_p.cross(&p)));
            match self.links[i].kind {
                JointKind::Revolute => {
                    wi = rt * w_p + z * qd[i];
                    wdi = rt * wd_p + (rt * w_p).cross(&(z * qd[i])) + z * qdd[i];
                }
                JointKind::Prismatic => {
                    wi = rt * w_p;
                    wdi = rt * wd_p;
                    vdi += 2.0 * wi.cross(&(z * qd[i])) + z * qdd[i];
                }
            }
            let b = &self.effective[i];
            let vdc = vdi + wdi.cross(&b.com) + wi.cross(&wi.cross(&b.com));
            f_in[i] = b.mass * vdc;
            n_in[i] = b.inertia * wdi + wi.cross(&(b.inertia * wi));
            w[i] = wi;
            wd[i] = wdi;
            w_p = wi;
            wd_p = wdi;
            vd_p = vdi;
        }
        let (mut f_next, mut n_next) = (Vector3::zeros(), Vector3::zeros());
        for i in (0..n).rev() {
            let (fi, ni) = if i + 1 < n {
                let r = rots[i + 1];
                let f_child = r * f_next;
                (
                    f_in[i] + f_child,
                    n_in[i]
                        + r * n_next
                        + self.effective[i].com.cross(&f_in[i])
                        + ps[i + 1].cross(&f_child),
                )
            } else {
                (f_in[i], n_in[i] + self.effective[i].com.cross(&f_in[i]))
            };
            tau[i] = match self.links[i].kind {
                JointKind::Revolute => ni.dot(&z),
                JointKind::Prismatic => fi.dot(&z),
            } + self.armature[i] * qdd[i];
            f_next = fi;
            n_next = ni;
        }
    }

    /// M(q) by the composite-rigid-body algorithm (Featherstone, *Rigid Body Dynamics
    /// Algorithms*, §6.2), in each joint's frame with 3-vectors:
    ///
    /// * composite body of links i..n in frame i: mass m_c, first moment h_c = m_c c_c and
    ///   rotational inertia J_c about the frame origin, accumulated from the tip
    ///   (J' = R J Rᵀ + m(|p|²1 − ppᵀ) + 2(p·Rh)1 − p(Rh)ᵀ − (Rh)pᵀ, h' = R h + m p);
    /// * the spatial force that a unit rate of joint i causes on that composite body —
    ///   revolute: (n, f) = (J_c z, z × h_c); prismatic: (h_c × z, m_c z) —
    ///   projected on joint i gives M_ii and, carried to each parent frame
    ///   (f ← R f, n ← R n + p × R f), on joint j < i gives M_ji = M_ij;
    /// * plus the armature on the diagonal: M_ii += I_a,i.
    pub fn crba(&self, q: &[f64], m: &mut DMatrix<f64>) {
        let n = self.links.len();
        let z = Vector3::z();
        let mut rots = [Matrix3::zeros(); MAX_DOF];
        let mut ps = [Vector3::zeros(); MAX_DOF];
        for i in 0..n {
            let (r, p) = self.joint_transform(i, q[i]);
            rots[i] = r;
            ps[i] = p;
        }
        // composite (mass, first moment, inertia about origin) of links i..n, frame i
        let mut mc = [0.0; MAX_DOF];
        let mut hc = [Vector3::zeros(); MAX_DOF];
        let mut jc = [Matrix3::zeros(); MAX_DOF];
        for i in (0..n).rev() {
            let b = &self.effective[i];
            let c = b.com;
            mc[i] = b.mass;
            hc[i] = b.mass * c;
            jc[i] = b.inertia + b.mass * (Matrix3::identity() * c.dot(&c) - c * c.transpose());
            if i + 1 < n {
                let (r, p) = (rots[i + 1], ps[i + 1]);
                let (mk, rh) = (mc[i + 1], r * hc[i + 1]);
                mc[i] += mk;
                hc[i] += rh + mk * p;
                jc[i] += r * jc[i + 1] * r.transpose()
                    + mk * (Matrix3::identity() * p.dot(&p) - p * p.transpose())
                    + Matrix3::identity() * (2.0 * p.dot(&rh))
                    - p * rh.transpose()
                    - rh * p.transpose();
            }
        }
        let project = |k: usize, nn: &Vector3<f64>, ff: &Vector3<f64>| match self.links[k].kind {
            JointKind::Revolute => nn.dot(&z),
            JointKind::Prismatic => ff.dot(&z),
        };
        for i in 0..n {
            let (mut nn, mut ff) = match self.links[i].kind {
                JointKind::Revolute => (jc[i] * z, z.cross(&hc[i])),
                JointKind::Prismatic => (hc[i].cross(&z), mc[i] * z),
            };
            m[(i, i)] = project(i, &nn, &ff) + self.armature[i];
            for j in (0..i).rev() {
                let (r, p) = (rots[j + 1], ps[j + 1]);
                ff = r * ff;
                nn = r * nn + p.cross(&ff);
                let v = project(j, &nn, &ff);
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
    }

    /// M(q) column by column from Newton–Euler with q̇ = 0, g = 0, q̈ = e_j (O(n³)); an
    /// independent check of [`SerialChain::crba`].
    pub fn mass_matrix_by_rnea(&self, x: &[f64], m: &mut DMatrix<f64>) {
        let n = self.links.len();
        let zero = [0.0; MAX_DOF];
        let mut e = [0.0; MAX_DOF];
        let mut col = [0.0; MAX_DOF];
        for j in 0..n {
            e[j] = 1.0;
            self.rnea(x, &zero[..n], &e[..n], false, &mut col[..n]);
            for i in 0..n {
                m[(i, j)] = col[i];
            }
            e[j] = 0.0;
        }
    }

    /// Total kinetic plus potential energy (potential relative to the base origin).
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let n = self.links.len();
        let mut m = DMatrix::zeros(n, n);
        self.mass_matrix(q, &mut m);
        let v = nalgebra::DVector::from_column_slice(qd);
        0.5 * v.dot(&(&m * &v)) + self.potential(q)
    }

    /// Potential energy −Σ m_i gᵀ p_ci(q) (base frame).
    pub fn potential(&self, q: &[f64]) -> f64 {
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        let mut u = 0.0;
        for i in 0..self.links.len() {
            let (ri, pi) = self.joint_transform(i, q[i]);
            p += r * pi;
            r *= ri;
            let b = &self.effective[i];
            u -= b.mass * self.gravity.dot(&(p + r * b.com));
        }
        u
    }
}

impl ElModel for SerialChain {
    fn dof(&self) -> usize {
        self.links.len()
    }

    fn mass_matrix(&self, x: &[f64], m: &mut DMatrix<f64>) {
        self.crba(x, m);
    }

    fn bias(&self, x: &[f64], v: &[f64], h: &mut [f64]) {
        let n = self.links.len();
        let zero = [0.0; MAX_DOF];
        self.rnea(x, v, &zero[..n], !self.compensate_gravity, h);
    }

    fn tau_limit(&self) -> &[f64] {
        &self.tau_max
    }

    fn friction(&self, v: &[f64], f: &mut [f64]) {
        for (i, l) in self.links.iter().enumerate() {
            f[i] = l.friction.torque(v[i]);
        }
    }

    fn q_range(&self) -> Option<(&[f64], &[f64])> {
        Some((&self.q_min, &self.q_max))
    }

    fn qd_limit(&self) -> Option<&[f64]> {
        self.qd_max.as_deref()
    }

    fn set_payload(&mut self, payload: Option<(usize, f64, [f64; 3])>) -> bool {
        SerialChain::set_payload(self, payload.map(|(k, m, p)| (k, m, Vector3::from(p))));
        true
    }
}

#[cfg(test)]
mod tests;
