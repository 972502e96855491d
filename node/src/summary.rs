//! `swarm-node summary`: the swarm summary from reports that `run --report` wrote, for drones started by
//! something other than `launch` (containers, companion computers); `docker/run.sh` prints it.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::report::{DroneReport, Summary};

/// Options of `summary`.
#[derive(Args, Clone, Debug)]
pub struct SummaryArgs {
    /// Folder holding the drones' JSON reports (every `*.json` file in it is read as one).
    pub dir: PathBuf,
    /// Drones started (success needs a report from each).
    #[arg(long)]
    pub agents: usize,
    /// Found share that ends the mission (as given to the drones).
    #[arg(long, default_value_t = 0.8, env = "SWARM_TARGET")]
    pub target: f64,
    /// Print only the JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Reads every report in `args.dir` and summarises them.
pub fn summary(args: &SummaryArgs) -> Result<Summary> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&args.dir)
        .with_context(|| format!("reading {}", args.dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    let mut reports = Vec::new();
    for p in &paths {
        let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
        let r: DroneReport = serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: not a drone report", p.display()))?;
        reports.push(r);
    }
    if reports.len() > args.agents {
        bail!(
            "{} reports in {} but --agents {}",
            reports.len(),
            args.dir.display(),
            args.agents
        );
    }
    reports.sort_by_key(|r| r.id);
    let wall_s = reports
        .iter()
        .map(|r| (r.wait_ms + r.mission_ms) as f64 / 1000.0)
        .fold(0.0, f64::max);
    Ok(crate::launch::summarise(
        args.agents,
        reports,
        args.target,
        wall_s,
    ))
}
