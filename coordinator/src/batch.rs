//! The robot traffic the coordinator's trackers consume: per-robot payloads as received, or
//! the messages of a batch (batch mode), decoded once on receipt.

use node_runtime::{TapItemEncoding, ZenohCodec};
use protocol::{
    CmdBatchMsg, CmdMsg, DecodeError, FleetKeys, StateBatchMsg, StateMsg, TelemetryBatchMsg,
    TelemetryMsg,
};
use zenoh::bytes::Encoding;

/// One robot message for the trackers.
#[derive(Debug, Clone)]
pub enum Traffic {
    /// A payload received on a per-robot key `ppc/<fleet>/robot/<id>/<leaf>`, not yet decoded.
    Raw {
        /// The key.
        key: String,
        /// Its encoding.
        encoding: Encoding,
        /// Its payload.
        bytes: Vec<u8>,
    },
    /// A state out of a batch.
    State(StateMsg),
    /// A command out of a batch.
    Cmd(CmdMsg),
    /// Telemetry out of a batch.
    Telemetry(TelemetryMsg),
}

/// The messages inside the batch received on `key`, or `None` when `key` is not a batch key.
pub fn decode(
    keys: &FleetKeys,
    key: &str,
    encoding: &Encoding,
    bytes: &[u8],
) -> Option<Result<Vec<Traffic>, DecodeError>> {
    Some(match keys.parse_batch(key)? {
        "state" => StateBatchMsg::decode(encoding, bytes)
            .map(|b| b.states.into_iter().map(Traffic::State).collect()),
        "cmd" => CmdBatchMsg::decode(encoding, bytes)
            .map(|b| b.cmds.into_iter().map(Traffic::Cmd).collect()),
        "telemetry" => TelemetryBatchMsg::decode(encoding, bytes)
            .map(|b| b.items.into_iter().map(Traffic::Telemetry).collect()),
        _ => return None,
    })
}

/// The robot traffic in one message received on `key`: a batch's messages, a per-robot
/// payload as it is, or nothing for a key that carries no robot traffic; the key and error of
/// a batch that does not decode.
pub fn traffic_of(
    keys: &FleetKeys,
    key: &str,
    encoding: &Encoding,
    bytes: &[u8],
) -> Result<Vec<Traffic>, (String, DecodeError)> {
    match decode(keys, key, encoding, bytes) {
        Some(r) => r.map_err(|e| (key.to_string(), e)),
        None if keys.parse_robot(key).is_some() => Ok(vec![Traffic::Raw {
            key: key.to_string(),
            encoding: encoding.clone(),
            bytes: bytes.to_vec(),
        }]),
        None => Ok(Vec::new()),
    }
}

/// The messages a plant's tap carries (`protocol::tap`): (key, encoding, payload) of each, in
/// the order they were published.
pub fn tap_items(
    encoding: &Encoding,
    bytes: &[u8],
) -> Result<Vec<(String, Encoding, Vec<u8>)>, DecodeError> {
    let tap = protocol::TapMsg::decode(encoding, bytes)?;
    Ok(tap
        .items
        .into_iter()
        .map(|i| {
            let e = i.zenoh_encoding();
            (i.key, e, i.bytes)
        })
        .collect())
}

impl Traffic {
    /// This message decoded: a `Raw` payload by its key's leaf (`Ok(None)` for a leaf that
    /// is not state, cmd or telemetry; the key and error when it does not decode); decoded
    /// ones as they are.
    pub fn decoded(self, keys: &FleetKeys) -> Result<Option<Traffic>, (String, DecodeError)> {
        let non_finite = |robot: &str| {
            (
                keys.state(robot),
                DecodeError::Malformed("non-finite state".into()),
            )
        };
        let Traffic::Raw {
            key,
            encoding,
            bytes,
        } = self
        else {
            // a state with NaN or infinite fields is refused like a malformed one
            if let Traffic::State(s) = &self {
                if !s.is_sane() {
                    return Err(non_finite(&s.robot));
                }
            }
            return Ok(Some(self));
        };
        let Some((id, leaf)) = keys.parse_robot(&key) else {
            return Ok(None);
        };
        // a message claiming another robot than its key's is ignored
        let r = match leaf {
            "state" => StateMsg::decode(&encoding, &bytes)
                .map(|m| (m.robot == id).then_some(Traffic::State(m))),
            "cmd" => CmdMsg::decode(&encoding, &bytes)
                .map(|m| (m.robot == id).then_some(Traffic::Cmd(m))),
            "telemetry" => TelemetryMsg::decode(&encoding, &bytes)
                .map(|m| (m.robot == id).then_some(Traffic::Telemetry(m))),
            _ => return Ok(None),
        };
        match r {
            Ok(Some(Traffic::State(s))) if !s.is_sane() => Err(non_finite(&s.robot)),
            r => r.map_err(|e| (key, e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::WireMessage;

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
    fn batches_decode_once_into_their_messages() {
        let keys = FleetKeys::new("f").expect("fleet name");
        let batch = CmdBatchMsg {
            node: "c0".into(),
            cmds: vec![cmd("a", 3), cmd("b", 3)],
        };
        let got = decode(
            &keys,
            &keys.batch_cmd("p0", "c0"),
            &CmdBatchMsg::encoding(),
            &batch.encode(),
        )
        .expect("a batch key")
        .expect("decodes");
        let robots: Vec<String> = got
            .iter()
            .map(|t| match t {
                Traffic::Cmd(c) => c.robot.clone(),
                other => panic!("not a command: {other:?}"),
            })
            .collect();
        assert_eq!(robots, ["a", "b"]);
        assert!(decode(&keys, &keys.cmd("a"), &CmdMsg::encoding(), &[]).is_none());
        // a state batch's bytes on a command batch key are refused, not misread
        assert!(decode(
            &keys,
            &keys.batch_cmd("p0", "c0"),
            &StateBatchMsg::encoding(),
            &batch.encode()
        )
        .expect("a batch key")
        .is_err());
    }

    #[test]
    fn raw_payloads_decode_by_their_key_and_an_impostor_is_ignored() {
        let keys = FleetKeys::new("f").expect("fleet name");
        let raw = Traffic::Raw {
            key: keys.cmd("a"),
            encoding: CmdMsg::encoding(),
            bytes: cmd("a", 7).encode(),
        };
        match raw.decoded(&keys) {
            Ok(Some(Traffic::Cmd(c))) => assert_eq!((c.robot.as_str(), c.seq), ("a", 7)),
            other => panic!("{other:?}"),
        }
        let bad = Traffic::Raw {
            key: keys.state("a"),
            encoding: StateMsg::encoding(),
            bytes: vec![1, 2, 3],
        };
        assert_eq!(
            bad.decoded(&keys).err().map(|(k, _)| k),
            Some(keys.state("a"))
        );
        let impostor = Traffic::Raw {
            key: keys.cmd("b"),
            encoding: CmdMsg::encoding(),
            bytes: cmd("a", 7).encode(),
        };
        assert!(matches!(impostor.decoded(&keys), Ok(None)));
    }

    #[test]
    fn a_non_finite_state_is_refused_raw_or_decoded() {
        let keys = FleetKeys::new("f").expect("fleet name");
        let nan_state = StateMsg {
            robot: "a".into(),
            run_id: 1,
            seq: 1 << 40,
            t: 1.0,
            x: vec![f64::NAN, 0.0],
            v: vec![0.0, 0.0],
            d: vec![],
            u_applied: vec![],
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 0,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        };
        for t in [
            Traffic::Raw {
                key: keys.state("a"),
                encoding: StateMsg::encoding(),
                bytes: nan_state.encode(),
            },
            Traffic::State(nan_state),
        ] {
            assert!(t.decoded(&keys).is_err(), "a NaN state is refused");
        }
    }
}
