//! The fuzz targets for a fixed number of mutated inputs (the bounded run of CI; the long,
//! coverage-guided run is `cargo +nightly fuzz run <target>` in `fuzz/`): no input may
//! panic a decoder or the manifest loader.

use coordinator::fuzzing::{bounded_run, manifest_parse, wire_decode, wire_seeds};

#[test]
fn wire_decoders_survive_two_hundred_thousand_mutants() {
    let n = bounded_run(&wire_seeds(), 200_000, 0x5eed_0001, wire_decode);
    assert_eq!(n, wire_seeds().len() + 200_000);
}

#[test]
fn the_manifest_loader_survives_ten_thousand_mutants_of_the_shipped_fleets() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/fleets");
    let mut seeds: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .expect("deploy/fleets")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
        .filter_map(|e| std::fs::read(e.path()).ok())
        .collect();
    seeds.sort();
    assert!(seeds.len() >= 5, "{} manifests", seeds.len());
    bounded_run(&seeds, 10_000, 0x5eed_0002, manifest_parse);
}
