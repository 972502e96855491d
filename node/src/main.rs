//! `swarm-node`: one search drone per process over Zenoh, peer to peer, no central node.

mod bench;
mod chaos;
mod delayq;
mod inject;
mod keys;
mod launch;
mod mission;
mod netns;
mod report;
mod run;
mod secure;
mod summary;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use tracing_subscriber::EnvFilter;

/// A peer-to-peer runtime for drone swarms searching for missing people.
///
/// With no command it launches the bundled mission: 4 drones on the thesis's default map with the
/// bundled policy, on loopback.
#[derive(Parser)]
#[command(name = "swarm-node", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one drone: wait for the expected peers, search until the merged map reaches the target.
    Run(Box<run::RunArgs>),
    /// Start N drones as separate processes on free loopback ports (or in network namespaces), wait, and
    /// summarise.
    Launch(Box<launch::LaunchArgs>),
    /// Measure the swarm runtime: parity with the simulator, bytes, latency, CPU, swarm sizes.
    Bench(bench::BenchArgs),
    /// Publish every kind of bad input into a mission (for testing the drones' defences).
    #[command(hide = true)]
    Inject(Box<inject::InjectArgs>),
    /// Create a mission CA and credentials for N drones and the observer (for `--secure DIR`).
    Keys(keys::KeysArgs),
    /// Delay the packets of netfilter queue 0 (`launch --netns` without sch_netem; needs root).
    #[command(hide = true)]
    DelayQueue(delayq::DelayQueueArgs),
    /// Summarise the JSON reports drones wrote with `run --report` (e.g. from containers).
    Summary(summary::SummaryArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Logs go to stderr (stdout carries summaries); RUST_LOG overrides the default level.
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .init();
    let result = match cli.command {
        Some(Cmd::Run(a)) => tokio_main(async move {
            // Every log line of the drone names it, so the logs of a launch's drones can be told apart.
            use tracing::Instrument;
            let span = tracing::info_span!("drone", id = a.id);
            run::run(*a).instrument(span).await.map(|r| r.success)
        }),
        Some(Cmd::Launch(a)) => launch::launch(&a).map(|s| {
            if a.json {
                println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
            } else {
                launch::print_summary(&s);
            }
            s.success
        }),
        Some(Cmd::Bench(a)) => bench::bench(&a).map(|()| true),
        Some(Cmd::Inject(a)) => tokio_main(async move { inject::inject(*a).await.map(|()| true) }),
        Some(Cmd::Keys(a)) => keys::keys(&a).map(|r| {
            keys::print_keys(&a, &r);
            true
        }),
        Some(Cmd::DelayQueue(a)) => delayq::delay_queue(&a).map(|()| true),
        Some(Cmd::Summary(a)) => summary::summary(&a).map(|s| {
            if a.json {
                println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
            } else {
                launch::print_summary(&s);
            }
            s.success
        }),
        None => {
            let a = launch::LaunchArgs::default_mission();
            launch::launch(&a).map(|s| {
                launch::print_summary(&s);
                s.success
            })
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

/// Runs a future on a small tokio runtime (a drone needs little: one worker thread keeps CPU low).
fn tokio_main<F: std::future::Future<Output = anyhow::Result<bool>>>(f: F) -> anyhow::Result<bool> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?
        .block_on(f)
}
