//! The per-tick numerics allocate nothing: for every robot of every shipped manifest, the
//! reference evaluation, the law step and the plant step of a 1 kHz tick make no heap
//! allocation once running (counted by a global allocator, per thread). The MPC baseline
//! is excluded: its QP solver (Clarabel) allocates per solve.
//!
//! The node's message path (building, encoding and decoding a state and a command) does
//! allocate; its count per tick is printed, not asserted (`cargo test -p ppc-tests --test
//! allocations -- --nocapture`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use controller::{Law, Measurement};
use node_runtime::ZenohCodec;
use protocol::{CmdMsg, LawKind, StateMsg, WireMessage};

/// The system allocator, counting this thread's allocations.
struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: defers every call to `System`; the counter is a const-initialised thread-local
// `Cell` without a destructor, so touching it never allocates or re-enters.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations this thread made while running `f`.
fn allocs_in(f: impl FnOnce()) -> u64 {
    let before = ALLOCS.with(Cell::get);
    f();
    ALLOCS.with(Cell::get) - before
}

fn shipped_robots() -> Vec<(String, protocol::RobotConfig)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/fleets");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("deploy/fleets")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut robots = Vec::new();
    for f in files {
        let fleet = coordinator::fleet::Fleet::load_file(&f)
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let name = f
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        for r in fleet.robots {
            robots.push((format!("{name}/{}", r.id), r));
        }
    }
    robots
}

#[test]
fn reference_law_and_plant_steps_allocate_nothing_per_tick() {
    const WARM_UP: usize = 10;
    const TICKS: usize = 1000;
    let robots = shipped_robots();
    let mut checked = 0;
    for (name, cfg) in &robots {
        if cfg.law.kind() == LawKind::Mpc {
            continue;
        }
        let mut law = controller::build::law_for(cfg).expect("law");
        let reference = controller::reference::reference_for(cfg).expect("reference");
        let mut plant = plant_sim::build::plant_for(cfg).expect("plant");
        let n = cfg.dof();
        let mut x_ref = cfg.x0.clone().unwrap_or_else(|| vec![0.0; n]);
        let mut v_ref = vec![0.0; n];
        let mut u = vec![0.0; n];
        let mut tick = |law: &mut Law, plant: &mut plant_sim::Plant| {
            let t = plant.t();
            // (a streamed reference is held at x0 here)
            if let Some(r) = &reference {
                r.eval(t, &mut x_ref, &mut v_ref);
            }
            let out = law.step(
                t,
                &Measurement {
                    x: plant.x().as_slice(),
                    v: plant.v().as_slice(),
                },
                &x_ref,
            );
            u.copy_from_slice(out.u.as_slice());
            plant.step(&u).expect("plant step");
        };
        for _ in 0..WARM_UP {
            tick(&mut law, &mut plant);
        }
        let n_allocs = allocs_in(|| {
            for _ in 0..TICKS {
                tick(&mut law, &mut plant);
            }
        });
        assert!(
            u.iter().all(|u| u.is_finite()),
            "{name}: a finite command after {TICKS} ticks"
        );
        assert_eq!(
            n_allocs, 0,
            "{name}: {n_allocs} allocations in {TICKS} ticks of reference, law and plant"
        );
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} robots checked");
    eprintln!("{checked} robots: 0 allocations per tick");
}

/// Not asserted: what the node's message path costs per tick, for docs/fleet-scale.md.
#[test]
fn message_path_allocations_per_tick_are_reported() {
    for (name, cfg) in shipped_robots()
        .into_iter()
        .filter(|(n, _)| n.starts_with("demo/"))
    {
        let n = cfg.dof();
        let count = allocs_in(|| {
            let s = StateMsg {
                robot: cfg.id.clone(),
                run_id: 1,
                seq: 7,
                t: 0.007,
                x: vec![0.1; n],
                v: vec![0.2; n],
                d: vec![0.0; n],
                u_applied: vec![0.3; n],
                deadline_misses: 0,
                clamps: 0,
                rtt_ns: 1000,
                late_rtt_ns: 0,
                tick_late_ns: 0,
            };
            let bytes = s.encode();
            let back = StateMsg::decode(&StateMsg::encoding(), &bytes).expect("state decodes");
            let c = CmdMsg {
                robot: back.robot,
                run_id: back.run_id,
                seq: back.seq,
                t: back.t,
                u: back.u_applied,
            };
            let bytes = c.encode();
            CmdMsg::decode(&CmdMsg::encoding(), &bytes).expect("command decodes");
        });
        assert!(count > 0, "{name}: the counter counts");
        eprintln!("{name}: {count} allocations per tick to build, encode and decode a state and a command");
    }
}
