//! Spawning the local controller and plant-sim processes of a run (their output to log
//! files or forwarded, [`super::node_logs`]), and reaping them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::node_logs::{report_exit, NodeLogs};
use super::RunError;

/// A free port on 127.0.0.1 for a spawned node's listener, outside the ephemeral range (so
/// the other nodes' outgoing connections cannot take it before the node binds it).
pub fn free_port() -> Result<u16, RunError> {
    node_runtime::ports::free_local_port().map_err(RunError::io("finding a free port"))
}

/// Where the sibling binaries are: `--bin-dir`, else the directory of this executable.
pub fn bin_dir(explicit: Option<&Path>) -> Result<PathBuf, RunError> {
    if let Some(d) = explicit {
        return Ok(d.to_path_buf());
    }
    let exe =
        std::env::current_exe().map_err(RunError::io("locating the coordinator executable"))?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_default())
}

/// A spawned node.
pub struct Node {
    pub name: String,
    pub child: Child,
    /// Its log file (with `--out`).
    pub log: Option<PathBuf>,
    /// The threads forwarding its output (without `--out`).
    readers: Vec<JoinHandle<()>>,
    /// Whether `reap` had to kill it.
    killed: bool,
}

/// Starts `bin` from `dir` with `args`, its output where `logs` says.
pub fn spawn(
    dir: &Path,
    bin: &str,
    name: &str,
    args: &[String],
    logs: &NodeLogs,
) -> Result<Node, RunError> {
    let path = dir.join(bin);
    if !path.exists() {
        return Err(RunError::Failed(format!(
            "{} not found: build the workspace's binaries first (cargo build --release --bins) or pass --bin-dir",
            path.display()
        )));
    }
    let (stdout, stderr, log) = logs.stdio(name)?;
    let mut cmd = Command::new(&path);
    if logs.plain() {
        cmd.env("NO_COLOR", "1");
    }
    let mut child = cmd
        .args(args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .map_err(RunError::io(format!("starting {}", path.display())))?;
    let readers = logs.forward(name, &mut child);
    match &log {
        Some(p) => tracing::info!(node = name, pid = child.id(), log = %p.display(), "spawned"),
        None => tracing::info!(node = name, pid = child.id(), "spawned"),
    }
    Ok(Node {
        name: name.to_string(),
        child,
        log,
        readers,
        killed: false,
    })
}

/// Waits up to `grace` for every node to exit, then kills the rest.
pub fn reap(nodes: &mut [Node], grace: Duration) {
    let start = Instant::now();
    loop {
        let alive = nodes
            .iter_mut()
            .map(|n| matches!(n.child.try_wait(), Ok(None)))
            .filter(|a| *a)
            .count();
        if alive == 0 || start.elapsed() > grace {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for n in nodes.iter_mut() {
        if let Ok(None) = n.child.try_wait() {
            tracing::warn!(node = %n.name, "did not exit, killing");
            let _ = n.child.kill();
            let _ = n.child.wait();
            n.killed = true;
        }
        for r in n.readers.drain(..) {
            let _ = r.join(); // its output is over: the pipes closed with the process
        }
    }
}

/// Tells the user about every reaped node that failed: its status and where its log is.
pub fn report_exits(nodes: &mut [Node]) {
    for n in nodes.iter_mut() {
        let Ok(Some(status)) = n.child.try_wait() else {
            continue;
        };
        if let Some(msg) = report_exit(&n.name, &status, n.killed, n.log.as_deref()) {
            eprintln!("{msg}");
        }
    }
}
