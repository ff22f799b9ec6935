//! The command subscribers of the robots with a separate controller: per robot, or in batch
//! mode one for the command batches of every controller. A command that decodes and is
//! valid (the right robot, finite, of the run this plant is running, answering a state this
//! plant published) goes to its robot's [`Inbox`] slot; the others are counted in the node's
//! rejects (a command of another run or for a tick not yet published as out of window).
//! Only a command the slot took ([`Verdict::Taken`]) is copied to the tap: the recording
//! holds each tick's command once (not a controller's repeated answer to a lockstep
//! re-send) and never a refused one (a forged command is neither applied nor recorded).

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use node_runtime::subscribe::subscribe_decoded;
use node_runtime::trace::{self, Stage};
use node_runtime::ZenohCodec;
use protocol::{CmdBatchMsg, CmdMsg, FleetKeys, RejectCounter, RobotConfig, WireMessage};
use zenoh::pubsub::Subscriber;

use crate::inbox::{accept, Inbox, Verdict};
use crate::outbox::{Item, Kind, Outbox, TapKey};

/// A separate controller's commands for robot `i`, into its inbox slot.
pub async fn cmd_subscriber(
    session: &zenoh::Session,
    keys: &FleetKeys,
    c: &RobotConfig,
    i: usize,
    inbox: &Arc<Inbox>,
    rejects: &Arc<RejectCounter>,
    tap: &Outbox,
) -> anyhow::Result<Subscriber<()>> {
    let (inbox, rejects, id, key, tap) = (
        inbox.clone(),
        rejects.clone(),
        c.id.clone(),
        keys.cmd(&c.id),
        tap.clone(),
    );
    // one key, one encoding: the tap's copies share them instead of allocating both per command
    let to = TapKey::copy(&key, &CmdMsg::encoding());
    subscribe_decoded(session, key.clone(), rejects, arrival, {
        move |(now, rx_ns), cmd: CmdMsg, rx| {
            if !cmd.is_sane_for(&id) {
                return rx.refuse("wrong robot or non-finite command");
            }
            let seq = cmd.seq;
            let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
            let run_id = slots[i].run_id;
            let verdict = accept(&mut slots[i], cmd, now);
            drop(slots);
            if let Some(window) = verdict.refusal(run_id) {
                return rx.refuse_seq(seq, &window);
            }
            if verdict != Verdict::Taken {
                return; // a repeated or reordered command: real, never applied, recorded once
            }
            // copied to the tap before the tick thread is woken: a run that ends on this
            // command flushes the tap with it
            tap.send(Item {
                to: to.clone(),
                kind: Kind::Cmd,
                bytes: rx.bytes.to_vec(),
            });
            inbox.cv.notify_all();
            if let Some(t) = rx_ns {
                trace::mark_ns(i, seq, Stage::CmdRx, t);
            }
        }
    })
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))
}

/// A command's arrival: when (for the inbox) and, when tracing, the trace clock.
fn arrival() -> (Instant, Option<u64>) {
    (Instant::now(), trace::stamp())
}

/// Batch mode: the command batches of every controller for this node's separate robots
/// (`index`: robot id → slot). This node's own batches (its in-plant laws' commands, on the
/// same key pattern for the coordinator) are skipped.
pub async fn batch_cmd_subscriber(
    session: &zenoh::Session,
    keys: &FleetKeys,
    node_id: &str,
    index: HashMap<String, usize>,
    inbox: &Arc<Inbox>,
    rejects: &Arc<RejectCounter>,
    tap: &Outbox,
) -> anyhow::Result<Subscriber<()>> {
    let (inbox, rejects, key) = (inbox.clone(), rejects.clone(), keys.batch_cmds_for(node_id));
    let (own, tap) = (node_id.to_string(), tap.clone());
    subscribe_decoded(session, key.clone(), rejects, arrival, {
        move |(now, rx_ns), batch: CmdBatchMsg, rx| {
            if batch.node == own {
                return; // this node's in-plant laws' commands: tapped where they were made
            }
            let (sent, node) = (batch.cmds.len(), batch.node);
            let mut taken = Vec::with_capacity(sent);
            let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
            for cmd in batch.cmds {
                match index.get(&cmd.robot) {
                    Some(&i) if cmd.is_sane() => {
                        if let Some(t) = rx_ns {
                            trace::mark_ns(i, cmd.seq, Stage::CmdRx, t);
                        }
                        let (seq, run_id) = (cmd.seq, slots[i].run_id);
                        let verdict = accept(&mut slots[i], cmd, now);
                        if let Some(window) = verdict.refusal(run_id) {
                            rx.refuse_seq(seq, &window);
                        } else if verdict == Verdict::Taken {
                            taken.push(i);
                        }
                    }
                    _ => rx.refuse("unknown robot or non-finite command in a batch"),
                }
            }
            if taken.is_empty() {
                return; // refused, repeated or reordered only: nothing applied, nothing new
            }
            // copied to the tap before the tick thread is woken: a run that ends on these
            // commands flushes the tap with them
            if taken.len() == sent {
                drop(slots);
                copy_to_tap(&tap, rx.sample, rx.bytes);
            } else {
                // a batch mixing new commands with others: the recording takes the new ones only
                let cmds = taken.iter().filter_map(|&i| slots[i].cmd.clone()).collect();
                drop(slots);
                let bytes = CmdBatchMsg { node, cmds }.encode();
                copy_to_tap(&tap, rx.sample, &bytes);
            }
            inbox.cv.notify_all();
        }
    })
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))
}

/// The recorder's copy of a command message that reached this node and decoded (a payload
/// this node refuses is counted in its rejects, and never copied: a forged oversized one must
/// not take the real messages of its tap with it).
fn copy_to_tap(tap: &Outbox, sample: &zenoh::sample::Sample, bytes: &[u8]) {
    tap.send(Item {
        to: TapKey::copy(sample.key_expr().as_str(), sample.encoding()),
        kind: Kind::Cmd,
        bytes: bytes.to_vec(),
    });
}
