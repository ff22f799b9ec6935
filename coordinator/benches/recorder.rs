//! The recorder alone: messages per second into an MCAP file (decode postcard → JSON,
//! chunked), with no compression, LZ4 and zstd. `cargo bench -p ppc-coordinator --bench recorder`.

use std::hint::black_box;
use std::time::Duration;

use coordinator::record::{Compression, Recorder, RecorderOptions};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use node_runtime::ZenohCodec;
use protocol::{StateMsg, WireMessage};

const N: u64 = 20_000;

fn payloads() -> Vec<Vec<u8>> {
    (0..N)
        .map(|k| {
            StateMsg {
                robot: "arm-0".into(),
                run_id: 1,
                seq: k,
                t: k as f64 * 1e-3,
                x: vec![0.1 + k as f64 * 1e-6, -0.2],
                v: vec![0.3, 0.01 * (k as f64).sin()],
                d: vec![2.0 * (k as f64 * 1e-3).sin(), 0.0],
                u_applied: vec![1.5, -0.5],
                deadline_misses: 0,
                clamps: 0,
                rtt_ns: 350_000,
                late_rtt_ns: 0,
                tick_late_ns: 0,
            }
            .encode()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let msgs = payloads();
    let enc = StateMsg::encoding();
    let dir = std::env::temp_dir().join(format!("ppc-recorder-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g = c.benchmark_group("recorder");
    g.throughput(Throughput::Elements(N));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    for comp in [Compression::None, Compression::Lz4, Compression::Zstd] {
        let path = dir.join(format!("{comp:?}.mcap"));
        g.bench_function(format!("state_json/{comp:?}"), |b| {
            b.iter(|| {
                let rec = Recorder::start(
                    &path,
                    "bench",
                    RecorderOptions {
                        compression: comp,
                        queue: N as usize + 1,
                        ..RecorderOptions::default()
                    },
                )
                .unwrap();
                let input = rec.input();
                for m in &msgs {
                    input.offer("ppc/bench/robot/arm-0/state", &enc, m.clone());
                }
                drop(input);
                let stats = rec.finish().unwrap();
                assert_eq!(stats.total().written, N);
                black_box(stats)
            })
        });
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        eprintln!(
            "{comp:?}: {N} states -> {size} bytes ({:.1} B/message)",
            size as f64 / N as f64
        );
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
