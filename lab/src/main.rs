//! `swarm-lab`: launches swarms of `swarm-node` drones on this machine, injects faults, attacks and
//! measures them.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use swarm_lab::{bench, delay_queue, drone, flood, inject, launch, radio_links, summary};

/// The lab around a peer-to-peer swarm of search drones: launch, chaos, intruders, benchmarks.
///
/// With no command it launches the bundled mission: 4 drones on the thesis's default map with the
/// bundled policy, on loopback.
#[derive(Parser)]
#[command(name = "swarm-lab", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Start N drones as separate processes on free loopback ports (or in network namespaces), wait, and
    /// summarize.
    Launch(Box<launch::LaunchArgs>),
    /// Run one drone as `swarm-node run` does, with in-drone faults (the launcher's `--chaos`).
    Drone(Box<drone::DroneArgs>),
    /// Measure the swarm runtime: parity with the simulator, bytes, latency, CPU, swarm sizes.
    Bench(Box<bench::BenchArgs>),
    /// Publish every kind of bad input into a mission (for testing the drones' defences).
    Inject(Box<inject::InjectArgs>),
    /// Try to exhaust the drones' resources: idle TCP connections, oversized payloads (for tests).
    Flood(Box<flood::FloodArgs>),
    /// Summarize the JSON reports drones wrote with `swarm-node run --report` (e.g. from containers).
    Summary(summary::SummaryArgs),
    /// Delay the packets of netfilter queue 0 (`launch --netns` without sch_netem; needs root).
    #[command(hide = true)]
    DelayQueue(delay_queue::DelayQueueArgs),
    /// Raise and cut the drones' links as they fly in and out of range (`launch --netns --radio-range`;
    /// runs in the hub namespace, needs root).
    #[command(hide = true)]
    RadioLinks(radio_links::RadioLinksArgs),
}

fn print(s: &summary::Summary, json: bool) -> bool {
    if json {
        println!("{}", serde_json::to_string_pretty(s).unwrap_or_default());
    } else {
        summary::print_summary(s);
    }
    s.success
}

/// Prints a launch's summary, then writes its `--report`: the summary is on screen even if the file
/// cannot be written.
fn finish(s: &summary::Summary, a: &launch::LaunchArgs) -> anyhow::Result<bool> {
    let ok = print(s, a.json);
    if let Some(p) = &a.report {
        launch::write_summary(p, s)?;
    }
    Ok(ok)
}

/// The exit code of a failed command; an interrupted launch first prints (and writes) what finished.
fn failed(e: &anyhow::Error, launched: Option<&launch::LaunchArgs>) -> ExitCode {
    if let Some(i) = e.downcast_ref::<launch::Interrupted>() {
        let json = launched.is_some_and(|a| a.json);
        let _ = print(&i.summary, json);
        if let Some(Err(w)) = launched.and_then(|a| {
            a.report
                .as_ref()
                .map(|p| launch::write_summary(p, &i.summary))
        }) {
            eprintln!("error: {w:#}");
        }
        eprintln!("{i}");
        return ExitCode::from(i.exit_code());
    }
    eprintln!("error: {e:#}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    let launched = match &cli.command {
        Some(Cmd::Launch(a)) => Some(a.as_ref().clone()),
        None => Some(launch::LaunchArgs::default_mission()),
        _ => None,
    };
    let result = match cli.command {
        Some(Cmd::Launch(a)) => launch::launch(&a).and_then(|s| finish(&s, &a)),
        Some(Cmd::Drone(a)) => drone::drone(*a).map(|r| r.success),
        Some(Cmd::Bench(a)) => bench::bench(&a).map(|()| true),
        Some(Cmd::Inject(a)) => node::tokio_main(inject::inject(*a)).map(|()| true),
        Some(Cmd::Flood(a)) => node::tokio_main(flood::flood(*a)).map(|()| true),
        Some(Cmd::Summary(a)) => summary::summary(&a).map(|s| print(&s, a.json)),
        Some(Cmd::DelayQueue(a)) => delay_queue::delay_queue(&a).map(|()| true),
        Some(Cmd::RadioLinks(a)) => node::tokio_main(radio_links::radio_links(a)).map(|()| true),
        None => launch::launch(&launch::LaunchArgs::default_mission()).map(|s| print(&s, false)),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => failed(&e, launched.as_ref()),
    }
}
