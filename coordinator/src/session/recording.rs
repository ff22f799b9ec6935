//! The run's recording: the recorder and its subscribers, the nodes' counts of what they
//! published, and whether the recording holds all of it.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use node_runtime::ZenohCodec;
use protocol::{FleetKeys, PublishedMsg, WireMessage};
use zenoh::pubsub::Subscriber;

use super::error::zerr;
use super::{RunError, RunOptions};
use crate::analyze::meta;
use crate::batch;
use crate::feasibility::RobotFeasibility;
use crate::fleet::Fleet;
use crate::record::{Completeness, Recorder, RecorderOptions};

/// Lockstep: how long a recorder offer waits for room in a full queue (the run waits with it:
/// a lockstep recording is complete) before it drops and counts.
const LOCKSTEP_RECORD_WAIT: Duration = Duration::from_secs(10);

/// The metadata record holding the URDF arms' files (robot id → URDF text).
pub const URDF_METADATA: &str = "ppc.urdf";

/// The recorder's options: `opts`' settings and the fleet, run and feasibility metadata.
pub fn recorder_options(
    opts: &RunOptions,
    fleet: &Fleet,
    feas: &[RobotFeasibility],
    run_id: u64,
) -> Result<RecorderOptions, RunError> {
    let mut fleet_meta = BTreeMap::new();
    fleet_meta.insert("name".to_string(), fleet.name().to_string());
    fleet_meta.insert("source".to_string(), fleet.source.clone());
    fleet_meta.insert("manifest".to_string(), fleet.text.clone());
    fleet_meta.insert("run_id".to_string(), run_id.to_string());
    fleet_meta.insert(
        "mode".to_string(),
        format!("{:?}", fleet.manifest.run.mode).to_lowercase(),
    );
    let robots: BTreeMap<String, String> = fleet
        .robots
        .iter()
        .map(|r| {
            (
                r.id.clone(),
                String::from_utf8_lossy(&r.encode()).to_string(),
            )
        })
        .collect();
    let mut feasibility = BTreeMap::new();
    feasibility.insert("json".to_string(), serde_json::to_string(feas)?);
    let mut metadata = vec![
        (meta::FLEET.into(), fleet_meta),
        (meta::ROBOTS.into(), robots),
        (meta::FEASIBILITY.into(), feasibility),
    ];
    // the URDF arms' files, so a viewer can render them (robot id → URDF text)
    let urdfs: BTreeMap<String, String> = fleet
        .robots
        .iter()
        .filter_map(|r| match &r.plant {
            protocol::PlantParams::Urdf(u) => Some((r.id.clone(), u.xml.clone())),
            _ => None,
        })
        .collect();
    if !urdfs.is_empty() {
        metadata.push((URDF_METADATA.into(), urdfs));
    }
    Ok(RecorderOptions {
        compression: opts.compression,
        split_size: opts.split_size,
        split_duration: opts.split_duration.map(Duration::from_secs_f64),
        queue: opts.record_queue,
        wait_when_full: (fleet.manifest.run.mode == protocol::Mode::Lockstep)
            .then_some(LOCKSTEP_RECORD_WAIT),
        metadata,
        ..RecorderOptions::default()
    })
}

/// A recorder writing `dir/run.mcap`.
pub fn start_recorder(
    dir: &Path,
    fleet: &Fleet,
    opts: RecorderOptions,
) -> Result<Recorder, RunError> {
    Ok(Recorder::start(&dir.join("run.mcap"), fleet.name(), opts)?)
}

/// The recorder's subscribers: every key of the fleet off the loop, and the plants' taps,
/// whose items it records on the channel of their own key. Batches are recorded as sent (one
/// MCAP message each); the reader splits them into the per-robot channels. The receive path
/// only copies bytes.
pub async fn recorder_subscribers(
    session: &zenoh::Session,
    keys: &FleetKeys,
    scope: crate::acl::TapScope,
    r: &Recorder,
) -> Result<Vec<Subscriber<()>>, RunError> {
    let mut subs = Vec::new();
    for key in keys.off_loop() {
        let input = r.input();
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                input.offer(
                    s.key_expr().as_str(),
                    s.encoding(),
                    s.payload().to_bytes().to_vec(),
                )
            })
            .await
            .map_err(zerr("subscribing the recorder"))?;
        subs.push(sub);
    }
    let input = r.input();
    let sub = session
        .declare_subscriber(keys.every_tap())
        .callback(move |s| {
            // a tap that does not decode is counted by the monitor's subscriber
            let Ok(items) = batch::tap_items(s.encoding(), &s.payload().to_bytes()) else {
                return;
            };
            // a tap carries only its own node's robots (crate::acl::TapScope)
            for (key, enc, bytes) in items {
                if scope.allows(s.key_expr().as_str(), &key) {
                    input.offer(&key, &enc, bytes);
                }
            }
        })
        .await
        .map_err(zerr("subscribing the recorder to the taps"))?;
    subs.push(sub);
    Ok(subs)
}

/// The nodes' end-of-run counts of what they published, for recorded = published.
pub struct NodeReports {
    got: Arc<Mutex<Vec<PublishedMsg>>>,
    _sub: Subscriber<()>,
}

impl NodeReports {
    /// Subscribes to every node's counts.
    pub async fn subscribe(
        session: &zenoh::Session,
        keys: &FleetKeys,
    ) -> Result<NodeReports, RunError> {
        let got: Arc<Mutex<Vec<PublishedMsg>>> = Arc::default();
        let reports = got.clone();
        let sub = session
            .declare_subscriber(keys.every_published())
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                if let Ok(m) = PublishedMsg::decode(s.encoding(), &bytes) {
                    reports.lock().unwrap_or_else(|e| e.into_inner()).push(m);
                }
            })
            .await
            .map_err(zerr("subscribing to the nodes' counts"))?;
        Ok(NodeReports { got, _sub: sub })
    }

    /// The counts received so far.
    pub fn got(&self) -> Vec<PublishedMsg> {
        self.got.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Waits (up to 5 s) until every robot's nodes reported what they published in `run_id`.
    pub async fn wait_for_all(&self, fleet: &Fleet, run_id: u64) {
        let until = Instant::now() + Duration::from_secs(5);
        while !covers(fleet, &self.got(), run_id) && Instant::now() < until {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

/// Whether `got` holds, for every robot, the report of its plant-sim and of its controller
/// process unless its law runs in the plant.
pub fn covers(fleet: &Fleet, got: &[PublishedMsg], run_id: u64) -> bool {
    fleet.robots.iter().all(|r| {
        let by = |prefix: &str| {
            got.iter().any(|m| {
                m.run_id == run_id && m.node.starts_with(prefix) && m.robots.contains(&r.id)
            })
        };
        by("plant-") && (r.in_plant() || by("controller-"))
    })
}

/// Says whether the recording holds every message the nodes published.
pub fn report_completeness(c: &Completeness) {
    if c.complete() {
        eprintln!(
            "recording: all {} messages the nodes published were recorded once ({} node reports{})",
            c.published,
            c.nodes.len(),
            match c.resent {
                0 => String::new(),
                n => format!("; {n} lockstep re-sends on the wire, not recorded again"),
            }
        );
        return;
    }
    for m in &c.surplus {
        eprintln!(
            "WARNING recording: {} messages written on {} beyond the {} its nodes published once: \
             a tick recorded twice, or a message no node published",
            m.written - m.published,
            m.key,
            m.published
        );
    }
    for m in &c.missing {
        eprintln!(
            "WARNING recording: {} of {} messages published on {} were not recorded",
            m.published - m.written,
            m.published,
            m.key
        );
    }
    if !c.unreported_robots.is_empty() {
        eprintln!(
            "WARNING recording: no node reported what it published for {} robot(s): {} (not checked)",
            c.unreported_robots.len(),
            c.unreported_robots.iter().take(10).cloned().collect::<Vec<_>>().join(", ")
        );
    }
}
