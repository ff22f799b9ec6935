//! The test harness: temp dirs, free ports, real processes of the workspace's binaries
//! (found next to the test executable, as ripgrep's harness does), and a test-side Zenoh
//! session that records what the fleet publishes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use coordinator::run_summary::RunSummary;
use node_runtime::ZenohCodec;
use protocol::{StateBatchMsg, StateMsg};
use zenoh::Wait;

/// Generous: process start on a loaded 2-core machine can take seconds.
pub const START_TIMEOUT: Duration = Duration::from_secs(120);

/// `target/<profile>/<name>`, next to `target/<profile>/deps/it-…`.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} not built (cargo test --workspace builds it)",
        p.display()
    );
    p
}

/// A fresh directory under the system temp dir, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let p = std::env::temp_dir().join(format!(
            "ppc-it-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("temp dir");
        Self(p)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).expect("write file");
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A free port on 127.0.0.1, outside the ephemeral range (so no node's outgoing connection
/// takes it before its listener binds it); each test asks for its own.
pub fn free_port() -> u16 {
    node_runtime::ports::free_local_port().expect("a free local port")
}

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A running process whose output goes to files; killed on drop.
pub struct Proc {
    pub name: String,
    pub args: Vec<String>,
    child: Child,
    out: PathBuf,
    err: PathBuf,
}

impl Proc {
    pub fn start(dir: &Path, name: &str, bin_name: &str, args: &[String]) -> Proc {
        Self::start_with(dir, name, &[], bin_name, args)
    }

    /// As [`Proc::start`], inside network namespace `ns` (`ip netns exec`, which execs the
    /// binary, so the child's pid is the node's).
    pub fn start_in_netns(
        dir: &Path,
        name: &str,
        ns: &str,
        bin_name: &str,
        args: &[String],
    ) -> Proc {
        let prefix = ["netns".to_string(), "exec".into(), ns.into()];
        Self::start_with(dir, name, &prefix, bin_name, args)
    }

    fn start_with(
        dir: &Path,
        name: &str,
        ip_prefix: &[String],
        bin_name: &str,
        args: &[String],
    ) -> Proc {
        let out = dir.join(format!("{name}.stdout"));
        let err = dir.join(format!("{name}.stderr"));
        let mut cmd = if ip_prefix.is_empty() {
            Command::new(bin(bin_name))
        } else {
            let mut c = Command::new("ip");
            c.args(ip_prefix).arg(bin(bin_name));
            c
        };
        // the process dies with the test thread that started it: nothing a test starts
        // outlives it (prctl's parent-death signal, kept across the exec of `ip netns exec`)
        // SAFETY: prctl is async-signal-safe, and nothing else runs between fork and exec.
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd
            .args(args)
            .env("RUST_LOG", "info,zenoh=warn")
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&out).expect("stdout file"))
            .stderr(std::fs::File::create(&err).expect("stderr file"))
            .spawn()
            .unwrap_or_else(|e| panic!("starting {bin_name}: {e}"));
        Proc {
            name: name.to_string(),
            args: args.to_vec(),
            child,
            out,
            err,
        }
    }

    pub fn wait_timeout(&mut self, t: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            if start.elapsed() > t {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for exit; panics with the process's output on timeout.
    pub fn wait_ok(&mut self, t: Duration) -> ExitStatus {
        match self.wait_timeout(t) {
            Some(s) => s,
            None => {
                let _ = self.child.kill();
                panic!(
                    "{} did not exit within {:?}\nstderr:\n{}",
                    self.name,
                    t,
                    self.stderr()
                );
            }
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn kill9(&mut self) {
        let _ = self.child.kill(); // SIGKILL on unix
        let _ = self.child.wait();
    }

    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.out).unwrap_or_default()
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.err).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Zenoh flags for a node: listen on its own port, connect to `peers`, no multicast.
pub fn zenoh_args(listen: u16, peers: &[u16]) -> Vec<String> {
    let mut a = vec![
        "--no-multicast-scouting".to_string(),
        "-l".into(),
        endpoint(listen),
    ];
    for p in peers {
        a.extend(["-e".to_string(), endpoint(*p)]);
    }
    a
}

/// A test-side Zenoh session that records every state of a fleet, by robot and tick (per
/// robot keys, and batch mode's state batches split).
pub struct StateRecorder {
    _session: zenoh::Session,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    pub states: Arc<Mutex<BTreeMap<String, BTreeMap<u64, StateMsg>>>>,
    /// States that came on per-robot keys (none in batch mode).
    on_robot_keys: Arc<std::sync::atomic::AtomicU64>,
}

impl StateRecorder {
    pub fn connect(fleet: &str, peers: &[u16]) -> StateRecorder {
        let args = node_runtime::zenoh_args::CommonArgs {
            connect: peers.iter().map(|p| endpoint(*p)).collect(),
            no_multicast_scouting: true,
            ..Default::default()
        };
        let session = zenoh::open(args.to_config().expect("config"))
            .wait()
            .expect("open zenoh");
        let states: Arc<Mutex<BTreeMap<String, BTreeMap<u64, StateMsg>>>> = Arc::default();
        let keep = |st: &Arc<Mutex<BTreeMap<String, BTreeMap<u64, StateMsg>>>>, m: StateMsg| {
            st.lock()
                .unwrap()
                .entry(m.robot.clone())
                .or_default()
                .insert(m.seq, m);
        };
        let st = states.clone();
        let on_robot_keys: Arc<std::sync::atomic::AtomicU64> = Arc::default();
        let n = on_robot_keys.clone();
        let sub = session
            .declare_subscriber(format!("ppc/{fleet}/robot/*/state"))
            .callback(move |s| {
                if let Ok(m) = StateMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                    n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    keep(&st, m);
                }
            })
            .wait()
            .expect("subscribe");
        let st = states.clone();
        let batches = session
            .declare_subscriber(format!("ppc/{fleet}/batch/*/state"))
            .callback(move |s| {
                if let Ok(b) = StateBatchMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                    b.states.into_iter().for_each(|m| keep(&st, m));
                }
            })
            .wait()
            .expect("subscribe batches");
        StateRecorder {
            _session: session,
            _subs: vec![sub, batches],
            states,
            on_robot_keys,
        }
    }

    /// How many states came on per-robot keys (batch mode sends none).
    pub fn states_on_robot_keys(&self) -> u64 {
        self.on_robot_keys
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The highest tick seen for `robot`.
    pub fn last_seq(&self, robot: &str) -> Option<u64> {
        self.states
            .lock()
            .unwrap()
            .get(robot)
            .and_then(|m| m.keys().next_back().copied())
    }

    /// Waits until `robot` reached tick `seq`.
    pub fn wait_seq(&self, robot: &str, seq: u64, t: Duration) -> bool {
        let start = Instant::now();
        while start.elapsed() < t {
            if self.last_seq(robot).is_some_and(|s| s >= seq) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }
}

/// Reads `dir/summary.json` as JSON (for checks of the file's own shape), after the checks
/// of [`run_summary`].
pub fn read_summary(dir: &Path) -> serde_json::Value {
    read_both(dir).1
}

/// Reads `dir/summary.json` as the library's [`RunSummary`], checking that the type holds
/// all of the file (re-serialized, it is the same JSON).
pub fn run_summary(dir: &Path) -> RunSummary {
    read_both(dir).0
}

fn read_both(dir: &Path) -> (RunSummary, serde_json::Value) {
    let p = dir.join("summary.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let value: serde_json::Value = serde_json::from_str(&text).expect("summary.json is JSON");
    let typed = RunSummary::read(dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        serde_json::to_value(&typed).expect("summary serializes"),
        value,
        "{}: the typed summary does not hold all of the file",
        p.display()
    );
    (typed, value)
}

/// A small mixed fleet manifest: `scara` arms on a shared circle and `omni` robots on a
/// shared ring, lockstep, `duration` s at 1 ms.
pub fn mixed_manifest(name: &str, scara: usize, omni: usize, duration: f64, mode: &str) -> String {
    let mut s = format!(
        "[run]\nname = \"{name}\"\nduration = {duration}\ndt = 0.001\nmode = \"{mode}\"\n\n\
         [references.circle]\ntype = \"circle\"\ncenter = [1.2, 0.0]\nradius = 0.3\nomega = 0.5\n\n\
         [references.ring]\ntype = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.5\nomega = 0.1\n"
    );
    for i in 0..scara {
        s += &format!(
            "\n[[robots]]\nid = \"arm-{i}\"\nkind = \"scara2\"\ntransform = \"{}\"\nreference = \"circle\"\nphase = {}\n\
             funnel_x = {{ p = 0.2, q = 0.02, mu = 0.1 }}\nfunnel_v = {{ p = 2.0, q = 0.02, mu = 0.1 }}\nv_bar = 6.0\ntau_bar = 10.0\n\
             bounds = {{ m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }}\n\
             disturbance = {{ type = \"sinusoid\", amplitude = [2.0], omega = [1.0] }}\n",
            if i % 2 == 0 { "sat-cubic" } else { "tanh" },
            0.7 * i as f64
        );
    }
    for i in 0..omni {
        s += &format!(
            "\n[[robots]]\nid = \"omni-{i}\"\nkind = \"omni\"\ntransform = \"{}\"\nreference = \"ring\"\nphase = {}\noffset = [{}, 0.0]\n\
             funnel_x = {{ p = 0.1, q = 0.01, mu = 0.1 }}\nv_bar = [0.07, 0.07, 0.1]\nbounds = {{ d_bar = 0.005 }}\n\
             disturbance = {{ type = \"noise\", bound = [0.004], seed = {i}, hold = 0.01 }}\n",
            if i % 2 == 0 { "sat-cubic" } else { "zero-gauss" },
            1.3 * i as f64,
            0.1 * i as f64
        );
    }
    s
}

/// A node's arguments: `--fleet FLEET --exit-on-stop` and its Zenoh flags.
pub fn node_args(fleet: &str, zenoh: Vec<String>) -> Vec<String> {
    [
        vec!["--fleet".to_string(), fleet.into(), "--exit-on-stop".into()],
        zenoh,
    ]
    .concat()
}

/// `coordinator run MANIFEST --no-spawn --out OUT` and its Zenoh flags.
pub fn coordinator_args(manifest: &Path, out: &Path, zenoh: Vec<String>) -> Vec<String> {
    [
        vec![
            "run".into(),
            manifest.display().to_string(),
            "--no-spawn".into(),
            "--out".into(),
            out.display().to_string(),
        ],
        zenoh,
    ]
    .concat()
}

/// `coordinator run MANIFEST --out OUT` (written to `fleet.toml` in `dir`), the coordinator
/// spawning the nodes from this build's binaries; `extra` flags after those.
pub fn run_spawning(dir: &TempDir, manifest: &str, extra: &[&str]) -> (Proc, PathBuf) {
    let path = dir.write("fleet.toml", manifest);
    let out = dir.path().join("out");
    let mut args = vec![
        "run".to_string(),
        path.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--bin-dir".into(),
        bin("plant-sim").parent().unwrap().display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    (
        Proc::start(dir.path(), "coordinator", "coordinator", &args),
        out,
    )
}

/// Waits until `file` holds at least `bytes` (a recording under way), failing with the
/// coordinator's log after `START_TIMEOUT`.
pub fn wait_for_file(file: &Path, bytes: u64, coord: &Proc) {
    let start = Instant::now();
    while std::fs::metadata(file).map(|m| m.len()).unwrap_or(0) < bytes {
        assert!(
            start.elapsed() < START_TIMEOUT,
            "{} reaches {bytes} bytes: {}",
            file.display(),
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A Zenoh session from `open`, retried every 200 ms while it fails (a router that is still
/// starting, as it may be for seconds on a loaded machine), panicking with `what` and the
/// last error after [`START_TIMEOUT`].
pub fn open_retrying(
    what: &str,
    mut open: impl FnMut() -> zenoh::Result<zenoh::Session>,
) -> zenoh::Session {
    let start = Instant::now();
    loop {
        match open() {
            Ok(s) => return s,
            Err(e) if start.elapsed() > START_TIMEOUT => panic!("{what}: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    }
}

/// Ends fleet `fleet`'s run now (the fleet client's stop, as `ppc stop`, through a session
/// connected to `peers`) and returns the coordinator's acknowledgement, which must have
/// accepted it (a run in progress). For tests that wait on a condition in a run made long
/// enough that it cannot end before the condition on a loaded machine.
pub fn stop_run(fleet: &str, peers: &[u16]) -> serde_json::Value {
    let args = node_runtime::zenoh_args::CommonArgs {
        connect: peers.iter().map(|p| endpoint(*p)).collect(),
        no_multicast_scouting: true,
        ..Default::default()
    };
    let client = coordinator::client::Client::open(&args, fleet).expect("a client session");
    let ack = coordinator::client::stop::stop(&client, START_TIMEOUT)
        .unwrap_or_else(|e| panic!("stopping the run of {fleet}: {e}"));
    assert_eq!(ack["accepted"], true, "the stop: {ack}");
    ack
}
