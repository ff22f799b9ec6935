//! One robot's tick with its law beside its plant, as the plant-sim's tick thread runs it
//! for an in-plant robot: RK4 step of the SCARA (with its sinusoidal disturbance), the
//! state message built and encoded, the law's answer (`RobotLoop::answer`: reference,
//! two-stage law, command and telemetry every 10th tick) and the command encoded. The
//! figure bounds how many robots one tick thread can host at a period:
//! robots ≤ dt / (time per robot-tick). `cargo bench -p ppc-plant-sim --bench in_plant_tick`.

use std::hint::black_box;

use controller::robot_loop::RobotLoop;
use criterion::{criterion_group, criterion_main, Criterion};
use protocol::manifest::{Manifest, RobotConfig};
use protocol::{StateMsg, WireMessage};

/// The SCARA of `fleet-bench` (its manifest's robot, in-plant, telemetry every 10 ticks).
const MANIFEST: &str = r#"
[run]
name = "bench"
duration = 10
dt = 0.001
mode = "realtime"
batch = true
telemetry_every = 10
controller = "in-plant"

[references.circle]
type = "circle"
center = [1.2, 0.0]
radius = 0.3
omega = 0.5

[[robots]]
id = "arm-0"
kind = "scara2"
reference = "circle"
x0 = [0.3, 0.6]
funnel_x = { p = 0.2, q = 0.02, mu = 0.1 }
funnel_v = { p = 2.0, q = 0.02, mu = 0.1 }
v_bar = 6.0
tau_bar = 10.0
bounds = { m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }
disturbance = { type = "sinusoid", amplitude = [2.0], omega = [1.0] }
"#;

fn config() -> RobotConfig {
    let m = Manifest::from_toml(MANIFEST).expect("bench manifest parses");
    RobotConfig::resolve(&m, &m.robots[0]).expect("bench robot resolves")
}

fn bench(c: &mut Criterion) {
    let cfg = config();
    let mut plant = plant_sim::build::plant_for(&cfg).expect("bench plant builds");
    let mut ctl = RobotLoop::new(cfg.clone()).expect("bench law builds");
    let mut u = vec![0.0; cfg.dof()];
    let mut seq = 0u64;
    c.bench_function("in_plant_tick/scara2", |b| {
        b.iter(|| {
            // restart before the funnels' transient ends, so every tick is a typical one
            if seq.is_multiple_of(20_000) {
                plant = plant_sim::build::plant_for(&cfg).expect("bench plant builds");
                ctl = RobotLoop::new(cfg.clone()).expect("bench law builds");
            }
            plant.step(black_box(&u)).expect("finite step");
            let s = StateMsg {
                robot: cfg.id.clone(),
                run_id: 1,
                seq,
                t: plant.t(),
                x: plant.x().as_slice().to_vec(),
                v: plant.v().as_slice().to_vec(),
                d: plant.disturbance_now().to_vec(),
                u_applied: plant.actuator().applied().to_vec(),
                deadline_misses: 0,
                clamps: 0,
                rtt_ns: 1000,
                late_rtt_ns: 0,
                tick_late_ns: 0,
            };
            let state_bytes = s.encode();
            let a = ctl.answer(&s).expect("answered");
            let cmd_bytes = a.cmd.encode();
            let tel_bytes = a.tel.map(|t| t.encode());
            u.copy_from_slice(&a.cmd.u);
            seq += 1;
            black_box((state_bytes, cmd_bytes, tel_bytes))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
