//! The golden wire fixtures, one source of truth for the Rust and the Python codec
//! (`python/tests/test_golden.py` reads the same files).
//!
//! `tests/golden/<name>.json` holds a message's values as the serde JSON of its Rust type,
//! wrapped as `{"type", "encoding", "note", "message"}`; `<name>.bin` holds its postcard
//! bytes. For every fixture the real encoder ([`WireMessage::encode`]) must reproduce the
//! `.bin` byte for byte, and decoding the `.bin` must give the JSON's value; every postcard
//! `WireMessage` type of the crate must have a fixture.
//!
//! After a deliberate layout change (and a schema version bump), rewrite the `.bin` files:
//! `PPC_BLESS=1 cargo test -p ppc-protocol --test golden`.

use std::path::{Path, PathBuf};

use protocol::{
    CmdBatchMsg, CmdMsg, PublishedMsg, RefSampleMsg, RunMsg, StateBatchMsg, StateMsg, TapMsg,
    TelemetryBatchMsg, TelemetryMsg, WireMessage,
};
use serde::Deserialize;

/// One fixture's JSON.
#[derive(Deserialize)]
struct Fixture {
    /// The type name of the encoding schema (`State`, `Run`, …).
    #[serde(rename = "type")]
    type_name: String,
    /// The full encoding, `application/octet-stream;ppc.<Type>/v<N>`.
    encoding: String,
    /// The message, as serde JSON of the Rust type.
    message: serde_json::Value,
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn fixtures() -> Vec<(String, Fixture)> {
    let dir = golden_dir();
    let mut out = Vec::new();
    let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("directory entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let fixture: Fixture =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        out.push((name.to_string(), fixture));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Checks (or with `PPC_BLESS=1` writes) fixture `name` of type `T`; the encoded bytes.
fn check<T: WireMessage + PartialEq + std::fmt::Debug>(name: &str, f: &Fixture) -> Vec<u8> {
    let msg: T = serde_json::from_value(f.message.clone())
        .unwrap_or_else(|e| panic!("{name}.json: not a {}: {e}", T::TYPE));
    assert_eq!(
        f.encoding,
        T::wire_encoding().to_string(),
        "{name}.json: encoding"
    );
    let bytes = msg.encode();
    let bin = golden_dir().join(format!("{name}.bin"));
    if std::env::var_os("PPC_BLESS").is_some() {
        std::fs::write(&bin, &bytes).unwrap_or_else(|e| panic!("{}: {e}", bin.display()));
    }
    let golden = std::fs::read(&bin).unwrap_or_else(|e| {
        panic!("{}: {e} (PPC_BLESS=1 writes it)", bin.display());
    });
    assert_eq!(
        bytes, golden,
        "{name}: the encoder no longer gives the golden bytes"
    );
    let back = T::decode_wire(&T::wire_encoding(), &golden)
        .unwrap_or_else(|e| panic!("{name}.bin does not decode: {e}"));
    assert_eq!(
        back, msg,
        "{name}.bin decodes to another value than {name}.json"
    );
    assert_eq!(
        back.encode(),
        golden,
        "{name}: decode → encode is not bit exact"
    );
    golden
}

/// Checks fixture `name` by its type name; `false` for a type this test does not know.
fn check_by_type(name: &str, f: &Fixture) -> bool {
    match f.type_name.as_str() {
        "State" => check::<StateMsg>(name, f),
        "Cmd" => check::<CmdMsg>(name, f),
        "Telemetry" => check::<TelemetryMsg>(name, f),
        "RefSample" => check::<RefSampleMsg>(name, f),
        "Run" => check::<RunMsg>(name, f),
        "StateBatch" => check::<StateBatchMsg>(name, f),
        "CmdBatch" => check::<CmdBatchMsg>(name, f),
        "TelemetryBatch" => check::<TelemetryBatchMsg>(name, f),
        "Published" => check::<PublishedMsg>(name, f),
        "Tap" => {
            let bytes = check::<TapMsg>(name, f);
            check_tap_items(name, &bytes);
            bytes
        }
        _ => return false,
    };
    true
}

/// A tap fixture's items carry real messages: each decodes as the type its encoding names.
fn check_tap_items(name: &str, bytes: &[u8]) {
    let tap = TapMsg::decode_payload(bytes).expect("checked above");
    for (i, item) in tap.items.iter().enumerate() {
        let ok = match item.encoding.as_str() {
            e if e == StateMsg::wire_encoding().to_string() => {
                StateMsg::decode_payload(&item.bytes).is_ok()
            }
            e if e == CmdMsg::wire_encoding().to_string() => {
                CmdMsg::decode_payload(&item.bytes).is_ok()
            }
            e if e == StateBatchMsg::wire_encoding().to_string() => {
                StateBatchMsg::decode_payload(&item.bytes).is_ok()
            }
            _ => true, // an item of another encoding is carried as it is
        };
        assert!(ok, "{name}: items[{i}] ({}) does not decode", item.encoding);
    }
}

/// The type names of every postcard `WireMessage` in the crate's sources (an
/// `impl WireMessage for` block with `Format::Postcard`).
fn postcard_types_in_sources() -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("src")];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("protocol/src") {
            let path = entry.expect("directory entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().and_then(|e| e.to_str()) == Some("rs") {
                let text = std::fs::read_to_string(&path).expect("source file");
                for block in text.split("impl WireMessage for ").skip(1) {
                    let block = block.split("\n}").next().unwrap_or_default();
                    let ty = block
                        .split("const TYPE: &'static str = \"")
                        .nth(1)
                        .and_then(|r| r.split('"').next());
                    if let (Some(ty), true) = (ty, block.contains("Format::Postcard")) {
                        out.push(ty.to_string());
                    }
                }
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_fixture_is_what_the_real_codec_writes_and_reads() {
    let all = fixtures();
    assert!(!all.is_empty(), "no fixtures in {}", golden_dir().display());
    for (name, f) in &all {
        assert!(
            check_by_type(name, f),
            "{name}.json: type {:?} is not a postcard wire message this test knows",
            f.type_name
        );
    }
}

#[test]
fn every_postcard_message_type_has_a_fixture() {
    let types = postcard_types_in_sources();
    assert!(types.len() >= 10, "found only {types:?} in protocol/src");
    let covered: Vec<String> = fixtures().into_iter().map(|(_, f)| f.type_name).collect();
    for ty in &types {
        assert!(
            covered.contains(ty),
            "the postcard type {ty} has no fixture in {}",
            golden_dir().display()
        );
    }
}

#[test]
fn telemetry_and_run_fixtures_cover_both_shapes() {
    let all = fixtures();
    let has = |ty: &str, pred: &dyn Fn(&serde_json::Value) -> bool| {
        all.iter()
            .any(|(_, f)| f.type_name == ty && pred(&f.message))
    };
    assert!(has("Telemetry", &|m| m["fault"].is_null()));
    assert!(has("Telemetry", &|m| m["fault"].is_string()));
    assert!(has("Run", &|m| m["Start"]["mode"] == "lockstep"));
    assert!(has("Run", &|m| m["Start"]["mode"] == "realtime"));
    assert!(has("Run", &|m| m.get("Stop").is_some()));
}
