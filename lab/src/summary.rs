//! The swarm summary: what `launch` prints and writes, built from the drones' reports; and
//! `swarm-lab summary DIR`, the same for reports that `swarm-node run --report` wrote for drones started
//! by something other than `launch` (containers, companion computers): `docker/run.sh` prints it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use coordinator_free::detection::Detection;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::survivor::Survivor;
use node::drone::traffic::{self, Traffic};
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
    /// Payload bytes received per drone per round (the same rounds as `bytes_per_drone_per_tick`).
    #[serde(default)]
    pub bytes_received_per_drone_per_tick: f64,
    /// Per message kind, all drones' traffic, sent and received.
    #[serde(default)]
    pub traffic: Traffic,
    /// Per message kind, the same per drone per round: where the bytes of the two figures above go.
    #[serde(default)]
    pub traffic_per_drone_per_tick: BTreeMap<String, KindRate>,
    /// Moves per drone, by id.
    pub moves: Vec<u32>,
    /// Dropped inputs, all drones.
    pub dropped: DropCounts,
    /// Messages taken under a key zenoh relabelled on the way, all drones.
    #[serde(default)]
    pub relabelled_keys: u64,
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
    /// Operator map updates every drone applied: the minimum over the reports of the updates each
    /// adopted (0 without reports).
    #[serde(default)]
    pub operator_updates: u32,
    /// What each `launch --operator-at` operator printed (its JSON line), or why it failed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub operator_runs: Vec<String>,
    /// `launch --netns --radio-range`: the range in cells (absent: unlimited).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radio_range: Option<f64>,
    /// Links raised or cut during the mission as the drones flew in and out of range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_changes: Option<u64>,
    /// `launch --routers K`: the drones attached to K zenoh routers (absent: one flat peer mesh).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub routers: Option<usize>,
    /// The drones' zenoh mode, from [`zenoh_mode`]: `peer`, `router` (`--zenoh-mode`) or `client` (of
    /// `--routers`); absent when the summary is built from reports alone (`swarm-lab summary`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zenoh_mode: Option<String>,
    /// The routers' CPU, all together, as a share of one core over the launch's wall time (read from
    /// /proc as the drones end; a killed router's does not count).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub router_cpu: Option<f64>,
    /// The slowest drone's start-up: ms from its process start until its expected peers were seen
    /// (its `wait_ms`; absent without reports).
    #[serde(default)]
    pub ready_ms_max: Option<u64>,
    /// Faults injected by `launch --chaos` and what they cost (absent fields: no chaos).
    #[serde(flatten, default)]
    pub chaos: ChaosSummary,
    /// The probability of success and the simulated survivor (docs/model.md section 13).
    #[serde(flatten, default)]
    pub survivor: PosSummary,
    /// Rounds as minutes of flight, and what `--export` wrote.
    #[serde(flatten, default)]
    pub field: crate::field::FieldSummary,
    /// The per-drone reports.
    pub drones: Vec<DroneReport>,
}

/// One message kind's traffic per drone per round.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KindRate {
    /// Messages published.
    pub sent: f64,
    /// Payload bytes published.
    pub sent_bytes: f64,
    /// Messages received.
    pub received: f64,
    /// Payload bytes received.
    pub received_bytes: f64,
}

/// Each kind's traffic divided by `drone_rounds` (the rounds of every drone, summed).
fn per_drone_round(t: &Traffic, drone_rounds: u64) -> BTreeMap<String, KindRate> {
    let d = drone_rounds.max(1) as f64;
    t.iter()
        .map(|(k, v)| {
            let rate = KindRate {
                sent: v.sent as f64 / d,
                sent_bytes: v.sent_bytes as f64 / d,
                received: v.received as f64 / d,
                received_bytes: v.received_bytes as f64 / d,
            };
            (k.clone(), rate)
        })
        .collect()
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
    /// Cells a killed incarnation published last, in the tick `kill -9` may have cut short, that no
    /// survivor holds (not promised, so not in `cells_lost`).
    #[serde(default)]
    pub cells_in_flight_at_kill: usize,
    /// Rounds to target of the same mission without chaos (`--compare`).
    #[serde(default)]
    pub rounds_without_chaos: Option<u32>,
    /// After the partition healed: the slowest drone's ms until it merged a digest or snapshot of every
    /// peer of the other side.
    #[serde(default)]
    pub repair_ms: Option<u64>,
}

/// What the summary says about the search's probability of success and its simulated survivor.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PosSummary {
    /// Final cumulative probability of success (POS): the highest over the drones' final merged maps
    /// (each report's `found`, the POS of its map; at P = 1 the found share). Null without reports.
    #[serde(default)]
    pub pos: Option<f64>,
    /// The simulated survivor's cell, drawn from the heatmap as eval's episode 0 under the mission seed
    /// (`launch` only: `summary DIR` does not know the mission).
    #[serde(default)]
    pub survivor_cell: Option<Cell>,
    /// The mission round after which a pass over the survivor's cell detected them (0: the spawn), each
    /// pass detecting with probability P, rolled as eval rolls; null if no pass did before the drones
    /// stopped. Passes are the reports' own landings, so under `--chaos kill` those of a killed
    /// incarnation (which writes no report) do not count.
    #[serde(default)]
    pub survivor_found_round: Option<u32>,
}

impl PosSummary {
    /// Places the mission's simulated survivor (seeded by `seed`, the mission's) and rolls detection for
    /// every pass the reports flew over its cell, in round order on the swarm's clock.
    pub fn place_survivor(
        &mut self,
        grid: &Grid,
        detection: Detection,
        seed: u64,
        spawn: Cell,
        reports: &[DroneReport],
    ) {
        let survivor = Survivor::draw(grid, detection, seed, 0);
        let cell = survivor.cell;
        let t0 = reports.iter().filter_map(|r| r.first_tick).min();
        let mut rounds: Vec<u32> = reports
            .iter()
            .flat_map(|r| &r.passes)
            .filter(|&&(c, _)| c as usize == cell)
            .filter_map(|&(_, tick)| t0.map(|t0| (tick.saturating_sub(t0) + 1) as u32))
            .collect();
        // The spawn counts one pass before the first round, as in the simulator.
        if grid.contains(spawn) && grid.index(spawn) == cell {
            rounds.push(0);
        }
        self.survivor_cell = Some(grid.cell(cell));
        self.survivor_found_round = survivor.found_round(&rounds);
    }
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
    let received: u64 = reports.iter().map(|r| r.bytes_received).sum();
    let traffic = traffic::total(reports.iter().map(|r| &r.traffic));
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
        bytes_received_per_drone_per_tick: received as f64 / drone_rounds.max(1) as f64,
        traffic_per_drone_per_tick: per_drone_round(&traffic, drone_rounds),
        traffic,
        moves: reports.iter().map(|r| r.moves).collect(),
        dropped,
        relabelled_keys: reports.iter().map(|r| r.relabelled_keys).sum(),
        latency_p50_ms: percentile(&lat, 50.0),
        latency_p99_ms: percentile(&lat, 99.0),
        cpu_per_drone: (!cpu.is_empty()).then(|| cpu.iter().sum::<f64>() / cpu.len() as f64),
        peak_rss_kib_max: reports.iter().filter_map(|r| r.peak_rss_kib).max(),
        wall_s,
        operator_updates: operator_updates(&reports),
        operator_runs: Vec::new(),
        radio_range: None,
        link_changes: None,
        routers: None,
        zenoh_mode: None,
        router_cpu: None,
        ready_ms_max: reports.iter().map(|r| r.wait_ms).max(),
        chaos: Default::default(),
        survivor: PosSummary {
            pos: reports.iter().map(|r| r.found).reduce(f64::max),
            ..Default::default()
        },
        field: Default::default(),
        drones: reports,
    }
}

/// The zenoh mode a launch's drones ran in: `client` with `--routers` (each drone a client of the
/// ground-station routers, whatever `--zenoh-mode` says), else `--zenoh-mode`'s `peer` or `router`.
pub fn zenoh_mode(
    routers: Option<usize>,
    mode: node::drone::zenoh_mode::ZenohMode,
) -> &'static str {
    if routers.is_some() {
        "client"
    } else {
        mode.name()
    }
}

/// The operator's updates every drone applied: the fewest any reporting drone adopted.
pub fn operator_updates(reports: &[DroneReport]) -> u32 {
    reports
        .iter()
        .map(|r| r.operator.updates)
        .min()
        .unwrap_or(0)
}

/// Prints the payload bytes per drone per tick, sent and received, in all and per message kind.
fn print_traffic(s: &Summary) {
    let kinds: Vec<String> = s
        .traffic_per_drone_per_tick
        .iter()
        .map(|(k, r)| format!("{k} {:.0}/{:.0}", r.sent_bytes, r.received_bytes))
        .collect();
    println!(
        "bytes per drone per tick, sent/received: all {:.0}/{:.0}; {}",
        s.bytes_per_drone_per_tick,
        s.bytes_received_per_drone_per_tick,
        kinds.join(", ")
    );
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
        "sent {} messages, {} bytes ({:.1} bytes per drone per tick); dropped inputs {}; keys relabelled by zenoh {}",
        s.messages,
        s.bytes,
        s.bytes_per_drone_per_tick,
        s.dropped.total(),
        s.relabelled_keys
    );
    print_traffic(s);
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
    print_survivor(&s.survivor);
    println!(
        "topology: {}; slowest drone ready after {} ms",
        s.routers
            .map_or("flat peer mesh".into(), |k| format!("{k} zenoh routers")),
        s.ready_ms_max.map_or("-".into(), |m| m.to_string())
    );
    if s.operator_updates > 0 || !s.operator_runs.is_empty() {
        println!(
            "operator updates applied by every drone: {}",
            s.operator_updates
        );
        for r in &s.operator_runs {
            println!("operator: {r}");
        }
    }
    if let Some(r) = s.radio_range {
        let changes = s.link_changes.map_or("-".into(), |n| n.to_string());
        println!("radio range {r} cells: {changes} links raised or cut");
    }
    if let Some(spec) = &s.chaos.chaos {
        let c = &s.chaos;
        println!("chaos {spec}: {}", c.faults_applied.join("; "));
        if !c.faults_not_applied.is_empty() {
            println!("chaos not applied: {}", c.faults_not_applied.join("; "));
        }
        println!(
            "drones lost {}, cells searched by drones that died {}, cells lost {} (+{} in flight at a kill), rounds to target without chaos {}{}",
            c.drones_lost,
            c.cells_by_dead,
            c.cells_lost,
            c.cells_in_flight_at_kill,
            c.rounds_without_chaos
                .map_or("- (--compare)".into(), |r| r.to_string()),
            c.repair_ms.map_or(String::new(), |r| format!(
                ", repair after the partition healed {r} ms"
            )),
        );
    }
}

/// The POS line: final POS, and where the simulated survivor was and when a pass found them.
fn print_survivor(p: &PosSummary) {
    let pos = p.pos.map_or("-".into(), |v| format!("{:.1}%", v * 100.0));
    let survivor = match (p.survivor_cell, p.survivor_found_round) {
        (None, _) => String::new(),
        (Some(c), Some(r)) => format!("; simulated survivor at {c}: found after round {r}"),
        (Some(c), None) => format!("; simulated survivor at {c}: not found"),
    };
    println!("probability of success (POS) {pos}{survivor}");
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
    fn the_summary_records_the_zenoh_mode() {
        use node::drone::zenoh_mode::ZenohMode;
        assert_eq!(zenoh_mode(None, ZenohMode::Peer), "peer");
        assert_eq!(zenoh_mode(None, ZenohMode::Router), "router");
        assert_eq!(zenoh_mode(Some(2), ZenohMode::Peer), "client");
        let mut s = summarize(1, Vec::new(), 0.8, 1.0);
        let json = |s: &Summary| serde_json::to_value(s).expect("JSON");
        assert!(
            json(&s).get("zenoh_mode").is_none(),
            "unknown from reports alone"
        );
        s.zenoh_mode = Some(zenoh_mode(None, ZenohMode::Router).into());
        assert_eq!(json(&s)["zenoh_mode"], "router");
        let back: Summary = serde_json::from_value(json(&s)).expect("read back");
        assert_eq!(back.zenoh_mode.as_deref(), Some("router"));
    }

    #[test]
    fn traffic_is_summed_by_kind_and_divided_by_the_drones_rounds() {
        let mut r = vec![
            report(0, Some(5), None, false),
            report(1, Some(5), None, false),
        ];
        for (i, d) in r.iter_mut().enumerate() {
            d.bytes_received = 1000 * (i as u64 + 1);
            traffic::count_sent(&mut d.traffic, "state", 30);
            traffic::count_received(&mut d.traffic, "digest", 2000);
        }
        let s = summarize(2, r, 0.8, 1.0);
        // Two drones of 50 rounds each: 100 drone-rounds.
        assert_eq!(s.bytes_received_per_drone_per_tick, 30.0);
        assert_eq!(s.traffic["state"].sent_bytes, 60);
        let digest = s.traffic_per_drone_per_tick["digest"];
        assert_eq!((digest.received, digest.received_bytes), (0.02, 40.0));
        assert_eq!(digest.sent, 0.0);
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
    fn the_survivor_is_found_by_a_pass_on_the_swarm_clock() {
        // All the weight on cell 1: the survivor lies there. Drone 1 started a tick later than drone 0.
        let g = Grid::new(3, 1, vec![0.0, 1.0, 0.0]).expect("grid");
        let mut r = vec![
            report(0, None, Some((1000, 1000)), false),
            report(1, None, Some((1001, 1001)), false),
        ];
        r[0].passes = vec![(2, 1000), (1, 1004), (2, 1005)];
        r[1].passes = vec![(1, 1002)];
        r[1].found = 0.5;
        let spawn = Cell::new(0, 0);
        let mut s = summarize(2, r.clone(), 0.8, 1.0).survivor;
        assert_eq!(s.pos, Some(1.0), "the best merged map's POS");
        assert_eq!((s.survivor_cell, s.survivor_found_round), (None, None));
        // P = 1: the first pass over it, drone 1's in round 3 of the swarm's clock, finds them.
        s.place_survivor(&g, Detection::CERTAIN, 9, spawn, &r);
        assert_eq!(s.survivor_cell, Some(Cell::new(1, 0)));
        assert_eq!(s.survivor_found_round, Some(3));
        // Below P = 1 one of the passes (rounds 3 and 5) finds them, or none; over many seeds all three.
        let half = Detection::new(0.5).expect("pod");
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..64 {
            s.place_survivor(&g, half, seed, spawn, &r);
            seen.insert(s.survivor_found_round);
        }
        assert_eq!(seen, [None, Some(3), Some(5)].into_iter().collect());
        // A survivor at the spawn is found before the first round at P = 1.
        let home = Grid::new(3, 1, vec![1.0, 0.0, 0.0]).expect("grid");
        s.place_survivor(&home, Detection::CERTAIN, 9, spawn, &r);
        assert_eq!(s.survivor_found_round, Some(0));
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
