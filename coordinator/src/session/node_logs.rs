//! Where the spawned nodes' output goes, so it does not interleave with the live view:
//! with `--out DIR`, each node's stdout and stderr into `DIR/logs/<node>.log`; without, each
//! line through one sink ([`NodeLogSink`], `eprintln!` by default), prefixed with the node's
//! name (`[plant-sim] …`). A node that exits with a failure is reported with where its log is
//! and its last lines ([`report_exit`]).

use std::collections::VecDeque;
use std::fmt;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::sync::Arc;
use std::thread::JoinHandle;

use super::RunError;

/// Lines kept from a node's log for the report of its failure.
pub const TAIL_LINES: usize = 10;

/// The function every forwarded line goes through (the live view may print it above
/// itself); `eprintln!` by default.
#[derive(Clone)]
pub struct NodeLogSink(Arc<dyn Fn(&str) + Send + Sync>);

impl NodeLogSink {
    /// A sink calling `f` with each prefixed line.
    pub fn new(f: impl Fn(&str) + Send + Sync + 'static) -> NodeLogSink {
        NodeLogSink(Arc::new(f))
    }

    /// Passes one line on.
    pub fn line(&self, line: &str) {
        (self.0)(line)
    }
}

impl Default for NodeLogSink {
    fn default() -> Self {
        NodeLogSink::new(|l| eprintln!("{l}"))
    }
}

impl fmt::Debug for NodeLogSink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("NodeLogSink")
    }
}

/// Where the nodes' output goes.
#[derive(Debug, Clone)]
pub enum NodeLogs {
    /// One file per node in this folder (`<out>/logs`).
    Files(PathBuf),
    /// Every line, prefixed, through the sink.
    Forward(NodeLogSink),
}

impl NodeLogs {
    /// Files under `out/logs` when there is an `out`, else forwarded to `sink`.
    pub fn of(out: Option<&Path>, sink: &NodeLogSink) -> NodeLogs {
        match out {
            Some(o) => NodeLogs::Files(o.join("logs")),
            None => NodeLogs::Forward(sink.clone()),
        }
    }

    /// Whether the node should log without colours (`NO_COLOR`): into a file, or forwarded
    /// to a stderr that is not a terminal.
    pub fn plain(&self) -> bool {
        match self {
            NodeLogs::Files(_) => true,
            NodeLogs::Forward(_) => !std::io::IsTerminal::is_terminal(&std::io::stderr()),
        }
    }

    /// The stdout and stderr of node `name`, and its log file.
    pub fn stdio(&self, name: &str) -> Result<(Stdio, Stdio, Option<PathBuf>), RunError> {
        match self {
            NodeLogs::Files(dir) => {
                let ctx = || format!("creating {}", dir.display());
                std::fs::create_dir_all(dir).map_err(RunError::io(ctx()))?;
                let path = dir.join(format!("{name}.log"));
                let file = File::create(&path)
                    .map_err(RunError::io(format!("creating {}", path.display())))?;
                let err = file
                    .try_clone()
                    .map_err(RunError::io(format!("opening {}", path.display())))?;
                Ok((file.into(), err.into(), Some(path)))
            }
            NodeLogs::Forward(_) => Ok((Stdio::piped(), Stdio::piped(), None)),
        }
    }

    /// The threads forwarding `child`'s piped output (none when it goes to a file).
    pub fn forward(&self, name: &str, child: &mut std::process::Child) -> Vec<JoinHandle<()>> {
        let NodeLogs::Forward(sink) = self else {
            return Vec::new();
        };
        let out = child
            .stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn Read + Send>);
        let err = child
            .stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn Read + Send>);
        [out, err]
            .into_iter()
            .flatten()
            .filter_map(|r| {
                let (sink, prefix) = (sink.clone(), format!("[{name}] "));
                std::thread::Builder::new()
                    .name(format!("log-{name}"))
                    .spawn(move || forward_lines(r, &prefix, &sink))
                    .ok()
            })
            .collect()
    }
}

/// Every line of `r`, prefixed, into `sink` (invalid UTF-8 replaced), until its end.
pub fn forward_lines(r: impl Read, prefix: &str, sink: &NodeLogSink) {
    let mut r = BufReader::new(r);
    let mut buf = Vec::new();
    while matches!(r.read_until(b'\n', &mut buf), Ok(n) if n > 0) {
        let line = String::from_utf8_lossy(&buf);
        sink.line(&format!("{prefix}{}", line.trim_end_matches(['\n', '\r'])));
        buf.clear();
    }
}

/// The last `n` lines of `path` (none when it does not read).
pub fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read(path).unwrap_or_default();
    let mut last = VecDeque::with_capacity(n + 1);
    for l in String::from_utf8_lossy(&text).lines() {
        last.push_back(l.to_string());
        if last.len() > n {
            last.pop_front();
        }
    }
    last.into()
}

/// What to tell the user about node `name`'s exit: nothing when it succeeded; otherwise its
/// status, and where its output is (the log file and its last lines, or the prefixed lines
/// above).
pub fn report_exit(
    name: &str,
    status: &ExitStatus,
    killed: bool,
    log: Option<&Path>,
) -> Option<String> {
    if status.success() {
        return None;
    }
    let how = if killed {
        "was killed after it did not exit".to_string()
    } else {
        format!("exited with {status}")
    };
    Some(match log {
        Some(p) => {
            let mut s = format!("node {name} {how}; its log: {}", p.display());
            for l in tail(p, TAIL_LINES) {
                s += &format!("\n  {l}");
            }
            s
        }
        None => format!("node {name} {how}; its output is above, prefixed [{name}]"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn forwarded_lines_carry_the_node_name_and_a_failure_names_its_log() {
        let got: Arc<Mutex<Vec<String>>> = Arc::default();
        let g = got.clone();
        let sink = NodeLogSink::new(move |l| g.lock().unwrap().push(l.to_string()));
        forward_lines(&b"one\r\ntwo\n\xffthree"[..], "[plant-1] ", &sink);
        assert_eq!(
            *got.lock().unwrap(),
            ["[plant-1] one", "[plant-1] two", "[plant-1] \u{fffd}three"]
        );
        let dir = std::env::temp_dir().join(format!("ppc-node-logs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("plant-sim.log");
        let text: String = (0..15).map(|i| format!("line {i}\n")).collect();
        std::fs::write(&log, text).unwrap();
        let failed = std::process::Command::new("false").status().unwrap();
        let r = report_exit("plant-sim", &failed, false, Some(&log)).unwrap();
        assert!(
            r.contains("node plant-sim exited with") && r.contains(&log.display().to_string()),
            "{r}"
        );
        assert!(
            r.contains("line 14") && r.contains("line 5") && !r.contains("line 4\n"),
            "{r}"
        );
        let ok = std::process::Command::new("true").status().unwrap();
        assert_eq!(report_exit("plant-sim", &ok, false, Some(&log)), None);
        let r = report_exit("controller", &failed, false, None).unwrap();
        assert!(r.contains("prefixed [controller]"), "{r}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
