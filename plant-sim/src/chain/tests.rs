//! Properties of the serial-chain dynamics that cannot be tuned.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use proptest::prelude::*;

use super::*;
use crate::cholesky::cholesky_solve_in_place;
use crate::{Plant, PlantModel, Scara2, Scara2Params};
use protocol::Disturbance;

fn arm() -> SerialChain {
    panda(false, 0.0).unwrap()
}

fn q_in_range() -> impl Strategy<Value = Vec<f64>> {
    (0..7usize)
        .map(|i| PANDA_Q_MIN[i]..PANDA_Q_MAX[i])
        .collect::<Vec<_>>()
        .prop_map(|v| v)
}

fn mass(c: &SerialChain, q: &[f64]) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(7, 7);
    c.mass_matrix(q, &mut m);
    m
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(q in q_in_range()) {
        let m = mass(&arm(), &q);
        let asym = (&m - m.transpose()).abs().max();
        prop_assert!(asym < 1e-12);
        let eig = m.clone().symmetric_eigen().eigenvalues;
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig}");
    }

    /// V from Newton–Euler equals C(q, q̇) q̇ with C from the Christoffel symbols of M (finite
    /// differences), and Ṁ − 2C is skew-symmetric.
    #[test]
    fn coriolis_matches_mass_matrix_and_mdot_minus_2c_is_skew(q in q_in_range(), qd in proptest::collection::vec(-2.0f64..2.0, 7), w in proptest::collection::vec(-1.0f64..1.0, 7)) {
        let mut c = arm();
        c.set_gravity(Vector3::zeros());
        let h = 1e-6;
        let dm: Vec<DMatrix<f64>> = (0..7).map(|k| {
            let mut a = q.clone(); a[k] += h;
            let mut b = q.clone(); b[k] -= h;
            (mass(&c, &a) - mass(&c, &b)) / (2.0 * h)
        }).collect();
        let mut cm: DMatrix<f64> = DMatrix::zeros(7, 7);
        for i in 0..7 { for j in 0..7 { for k in 0..7 {
            cm[(i, j)] += 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k];
        }}}
        let mut v = [0.0; 7];
        c.bias(&q, &qd, &mut v);
        let cq = &cm * DVector::from_column_slice(&qd);
        for i in 0..7 {
            prop_assert!((v[i] - cq[i]).abs() < 1e-5, "V[{i}] {} vs Cq̇ {}", v[i], cq[i]);
        }
        let mdot: DMatrix<f64> = dm.iter().zip(&qd).fold(DMatrix::zeros(7, 7), |acc, (d, qk)| acc + d * *qk);
        let wv = DVector::from_column_slice(&w);
        let s = wv.dot(&((&mdot - 2.0 * &cm) * &wv));
        prop_assert!(s.abs() < 1e-6, "wᵀ(Ṁ − 2C)w = {s}");
    }

    /// The composite-rigid-body M equals the Newton–Euler unit-vector M, for the Panda with a
    /// payload and for a chain mixing revolute and prismatic joints with skewed frames.
    #[test]
    fn crba_equals_newton_euler_mass_matrix(q in q_in_range(), mass_kg in 0.0f64..2.0, s in proptest::collection::vec(-1.5f64..1.5, 4)) {
        let mut c = arm();
        c.set_payload(Some((6, mass_kg, Vector3::new(0.01, -0.02, 0.1))));
        let (mut a, mut b) = (DMatrix::zeros(7, 7), DMatrix::zeros(7, 7));
        c.crba(&q, &mut a);
        c.mass_matrix_by_rnea(&q, &mut b);
        prop_assert!((&a - &b).abs().max() < 1e-12 * (1.0 + b.abs().max()), "CRBA {a} vs RNEA {b}");
        let mixed = mixed_chain();
        let (mut a, mut b) = (DMatrix::zeros(4, 4), DMatrix::zeros(4, 4));
        mixed.crba(&s, &mut a);
        mixed.mass_matrix_by_rnea(&s, &mut b);
        prop_assert!((&a - &b).abs().max() < 1e-12 * (1.0 + b.abs().max()), "mixed CRBA {a} vs RNEA {b}");
        prop_assert!(a.symmetric_eigen().eigenvalues.min() > 0.0);
    }

    /// G(q) = ∂P/∂q.
    #[test]
    fn gravity_is_the_gradient_of_potential_energy(q in q_in_range()) {
        let c = arm();
        let mut g = [0.0; 7];
        c.rnea(&q, &[0.0; 7], &[0.0; 7], true, &mut g);
        let h = 1e-6;
        for k in 0..7 {
            let mut a = q.clone(); a[k] += h;
            let mut b = q.clone(); b[k] -= h;
            let fd = (c.potential(&a) - c.potential(&b)) / (2.0 * h);
            prop_assert!((g[k] - fd).abs() < 1e-6, "G[{k}] {} vs dP/dq {fd}", g[k]);
        }
    }

    /// Inverse dynamics of the forward dynamics' acceleration returns the torque.
    #[test]
    fn inverse_dynamics_inverts_forward_dynamics(q in q_in_range(), qd in proptest::collection::vec(-2.0f64..2.0, 7), tau in proptest::collection::vec(-20.0f64..20.0, 7)) {
        let c = arm();
        let mut h = [0.0; 7];
        c.bias(&q, &qd, &mut h);
        let mut m = mass(&c, &q);
        let mut qdd: Vec<f64> = (0..7).map(|i| tau[i] - h[i]).collect();
        cholesky_solve_in_place(&mut m, &mut qdd).unwrap();
        let mut back = [0.0; 7];
        c.rnea(&q, &qd, &qdd, true, &mut back);
        for i in 0..7 {
            prop_assert!((back[i] - tau[i]).abs() < 1e-9 * (1.0 + tau[i].abs()), "τ[{i}] {} vs {}", back[i], tau[i]);
        }
    }
}

/// R-P-R-P with skewed fixed rotations, off-axis centres of mass and full inertia tensors.
fn mixed_chain() -> SerialChain {
    let body = |m: f64, c: [f64; 3]| Inertial {
        mass: m,
        com: Vector3::from(c),
        inertia: Matrix3::new(0.05, 0.004, -0.002, 0.004, 0.04, 0.003, -0.002, 0.003, 0.03),
    };
    let mut links = vec![
        Link::mdh("r1", 0.0, 0.2, 0.0, body(2.0, [0.05, 0.02, -0.1])),
        Link::mdh("p2", 0.1, 0.0, -0.7, body(1.5, [0.0, 0.03, 0.1])),
        Link::mdh("r3", 0.0, 0.15, 1.1, body(1.0, [0.08, -0.01, 0.02])),
        Link::mdh("p4", 0.05, 0.0, 0.4, body(0.7, [0.01, 0.02, 0.05])),
    ];
    links[1].kind = JointKind::Prismatic;
    links[3].kind = JointKind::Prismatic;
    SerialChain::new(
        links,
        Vector3::new(0.0, 0.0, -9.81),
        vec![50.0; 4],
        vec![-2.0; 4],
        vec![2.0; 4],
    )
    .unwrap()
}

/// No gravity, friction or input: the total energy is conserved over 10 s (RK4, dt = 1 ms).
#[test]
fn energy_is_conserved_without_gravity_friction_or_input() {
    let mut c = arm();
    c.set_gravity(Vector3::zeros());
    let q0 = [0.1, -0.6, 0.2, -2.0, 0.3, 1.5, 0.4];
    let qd0 = [0.5, -0.4, 0.6, 0.3, -0.8, 0.7, 1.0];
    let e0 = c.energy(&q0, &qd0);
    let mut p = Plant::new(
        PlantModel::El(Box::new(c.clone())),
        &q0,
        &qd0,
        1e-3,
        1,
        Disturbance::None,
    )
    .unwrap();
    for _ in 0..10_000 {
        p.step(&[0.0; 7]).unwrap();
    }
    let e1 = c.energy(p.x().as_slice(), p.v().as_slice());
    assert!(((e1 - e0) / e0).abs() < 1e-7, "energy {e0} -> {e1}");
}

/// A hand-built two-link planar chain of uniform rods is exactly the paper's SCARA closed form.
#[test]
fn two_link_chain_is_the_scara_closed_form() {
    let (m, l, g) = (1.3, 0.7, 9.81);
    let rod = Inertial {
        mass: m,
        com: Vector3::new(l / 2.0, 0.0, 0.0),
        inertia: Matrix3::from_diagonal(&Vector3::new(0.0, m * l * l / 12.0, m * l * l / 12.0)),
    };
    let links = vec![
        Link::mdh("l1", 0.0, 0.0, 0.0, rod),
        Link::mdh("l2", l, 0.0, 0.0, rod),
    ];
    // gravity in the arm's plane, along −y of the base
    let chain = SerialChain::new(
        links,
        Vector3::new(0.0, -g, 0.0),
        vec![10.0; 2],
        vec![-10.0; 2],
        vec![10.0; 2],
    )
    .unwrap();
    let scara = Scara2::new(Scara2Params {
        m,
        l,
        g,
        tau_max: [10.0, 10.0],
    })
    .unwrap();
    for (q, qd) in [
        ([0.3, 0.8], [1.1, -0.7]),
        ([-1.2, 2.0], [0.0, 2.5]),
        ([2.5, -0.4], [-1.5, 0.3]),
    ] {
        let (mut ma, mut mb) = (DMatrix::zeros(2, 2), DMatrix::zeros(2, 2));
        chain.mass_matrix(&q, &mut ma);
        scara.mass_matrix(&q, &mut mb);
        assert!((&ma - &mb).abs().max() < 1e-12, "M {ma} vs {mb}");
        let (mut ha, mut hb) = ([0.0; 2], [0.0; 2]);
        chain.bias(&q, &qd, &mut ha);
        scara.bias(&q, &qd, &mut hb);
        for i in 0..2 {
            assert!(
                (ha[i] - hb[i]).abs() < 1e-12,
                "V+G[{i}] {} vs {}",
                ha[i],
                hb[i]
            );
        }
    }
}

#[test]
fn payload_adds_its_weight_and_friction_opposes_motion() {
    let mut c = arm();
    let q = [0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.0];
    let mut g0 = [0.0; 7];
    c.rnea(&q, &[0.0; 7], &[0.0; 7], true, &mut g0);
    c.set_payload(Some((6, 0.5, Vector3::new(0.0, 0.0, 0.1))));
    let mut g1 = [0.0; 7];
    c.rnea(&q, &[0.0; 7], &[0.0; 7], true, &mut g1);
    assert!(
        (g1[1] - g0[1]).abs() > 0.1,
        "0.5 kg on link 7 loads joint 2: {} vs {}",
        g1[1],
        g0[1]
    );
    c.set_payload(None);
    let mut g2 = [0.0; 7];
    c.rnea(&q, &[0.0; 7], &[0.0; 7], true, &mut g2);
    assert_eq!(g0, g2);
    let f = Friction {
        phi1: 0.5,
        phi2: 5.0,
        phi3: 0.04,
        viscous: 0.1,
    };
    assert_eq!(f.torque(0.0), 0.0);
    assert!(f.torque(1.0) > 0.0 && f.torque(-1.0) < 0.0);
}

fn armature_strategy() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(0.0f64..0.3, 7)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Motor inertia adds exactly diag(I_a) to M(q), in CRBA and in the Newton–Euler
    /// unit-vector M alike (so the two stay equal).
    #[test]
    fn armature_adds_its_diagonal_to_the_mass_matrix(q in q_in_range(), a in armature_strategy()) {
        let bare = arm();
        let mut with = arm();
        with.set_armature(&a).unwrap();
        let expected = mass(&bare, &q) + DMatrix::from_diagonal(&DVector::from_column_slice(&a));
        let got = mass(&with, &q);
        prop_assert!((&got - &expected).abs().max() < 1e-12, "M {got} vs M₀ + diag(a) {expected}");
        let mut by_rnea = DMatrix::zeros(7, 7);
        with.mass_matrix_by_rnea(&q, &mut by_rnea);
        prop_assert!((&by_rnea - &expected).abs().max() < 1e-12);
    }
}

/// The simulated arm's acceleration under a torque is (M₀ + diag(I_a))⁻¹ (τ − G), with M₀
/// the link-only mass matrix: the plant's forward dynamics sees the armature. A heavy
/// armature slows the distal joints by much more than their own link inertia would.
#[test]
fn armature_changes_the_simulated_acceleration_accordingly() {
    let q0 = [0.1, -0.6, 0.2, -2.0, 0.3, 1.5, 0.4];
    let tau = [5.0, -3.0, 2.0, 4.0, 1.0, -1.0, 0.5];
    let a = [0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.2];
    let dt = 1e-6;
    let accel = |c: &SerialChain| {
        let mut p = Plant::new(
            PlantModel::El(Box::new(c.clone())),
            &q0,
            &[0.0; 7],
            dt,
            1,
            Disturbance::None,
        )
        .unwrap();
        p.step(&tau).unwrap();
        p.v().as_slice().iter().map(|v| v / dt).collect::<Vec<_>>()
    };
    let bare = arm();
    let mut g = [0.0; 7];
    bare.bias(&q0, &[0.0; 7], &mut g);
    let mut m = mass(&bare, &q0) + DMatrix::from_diagonal(&DVector::from_column_slice(&a));
    let mut expected: Vec<f64> = (0..7).map(|i| tau[i] - g[i]).collect();
    cholesky_solve_in_place(&mut m, &mut expected).unwrap();
    let mut with = arm();
    with.set_armature(&a).unwrap();
    let got = accel(&with);
    let scale = expected.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    for i in 0..7 {
        assert!(
            (got[i] - expected[i]).abs() < 1e-4 * scale,
            "q̈[{i}] {} vs (M₀ + diag a)⁻¹(τ − G) {}",
            got[i],
            expected[i]
        );
    }
    let without = accel(&bare);
    assert!(
        without[6].abs() > 5.0 * got[6].abs(),
        "joint 7: {} without armature, {} with",
        without[6],
        got[6]
    );
}

#[test]
fn armature_is_refused_when_negative_or_of_the_wrong_length() {
    let mut c = arm();
    let e = c.set_armature(&[0.1; 6]).unwrap_err().to_string();
    assert!(e.contains("armature") && e.contains("6 values"), "{e}");
    let e = c
        .set_armature(&[0.1, 0.1, -0.1, 0.1, 0.1, 0.1, 0.1])
        .unwrap_err()
        .to_string();
    assert!(e.contains("armature") && e.contains("panda_link3"), "{e}");
    assert_eq!(c.armature(), &[0.0; 7]);
}

#[test]
fn fer_and_fr3_limits_are_franka_s_published_ones() {
    let fer = arm();
    assert_eq!(fer.qd_limit(), Some(&PANDA_QD_MAX[..]));
    let fr3 = panda_with_limits(false, 0.0, &FR3_LIMITS).unwrap();
    assert_eq!(fr3.qd_limit(), Some(&FR3_QD_MAX[..]));
    assert_eq!(fr3.tau_limit(), &FR3_TAU_MAX[..]);
    assert_eq!(fr3.q_limits(), (&FR3_Q_MIN[..], &FR3_Q_MAX[..]));
    // same dynamics
    let q = [0.1, -0.6, 0.2, -2.0, 0.3, 1.5, 0.4];
    assert_eq!(mass(&fer, &q), mass(&fr3, &q));
}
