//! Every key expression of the fleet, built in one place (the layout is described in docs/design.md):
//!
//! ```text
//! ppc/<fleet>/robot/<id>/state       plant-sim → controller
//! ppc/<fleet>/robot/<id>/cmd         controller → plant-sim
//! ppc/<fleet>/robot/<id>/telemetry   controller
//! ppc/<fleet>/ref/<name>             streamed shared reference samples
//! ppc/<fleet>/config/<id>            coordinator queryable (resolved robot config)
//! ppc/<fleet>/run                    coordinator: run start / stop
//! ppc/<fleet>/events                 coordinator and nodes: feasibility and runtime flags
//! ppc/<fleet>/status                 coordinator queryable (fleet status, JSON)
//! ppc/<fleet>/control/stop           coordinator queryable: end the run now (`ppc stop`)
//! ppc/<fleet>/alive/<role>/<id>      liveliness tokens
//! ppc/<fleet>/batch/<plant>/state            batch mode: a plant node's states of one tick
//! ppc/<fleet>/batch/<plant>/cmd/<controller> batch mode: a controller's answer to it
//! ppc/<fleet>/batch/<controller>/telemetry   batch mode: a controller's telemetry
//! ppc/<fleet>/tap/<plant>                    copies of a plant's loop messages, for the recorder
//! ppc/<fleet>/published/<node>               a node's end-of-run count of what it published
//! ```
//!
//! [`FleetKeys`] builds them; [`FleetKeys::parse`] (or [`parse`] for a fleet given by name)
//! reads one back into a [`Key`], and [`fleet_of`] reads the fleet of any key.

use crate::FieldError;

/// The prefix of every key.
pub const ROOT: &str = "ppc";

/// A node's role, as it appears in liveliness keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// A plant-sim hosting the robot.
    Plant,
    /// A controller hosting the robot.
    Controller,
    /// The coordinator (id = its instance id).
    Coordinator,
}

impl Role {
    /// The key chunk.
    pub fn as_str(&self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Coordinator => "coordinator",
        }
    }
}

/// Checks that `s` can be one chunk of a key expression: non-empty, ASCII letters, digits,
/// `-` and `_` only (no `/`, `*`, `$`, `?`, `#`).
pub fn check_chunk(field: &str, s: &str) -> Result<(), FieldError> {
    if s.is_empty()
        || s.len() > 64
        || !s
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(FieldError::new(
            field,
            f64::NAN,
            format!(
                "{s:?} must be 1–64 characters of [A-Za-z0-9_-] (it is a key-expression chunk)"
            ),
        ));
    }
    Ok(())
}

/// The keys of one fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FleetKeys {
    fleet: String,
}

impl FleetKeys {
    /// Keys for fleet `name` (checked with [`check_chunk`]).
    pub fn new(fleet: &str) -> Result<Self, FieldError> {
        check_chunk("run.name", fleet)?;
        Ok(Self {
            fleet: fleet.to_string(),
        })
    }

    /// The fleet name.
    pub fn fleet(&self) -> &str {
        &self.fleet
    }

    /// `ppc/<fleet>/published/<node>`: a node's end-of-run count of what it published.
    pub fn published(&self, node: &str) -> String {
        format!("{ROOT}/{}/published/{node}", self.fleet)
    }

    /// Every node's end-of-run counts: `ppc/<fleet>/published/*`.
    pub fn every_published(&self) -> String {
        format!("{ROOT}/{}/published/*", self.fleet)
    }

    /// `ppc/<fleet>/tap/<plant>`: a plant node's copies of its loop messages (`crate::tap`).
    pub fn tap(&self, plant: &str) -> String {
        format!("{ROOT}/{}/tap/{plant}", self.fleet)
    }

    /// Every plant node's taps: `ppc/<fleet>/tap/*`.
    pub fn every_tap(&self) -> String {
        format!("{ROOT}/{}/tap/*", self.fleet)
    }

    /// What the recorder and the monitor subscribe to besides the taps: every key of the
    /// fleet that no loop runs on (telemetry, references, events, run control). A
    /// subscriber on a loop key would be a second destination of every put on it.
    pub fn off_loop(&self) -> [String; 5] {
        [
            self.every_robot("telemetry"),
            format!("{ROOT}/{}/batch/*/telemetry", self.fleet),
            format!("{ROOT}/{}/ref/*", self.fleet),
            self.events(),
            self.run(),
        ]
    }

    /// `ppc/<fleet>/**`: everything of the fleet.
    pub fn all(&self) -> String {
        format!("{ROOT}/{}/**", self.fleet)
    }

    /// `ppc/<fleet>/batch/<plant>/state`.
    pub fn batch_state(&self, plant: &str) -> String {
        format!("{ROOT}/{}/batch/{plant}/state", self.fleet)
    }

    /// Every plant node's state batches: `ppc/<fleet>/batch/*/state`.
    pub fn batch_states(&self) -> String {
        format!("{ROOT}/{}/batch/*/state", self.fleet)
    }

    /// `ppc/<fleet>/batch/<plant>/cmd/<controller>`.
    pub fn batch_cmd(&self, plant: &str, controller: &str) -> String {
        format!("{ROOT}/{}/batch/{plant}/cmd/{controller}", self.fleet)
    }

    /// Every controller's answers to plant node `plant`: `ppc/<fleet>/batch/<plant>/cmd/*`.
    pub fn batch_cmds_for(&self, plant: &str) -> String {
        format!("{ROOT}/{}/batch/{plant}/cmd/*", self.fleet)
    }

    /// `ppc/<fleet>/batch/<controller>/telemetry`.
    pub fn batch_telemetry(&self, controller: &str) -> String {
        format!("{ROOT}/{}/batch/{controller}/telemetry", self.fleet)
    }

    /// All batch traffic: `ppc/<fleet>/batch/**`.
    pub fn batch_all(&self) -> String {
        format!("{ROOT}/{}/batch/**", self.fleet)
    }

    /// The leaf of a batch key: `state`, `cmd` or `telemetry`.
    pub fn parse_batch<'a>(&self, key: &'a str) -> Option<&'a str> {
        let rest = strip_fleet(&self.fleet, key)?.strip_prefix("batch/")?;
        let mut parts = rest.split('/');
        let _node = parts.next()?;
        parts.next()
    }

    /// `ppc/<fleet>/robot/<id>/state`.
    pub fn state(&self, id: &str) -> String {
        self.robot(id, RobotLeaf::State)
    }

    /// `ppc/<fleet>/robot/<id>/cmd`.
    pub fn cmd(&self, id: &str) -> String {
        self.robot(id, RobotLeaf::Cmd)
    }

    /// `ppc/<fleet>/robot/<id>/telemetry`.
    pub fn telemetry(&self, id: &str) -> String {
        self.robot(id, RobotLeaf::Telemetry)
    }

    /// `ppc/<fleet>/robot/<id>/<leaf>`.
    pub fn robot(&self, id: &str, leaf: RobotLeaf) -> String {
        robot_key(&self.fleet, id, leaf)
    }

    /// `ppc/<fleet>/robot/*/<leaf>`: one leaf of every robot.
    pub fn every_robot(&self, leaf: &str) -> String {
        format!("{ROOT}/{}/robot/*/{leaf}", self.fleet)
    }

    /// `ppc/<fleet>/ref/<name>`.
    pub fn reference(&self, name: &str) -> String {
        format!("{ROOT}/{}/ref/{name}", self.fleet)
    }

    /// `ppc/<fleet>/config/<id>`.
    pub fn config(&self, id: &str) -> String {
        format!("{ROOT}/{}/config/{id}", self.fleet)
    }

    /// `ppc/<fleet>/config/*`.
    pub fn every_config(&self) -> String {
        format!("{ROOT}/{}/config/*", self.fleet)
    }

    /// `ppc/<fleet>/run`.
    pub fn run(&self) -> String {
        format!("{ROOT}/{}/run", self.fleet)
    }

    /// `ppc/<fleet>/events`.
    pub fn events(&self) -> String {
        format!("{ROOT}/{}/events", self.fleet)
    }

    /// `ppc/<fleet>/status`.
    pub fn status(&self) -> String {
        format!("{ROOT}/{}/status", self.fleet)
    }

    /// `ppc/<fleet>/control/stop`: the coordinator's queryable that ends the run as if its
    /// duration were over (`ppc stop`; under the shipped access control only the coordinator
    /// and the operator role may query it).
    pub fn control_stop(&self) -> String {
        format!("{ROOT}/{}/control/stop", self.fleet)
    }

    /// `ppc/<fleet>/alive/<role>/<id>`.
    pub fn alive(&self, role: Role, id: &str) -> String {
        format!("{ROOT}/{}/alive/{}/{id}", self.fleet, role.as_str())
    }

    /// `ppc/<fleet>/alive/**`.
    pub fn every_alive(&self) -> String {
        format!("{ROOT}/{}/alive/**", self.fleet)
    }

    /// Parses `ppc/<fleet>/alive/<role>/<id>` back into (role, id).
    pub fn parse_alive<'a>(&self, key: &'a str) -> Option<(Role, &'a str)> {
        let rest = strip_fleet(&self.fleet, key)?.strip_prefix("alive/")?;
        let (role, id) = rest.split_once('/')?;
        Some((Role::of_chunk(role)?, id))
    }

    /// Parses `ppc/<fleet>/robot/<id>/<leaf>` into (id, leaf).
    pub fn parse_robot<'a>(&self, key: &'a str) -> Option<(&'a str, &'a str)> {
        let rest = strip_fleet(&self.fleet, key)?.strip_prefix("robot/")?;
        rest.split_once('/')
    }

    /// What `key` is, if it is one of this fleet's keys (see [`parse`]).
    pub fn parse<'a>(&self, key: &'a str) -> Option<Key<'a>> {
        parse(&self.fleet, key)
    }
}

/// The leaf of a per-robot key `ppc/<fleet>/robot/<id>/<leaf>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RobotLeaf {
    /// `state`: plant-sim → controller.
    State,
    /// `cmd`: controller → plant-sim.
    Cmd,
    /// `telemetry`: controller.
    Telemetry,
}

impl RobotLeaf {
    /// The key chunk.
    pub fn as_str(&self) -> &'static str {
        match self {
            RobotLeaf::State => "state",
            RobotLeaf::Cmd => "cmd",
            RobotLeaf::Telemetry => "telemetry",
        }
    }

    fn of_chunk(s: &str) -> Option<Self> {
        Some(match s {
            "state" => RobotLeaf::State,
            "cmd" => RobotLeaf::Cmd,
            "telemetry" => RobotLeaf::Telemetry,
            _ => return None,
        })
    }
}

impl Role {
    fn of_chunk(s: &str) -> Option<Self> {
        Some(match s {
            "plant" => Role::Plant,
            "controller" => Role::Controller,
            "coordinator" => Role::Coordinator,
            _ => return None,
        })
    }
}

/// One key of a fleet, parsed back from its shape (the chunks borrow from the key).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key<'a> {
    /// `robot/<id>/<leaf>`.
    Robot {
        /// The robot id.
        id: &'a str,
        /// Its leaf.
        leaf: RobotLeaf,
    },
    /// `ref/<name>`.
    Ref(&'a str),
    /// `config/<id>`.
    Config(&'a str),
    /// `run`.
    Run,
    /// `events`.
    Events,
    /// `status`.
    Status,
    /// `alive/<role>/<id>`.
    Alive(Role, &'a str),
    /// `batch/<plant>/state`.
    BatchState(&'a str),
    /// `batch/<plant>/cmd/<controller>`.
    BatchCmd {
        /// The plant node the answer goes to.
        plant: &'a str,
        /// The controller node answering.
        controller: &'a str,
    },
    /// `batch/<controller>/telemetry`.
    BatchTelemetry(&'a str),
    /// `tap/<plant>`.
    Tap(&'a str),
    /// `published/<node>`.
    Published(&'a str),
}

impl<'a> Key<'a> {
    /// The robot of a per-robot key (`robot/<id>/…`), `None` for every other key.
    pub fn robot(&self) -> Option<&'a str> {
        match self {
            Key::Robot { id, .. } => Some(id),
            _ => None,
        }
    }
}

/// The part of `key` after `ppc/<fleet>/`, if `key` is a key of fleet `fleet`.
fn strip_fleet<'a>(fleet: &str, key: &'a str) -> Option<&'a str> {
    key.strip_prefix(ROOT)?
        .strip_prefix('/')?
        .strip_prefix(fleet)?
        .strip_prefix('/')
}

/// What `key` is, if it is a key of fleet `fleet` with one of the layout's shapes (chunks
/// are taken as they are, not checked). Allocation-free: the recorder calls it per message.
pub fn parse<'a>(fleet: &str, key: &'a str) -> Option<Key<'a>> {
    let rest = strip_fleet(fleet, key)?;
    let mut chunks = [""; 4];
    let mut n = 0;
    for c in rest.split('/') {
        *chunks.get_mut(n)? = c;
        n += 1;
    }
    Some(match &chunks[..n] {
        ["robot", id, leaf] => Key::Robot {
            id,
            leaf: RobotLeaf::of_chunk(leaf)?,
        },
        ["ref", name] => Key::Ref(name),
        ["config", id] => Key::Config(id),
        ["run"] => Key::Run,
        ["events"] => Key::Events,
        ["status"] => Key::Status,
        ["alive", role, id] => Key::Alive(Role::of_chunk(role)?, id),
        ["batch", plant, "state"] => Key::BatchState(plant),
        ["batch", plant, "cmd", controller] => Key::BatchCmd { plant, controller },
        ["batch", controller, "telemetry"] => Key::BatchTelemetry(controller),
        ["tap", plant] => Key::Tap(plant),
        ["published", node] => Key::Published(node),
        _ => return None,
    })
}

/// The fleet chunk of a key `ppc/<fleet>/…`.
pub fn fleet_of(key: &str) -> Option<&str> {
    key.strip_prefix(ROOT)?.strip_prefix('/')?.split('/').next()
}

/// `ppc/<fleet>/robot/<id>/<leaf>` for a fleet name read back from a key (not checked, unlike
/// [`FleetKeys::new`]).
pub fn robot_key(fleet: &str, id: &str, leaf: RobotLeaf) -> String {
    format!("{ROOT}/{fleet}/robot/{id}/{}", leaf.as_str())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_layout_and_parse_back() {
        let k = FleetKeys::new("demo").unwrap();
        assert_eq!(k.state("scara-1"), "ppc/demo/robot/scara-1/state");
        assert_eq!(k.cmd("a"), "ppc/demo/robot/a/cmd");
        assert_eq!(
            k.alive(Role::Controller, "a"),
            "ppc/demo/alive/controller/a"
        );
        assert_eq!(
            k.parse_alive("ppc/demo/alive/plant/omni-2"),
            Some((Role::Plant, "omni-2"))
        );
        assert_eq!(k.parse_alive("ppc/other/alive/plant/omni-2"), None);
        assert_eq!(
            k.parse_robot("ppc/demo/robot/x/telemetry"),
            Some(("x", "telemetry"))
        );
        assert_eq!(k.control_stop(), "ppc/demo/control/stop");
        assert_eq!(k.parse(&k.control_stop()), None, "not a recorded key");
        assert!(FleetKeys::new("a/b").is_err());
        assert!(FleetKeys::new("*").is_err());
        assert!(check_chunk("robots[0].id", "").is_err());
    }

    #[test]
    fn every_built_key_parses_back_to_what_built_it() {
        let k = FleetKeys::new("f").unwrap();
        let robot = |id, leaf| Key::Robot { id, leaf };
        let cases = [
            (k.state("a"), robot("a", RobotLeaf::State)),
            (k.cmd("a"), robot("a", RobotLeaf::Cmd)),
            (k.telemetry("a"), robot("a", RobotLeaf::Telemetry)),
            (k.reference("teleop"), Key::Ref("teleop")),
            (k.config("a"), Key::Config("a")),
            (k.run(), Key::Run),
            (k.events(), Key::Events),
            (k.status(), Key::Status),
            (k.alive(Role::Plant, "p"), Key::Alive(Role::Plant, "p")),
            (k.batch_state("p"), Key::BatchState("p")),
            (
                k.batch_cmd("p", "c"),
                Key::BatchCmd {
                    plant: "p",
                    controller: "c",
                },
            ),
            (k.batch_telemetry("c"), Key::BatchTelemetry("c")),
            (k.tap("p"), Key::Tap("p")),
            (k.published("n"), Key::Published("n")),
        ];
        for (key, want) in cases {
            assert_eq!(k.parse(&key), Some(want), "{key}");
            assert_eq!(fleet_of(&key), Some("f"), "{key}");
        }
        assert_eq!(
            k.parse("ppc/f/robot/a/state").and_then(|k| k.robot()),
            Some("a")
        );
        assert_eq!(k.parse("ppc/f/ref/teleop").and_then(|k| k.robot()), None);
        assert_eq!(robot_key("f", "a", RobotLeaf::Cmd), k.cmd("a"));
    }

    #[test]
    fn keys_of_other_shapes_or_fleets_do_not_parse() {
        let k = FleetKeys::new("f").unwrap();
        for key in [
            "ppc/g/robot/a/state",
            "ppc/ff/robot/a/state",
            "ppx/f/robot/a/state",
            "ppc/f/robot/a/other",
            "ppc/f/robot/a/state/x",
            "ppc/f/batch/p/cmd",
            "ppc/f/batch/p/cmd/c/x",
            "ppc/f/alive/nobody/a",
            "ppc/f",
            "ppc/f/",
            "ppc/f/run/x",
        ] {
            assert_eq!(k.parse(key), None, "{key}");
        }
        assert_eq!(fleet_of("ppc/demo"), Some("demo"));
        assert_eq!(fleet_of("other/demo/run"), None);
        assert_eq!(k.parse_batch("ppc/f/batch/p/cmd/c"), Some("cmd"));
        assert_eq!(k.parse_batch("ppc/g/batch/p/cmd/c"), None);
        assert_eq!(k.parse_robot("ppc/f/robot/a/x/y"), Some(("a", "x/y")));
        assert_eq!(k.parse_robot("ppc/ff/robot/a/state"), None);
    }
}
