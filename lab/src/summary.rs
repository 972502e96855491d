//! The swarm summary: what `launch` prints and writes, built from the drones' reports; and
//! `swarm-lab summary DIR`, the same for reports that `swarm-node run --report` wrote for drones started
//! by something other than `launch` (containers, companion computers): `docker/run.sh` prints it.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use node::drone::{DroneReport, DropCounts};
use serde::{Deserialize, Serialize};

/// What `launch` prints and writes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Every drone reported success and every merged map reached the target.
    pub success: bool,
    /// Lowest found share over the drones' merged maps at the end.
    pub found: f64,
    /// Mission rounds from the common start (the earliest first tick of any drone, on the shared wall
    /// clock) until the first drone's merged map showed the target. Restarts and hangs cannot lower it.
    /// Reports without tick numbers: the fastest own count among drones that ran the whole mission.
    pub rounds_to_target: Option<u32>,
    /// Same, until the last reporting drone's merged map showed the target.
    pub rounds_to_target_max: Option<u32>,
    /// Drones started.
    pub agents: usize,
    /// Drones whose final report was read (those stopped by the round cap or their deadline too).
    pub alive_at_end: usize,
    /// Every drone's final merged map (searched set and counters) was identical.
    pub maps_identical: bool,
    /// Every drone's final searched set was identical.
    pub searched_identical: bool,
    /// Messages published, all drones.
    pub messages: u64,
    /// Payload bytes published, all drones.
    pub bytes: u64,
    /// Payload bytes per drone per round.
    pub bytes_per_drone_per_tick: f64,
    /// Moves per drone, by id.
    pub moves: Vec<u32>,
    /// Dropped inputs, all drones.
    pub dropped: DropCounts,
    /// Propagation latency (published at one drone -> merged at every other), ms: p50.
    pub latency_p50_ms: Option<f64>,
    /// Same, p99.
    pub latency_p99_ms: Option<f64>,
    /// Mean CPU per drone, as a share of one core over the mission.
    pub cpu_per_drone: Option<f64>,
    /// Highest peak resident memory of any drone, KiB (reports without it do not count).
    #[serde(default)]
    pub peak_rss_kib_max: Option<u64>,
    /// Wall-clock seconds from start to the last exit.
    pub wall_s: f64,
    /// Faults injected by `launch --chaos` and what they cost (absent fields: no chaos).
    #[serde(flatten, default)]
    pub chaos: ChaosSummary,
    /// Rounds as minutes of flight, and what `--export` wrote.
    #[serde(flatten, default)]
    pub field: crate::field::FieldSummary,
    /// The per-drone reports.
    pub drones: Vec<DroneReport>,
}

/// What the chaos run adds to the launch summary (all zero or absent without `--chaos`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ChaosSummary {
    /// The `--chaos` spec, if any.
    #[serde(default)]
    pub chaos: Option<String>,
    /// The faults as applied: `round R: kill drone 3`, ...
    #[serde(default)]
    pub faults_applied: Vec<String>,
    /// The faults that never acted (`kill:2@40: not applied (mission ended at round 36)`): not counted
    /// against the mission.
    #[serde(default)]
    pub faults_not_applied: Vec<String>,
    /// Drones killed and not restarted.
    #[serde(default)]
    pub drones_lost: usize,
    /// Distinct cells published as searched by drone incarnations that were killed.
    #[serde(default)]
    pub cells_by_dead: usize,
    /// Cells published as searched by any incarnation but missing from a survivor's final map (the worst
    /// survivor): must be 0.
    #[serde(default)]
    pub cells_lost: usize,
    /// Rounds to target of the same mission without chaos (`--compare`).
    #[serde(default)]
    pub rounds_without_chaos: Option<u32>,
    /// After the partition healed: the slowest drone's ms until it merged a digest or snapshot of every
    /// peer of the other side.
    #[serde(default)]
    pub repair_ms: Option<u64>,
}

/// Percentile (0..=100) of sorted values, nearest rank.
pub(crate) fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted.get(rank.clamp(1, sorted.len()) - 1).copied()
}

/// Propagation latencies, ms: for each searched delta, publish at its sender -> merged at the last of the
/// other drones (only deltas every other drone merged count).
pub(crate) fn latencies(reports: &[DroneReport]) -> Vec<f64> {
    use std::collections::HashMap;
    let mut merged: HashMap<(u16, u32), (u64, usize)> = HashMap::new();
    for r in reports {
        for &(sender, seq, t) in &r.merged_at {
            let e = merged.entry((sender, seq)).or_insert((0, 0));
            e.0 = e.0.max(t);
            e.1 += 1;
        }
    }
    let mut out = Vec::new();
    for r in reports {
        for &(seq, sent) in &r.sent_at {
            if let Some(&(last, n)) = merged.get(&(r.id, seq))
                && n + 1 == reports.len()
            {
                out.push(last.saturating_sub(sent) as f64 / 1000.0);
            }
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

/// Rounds to target, first and last drone, on the swarm's common clock: ticks from the earliest first
/// tick. A restarted drone's or a hung drone's own round count is lower than the mission's, so own counts
/// serve only for reports without tick numbers, and then only of drones that ran the whole mission
/// (neither joined late nor rejoined after a hang).
pub fn swarm_rounds(reports: &[DroneReport]) -> (Option<u32>, Option<u32>) {
    let t0 = reports.iter().filter_map(|r| r.first_tick).min();
    let all_ticked = reports
        .iter()
        .all(|r| r.rounds_to_target.is_none() || r.reached_tick.is_some());
    let rounds: Vec<u32> = match t0 {
        Some(t0) if all_ticked => reports
            .iter()
            .filter_map(|r| r.reached_tick)
            .map(|t| (t.saturating_sub(t0) + 1) as u32)
            .collect(),
        _ => reports
            .iter()
            .filter(|r| !r.late_join && r.rejoins == 0)
            .filter_map(|r| r.rounds_to_target)
            .collect(),
    };
    (rounds.iter().copied().min(), rounds.iter().copied().max())
}

/// Builds the summary from the drones' reports.
pub fn summarize(agents: usize, reports: Vec<DroneReport>, target: f64, wall_s: f64) -> Summary {
    let alive = reports.len();
    let (rounds_to_target, rounds_to_target_max) = swarm_rounds(&reports);
    let success = alive == agents && reports.iter().all(|r| r.success && r.found >= target);
    let same = |f: fn(&DroneReport) -> &String| {
        reports
            .first()
            .is_some_and(|a| reports.iter().all(|r| f(r) == f(a)))
    };
    let maps_identical = alive == agents && same(|r| &r.map_hash);
    let searched_identical = alive == agents && same(|r| &r.searched_hash);
    let messages = reports.iter().map(|r| r.messages_sent).sum();
    let bytes: u64 = reports.iter().map(|r| r.bytes_sent).sum();
    let drone_rounds: u64 = reports.iter().map(|r| r.rounds.max(1) as u64).sum();
    let mut dropped = DropCounts::default();
    for r in &reports {
        dropped.add(&r.dropped);
    }
    let lat = latencies(&reports);
    let cpu: Vec<f64> = reports
        .iter()
        .filter_map(|r| {
            let total = r.wait_ms + r.mission_ms;
            r.cpu_ms
                .filter(|_| total > 0)
                .map(|c| c as f64 / total as f64)
        })
        .collect();
    Summary {
        success,
        found: reports
            .iter()
            .map(|r| r.found)
            .reduce(f64::min)
            .unwrap_or(0.0),
        rounds_to_target,
        rounds_to_target_max,
        agents,
        alive_at_end: alive,
        maps_identical,
        searched_identical,
        messages,
        bytes,
        bytes_per_drone_per_tick: bytes as f64 / drone_rounds.max(1) as f64,
        moves: reports.iter().map(|r| r.moves).collect(),
        dropped,
        latency_p50_ms: percentile(&lat, 50.0),
        latency_p99_ms: percentile(&lat, 99.0),
        cpu_per_drone: (!cpu.is_empty()).then(|| cpu.iter().sum::<f64>() / cpu.len() as f64),
        peak_rss_kib_max: reports.iter().filter_map(|r| r.peak_rss_kib).max(),
        wall_s,
        chaos: Default::default(),
        field: Default::default(),
        drones: reports,
    }
}

/// Prints a human-readable summary.
pub fn print_summary(s: &Summary) {
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    println!(
        "mission {}: {} drones ({} reported), found {:.1}%, rounds to target {} (last drone {})",
        if s.success { "succeeded" } else { "FAILED" },
        s.agents,
        s.alive_at_end,
        s.found * 100.0,
        s.rounds_to_target.map_or("-".into(), |r| r.to_string()),
        s.rounds_to_target_max.map_or("-".into(), |r| r.to_string()),
    );
    match (&s.field.minutes_note, s.field.minutes_to_target) {
        (Some(note), _) => println!("{note}"),
        (None, Some(m)) => println!(
            "minutes to target {m:.1} (last drone {}), {} s per round",
            s.field
                .minutes_to_target_max
                .map_or("-".into(), |v| format!("{v:.1}")),
            opt(s.field.minutes_per_round.map(|v| v * 60.0))
        ),
        _ => {}
    }
    if !s.field.exported.is_empty() {
        println!("exported {}", s.field.exported.join(", "));
    }
    let moves: Vec<String> = s.moves.iter().map(u32::to_string).collect();
    let moves = if moves.is_empty() {
        "-".to_string()
    } else {
        moves.join(" ")
    };
    println!("moves per drone: {moves}");
    println!(
        "sent {} messages, {} bytes ({:.1} bytes per drone per tick); dropped inputs {}",
        s.messages,
        s.bytes,
        s.bytes_per_drone_per_tick,
        s.dropped.total()
    );
    println!(
        "propagation latency p50 {} ms, p99 {} ms; CPU per drone {}% of a core; wall {:.1} s",
        opt(s.latency_p50_ms),
        opt(s.latency_p99_ms),
        opt(s.cpu_per_drone.map(|c| c * 100.0)),
        s.wall_s
    );
    println!(
        "final maps identical: {} (searched sets identical: {}); peak memory of the worst drone {}",
        s.maps_identical,
        s.searched_identical,
        s.peak_rss_kib_max
            .map_or("-".into(), |k| format!("{:.1} MiB", k as f64 / 1024.0))
    );
    if let Some(spec) = &s.chaos.chaos {
        let c = &s.chaos;
        println!("chaos {spec}: {}", c.faults_applied.join("; "));
        if !c.faults_not_applied.is_empty() {
            println!("chaos not applied: {}", c.faults_not_applied.join("; "));
        }
        println!(
            "drones lost {}, cells searched by drones that died {}, cells lost {}, rounds to target without chaos {}{}",
            c.drones_lost,
            c.cells_by_dead,
            c.cells_lost,
            c.rounds_without_chaos
                .map_or("- (--compare)".into(), |r| r.to_string()),
            c.repair_ms.map_or(String::new(), |r| format!(
                ", repair after the partition healed {r} ms"
            )),
        );
    }
}

fn agents(s: &str) -> Result<usize, String> {
    node::drone::args::bounded(s, 1, u64::from(u16::MAX), "drones").map(|n| n as usize)
}

/// Options of `summary`.
#[derive(Args, Clone, Debug)]
pub struct SummaryArgs {
    /// Folder holding the drones' JSON reports (every `*.json` file in it is read as one).
    pub dir: PathBuf,
    /// Drones started (success needs a report from each).
    #[arg(long, value_parser = agents)]
    pub agents: usize,
    /// Found share that ends the mission (as given to the drones).
    #[arg(long, default_value_t = 0.8, env = "SWARM_TARGET", value_parser = share)]
    pub target: f64,
    /// Print only the JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// A share within (0, 1], as the drones' `--target`.
fn share(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("{s:?} is not a share within (0, 1]")),
    }
}

/// Reads every report in `args.dir` and summarizes them.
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
    Ok(summarize(args.agents, reports, args.target, wall_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_flags_are_bounded() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            summary: SummaryArgs,
        }
        for bad in [
            &["--agents", "0"][..],
            &["--agents", "65536"],
            &["--target", "nan"],
            &["--target", "0"],
            &["--target", "1.5"],
        ] {
            let args = ["x", "dir", "--agents", "2"].iter().chain(bad);
            let e = Cli::try_parse_from(args)
                .err()
                .unwrap_or_else(|| panic!("{bad:?} accepted"));
            assert_eq!(e.exit_code(), 2, "{bad:?}");
        }
        let ok = Cli::try_parse_from(["x", "dir", "--agents", "2", "--target", "1"]).expect("ok");
        assert_eq!((ok.summary.agents, ok.summary.target), (2, 1.0));
    }

    #[test]
    fn a_drone_that_reported_failure_fails_the_mission() {
        let mut r = vec![
            report(0, Some(40), None, false),
            report(1, Some(41), None, false),
        ];
        assert!(summarize(2, r.clone(), 0.8, 1.0).success);
        r[1].success = false;
        let s = summarize(2, r, 0.8, 1.0);
        assert!(!s.success);
        assert_eq!(s.alive_at_end, 2, "its report still counts");
    }

    #[test]
    fn the_peak_memory_is_the_worst_drones() {
        let mut r = vec![
            report(0, Some(40), None, false),
            report(1, Some(41), None, false),
            report(2, Some(41), None, false),
        ];
        assert_eq!(summarize(3, r.clone(), 0.8, 1.0).peak_rss_kib_max, None);
        r[0].peak_rss_kib = Some(22_000);
        r[1].peak_rss_kib = Some(87_000);
        assert_eq!(summarize(3, r, 0.8, 1.0).peak_rss_kib_max, Some(87_000));
    }

    #[test]
    fn percentiles_use_the_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(50.0));
        assert_eq!(percentile(&v, 99.0), Some(99.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&[], 50.0), None);
    }

    fn report(id: u16, own: Option<u32>, ticks: Option<(u64, u64)>, late: bool) -> DroneReport {
        let mut v = serde_json::json!({
            "id": id, "incarnation": 1, "mission": "0", "success": true, "found": 1.0, "rounds": 50,
            "rounds_to_target": own, "moves": 1, "searched_cells": 1, "searched_hash": "0",
            "map_hash": "0", "landings": [], "messages_sent": 0, "bytes_sent": 0,
            "messages_received": 0, "bytes_received": 0, "dropped": DropCounts::default(),
            "late_join": late, "snapshot_replies": 0, "peers_seen": 0, "peers_live_at_end": 0,
            "wait_ms": 0, "mission_ms": 0, "cpu_ms": null, "sent_at": [], "merged_at": [],
        });
        if let Some((first, reached)) = ticks {
            v["first_tick"] = first.into();
            v["reached_tick"] = reached.into();
        }
        serde_json::from_value(v).expect("a report")
    }

    #[test]
    fn rounds_to_target_count_on_the_swarm_clock() {
        // Drone 2 restarted at tick 1030 and reached the target 13 of its own rounds later: the swarm
        // reached it at round 40 (drone 0), the last drone at round 43, not at round 13.
        let r = vec![
            report(0, Some(40), Some((1000, 1039)), false),
            report(1, Some(41), Some((1000, 1041)), false),
            report(2, Some(13), Some((1030, 1042)), true),
        ];
        assert_eq!(swarm_rounds(&r), (Some(40), Some(43)));
        let r = vec![
            report(0, Some(40), Some((1000, 1039)), false),
            report(1, Some(42), Some((1000, 1041)), false),
        ];
        assert_eq!(swarm_rounds(&r), (Some(40), Some(42)));
        // Old reports without ticks: only drones that ran the whole mission count.
        let r = vec![
            report(0, Some(40), None, false),
            report(1, Some(44), None, false),
            report(2, Some(5), None, true),
        ];
        assert_eq!(swarm_rounds(&r), (Some(40), Some(44)));
        assert_eq!(swarm_rounds(&[]), (None, None));
    }
}
