//! One Panda step: forward dynamics (M by the composite-rigid-body algorithm, bias by
//! Newton–Euler, Cholesky) and one RK4 step at dt = 1 ms; M alone by CRBA and by the
//! Newton–Euler unit-vector method, for the ratio. `cargo bench -p ppc-plant-sim --bench panda_step`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use plant_sim::chain::panda;
use plant_sim::cholesky::cholesky_solve_in_place;
use plant_sim::{ElModel, Plant, PlantModel};
use protocol::Disturbance;

fn bench(c: &mut Criterion) {
    let arm = panda(true, 0.0).unwrap();
    let q = [0.1, -0.7, 0.2, -2.3, 0.1, 1.6, 0.8];
    let qd = [0.3, -0.2, 0.4, 0.1, -0.5, 0.3, 0.6];
    let tau = [1.0, -2.0, 0.5, 1.5, -0.3, 0.2, 0.1];
    let mut m = DMatrix::zeros(7, 7);
    let mut h = [0.0; 7];
    c.bench_function("panda/forward_dynamics", |b| {
        b.iter(|| {
            arm.mass_matrix(black_box(&q), &mut m);
            arm.bias(black_box(&q), black_box(&qd), &mut h);
            let mut qdd: [f64; 7] = std::array::from_fn(|i| tau[i] - h[i]);
            cholesky_solve_in_place(&mut m, &mut qdd).unwrap();
            black_box(qdd)
        })
    });
    c.bench_function("panda/mass_matrix_crba", |b| {
        b.iter(|| {
            arm.crba(black_box(&q), &mut m);
            black_box(m[(0, 0)])
        })
    });
    c.bench_function("panda/mass_matrix_newton_euler_columns", |b| {
        b.iter(|| {
            arm.mass_matrix_by_rnea(black_box(&q), &mut m);
            black_box(m[(0, 0)])
        })
    });
    let mut plant = Plant::new(
        PlantModel::El(Box::new(arm)),
        &q,
        &qd,
        1e-3,
        1,
        Disturbance::None,
    )
    .unwrap();
    c.bench_function("panda/rk4_step_1ms", |b| {
        b.iter(|| {
            plant.step(black_box(&tau)).unwrap();
            black_box(plant.x()[0])
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
