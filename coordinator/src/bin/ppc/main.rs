//! `ppc`: the fleet CLI, for any host that reaches the fleet's Zenoh network (the coordinator
//! is what runs a fleet; `ppc` is what a user on a second machine types to watch and steer
//! it, as `ros2 topic echo` or `dora list`). It parses the arguments ([`args`]) and calls
//! [`coordinator::client`].

mod args;

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use args::{Cli, Cmd};
use coordinator::client::{self, Client};

fn main() -> ExitCode {
    // zenoh's warnings (an endpoint refused, a peer unreachable) are the session's business,
    // not the user's: the command's own error says what failed
    node_runtime::node::init_tracing("warn,zenoh=error");
    let cli = args::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("ppc: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Prints `line` on stdout: false once stdout is closed (`ppc echo … | head`).
fn print(line: &str) -> bool {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}").and_then(|_| out.flush()).is_ok()
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let timeout = Duration::from_secs_f64(cli.timeout);
    match &cli.cmd {
        Cmd::Completions { shell } => {
            args::completions(*shell, &mut std::io::stdout());
            return Ok(ExitCode::SUCCESS);
        }
        Cmd::Man { command } => {
            args::man(command.as_deref(), &mut std::io::stdout())
                .context("writing the man page")?;
            return Ok(ExitCode::SUCCESS);
        }
        _ => {}
    }
    let c = connect(&cli)?;
    match cli.cmd {
        Cmd::Status { json } => {
            if json {
                let raw = client::status::fetch_raw(&c, timeout)?;
                print(&String::from_utf8_lossy(&raw));
            } else {
                print(client::status::text(&client::status::fetch(&c, timeout)?).trim_end());
            }
        }
        Cmd::Top { interval } => {
            client::top::run(&c, Duration::from_secs_f64(interval), timeout)?;
        }
        Cmd::Events { follow, json } => {
            client::events::run(&c, timeout, follow, |e| {
                print(&client::events::line(e, json))
            })?;
        }
        Cmd::Echo { key, json, count } => {
            client::echo::run(&c, &key, count, |v| print(&client::echo::render(v, json)))?;
        }
        Cmd::Hz {
            key,
            window,
            windows,
        } => {
            let w = Duration::from_secs_f64(window);
            client::hz::run(&c, &key, w, windows, |r| {
                print(r);
            })?;
        }
        Cmd::Stop => {
            let ack = client::stop::stop(&c, timeout)?;
            print(&ack.to_string());
            if ack["accepted"] != true {
                eprintln!("ppc stop: {}", ack["message"].as_str().unwrap_or("refused"));
                return Ok(ExitCode::FAILURE);
            }
        }
        Cmd::Completions { .. } | Cmd::Man { .. } => {}
    }
    Ok(ExitCode::SUCCESS)
}

/// The session: the Zenoh flags (client mode unless -m says otherwise), multicast scouting
/// off unless asked, the fleet named.
fn connect(cli: &Cli) -> anyhow::Result<Client> {
    let fleet = cli
        .fleet
        .as_deref()
        .context("which fleet? --fleet NAME or PPC_FLEET (the manifest's run.name)")?;
    let mut z = cli.zenoh.clone();
    // a client of the endpoint it names (the fleet's peers do not connect to it), unless
    // -m or a configuration file says otherwise
    if z.config.is_none() {
        z.mode
            .get_or_insert(node_runtime::zenoh_args::SessionMode::Client);
    }
    if !cli.multicast_scouting {
        z.no_multicast_scouting = true;
    }
    Ok(Client::open(&z, fleet)?)
}
