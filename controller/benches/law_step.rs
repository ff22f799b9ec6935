//! One step of each law, n = 2 (SCARA) and n = 7 (Panda) for the two-stage law, n = 3 for
//! the single-stage law, and the baselines on the omni robot (n = 3): classic PPC, PID and
//! MPC (horizon 20, one Clarabel QP per step). `cargo bench -p ppc-controller`.

use std::hint::black_box;

use controller::{
    BoundedTransform, ClassicPpcLaw, Frame, Funnel, Law, Measurement, MpcLaw, PidLaw,
    SingleStageLaw, TwoStageLaw,
};
use criterion::{criterion_group, criterion_main, Criterion};

fn two_stage(n: usize, psi: BoundedTransform) -> TwoStageLaw {
    TwoStageLaw::new(
        Funnel::uniform("x", n, 1.0, 0.1, 0.5).unwrap(),
        Funnel::uniform("v", n, 2.0, 0.1, 0.5).unwrap(),
        &vec![6.0; n],
        &vec![8.0; n],
        psi,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    for n in [2usize, 7] {
        for psi in [
            BoundedTransform::SatCubic,
            BoundedTransform::Tanh { k: 5.0 },
            BoundedTransform::ZeroGauss,
        ] {
            let mut law = two_stage(n, psi);
            let x: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
            let v: Vec<f64> = (0..n).map(|i| -0.05 * i as f64).collect();
            let r: Vec<f64> = (0..n).map(|i| 0.09 * i as f64 + 0.01).collect();
            let mut t = 0.0;
            c.bench_function(&format!("two_stage/n={n}/{psi}"), |b| {
                b.iter(|| {
                    t += 1e-3;
                    let out = law.step(
                        black_box(t),
                        &Measurement {
                            x: black_box(&x),
                            v: black_box(&v),
                        },
                        black_box(&r),
                    );
                    black_box(out.u[0])
                })
            });
        }
    }
    let mut law = SingleStageLaw::new(
        Funnel::uniform("x", 3, 0.1, 0.01, 0.1).unwrap(),
        &[0.07, 0.07, 0.1],
        BoundedTransform::SatCubic,
        Frame::PlanarBody { heading: 2 },
    )
    .unwrap();
    let mut t = 0.0;
    c.bench_function("single_stage/n=3/sat-cubic", |b| {
        b.iter(|| {
            t += 1e-2;
            let out = law.step(
                black_box(t),
                &Measurement {
                    x: black_box(&[0.1, 0.2, 0.3]),
                    v: &[],
                },
                black_box(&[0.11, 0.19, 0.29]),
            );
            black_box(out.u[0])
        })
    });
    let fx = || Funnel::uniform("x", 3, 0.1, 0.01, 0.1).unwrap();
    let body = Frame::PlanarBody { heading: 2 };
    let v_bar = [0.07, 0.07, 0.1];
    let baselines: Vec<(&str, Law)> = vec![
        (
            "ppc_bounded",
            Law::SingleStage(
                SingleStageLaw::new(fx(), &v_bar, BoundedTransform::SatCubic, body).unwrap(),
            ),
        ),
        (
            "ppc_classic",
            Law::Classic(ClassicPpcLaw::single_stage(fx(), &[0.05; 3], &v_bar, body).unwrap()),
        ),
        (
            "pid",
            Law::Pid(PidLaw::new(fx(), &[4.0; 3], &[2.0; 3], &[0.0; 3], &v_bar, body).unwrap()),
        ),
        (
            "mpc_h20",
            Law::Mpc(Box::new(
                MpcLaw::new(fx(), &v_bar, &[1.0; 3], &[0.5; 3], 20, 0.1, body).unwrap(),
            )),
        ),
    ];
    for (name, mut law) in baselines {
        let mut t = 0.0;
        c.bench_function(&format!("omni/{name}"), |b| {
            b.iter(|| {
                t += 1e-2;
                let out = law.step(
                    black_box(t),
                    &Measurement {
                        x: black_box(&[0.1, 0.2, 0.3]),
                        v: &[0.0, 0.0, 0.0],
                    },
                    black_box(&[0.11, 0.19, 0.29]),
                );
                black_box(out.u[0])
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
