//! Loading a manifest: parse, validate structure, resolve per-robot configs, and check every
//! numeric rule by building each robot's reference, law and plant. Every problem is reported
//! at once, located by robot and field; nothing starts on an invalid manifest.

use std::path::Path;

use protocol::manifest::validate::robot_path;
use protocol::manifest::{ManifestError, ManifestIssue};
use protocol::{FleetKeys, Manifest, RobotConfig};

/// The embedded default fleet (`deploy/fleets/demo.toml`): SCARA arms and omni robots on
/// shared references.
pub const DEFAULT_MANIFEST: &str = include_str!("../../deploy/fleets/demo.toml");

/// A validated fleet.
#[derive(Debug, Clone)]
pub struct Fleet {
    /// Where it came from (a path, or `<embedded demo>`).
    pub source: String,
    /// The manifest text, verbatim (stored with recordings).
    pub text: String,
    /// The parsed manifest.
    pub manifest: Manifest,
    /// One resolved config per robot, in manifest order, x0 filled in.
    pub robots: Vec<RobotConfig>,
    /// Key expressions of the fleet.
    pub keys: FleetKeys,
}

impl Fleet {
    /// Loads and validates a manifest file.
    pub fn load_file(path: &Path) -> Result<Fleet, ManifestError> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ManifestError {
            source_name: source.clone(),
            issues: vec![ManifestIssue {
                path: "(file)".into(),
                message: e.to_string(),
            }],
        })?;
        Self::load_str_in(&source, &text, path.parent())
    }

    /// The embedded default fleet.
    pub fn default_fleet() -> Result<Fleet, ManifestError> {
        Self::load_str("<embedded demo>", DEFAULT_MANIFEST)
    }

    /// Loads and validates manifest text; URDF paths are relative to the working directory.
    pub fn load_str(source: &str, text: &str) -> Result<Fleet, ManifestError> {
        Self::load_str_in(source, text, None)
    }

    /// Loads and validates manifest text whose URDF paths are relative to `base`.
    pub fn load_str_in(
        source: &str,
        text: &str,
        base: Option<&Path>,
    ) -> Result<Fleet, ManifestError> {
        let err = |issues: Vec<ManifestIssue>| ManifestError {
            source_name: source.to_string(),
            issues,
        };
        let mut manifest = Manifest::from_toml(text).map_err(|e| {
            err(vec![ManifestIssue {
                path: "(toml)".into(),
                message: e.trim().to_string(),
            }])
        })?;
        let mut issues = load_urdfs(&mut manifest, base);
        let unread: Vec<String> = issues.iter().map(|i| i.path.clone()).collect();
        let resolved = protocol::manifest::resolve::fleet(&manifest);
        if let Err(found) = &resolved {
            issues.extend(found.iter().filter(|i| !unread.contains(&i.path)).cloned());
        }
        let robots = match resolved {
            Ok(robots) if issues.is_empty() => robots,
            _ => return Err(err(issues)),
        };
        let robots: Vec<RobotConfig> = robots
            .into_iter()
            .zip(&manifest.robots)
            .enumerate()
            .map(|(i, (cfg, r))| build_robot(&mut issues, &robot_path(i, r), &r.reference, cfg))
            .collect();
        if !issues.is_empty() {
            return Err(err(issues));
        }
        let keys = FleetKeys::new(&manifest.run.name).map_err(|e| {
            err(vec![ManifestIssue {
                path: e.field,
                message: e.reason,
            }])
        })?;
        Ok(Fleet {
            source: source.to_string(),
            text: text.to_string(),
            manifest,
            robots,
            keys,
        })
    }

    /// The fleet name.
    pub fn name(&self) -> &str {
        &self.manifest.run.name
    }

    /// The fleet's run settings: `[run]`, with any override; every robot's config carries
    /// this one value.
    pub fn run(&self) -> &protocol::manifest::RunSettings {
        &self.manifest.run
    }

    /// Replaces the run settings (a command line's overrides of `[run]`): the manifest's and
    /// every robot config's, which are served to the nodes and recorded as they are here.
    pub fn set_run(&mut self, run: protocol::manifest::RunSettings) {
        for r in &mut self.robots {
            r.run = run.clone();
        }
        self.manifest.run = run;
    }

    /// The remedy of the sampled-data condition: every funnel floor q that lets its sampled
    /// loop stop contracting within the run raised to the q_min that keeps it contractive
    /// (times [`crate::sampled::FLOOR_MARGIN`]), in the configs served to the nodes and
    /// recorded. Returns what was raised.
    pub fn raise_sampled_floors(&mut self, late_ticks: u32) -> Vec<crate::sampled::RaisedFloor> {
        crate::sampled::raise_floors(&mut self.robots, late_ticks, crate::sampled::FLOOR_MARGIN)
    }

    /// The config of robot `id`.
    pub fn robot(&self, id: &str) -> Option<&RobotConfig> {
        self.robots.iter().find(|r| r.id == id)
    }
}

/// Fills in x0 (x_ref(0), of the shared reference `reference_name`) and checks every numeric rule by building the robot's reference,
/// law and plant; problems are pushed located under `rp`.
fn build_robot(
    issues: &mut Vec<ManifestIssue>,
    rp: &str,
    reference_name: &str,
    mut cfg: RobotConfig,
) -> RobotConfig {
    let located = |field: &str, message: String| ManifestIssue {
        path: format!("{rp}.{field}"),
        message,
    };
    match controller::reference::reference_for(&cfg) {
        Ok(Some(reference)) if cfg.x0.is_none() => {
            let mut x = vec![0.0; cfg.dof()];
            let mut v = vec![0.0; cfg.dof()];
            reference.eval(0.0, &mut x, &mut v);
            cfg.x0 = Some(x);
        }
        Ok(_) => {}
        Err(e) => issues.push(located("reference", format!("{reference_name:?}: {e}"))),
    }
    if let Err(e) = controller::build::law_for(&cfg) {
        issues.push(located(&e.field, format!("{} {}", e.value, e.reason)));
    }
    if cfg.x0.is_some() {
        if let Err(e) = plant_sim::build::plant_for(&cfg) {
            issues.push(located(&e.field, format!("{} {}", e.value, e.reason)));
        }
    }
    cfg
}

/// The largest URDF file a manifest may name (a hostile path such as `/dev/zero` must not
/// be read forever).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// Reads the UTF-8 text of `path`, refusing files larger than `limit` bytes.
fn read_limited(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(std::io::Error::other(format!(
            "larger than {} MiB",
            limit >> 20
        )));
    }
    Ok(text)
}

/// Reads every URDF robot's file (relative to `base`), so its joints are known to the
/// validation and its text travels in the robot's config to nodes on other machines.
fn load_urdfs(manifest: &mut Manifest, base: Option<&Path>) -> Vec<ManifestIssue> {
    let mut issues = Vec::new();
    for (i, r) in manifest.robots.iter_mut().enumerate() {
        let rp = robot_path(i, r);
        let Some(u) = r.urdf.as_mut() else { continue };
        let path = match base {
            Some(b) => b.join(&u.path),
            None => Path::new(&u.path).to_path_buf(),
        };
        let xml = match read_limited(&path, MAX_URDF_BYTES) {
            Ok(x) => x,
            Err(e) => {
                issues.push(ManifestIssue {
                    path: format!("{rp}.urdf.path"),
                    message: format!("{}: {e}", path.display()),
                });
                continue;
            }
        };
        match plant_sim::chain::chain_from_urdf(&xml, u.gravity.into()) {
            Ok(chain) => {
                u.dof = chain.links().len();
                u.xml = xml;
            }
            Err(e) => issues.push(ManifestIssue {
                path: format!("{rp}.urdf.path"),
                message: format!("{}: {e}", path.display()),
            }),
        }
    }
    issues
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_urdf_path_to_an_endless_file_is_refused_not_read_forever() {
        let e = read_limited(Path::new("/dev/zero"), 1 << 10).unwrap_err();
        assert!(e.to_string().contains("larger than"), "{e}");
        let dir = std::env::temp_dir().join(format!("ppc-urdf-limit-{}", std::process::id()));
        std::fs::write(&dir, "<robot/>").unwrap();
        assert_eq!(read_limited(&dir, 1 << 10).unwrap(), "<robot/>");
        let _ = std::fs::remove_file(&dir);
    }

    #[test]
    fn embedded_demo_is_valid_and_mixed() {
        let f = Fleet::default_fleet().unwrap();
        assert!(f
            .robots
            .iter()
            .any(|r| r.kind == protocol::RobotKind::Scara2));
        assert!(f.robots.iter().any(|r| r.kind == protocol::RobotKind::Omni));
        assert!(f.robots.iter().all(|r| r.x0.is_some()));
    }

    #[test]
    fn every_problem_is_reported_with_robot_and_field() {
        let bad = DEFAULT_MANIFEST
            .replacen(
                "kind = \"scara2\"",
                "kind = \"scara2\"\nlaw = \"single-stage\"",
                1,
            )
            .replace(
                "reference = \"ring\"\nfunnel_x",
                "reference = \"nowhere\"\nfunnel_x",
            )
            .replacen("id = \"scara-2\"", "id = \"scara-1\"", 1);
        let e = Fleet::load_str("bad.toml", &bad).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("robots[0] (scara-1).law"), "{text}");
        assert!(
            text.contains("robots[1] (scara-1).id: duplicate id"),
            "{text}"
        );
        assert!(
            text.contains("robots[3] (omni-1).reference: unknown reference \"nowhere\""),
            "{text}"
        );
        assert!(e.issues.len() >= 4, "{text}");

        // numeric rules come from the builders, still located
        let bad = DEFAULT_MANIFEST.replacen(
            "funnel_x = { p = 0.2, q = 0.02, mu = 0.1 }",
            "funnel_x = { p = 0.2, q = 0.3, mu = 0.1 }",
            1,
        );
        let e = Fleet::load_str("bad.toml", &bad).unwrap_err();
        assert_eq!(e.issues.len(), 1, "{e}");
        assert_eq!(e.issues[0].path, "robots[0] (scara-1).funnel_x.q[0]");
        let bad = DEFAULT_MANIFEST.replacen("tau_bar = 10.0", "tau_bar = -1.0", 1);
        let e = Fleet::load_str("bad.toml", &bad).unwrap_err();
        assert_eq!(e.issues[0].path, "robots[0] (scara-1).tau_bar[0]");
        let e = Fleet::load_str("bad.toml", "[run]\nname = \"x\"\n").unwrap_err();
        assert!(e.to_string().contains("(toml)"), "{e}");
    }
}
