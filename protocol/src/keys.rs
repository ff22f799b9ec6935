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
//! ppc/<fleet>/alive/<role>/<id>      liveliness tokens
//! ppc/<fleet>/batch/<plant>/state            batch mode: a plant node's states of one tick
//! ppc/<fleet>/batch/<plant>/cmd/<controller> batch mode: a controller's answer to it
//! ppc/<fleet>/batch/<controller>/telemetry   batch mode: a controller's telemetry
//! ppc/<fleet>/tap/<plant>                    copies of a plant's loop messages, for the recorder
//! ppc/<fleet>/published/<node>               a node's end-of-run count of what it published
//! ```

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
        let rest = key.strip_prefix(&format!("{ROOT}/{}/batch/", self.fleet))?;
        let mut parts = rest.split('/');
        let _node = parts.next()?;
        parts.next()
    }

    /// `ppc/<fleet>/robot/<id>/state`.
    pub fn state(&self, id: &str) -> String {
        format!("{ROOT}/{}/robot/{id}/state", self.fleet)
    }

    /// `ppc/<fleet>/robot/<id>/cmd`.
    pub fn cmd(&self, id: &str) -> String {
        format!("{ROOT}/{}/robot/{id}/cmd", self.fleet)
    }

    /// `ppc/<fleet>/robot/<id>/telemetry`.
    pub fn telemetry(&self, id: &str) -> String {
        format!("{ROOT}/{}/robot/{id}/telemetry", self.fleet)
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
        let rest = key.strip_prefix(&format!("{ROOT}/{}/alive/", self.fleet))?;
        let (role, id) = rest.split_once('/')?;
        let role = match role {
            "plant" => Role::Plant,
            "controller" => Role::Controller,
            "coordinator" => Role::Coordinator,
            _ => return None,
        };
        Some((role, id))
    }

    /// Parses `ppc/<fleet>/robot/<id>/<leaf>` into (id, leaf).
    pub fn parse_robot<'a>(&self, key: &'a str) -> Option<(&'a str, &'a str)> {
        let rest = key.strip_prefix(&format!("{ROOT}/{}/robot/", self.fleet))?;
        rest.split_once('/')
    }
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
        assert!(FleetKeys::new("a/b").is_err());
        assert!(FleetKeys::new("*").is_err());
        assert!(check_chunk("robots[0].id", "").is_err());
    }
}
