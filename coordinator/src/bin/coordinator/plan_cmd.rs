//! `coordinator plan MANIFEST`: per host, the command lines of a multi-host run.

use std::path::PathBuf;

use anyhow::Context;
use coordinator::fleet::Fleet;
use coordinator::plan::{plan, systemd_files, PlanOptions};

use crate::ExitCode;

#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The fleet manifest (with a `[deploy]` section).
    pub manifest: PathBuf,
    /// Print only this host's commands, one per line (for a script to run there).
    #[arg(long)]
    pub host: Option<String>,
    /// Nodes exit when the run ends (a single run; services omit it).
    #[arg(long)]
    pub one_shot: bool,
    /// The coordinator's output directory.
    #[arg(long)]
    pub out: Option<String>,
    /// The manifest's path on the coordinator host (default: as given here).
    #[arg(long)]
    pub manifest_path: Option<String>,
    /// Mutual TLS + access control: the directory holding the role configs
    /// (deploy/security/*.json5 with their certificate paths) on every host.
    #[arg(long)]
    pub tls_dir: Option<String>,
    /// Least privilege per node: write into DIR the router's access control generated from
    /// `[deploy]` (router.json5: each node may send and receive only its own robots' keys)
    /// and one client config per node (<cn>.json5, CN = <plant|controller>.<host>.<fleet>,
    /// coordinator.<fleet>); the plan's nodes then use them (from --tls-dir, with
    /// --node-id). Prints the make-certs.sh command that issues their certificates.
    #[arg(long, requires = "tls_dir")]
    pub acl_out: Option<PathBuf>,
    /// With --acl-out: where the certificates are on every host.
    #[arg(long, default_value = "/etc/ppc/certs")]
    pub cert_dir: String,
    /// Write systemd unit instances (environment files for deploy/systemd's templates and an
    /// enable.sh) into DIR/<host>/.
    #[arg(long)]
    pub systemd: Option<PathBuf>,
}

pub fn plan_cmd(a: PlanArgs) -> anyhow::Result<ExitCode> {
    let fleet = match Fleet::load_file(&a.manifest) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            return Ok(ExitCode::Invalid);
        }
    };
    let o = PlanOptions {
        manifest_path: a
            .manifest_path
            .clone()
            .unwrap_or_else(|| a.manifest.display().to_string()),
        out: a
            .out
            .clone()
            .unwrap_or_else(|| format!("out/{}", fleet.name())),
        one_shot: a.one_shot,
        tls_dir: a.tls_dir.clone(),
        per_node: a.acl_out.is_some(),
    };
    if let Some(dir) = &a.acl_out {
        if let Err(e) = write_acl(&fleet, dir, &a.cert_dir) {
            eprintln!("{e:#}");
            return Ok(ExitCode::Invalid);
        }
    }
    let hosts = match plan(&fleet, &o) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("{e}");
            return Ok(ExitCode::Invalid);
        }
    };
    if let Some(h) = &a.host {
        let Some(procs) = hosts.get(h) else {
            eprintln!(
                "{}: no host {h:?} in [deploy.hosts] (hosts: {})",
                a.manifest.display(),
                hosts.keys().cloned().collect::<Vec<_>>().join(", ")
            );
            return Ok(ExitCode::Invalid);
        };
        for p in procs {
            println!("{}", p.shell());
        }
    } else {
        let d = fleet.manifest.deploy.as_ref().context("deploy section")?;
        for (h, procs) in &hosts {
            println!("# host {h} ({})", d.hosts[h]);
            for p in procs {
                println!("{}", p.shell());
            }
            println!();
        }
    }
    if let Some(dir) = &a.systemd {
        for (h, files) in systemd_files(fleet.name(), &hosts) {
            let d = dir.join(&h);
            std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
            for (name, text) in files {
                let p = d.join(&name);
                std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
            }
        }
        eprintln!("systemd unit instances written under {}", dir.display());
    }
    Ok(ExitCode::Ok)
}

/// `--acl-out`: the generated router config and client configs, and the command that issues
/// their certificates (on stderr).
fn write_acl(fleet: &Fleet, dir: &std::path::Path, cert_dir: &str) -> anyhow::Result<()> {
    let files = coordinator::acl::files(fleet, cert_dir)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, text) in files {
        let p = dir.join(&name);
        // a file that is already so stays; others are replaced whole (a router reading it
        // while another host's plan writes it sees the old or the new file, never half)
        if std::fs::read_to_string(&p).is_ok_and(|t| t == text) {
            continue;
        }
        let tmp = dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &p).with_context(|| format!("writing {}", p.display()))?;
    }
    let cns = coordinator::acl::common_names(fleet)?;
    eprintln!(
        "per-node access control written under {}; issue the certificates with\n  \
         deploy/security/make-certs.sh {cert_dir} {}",
        dir.display(),
        cns.join(" ")
    );
    Ok(())
}
