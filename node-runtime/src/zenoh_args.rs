//! The Zenoh examples' common flags, flattened into each binary's clap arguments, and the
//! session configuration they build: file (`-c`) → flags → `--cfg KEY:VALUE` overrides.

use zenoh::config::Config;

/// Zenoh session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SessionMode {
    /// Peer (default): talks directly to other peers.
    Peer,
    /// Client: talks through a router.
    Client,
    /// Router.
    Router,
}

/// `-c/--config`, `-m/--mode`, `-e/--connect`, `-l/--listen`, `--no-multicast-scouting`,
/// `--cfg KEY:VALUE`, as in Zenoh's own examples.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct CommonArgs {
    /// A Zenoh configuration file (JSON5).
    #[arg(short, long, value_name = "FILE")]
    pub config: Option<String>,
    /// The Zenoh session mode [default: peer].
    #[arg(short, long, value_enum)]
    pub mode: Option<SessionMode>,
    /// Endpoints to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'e', long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoints to listen on (repeatable).
    #[arg(short, long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Disable multicast scouting.
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Arbitrary configuration changes as KEY:VALUE, VALUE in JSON5 (repeatable),
    /// e.g. --cfg 'scouting/gossip/enabled:false'.
    #[arg(long, value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
}

/// A flag that could not be applied.
#[derive(Debug, thiserror::Error)]
#[error("zenoh config {flag}: {message}")]
pub struct ConfigError {
    /// The flag or key at fault.
    pub flag: String,
    /// What went wrong.
    pub message: String,
}

fn set(config: &mut Config, flag: &str, key: &str, value: &str) -> Result<(), ConfigError> {
    config.insert_json5(key, value).map_err(|e| ConfigError {
        flag: flag.to_string(),
        message: format!("{key} = {value}: {e}"),
    })
}

/// Refuses `tls/` endpoints wherever the configuration lists them (a file, `-e`, `-l` or
/// `--cfg`). Zenoh 1.10's TLS link reads and writes one rustls connection from two tasks at
/// once through an `UnsafeCell` (eclipse-zenoh/zenoh#2557, open): on this project's test
/// machine that corrupted memory and killed routers, controllers and test processes with
/// SIGILL in their `tx-0` thread. QUIC carries the same mutual TLS 1.3 with the same
/// certificates and access control, over separate send and receive streams, so the secure
/// deployment (`deploy/security/`) uses `quic/` endpoints; the `transport_tls` feature is not
/// built.
fn refuse_tls_links(config: &Config) -> Result<(), ConfigError> {
    fn tls_endpoint(v: &serde_json::Value) -> Option<String> {
        match v {
            serde_json::Value::String(s) if s.starts_with("tls/") => Some(s.clone()),
            serde_json::Value::Array(a) => a.iter().find_map(tls_endpoint),
            serde_json::Value::Object(o) => o.values().find_map(tls_endpoint),
            _ => None,
        }
    }
    for key in ["connect/endpoints", "listen/endpoints"] {
        let found = config
            .get_json(key)
            .ok()
            .and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok())
            .and_then(|v| tls_endpoint(&v));
        if let Some(ep) = found {
            return Err(ConfigError {
                flag: key.into(),
                message: format!(
                    "{ep}: tls/ links are refused because zenoh 1.10's TLS link is unsound \
                     under concurrent reads and writes (eclipse-zenoh/zenoh#2557; it crashed \
                     nodes here); use quic/ with the same certificates (deploy/security/)"
                ),
            });
        }
    }
    Ok(())
}

impl CommonArgs {
    /// Builds the session configuration. Without a configuration file two defaults differ
    /// from Zenoh's, and `--cfg` can override either:
    /// * connection retries are capped at 1 s (Zenoh's default is 4 s), so a restarted peer
    ///   is found quickly;
    /// * the real-time priority's send queue holds 16 batches per link (Zenoh's default is
    ///   2): the loop's express messages are one batch each, and with two the queue of a
    ///   link whose TX thread was descheduled for a moment dropped them (fleet-bench: 10–21
    ///   of 30 006 messages of a two-robot separate loop in 5 s lost, then none in three
    ///   interleaved runs; docs/realtime.md).
    pub fn to_config(&self) -> Result<Config, ConfigError> {
        let mut config = match &self.config {
            Some(path) => Config::from_file(path).map_err(|e| ConfigError {
                flag: "--config".into(),
                message: format!("{path}: {e}"),
            })?,
            None => Config::default(),
        };
        if self.config.is_none() {
            set(
                &mut config,
                "default",
                "connect/retry",
                "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}",
            )?;
            set(
                &mut config,
                "default",
                "transport/link/tx/queue/size/real_time",
                "16",
            )?;
        }
        if let Some(m) = self.mode {
            let v = match m {
                SessionMode::Peer => "\"peer\"",
                SessionMode::Client => "\"client\"",
                SessionMode::Router => "\"router\"",
            };
            set(&mut config, "--mode", "mode", v)?;
        }
        let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !self.connect.is_empty() {
            set(
                &mut config,
                "--connect",
                "connect/endpoints",
                &list(&self.connect),
            )?;
        }
        if !self.listen.is_empty() {
            set(
                &mut config,
                "--listen",
                "listen/endpoints",
                &list(&self.listen),
            )?;
        }
        if self.no_multicast_scouting {
            set(
                &mut config,
                "--no-multicast-scouting",
                "scouting/multicast/enabled",
                "false",
            )?;
        }
        for kv in &self.cfg {
            let (k, v) = kv.split_once(':').ok_or_else(|| ConfigError {
                flag: "--cfg".into(),
                message: format!("{kv:?} is not KEY:VALUE"),
            })?;
            set(&mut config, "--cfg", k, v)?;
        }
        refuse_tls_links(&config)?;
        Ok(config)
    }

    /// The same flags as command-line arguments, to hand to a spawned child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = &self.config {
            a.extend(["--config".to_string(), c.clone()]);
        }
        if let Some(m) = self.mode {
            let m = match m {
                SessionMode::Peer => "peer",
                SessionMode::Client => "client",
                SessionMode::Router => "router",
            };
            a.extend(["--mode".to_string(), m.to_string()]);
        }
        for e in &self.connect {
            a.extend(["--connect".to_string(), e.clone()]);
        }
        for l in &self.listen {
            a.extend(["--listen".to_string(), l.clone()]);
        }
        if self.no_multicast_scouting {
            a.push("--no-multicast-scouting".into());
        }
        for c in &self.cfg {
            a.extend(["--cfg".to_string(), c.clone()]);
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_build_a_config_and_bad_cfg_is_named() {
        let a = CommonArgs {
            mode: Some(SessionMode::Peer),
            connect: vec!["tcp/127.0.0.1:7447".into()],
            listen: vec!["tcp/127.0.0.1:7448".into()],
            no_multicast_scouting: true,
            cfg: vec!["scouting/gossip/enabled:false".into()],
            ..Default::default()
        };
        let c = a.to_config().unwrap();
        let s = format!("{c}");
        assert!(s.contains("7447") && s.contains("7448"), "{s}");
        let bad = CommonArgs {
            cfg: vec!["no-colon".into()],
            ..Default::default()
        };
        assert_eq!(bad.to_config().unwrap_err().flag, "--cfg");
        let bad = CommonArgs {
            cfg: vec!["not/a/key:1".into()],
            ..Default::default()
        };
        assert!(bad.to_config().is_err());
        assert!(a.to_args().contains(&"--no-multicast-scouting".to_string()));
    }

    /// `tls/` endpoints are refused with the reason, from flags and from `--cfg` alike, for
    /// connecting and listening; `quic/` ones (the secure deployment's) are accepted.
    #[test]
    fn tls_endpoints_are_refused_and_quic_ones_accepted() {
        let connect = CommonArgs {
            connect: vec!["tcp/127.0.0.1:7447".into(), "tls/localhost:7447".into()],
            ..Default::default()
        };
        let e = connect.to_config().unwrap_err();
        assert_eq!(e.flag, "connect/endpoints");
        assert!(
            e.message.contains("tls/localhost:7447") && e.message.contains("zenoh#2557"),
            "{e}"
        );
        let listen = CommonArgs {
            cfg: vec!["listen/endpoints:[\"tls/0.0.0.0:7447\"]".into()],
            ..Default::default()
        };
        assert_eq!(listen.to_config().unwrap_err().flag, "listen/endpoints");
        let quic = CommonArgs {
            connect: vec!["quic/localhost:7447".into()],
            listen: vec!["quic/0.0.0.0:7448".into()],
            ..Default::default()
        };
        assert!(quic.to_config().is_ok());
    }
}
