//! `ppc echo KEY`: every message on a key expression, decoded (the recorder's decoding,
//! [`crate::record::schema::Kind::to_json`]) into one JSON line each; a batch is split into
//! one line per robot (under the robot's own key, naming the batch it came in), a plant's
//! tap into the messages it copies.

use protocol::keys::{fleet_of, robot_key};
use serde_json::{json, Value};
use zenoh::bytes::Encoding;
use zenoh::Wait;

use super::{Client, ClientError};
use crate::record::schema::Kind;

/// The lines of one message received on `key`: `{"key", "kind", "robot"?, "batch"?, "msg"}`
/// per message it carries; `{"key", "encoding", "bytes", "error"?}` for one it cannot decode.
pub fn decode(key: &str, encoding: &Encoding, bytes: &[u8]) -> Vec<Value> {
    let undecoded = |error: Option<String>| {
        let mut v = json!({"key": key, "encoding": encoding.to_string(), "bytes": bytes.len()});
        if let Some(e) = error {
            v["error"] = e.into();
        }
        vec![v]
    };
    let Some(fleet) = fleet_of(key) else {
        return undecoded(None);
    };
    if let Some(protocol::keys::Key::Tap(_)) = protocol::keys::parse(fleet, key) {
        return match crate::batch::tap_items(encoding, bytes) {
            Ok(items) => items
                .iter()
                .flat_map(|(k, e, b)| decode(k, e, b))
                .map(|mut v| {
                    v["tap"] = key.into();
                    v
                })
                .collect(),
            Err(e) => undecoded(Some(e.to_string())),
        };
    }
    let Some(kind) = Kind::of_key(fleet, key) else {
        return undecoded(None);
    };
    let msg: Value = match kind.to_json(encoding, bytes) {
        Ok((_, j)) => serde_json::from_slice(&j).unwrap_or(Value::Null),
        Err(e) => return undecoded(Some(e.to_string())),
    };
    match (kind.batch_of(), kind.robot_leaf()) {
        (Some((each, field)), Some(leaf)) => split(key, fleet, each, leaf, &msg[field]),
        _ => {
            let robot = msg.get("robot").cloned().unwrap_or(Value::Null);
            vec![json!({"key": key, "kind": format!("{kind:?}"), "robot": robot, "msg": msg})]
        }
    }
}

/// A batch's messages, one line each under its robot's key.
fn split(
    batch_key: &str,
    fleet: &str,
    each: Kind,
    leaf: protocol::keys::RobotLeaf,
    items: &Value,
) -> Vec<Value> {
    let Some(items) = items.as_array() else {
        return Vec::new();
    };
    items
        .iter()
        .map(|m| {
            let robot = m.get("robot").and_then(Value::as_str).unwrap_or("?");
            json!({
                "key": robot_key(fleet, robot, leaf),
                "kind": format!("{each:?}"),
                "robot": robot,
                "batch": batch_key,
                "msg": m,
            })
        })
        .collect()
}

/// A line as printed: the JSON, or `key  msg` for people.
pub fn render(v: &Value, json: bool) -> String {
    if json {
        return v.to_string();
    }
    let key = v["key"].as_str().unwrap_or("?");
    match v.get("msg") {
        Some(m) => format!("{key}  {m}"),
        None => format!("{key}  (undecoded) {v}"),
    }
}

/// Subscribes to `key` and hands every line to `out` until it returns false (or `count`
/// lines were handed, when not 0).
pub fn run(
    client: &Client,
    key: &str,
    count: u64,
    mut out: impl FnMut(&Value) -> bool,
) -> Result<(), ClientError> {
    let key = client.resolve(key);
    let sub = client
        .session
        .declare_subscriber(&key)
        .with(zenoh::handlers::FifoChannel::new(1 << 14))
        .wait()
        .map_err(|e| ClientError::Zenoh(format!("subscribing {key}: {e}")))?;
    let mut n = 0;
    while let Ok(s) = sub.recv() {
        let bytes = s.payload().to_bytes();
        for v in decode(s.key_expr().as_str(), s.encoding(), &bytes) {
            n += 1;
            if !out(&v) || (count > 0 && n >= count) {
                return Ok(());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use node_runtime::ZenohCodec;
    use protocol::{CmdBatchMsg, CmdMsg, FleetKeys, WireMessage};

    fn cmd(robot: &str, seq: u64) -> CmdMsg {
        CmdMsg {
            robot: robot.into(),
            run_id: 1,
            seq,
            t: seq as f64 * 1e-3,
            u: vec![0.5, -0.25],
        }
    }

    #[test]
    fn a_per_robot_message_is_one_line_and_a_batch_one_per_robot() {
        let k = FleetKeys::new("f").expect("fleet");
        let one = decode(&k.cmd("a"), &CmdMsg::encoding(), &cmd("a", 7).encode());
        assert_eq!(one.len(), 1);
        assert_eq!(one[0]["kind"], "Cmd");
        assert_eq!(one[0]["robot"], "a");
        assert_eq!(one[0]["msg"]["seq"], 7);
        let batch = CmdBatchMsg {
            node: "c0".into(),
            cmds: vec![cmd("a", 3), cmd("b", 3)],
        };
        let key = k.batch_cmd("p0", "c0");
        let lines = decode(&key, &CmdBatchMsg::encoding(), &batch.encode());
        let robots: Vec<&str> = lines.iter().filter_map(|v| v["robot"].as_str()).collect();
        assert_eq!(robots, ["a", "b"]);
        assert_eq!(lines[1]["key"], k.cmd("b"));
        assert_eq!(lines[1]["batch"], key.as_str());
        assert_eq!(lines[1]["msg"]["u"][1], -0.25);
        // bytes that do not decode are said so, with the key
        let bad = decode(&k.cmd("a"), &CmdMsg::encoding(), &[1, 2, 3]);
        assert!(
            bad[0]["error"].is_string() && bad[0]["key"] == k.cmd("a"),
            "{bad:?}"
        );
        assert!(render(&one[0], false).starts_with("ppc/f/robot/a/cmd  {"));
    }
}
