//! `fleet-bench`'s flags, and the manifest of the fleet they describe.

use std::path::PathBuf;

use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "fleet-bench",
    about = "Fleet latency and throughput against bare Zenoh"
)]
pub struct Args {
    /// SCARA arms in the fleet.
    #[arg(long, default_value_t = 1)]
    pub scara: usize,
    /// Omni robots in the fleet.
    #[arg(long, default_value_t = 0)]
    pub omni: usize,
    /// Panda arms in the fleet (7 joints each).
    #[arg(long, default_value_t = 0)]
    pub panda: usize,
    /// Batch the robot traffic (`[run] batch = true`): one state and one command message per
    /// tick and node pair instead of one per robot.
    #[arg(long)]
    pub batch: bool,
    /// Telemetry every K ticks (`[run] telemetry_every`).
    #[arg(long, default_value_t = 1)]
    pub telemetry_every: u64,
    /// Recorder compression (none, lz4, zstd).
    #[arg(long, default_value = "zstd")]
    pub compression: String,
    /// Start a new recording file every this many seconds (the coordinator's
    /// `--split-duration`, every 120 s when not given, 0 for one file; a file's chunk index
    /// stays in memory until the file is finished).
    #[arg(long)]
    pub split_duration: Option<f64>,
    /// Lockstep run length (simulated s).
    #[arg(long, default_value_t = 5.0)]
    pub lockstep_duration: f64,
    /// Realtime run length (s).
    #[arg(long, default_value_t = 5.0)]
    pub realtime_duration: f64,
    /// Control period (s).
    #[arg(long, default_value_t = 0.001)]
    pub dt: f64,
    /// Where the binaries are (default: next to this one).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Run plant-sim, controller and the bare-Zenoh processes under SCHED_FIFO at this
    /// priority (their `--rt-priority`; the coordinator stays at normal priority).
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// Put only the loop's message threads (Zenoh's `rx-*`, `tx-*`) of plant-sim, controller
    /// and bare Zenoh's two processes under SCHED_FIFO at this priority (their
    /// `--loop-priority`), below the tick thread's 80. Default: 60 when the run is placed
    /// (`--pin`), as `coordinator run` does; 0 turns it off.
    #[arg(long, conflicts_with = "rt_priority")]
    pub loop_priority: Option<i32>,
    /// Run every robot's law in its plant-sim process (`[run] controller = "in-plant"`): no
    /// controller process, the loop crosses no process boundary.
    #[arg(long)]
    pub in_plant: bool,
    /// Trace the realtime run hop by hop (the nodes' `--trace`) and print the latency
    /// budget: each hop's p50 / p99 / max.
    #[arg(long)]
    pub hops: bool,
    /// CPU placement of the realtime run, as `coordinator run --pin` does it: `loop` keeps
    /// plant-sim and controller on the last CPU and the coordinator on the others (when
    /// there are two or more); `auto` (default) does so unless `--in-plant`; `off` leaves it
    /// to the OS; `split` puts plant-sim alone on the last CPU and the controller with the
    /// coordinator on the others. Bare Zenoh's ping goes where plant-sim goes, its pong where
    /// the controller goes.
    #[arg(long, default_value = "auto", value_parser = ["auto", "loop", "split", "off"])]
    pub pin: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// The realtime run's coordinator serves Foxglove (`--foxglove` on a free port).
    #[arg(long)]
    pub foxglove: bool,
    /// The realtime run's coordinator serves Foxglove and one client is connected to it: this
    /// Node script (the tests' `@foxglove/ws-protocol` client, subscribed to every channel;
    /// install it with tests/clients/setup.sh).
    #[arg(long, num_args = 0..=1, default_missing_value = "tests/clients/foxglove-client.mjs", value_name = "SCRIPT")]
    pub foxglove_client: Option<PathBuf>,
    /// No Foxglove view at all, not even the recording's 3D channels (`--foxglove-hz 0`):
    /// the coordinator as it was before the view.
    #[arg(long, conflicts_with_all = ["foxglove", "foxglove_client"])]
    pub no_3d: bool,
    /// A Zenoh configuration override for every process of the bench, bare Zenoh's included
    /// (`--cfg KEY:VALUE` of each; repeatable), e.g. `transport/unicast/lowlatency:true`
    /// with `transport/unicast/qos/enabled:false`.
    #[arg(long, value_name = "KEY:VALUE")]
    pub zenoh_cfg: Vec<String>,
}

impl Args {
    /// Whether the realtime run serves Foxglove.
    pub fn serves_foxglove(&self) -> bool {
        self.foxglove || self.foxglove_client.is_some()
    }

    /// `--pin` of a realtime run: (the loop's CPU, the coordinator's CPUs), or none.
    pub fn placement(&self) -> Option<(usize, Vec<usize>)> {
        let pin = match self.pin.as_str() {
            "loop" | "split" => true,
            "auto" => !self.in_plant,
            _ => false,
        };
        pin.then(node_runtime::affinity::loop_and_rest).flatten()
    }

    /// The CPUs of the node `bin` (plant-sim, controller; zenoh-pingpong's ping and pong
    /// likewise) in a realtime run, comma-separated: the loop's CPU, or under `split` the
    /// coordinator's for the controller's side.
    pub fn node_cpus(&self, bin: &str) -> Option<String> {
        let (last, rest) = self.placement()?;
        let list = |v: &[usize]| {
            v.iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        Some(match bin {
            "controller" | "pong" if self.pin == "split" => list(&rest),
            _ => last.to_string(),
        })
    }

    /// `--cfg KEY:VALUE` for each `--zenoh-cfg`.
    pub fn zenoh_cfg_args(&self) -> Vec<String> {
        self.zenoh_cfg
            .iter()
            .flat_map(|kv| ["--cfg".to_string(), kv.clone()])
            .collect()
    }

    /// `--rt-priority P` or `--loop-priority P` for a node's command line, when asked for.
    pub fn rt_args(&self) -> Vec<String> {
        if let Some(p) = self.rt_priority {
            return vec!["--rt-priority".to_string(), p.to_string()];
        }
        let placed = self.placement().is_some();
        let lp = self.loop_priority.unwrap_or(if placed {
            node_runtime::rt_priority::LOOP_PRIORITY
        } else {
            0
        });
        if lp > 0 {
            vec!["--loop-priority".to_string(), lp.to_string()]
        } else {
            Vec::new()
        }
    }
}

pub fn manifest(a: &Args, mode: &str, duration: f64) -> String {
    let mut s = format!(
        "[run]\nname = \"bench\"\nduration = {duration}\ndt = {}\nmode = \"{mode}\"\nbatch = {}\ntelemetry_every = {}\ncontroller = \"{}\"\n\n\
         [references.circle]\ntype = \"circle\"\ncenter = [1.2, 0.0]\nradius = 0.3\nomega = 0.5\n\n\
         [references.ring]\ntype = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.5\nomega = 0.1\n\n\
         [references.ready]\ntype = \"joint-sinusoid\"\noffset = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]\n\
         amplitude = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]\nomega = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n",
        a.dt,
        a.batch,
        a.telemetry_every,
        if a.in_plant { "in-plant" } else { "separate" }
    );
    for i in 0..a.scara {
        s += &format!(
            "\n[[robots]]\nid = \"arm-{i}\"\nkind = \"scara2\"\nreference = \"circle\"\nphase = {}\n\
             funnel_x = {{ p = 0.2, q = 0.02, mu = 0.1 }}\nfunnel_v = {{ p = 2.0, q = 0.02, mu = 0.1 }}\nv_bar = 6.0\ntau_bar = 10.0\n\
             bounds = {{ m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }}\n\
             disturbance = {{ type = \"sinusoid\", amplitude = [2.0], omega = [1.0] }}\n",
            0.01 * i as f64
        );
    }
    for i in 0..a.omni {
        s += &format!(
            "\n[[robots]]\nid = \"omni-{i}\"\nkind = \"omni\"\nreference = \"ring\"\nphase = {}\n\
             funnel_x = {{ p = 0.1, q = 0.01, mu = 0.1 }}\nv_bar = [0.07, 0.07, 0.1]\nbounds = {{ d_bar = 0.005 }}\n",
            0.01 * i as f64
        );
    }
    for i in 0..a.panda {
        s += &format!(
            "\n[[robots]]\nid = \"panda-{i}\"\nkind = \"panda\"\nreference = \"ready\"\nphase = {}\n\
             funnel_x = {{ p = 1.0, q = 0.1, mu = 0.5 }}\nfunnel_v = {{ p = 2.0, q = 0.1, mu = 0.5 }}\nv_bar = 6.0\ntau_bar = 8.0\n\
             bounds = {{ m_lower = 1.0, m_i = 1.0, v_m = 2.0, d_bar = 0.5, a_r = 6.0 }}\n",
            0.01 * i as f64
        );
    }
    s
}
