//! The Foxglove view against independent clients: the protocol's reference WebSocket client
//! (`@foxglove/ws-protocol` under Node) on a live run, and the Python `mcap` reader (with its
//! protobuf decoder) on a recorded run's 3D channels. The clients are installed by
//! `tests/clients/setup.sh`; without them these tests fail, saying so.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use ::foxglove::messages::FrameTransforms;
use ::foxglove::Decode;
use serde_json::Value;

use super::harness::{free_port, mixed_manifest, run_spawning, TempDir, START_TIMEOUT};

/// The viewer rate the coordinator defaults to (`--foxglove-hz`).
const HZ: f64 = 30.0;

fn clients() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("clients")
}

/// The installed client `rel` (under tests/clients), or a failure saying how to install it.
fn client(rel: &str) -> PathBuf {
    let p = clients().join(rel);
    assert!(
        p.exists(),
        "{} is missing: run tests/clients/setup.sh (installs @foxglove/ws-protocol, ws and the Python mcap reader)",
        p.display()
    );
    p
}

/// Every kind of body: two SCARA arms and an omni robot (sharing references), a Panda from
/// its DH table and a URDF arm; lockstep, `duration` s.
fn manifest(name: &str, duration: f64) -> String {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/two-link.urdf");
    let mut s = mixed_manifest(name, 2, 1, duration, "lockstep");
    s += "\n[references.ready]\ntype = \"joint-sinusoid\"\noffset = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]\n\
          amplitude = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]\nomega = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n\n\
          [references.joints]\ntype = \"joint-sinusoid\"\noffset = [0.0, 1.2]\namplitude = [0.6, 0.4]\nomega = [0.5, 0.7]\n\n\
          [[robots]]\nid = \"panda-0\"\nkind = \"panda\"\nreference = \"ready\"\n\
          funnel_x = { p = 1.0, q = 0.1, mu = 0.5 }\nfunnel_v = { p = 2.0, q = 0.1, mu = 0.5 }\nv_bar = 6.0\ntau_bar = 8.0\n\
          bounds = { m_lower = 1.0, m_i = 1.0, v_m = 2.0, d_bar = 0.5, a_r = 6.0 }\n";
    s += &format!(
        "\n[[robots]]\nid = \"urdf-0\"\nkind = \"urdf\"\nurdf = {{ path = \"{}\", gravity = [0.0, 0.0, -9.81] }}\n\
         reference = \"joints\"\nfunnel_x = {{ p = 0.2, q = 0.02, mu = 0.1 }}\nfunnel_v = {{ p = 2.0, q = 0.02, mu = 0.1 }}\n\
         v_bar = 6.0\ntau_bar = 10.0\nbounds = {{ m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }}\n",
        urdf.display()
    );
    s
}

/// The fleet's robots, their moving frames and their state's dimension.
const ROBOTS: [(&str, &[&str], usize); 5] = [
    ("arm-0", &["link1", "link2"], 2),
    ("arm-1", &["link1", "link2"], 2),
    ("omni-0", &["body"], 3),
    (
        "panda-0",
        &[
            "link1", "link2", "link3", "link4", "link5", "link6", "link7",
        ],
        7,
    ),
    ("urdf-0", &["link1", "link2"], 2),
];

/// The (parent, child) pairs a robot's FrameTransforms must hold: the world → base, then one
/// per link.
fn expected_frames(id: &str, links: &[&str]) -> Vec<(String, String)> {
    let mut v = vec![("world".to_string(), id.to_string())];
    let mut parent = id.to_string();
    for l in links {
        let child = format!("{id}/{l}");
        v.push((parent, child.clone()));
        parent = child;
    }
    v
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).expect("hex"))
        .collect()
}

fn channel<'a>(out: &'a Value, topic: &str) -> &'a Value {
    out["channels"]
        .as_array()
        .and_then(|cs| cs.iter().find(|c| c["topic"] == topic))
        .unwrap_or_else(|| panic!("{topic} is not advertised: {}", out["channels"]))
}

#[test]
fn a_foxglove_websocket_client_sees_every_robot_of_a_live_run() {
    let script = client("foxglove-client.mjs");
    client("node_modules/@foxglove/ws-protocol");
    let dir = TempDir::new("fox-live");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let (mut coord, _out) = run_spawning(
        &dir,
        &manifest("foxlive", 30.0),
        &["--foxglove", &addr, "--no-plots"],
    );
    let ids: Vec<&str> = ROBOTS.iter().map(|r| r.0).collect();
    let run = Command::new("node")
        .arg(&script)
        .args(["--url", &format!("ws://{addr}"), "--robots", &ids.join(",")])
        .args(["--timeout-ms", &START_TIMEOUT.as_millis().to_string()])
        .output()
        .expect("node runs (install Node.js, then tests/clients/setup.sh)");
    let text = String::from_utf8_lossy(&run.stdout);
    let out: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "client output is JSON ({e}): {text}\nstderr: {}\ncoordinator: {}",
            String::from_utf8_lossy(&run.stderr),
            coord.stderr()
        )
    });
    assert!(
        run.status.success(),
        "client: {out}\ncoordinator: {}",
        coord.stderr()
    );
    assert_eq!(out["subprotocol"], "foxglove.sdk.v1", "{out}");
    let fleet = "ppc/foxlive";
    for (topic, schema, enc) in [
        (
            format!("{fleet}/viz/scene"),
            "foxglove.SceneUpdate",
            "protobuf",
        ),
        (format!("{fleet}/viz/log"), "foxglove.Log", "protobuf"),
        (format!("{fleet}/events"), "ppc.Event/v1", "jsonschema"),
    ] {
        let c = channel(&out, &topic);
        assert_eq!(
            (c["schemaName"].as_str(), c["schemaEncoding"].as_str()),
            (Some(schema), Some(enc)),
            "{c}"
        );
    }
    for (id, links, dof) in ROBOTS {
        let tf_topic = format!("{fleet}/viz/tf/{id}");
        let c = channel(&out, &tf_topic);
        assert_eq!(c["schemaName"], "foxglove.FrameTransforms", "{c}");
        assert_eq!(c["schemaEncoding"], "protobuf", "{c}");
        assert!(
            c["schemaBytes"].as_u64().unwrap_or(0) > 100,
            "a FileDescriptorSet: {c}"
        );
        let state_topic = format!("{fleet}/robot/{id}/state");
        let c = channel(&out, &state_topic);
        assert_eq!(
            (c["encoding"].as_str(), c["schemaEncoding"].as_str()),
            (Some("json"), Some("jsonschema")),
            "{c}"
        );
        assert!(
            c["schemaName"]
                .as_str()
                .unwrap_or("")
                .starts_with("ppc.State/"),
            "{c}"
        );
        assert!(
            c["schema"]["properties"]["x"].is_object(),
            "the recorder's JSON Schema: {c}"
        );
        // the first frames received decode as FrameTransforms: the base and one per link
        let tf = &out["received"][&tf_topic];
        let bytes = unhex(
            tf["first_hex"]
                .as_str()
                .unwrap_or_else(|| panic!("{tf_topic}: nothing received: {out}")),
        );
        let ft = FrameTransforms::decode(&bytes[..]).unwrap_or_else(|e| panic!("{tf_topic}: {e}"));
        let got: Vec<(String, String)> = ft
            .transforms
            .iter()
            .map(|t| (t.parent_frame_id.clone(), t.child_frame_id.clone()))
            .collect();
        assert_eq!(got, expected_frames(id, links), "{tf_topic}");
        let state = &out["received"][&state_topic]["first_json"];
        assert_eq!(state["robot"], id, "{state_topic}: {state}");
        assert_eq!(
            state["x"].as_array().map(Vec::len),
            Some(dof),
            "{state_topic}: {state}"
        );
        // the log time is the state's run time, as in the recording
        let t_ns = (state["t"].as_f64().unwrap_or(-1.0) * 1e9).round() as u64;
        let log_ns: u64 = out["received"][&state_topic]["first_log_time"]
            .as_str()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        assert_eq!(log_ns, t_ns, "{state_topic}");
    }
    let status = coord
        .wait_timeout(Duration::from_secs(600))
        .expect("the run ends");
    assert!(status.success(), "coordinator: {}", coord.stderr());
}

#[test]
fn a_recorded_runs_3d_channels_hold_one_transform_per_link_per_decimated_tick() {
    let python = client(".venv/bin/python");
    let script = client("mcap-3d.py");
    let dir = TempDir::new("fox-rec");
    let (mut coord, out) = run_spawning(&dir, &manifest("foxrec", 3.0), &["--no-plots"]);
    let status = coord
        .wait_timeout(Duration::from_secs(600))
        .expect("the run ends");
    assert!(status.success(), "coordinator: {}", coord.stderr());
    let file = out.join("run.mcap");
    let run = Command::new(&python)
        .arg(&script)
        .arg(&file)
        .output()
        .expect("python runs");
    assert!(
        run.status.success(),
        "mcap-3d.py: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let o: Value = serde_json::from_slice(&run.stdout).expect("mcap-3d.py prints JSON");
    let fleet = "ppc/foxrec";
    for (topic, schema) in [
        (format!("{fleet}/viz/scene"), "foxglove.SceneUpdate"),
        (format!("{fleet}/viz/log"), "foxglove.Log"),
    ] {
        let c = &o["channels"][&topic];
        assert_eq!(c["schema"], schema, "{topic}: {c}");
        assert_eq!(c["schema_encoding"], "protobuf", "{topic}: {c}");
    }
    // the drawing is sent again every second of run time, with every robot's path
    assert!(
        o["scene"]["messages"].as_u64().unwrap_or(0) >= 3,
        "{}",
        o["scene"]
    );
    for (id, links, _) in ROBOTS {
        let topic = format!("{fleet}/viz/tf/{id}");
        let tf = o["tf"][&topic]
            .as_array()
            .unwrap_or_else(|| panic!("{topic}: not in the file"));
        // the decimated ticks: the first recorded state of every 1/HZ slot of run time
        let slot = |ns: u64| (ns as f64 * 1e-9 * HZ).floor() as i64;
        let states: BTreeSet<i64> = o["ticks"][id]
            .as_array()
            .unwrap_or_else(|| panic!("{id}: no states"))
            .iter()
            .filter_map(Value::as_u64)
            .map(slot)
            .collect();
        assert!(
            states.len() as f64 >= 3.0 * HZ,
            "{id}: {} slots",
            states.len()
        );
        let mut seen = BTreeSet::new();
        let want = expected_frames(id, links);
        for m in tf {
            let log = m["log_time"].as_u64().unwrap_or(u64::MAX);
            assert_eq!(
                m["stamp"].as_u64(),
                Some(log),
                "{topic}: stamped with its log time"
            );
            assert!(
                seen.insert(slot(log)),
                "{topic}: two messages in slot {}",
                slot(log)
            );
            let frames: Vec<(String, String)> = m["frames"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|p| {
                    (
                        p[0].as_str().unwrap_or("").to_string(),
                        p[1].as_str().unwrap_or("").to_string(),
                    )
                })
                .collect();
            assert_eq!(
                frames, want,
                "{topic} at {log} ns: the base and one transform per link"
            );
        }
        assert_eq!(seen, states, "{topic}: one message per decimated tick");
        let entities: Vec<&str> = o["scene"]["entities"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_str)
            .collect();
        assert!(
            entities.contains(&format!("{id}/path").as_str()),
            "{id}: {entities:?}"
        );
        for l in links {
            assert!(
                entities.contains(&format!("{id}/{l}").as_str()),
                "{id}/{l} drawn: {entities:?}"
            );
        }
    }
}
