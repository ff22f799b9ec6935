//! Forward kinematics of a serial chain: each joint frame's pose, relative to its parent and
//! in the base frame, at a configuration q. Pure (no I/O, no state): the 3D view
//! (`coordinator::scene`) draws the arms from it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::SerialChain;

impl SerialChain {
    /// Each joint frame's pose in its parent's frame at `q` (the fixed origin, then the
    /// joint's motion about/along its z): `[T_0^1, T_1^2, …]`. Joints beyond `q`'s length
    /// are taken at 0.
    pub fn joint_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        (0..self.links.len())
            .map(|i| {
                let (r, p) = self.joint_transform(i, q.get(i).copied().unwrap_or(0.0));
                let rot = UnitQuaternion::from_matrix(&r);
                Isometry3::from_parts(Translation3::from(p), rot)
            })
            .collect()
    }

    /// Each link's (joint frame's) pose in the base frame at `q`: `[T_0^1, T_0^2, …]`.
    pub fn link_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut acc = Isometry3::identity();
        self.joint_poses(q)
            .into_iter()
            .map(|t| {
                acc *= t;
                acc
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {

    use nalgebra::{Matrix4, Vector3};

    use crate::chain::panda;

    /// Craig's modified DH transform, written out as a matrix (independent of `Link::mdh`).
    fn mdh(a: f64, d: f64, alpha: f64, theta: f64) -> Matrix4<f64> {
        let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
        Matrix4::new(
            ct,
            -st,
            0.0,
            a, //
            st * ca,
            ct * ca,
            -sa,
            -sa * d, //
            st * sa,
            ct * sa,
            ca,
            ca * d, //
            0.0,
            0.0,
            0.0,
            1.0,
        )
    }

    #[test]
    fn the_panda_at_zero_stands_upright_with_its_wrist_offset_by_88_mm() {
        let arm = panda(false, 0.0).unwrap();
        let poses = arm.link_poses(&[0.0; 7]);
        assert_eq!(poses.len(), 7);
        let p = |i: usize| poses[i].translation.vector;
        assert!(
            (p(0) - Vector3::new(0.0, 0.0, 0.333)).norm() < 1e-12,
            "{}",
            p(0)
        );
        assert!(
            (p(2) - Vector3::new(0.0, 0.0, 0.649)).norm() < 1e-12,
            "{}",
            p(2)
        );
        assert!(
            (p(3) - Vector3::new(0.0825, 0.0, 0.649)).norm() < 1e-12,
            "{}",
            p(3)
        );
        // frame 7 at (a7, 0, d1 + d3 + d5); the flange is 0.107 m below it, at z = 0.926
        assert!(
            (p(6) - Vector3::new(0.088, 0.0, 1.033)).norm() < 1e-12,
            "{}",
            p(6)
        );
        let z7 = poses[6].rotation * Vector3::z();
        assert!(
            (z7 - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12,
            "z7 = {z7}"
        );
    }

    #[test]
    fn the_panda_poses_match_the_dh_product_at_any_configuration() {
        let arm = panda(false, 0.0).unwrap();
        let q = [0.3, -0.7, 0.2, -2.1, 0.4, 1.6, -0.9];
        let poses = arm.link_poses(&q);
        let mut t = Matrix4::identity();
        for (i, (a, d, alpha)) in super::super::panda::MDH.iter().enumerate() {
            t *= mdh(*a, *d, *alpha, q[i]);
            let got = poses[i].to_homogeneous();
            assert!(
                (got - t).abs().max() < 1e-12,
                "link {}: {got} vs {t}",
                i + 1
            );
        }
        let local = arm.joint_poses(&q);
        let rebuilt = local
            .iter()
            .fold(nalgebra::Isometry3::identity(), |a, b| a * b);
        assert!((rebuilt.to_homogeneous() - t).abs().max() < 1e-12);
    }
}
