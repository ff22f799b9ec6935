//! `ppc`'s arguments (clap), its shell completions (clap_complete) and man page
//! (clap_mangen), all from the one definition.

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use clap_complete::Shell;
use node_runtime::zenoh_args::CommonArgs;

/// The fleet CLI: watch and steer a running PPC fleet from any host that reaches its Zenoh
/// network.
#[derive(Debug, Parser)]
#[command(
    name = "ppc",
    version,
    after_help = "Environment: PPC_FLEET (--fleet), PPC_CONNECT (-e, comma-separated). \
                  Multicast scouting is off unless --multicast-scouting: name an endpoint."
)]
pub struct Cli {
    /// The fleet (its manifest's run.name).
    #[arg(long, env = "PPC_FLEET", global = true)]
    pub fleet: Option<String>,
    /// Find peers by multicast scouting too (off by default).
    #[arg(long, global = true)]
    pub multicast_scouting: bool,
    /// How long to wait for the coordinator's answers (s).
    #[arg(long, default_value_t = 5.0, global = true)]
    pub timeout: f64,
    /// Zenoh's flags, as the nodes take them (-c for a TLS client config of deploy/security).
    #[command(flatten)]
    pub zenoh: CommonArgs,
    #[command(subcommand)]
    pub cmd: Cmd,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// The run's phase, progress and per-robot table (from the coordinator's status).
    Status {
        /// The status as the coordinator answers it (JSON).
        #[arg(long)]
        json: bool,
    },
    /// A live per-robot table; arrows, j/k, PgUp/PgDn scroll; q quits.
    Top {
        /// Seconds between refreshes.
        #[arg(long, default_value_t = 0.5)]
        interval: f64,
    },
    /// The run's events (the latest the coordinator keeps); --follow for new ones too.
    Events {
        /// Keep printing events as they are published, until interrupted.
        #[arg(long)]
        follow: bool,
        /// One JSON object per line.
        #[arg(long)]
        json: bool,
    },
    /// Decoded messages on KEY, one per line; batches split per robot.
    Echo {
        /// A key under ppc/FLEET/ (robot/arm-0/state, batch/*/state) or a full key
        /// expression (ppc/demo/**).
        key: String,
        /// One JSON object per line.
        #[arg(long)]
        json: bool,
        /// Exit after this many lines (0: until interrupted).
        #[arg(long, default_value_t = 0)]
        count: u64,
    },
    /// Message rates on KEY per window, and per robot.
    Hz {
        /// A key under ppc/FLEET/ or a full key expression, as for echo.
        key: String,
        /// The window (s).
        #[arg(long, default_value_t = 1.0)]
        window: f64,
        /// Exit after this many windows (0: until interrupted).
        #[arg(long, default_value_t = 0)]
        windows: u64,
    },
    /// End the run now, as if its duration were over (summary and verdict written); under
    /// the shipped access control only the operator and coordinator roles may.
    Stop,
    /// Print the completion script for SHELL.
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: Shell,
    },
    /// Print the man page (roff): ppc(1), or ppc-COMMAND(1) of one subcommand.
    Man {
        /// The subcommand whose page to print.
        command: Option<String>,
    },
}

/// The command with what clap's derive cannot say of the flattened Zenoh flags: they are
/// global (before or after the subcommand), and `-e` defaults from `PPC_CONNECT`.
pub fn command() -> clap::Command {
    let global = ["config", "mode", "listen", "no_multicast_scouting", "cfg"];
    let mut cmd = Cli::command().mut_arg("connect", |a| {
        a.env("PPC_CONNECT").value_delimiter(',').global(true)
    });
    for id in global {
        cmd = cmd.mut_arg(id, |a| a.global(true));
    }
    cmd.mut_arg("mode", |a| {
        a.help("The Zenoh session mode [default: client, or the -c file's]")
    })
}

/// The parsed command line (exits on a usage error, as clap does).
pub fn parse() -> Cli {
    let matches = command().get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

/// Writes the completion script for `shell`.
pub fn completions(shell: Shell, out: &mut dyn std::io::Write) {
    clap_complete::generate(shell, &mut command(), "ppc", out);
}

/// Writes the man page of `ppc`, or of its subcommand `sub` (as `ppc-SUB`).
pub fn man(sub: Option<&str>, out: &mut dyn std::io::Write) -> std::io::Result<()> {
    let mut cmd = command();
    cmd.build();
    let man = match sub {
        None => clap_mangen::Man::new(cmd),
        Some(s) => {
            let page = cmd
                .find_subcommand(s)
                .cloned()
                .ok_or_else(|| std::io::Error::other(format!("no subcommand {s:?}")))?;
            clap_mangen::Man::new(page).title(format!("ppc-{s}"))
        }
    };
    man.render(out)
}
