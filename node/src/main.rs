//! `swarm-node`: one search drone per process over Zenoh, peer to peer, no central node.

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use node::{drone, faults::NoFaults, keys};

/// One search drone of a peer-to-peer swarm looking for missing people.
///
/// To start a whole swarm on this machine (4 drones, the bundled mission), run
/// `swarm-lab launch` (`cargo run --release --bin swarm-lab -- launch`).
#[derive(Parser)]
#[command(name = "swarm-node", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one drone: wait for the expected peers, search until the merged map reaches the target.
    Run(Box<drone::RunArgs>),
    /// Create a mission CA and credentials for N drones, the observer, the operator and the routers
    /// (`--secure DIR`).
    Keys(keys::KeysArgs),
    /// Re-task a running mission: publish a map update (clues or a new heatmap) until every live drone
    /// plans on it; exit 0 once they all do, 1 at the timeout.
    Operator(Box<node::operator::OperatorArgs>),
    /// Run a zenoh router (zenoh's own, in router mode) that drones attach to with `run --client`,
    /// linked to other routers; runs until SIGTERM or SIGINT (docs/scale.md).
    Router(Box<node::router::RouterArgs>),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    let result = match cli.command {
        Some(Cmd::Run(a)) => node::fly(*a, Box::new(NoFaults)).map(|r| r.success),
        Some(Cmd::Operator(a)) => node::operator::operate(*a),
        Some(Cmd::Router(a)) => node::router::route(&a),
        Some(Cmd::Keys(a)) => keys::keys(&a).map(|r| {
            keys::print_keys(&a, &r);
            true
        }),
        None => {
            let _ = Cli::command().print_long_help();
            println!(
                "\nA drone alone does not fly a mission: `swarm-lab launch` starts a swarm of them."
            );
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
