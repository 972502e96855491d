//! `swarm-node launch`: starts N `run` processes on free loopback ports (or, with `--netns`, each in its
//! own network namespace: `crate::netns`) and watches them.
//!
//! The launcher only starts and watches processes and reads their reports when they end; no mission data
//! passes through it while they fly.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::mission::MissionArgs;
use crate::report::{DroneReport, DropCounts, Summary};
use crate::run::write_json;

/// The zenoh runtime setting from the notes that cuts each process to ~3 threads.
pub const ZENOH_RUNTIME: &str = "(rx:(handover:app),tx:(handover:app),acc:(handover:app),net:(handover:app),app:(worker_threads:1,max_blocking_threads:2))";

/// Options of `launch`.
#[derive(Args, Clone, Debug)]
pub struct LaunchArgs {
    /// Number of drones.
    #[arg(long, default_value_t = 4)]
    pub agents: usize,
    /// The mission.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Milliseconds per tick.
    #[arg(long, default_value_t = 100)]
    pub tick_ms: u64,
    /// Kill every drone after this many seconds.
    #[arg(long, default_value_t = 300)]
    pub timeout_s: u64,
    /// Write the summary JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Keep the per-drone reports in this directory (default: a temporary one, removed afterwards).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Print only the JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    /// Inject faults, comma-separated (rounds count from the first tick):
    /// `kill:N@R` kill -9 N drones at round R; `stop:N@A-B` SIGSTOP N drones at round A, SIGCONT at B;
    /// `restart:N@R` start N killed drones again under the same id (a new incarnation);
    /// `partition:0-3|4-7@A-B` the two groups cannot hear each other from round A to B;
    /// `loss:P%` P% of the messages between drones are lost;
    /// `delay:MS` or `delay:MS~JITTER` messages arrive MS ms late (plus a seeded 0..JITTER ms).
    /// Kill, stop and restart are always real signals and processes. Without --netns, partition, loss
    /// and delay are simulated inside each receiving node (it drops or holds the samples itself; the
    /// links stay up). With --netns they are real kernel faults on the drones' links: loss by nftables,
    /// delay by tc netem (where the kernel lacks sch_netem: an NFQUEUE rule and a helper that holds
    /// each packet in the kernel for the delay; `faults_applied` says which), partition by blackhole
    /// routes, healed at round B.
    /// Example: kill:2@40,stop:1@30-60,restart:1@80,partition:0-3|4-7@50-90,loss:10%,delay:30~10
    #[arg(long, value_name = "SPEC", verbatim_doc_comment)]
    pub chaos: Option<crate::chaos::Chaos>,
    /// Seed of the chaos choices (which drones, which messages); default: the mission's --seed.
    #[arg(long)]
    pub chaos_seed: Option<u64>,
    /// With --chaos, first run the same mission without chaos and report its rounds to target.
    #[arg(long)]
    pub compare: bool,
    /// Secure mode: every drone talks mutual TLS with its credential from DIR (`swarm-node keys --out DIR
    /// --agents N`) and accepts only what each peer's credential allows.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Run every drone in its own network namespace (needs root and iproute2): drone i listens on
    /// tcp/10.201.0.(i+10):7447 on a veth linked to a bridge in a hub namespace `swarm<pid>-hub`; no
    /// route leaves these namespaces and the host's own network is not touched. Makes the partition,
    /// loss and delay chaos faults real. Every namespace is removed on exit, on error and on
    /// Ctrl-C; ones left by a launcher killed with -9 are removed by the next --netns launch.
    #[arg(long, verbatim_doc_comment)]
    pub netns: bool,
}

/// Child processes killed when dropped, so no drone outlives a failed launcher or test.
pub struct Children(pub Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `n` free loopback TCP ports, held open together so they are distinct, then released for the children.
pub fn free_ports(n: usize) -> Result<Vec<u16>> {
    let listeners: Vec<std::net::TcpListener> = (0..n)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0"))
        .collect::<std::io::Result<_>>()
        .context("finding free loopback ports")?;
    listeners
        .iter()
        .map(|l| Ok(l.local_addr()?.port()))
        .collect()
}

/// The loopback endpoints of a launch: one free port each.
pub fn loopback_endpoints(ports: &[u16]) -> Vec<String> {
    ports.iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect()
}

/// The `run` arguments of drone `id` of a launch whose drones listen on `endpoints`.
pub fn run_args(
    id: usize,
    endpoints: &[String],
    mission: &MissionArgs,
    tick_ms: u64,
    report: &Path,
    max_seconds: u64,
) -> Vec<String> {
    // Two seed peers; gossip builds the rest of the mesh.
    let seeds: Vec<String> = endpoints
        .iter()
        .take(2)
        .enumerate()
        .filter(|&(i, _)| i != id)
        .map(|(_, e)| e.clone())
        .collect();
    let mut a = vec![
        "run".to_string(),
        "--id".into(),
        id.to_string(),
        "--listen".into(),
        endpoints[id].clone(),
        "--agents-expected".into(),
        endpoints.len().to_string(),
        "--tick-ms".into(),
        tick_ms.to_string(),
        "--report".into(),
        report.display().to_string(),
        "--max-seconds".into(),
        max_seconds.to_string(),
    ];
    if !seeds.is_empty() {
        a.push("--connect".into());
        a.push(seeds.join(","));
    }
    a.extend(mission.to_args());
    a
}

/// Percentile (0..=100) of sorted values, nearest rank.
fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted.get(rank.clamp(1, sorted.len()) - 1).copied()
}

/// Propagation latencies, ms: for each searched delta, publish at its sender -> merged at the last of the
/// other drones (only deltas every other drone merged count).
fn latencies(reports: &[DroneReport]) -> Vec<f64> {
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
pub fn summarise(agents: usize, reports: Vec<DroneReport>, target: f64, wall_s: f64) -> Summary {
    let alive = reports.len();
    let (rounds_to_target, rounds_to_target_max) = swarm_rounds(&reports);
    let success = alive == agents && reports.iter().all(|r| r.found >= target);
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
        wall_s,
        chaos: Default::default(),
        drones: reports,
    }
}

/// Starts the drones, waits for them and summarises.
pub fn launch(args: &LaunchArgs) -> Result<Summary> {
    if args.agents == 0 {
        bail!("--agents must be at least 1");
    }
    // Check the mission here once, so a bad file fails before N processes start.
    let mission = args.mission.load()?;
    if let Some(dir) = &args.secure {
        let last = u16::try_from(args.agents - 1).context("--agents is too large")?;
        crate::secure::Credentials::load(dir, crate::secure::Role::Drone(last))?;
    }
    let rounds_without_chaos = match (&args.chaos, args.compare) {
        (Some(_), true) => {
            let clean = LaunchArgs {
                chaos: None,
                compare: false,
                report: None,
                dir: None,
                ..args.clone()
            };
            launch(&clean)?.rounds_to_target
        }
        _ => None,
    };
    let exe = std::env::current_exe().context("locating the swarm-node binary")?;
    let (dir, temporary) = match &args.dir {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!(
                "swarm-launch-{}-{}",
                std::process::id(),
                crate::run::wall_us()
            )),
            true,
        ),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    // Declared before the children, so it is dropped (namespaces deleted) after they are killed.
    let mut net = match args.netns {
        true => {
            crate::netns::cleanup_on_signal()?;
            Some(crate::netns::Netns::create(args.agents)?)
        }
        false => None,
    };
    let endpoints: Vec<String> = match &net {
        Some(n) => (0..args.agents).map(|i| n.plan.endpoint(i)).collect(),
        None => loopback_endpoints(&free_ports(args.agents)?),
    };
    // Secure drones speak TLS on the same addresses (listen, seeds and the observer's endpoint alike).
    let endpoints: Vec<String> = match &args.secure {
        Some(_) => endpoints
            .iter()
            .map(|e| e.replacen("tcp/", "tls/", 1))
            .collect(),
        None => endpoints,
    };
    // Where an observer (`observer/`: `python -m swarm_observer --connect ...`) can join, before any drone
    // starts: drone 0's address; the mission fingerprint tells this mission apart from others on the network.
    let shown = &endpoints[0];
    let credentials = match &args.secure {
        Some(d) => format!(", credentials --secure {}", d.display()),
        None => String::new(),
    };
    let observer = match &net {
        Some(n) => format!(
            "observer endpoint: {shown} in network namespace {} (mission {:016x}{credentials})",
            n.plan.ns(0),
            mission.fingerprint
        ),
        None => format!(
            "observer endpoint: {shown} (mission {:016x}{credentials})",
            mission.fingerprint
        ),
    };
    if args.json {
        eprintln!("{observer}");
    } else {
        println!("{observer}");
    }
    // With --netns, loss and delay go into the kernel before any drone starts; a delay the kernel cannot
    // apply (no sch_netem) falls back to the in-node one.
    let chaos_seed = args.chaos_seed.unwrap_or(args.mission.seed);
    let mut kernel_notes = Vec::new();
    let mut node_delay = args.chaos.as_ref().and_then(|c| c.delay());
    if let (Some(n), Some(c)) = (net.as_mut(), &args.chaos) {
        if let Some(p) = c.loss() {
            n.set_loss(p)?;
            kernel_notes.push(format!(
                "in the kernel: loss {p}% of the packets each drone sends (nftables)"
            ));
        }
        if let Some((ms, j)) = c.delay() {
            match n.set_delay(ms, j, &exe, chaos_seed)? {
                Ok(how) => {
                    node_delay = None;
                    kernel_notes.push(format!(
                        "in the kernel: delay {ms}~{j} ms of the packets each drone sends ({})",
                        match how {
                            crate::netns::DelayHow::Netem => "tc netem",
                            crate::netns::DelayHow::Queue =>
                                "NFQUEUE + delay-queue helper: this kernel has no sch_netem",
                        }
                    ));
                }
                Err(why) => kernel_notes.push(format!(
                    "delay {ms}~{j} ms simulated in each receiving node: {why}"
                )),
            }
        }
    }
    let started = Instant::now();
    let mut children = Children(Vec::new());
    let mut paths = Vec::new();
    let started_files: Vec<PathBuf> = (0..args.agents)
        .map(|id| dir.join(format!("started-{id}")))
        .collect();
    let mut director = args.chaos.clone().map(|c| {
        let mut d = crate::chaos::Director::new(c, chaos_seed, args.tick_ms, started_files.clone());
        d.applied.extend(kernel_notes);
        d
    });
    // The `run` arguments of drone `id`'s `k`-th process, with the chaos flags when chaos is on.
    let drone_args = |id: usize, k: usize, report: &Path| {
        let mut a = run_args(
            id,
            &endpoints,
            &args.mission,
            args.tick_ms,
            report,
            args.timeout_s,
        );
        if let Some(d) = &args.secure {
            a.extend(["--secure".into(), d.display().to_string()]);
        } else if net.is_some() {
            a.push("--insecure".into());
        }
        let journal = dir.join(format!("drone-{id}-{k}.journal"));
        if let Some(c) = &args.chaos {
            a.extend([
                "--chaos-seed".into(),
                chaos_seed.to_string(),
                "--started-file".into(),
                started_files[id].display().to_string(),
                "--journal".into(),
                journal.display().to_string(),
            ]);
            if let Some(p) = c.loss().filter(|_| net.is_none()) {
                a.extend(["--chaos-loss".into(), p.to_string()]);
            }
            if let Some((ms, j)) = node_delay {
                a.extend([
                    "--chaos-delay-ms".into(),
                    ms.to_string(),
                    "--chaos-jitter-ms".into(),
                    j.to_string(),
                ]);
            }
            if let Some(p) = c.partition_arg() {
                a.extend(["--chaos-partition".into(), p]);
                if net.is_some() {
                    // The kernel cuts; the node only measures the repair.
                    a.push("--chaos-partition-real".into());
                }
            }
        }
        (a, journal)
    };
    // A process resumed after SIGSTOP can deadlock zenoh's session teardown when every zenoh runtime is
    // handed over to one worker thread (seen in 3 of 6 `stop` runs): stop faults keep zenoh's own threads.
    let one_thread = !args.chaos.as_ref().is_some_and(|c| {
        c.faults
            .iter()
            .any(|f| matches!(f, crate::chaos::Fault::Stop { .. }))
    });
    // Drone `id`'s process: the binary itself, or `ip netns exec <its namespace> <binary>`.
    let spawn_drone = |id: usize, args_: Vec<String>| {
        let mut cmd = match &net {
            Some(n) => {
                let pre = n.plan.exec(id);
                let mut c = Command::new(&pre[0]);
                c.args(&pre[1..]).arg(&exe);
                c
            }
            None => Command::new(&exe),
        };
        if one_thread {
            cmd.env("ZENOH_RUNTIME", ZENOH_RUNTIME);
        } else {
            cmd.env_remove("ZENOH_RUNTIME");
        }
        cmd.args(args_).stdin(Stdio::null()).stdout(Stdio::null());
        if std::env::var_os("RUST_LOG").is_none() {
            // zenoh logs ~10 harmless errors when many peers stop at once; keep them out of the way.
            cmd.env("RUST_LOG", "warn,zenoh=off");
        }
        cmd.spawn()
    };
    for id in 0..args.agents {
        let report = dir.join(format!("drone-{id}.json"));
        let _ = std::fs::remove_file(&report);
        let (run, journal) = drone_args(id, 0, &report);
        if let Some(d) = director.as_mut() {
            d.procs.push(crate::chaos::Incarnation {
                id,
                journal,
                killed: false,
                stopped: false,
            });
        }
        children
            .0
            .push(spawn_drone(id, run).with_context(|| format!("starting drone {id}"))?);
        paths.push(report);
    }
    let deadline = started + Duration::from_secs(args.timeout_s + 5);
    let mut exited = vec![None; args.agents];
    while exited.iter().any(Option::is_none) && Instant::now() < deadline {
        if let Some(d) = director.as_mut() {
            d.step(&mut children.0, &exited, net.as_ref(), |id, kids, procs| {
                let report = dir.join(format!("drone-{id}.json"));
                let k = procs.iter().filter(|p| p.id == id).count();
                let (run, journal) = drone_args(id, k, &report);
                kids.push(spawn_drone(id, run).with_context(|| format!("restarting drone {id}"))?);
                procs.push(crate::chaos::Incarnation {
                    id,
                    journal,
                    killed: false,
                    stopped: false,
                });
                Ok(())
            })?;
            exited.resize(children.0.len(), None);
            paths.resize(children.0.len(), PathBuf::new());
            for (i, p) in d.procs.iter().enumerate() {
                if paths[i].as_os_str().is_empty() {
                    paths[i] = dir.join(format!("drone-{}.json", p.id));
                }
            }
        }
        for (i, c) in children.0.iter_mut().enumerate() {
            if exited[i].is_none()
                && let Ok(Some(status)) = c.try_wait()
            {
                exited[i] = Some(status.success());
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(children);
    drop(net);
    let wall_s = started.elapsed().as_secs_f64();
    let mut reports = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        if exited[i] != Some(true) {
            continue;
        }
        match std::fs::read(p)
            .ok()
            .and_then(|b| serde_json::from_slice::<DroneReport>(&b).ok())
        {
            Some(r) => reports.push(r),
            None => tracing::warn!(drone = i, "no readable report"),
        }
    }
    let mut summary = summarise(args.agents, reports, mission.target, wall_s);
    if let (Some(d), Some(c)) = (&director, &args.chaos) {
        d.summarise(&mut summary, &c.spec);
        summary.chaos.rounds_without_chaos = rounds_without_chaos;
    }
    if temporary {
        let _ = std::fs::remove_dir_all(&dir);
    }
    if let Some(p) = &args.report {
        write_json(p, &summary)?;
    }
    Ok(summary)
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
    println!("moves per drone: {:?}", s.moves);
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
        "final maps identical: {} (searched sets identical: {})",
        s.maps_identical, s.searched_identical
    );
    if let Some(spec) = &s.chaos.chaos {
        let c = &s.chaos;
        println!("chaos {spec}: {}", c.faults_applied.join("; "));
        println!(
            "drones lost {}, cells searched by drones that died {}, cells lost {}, rounds to target without chaos {}, repair after the partition healed {} ms",
            c.drones_lost,
            c.cells_by_dead,
            c.cells_lost,
            c.rounds_without_chaos
                .map_or("- (--compare)".into(), |r| r.to_string()),
            c.repair_ms.map_or("-".into(), |r| r.to_string()),
        );
    }
}

impl LaunchArgs {
    /// The bundled mission `swarm-node` runs with no arguments: 4 drones, default map and policy.
    pub fn default_mission() -> Self {
        #[derive(clap::Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: LaunchArgs,
        }
        <Wrapper as clap::Parser>::parse_from(["swarm-node"]).args
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn seeds_are_the_first_two_drones_but_never_oneself() {
        let m = LaunchArgs::default_mission().mission;
        let p = Path::new("r.json");
        let e = loopback_endpoints(&[7000, 7001, 7002]);
        let a = run_args(0, &e, &m, 100, p, 10);
        let c = a.iter().position(|x| x == "--connect").expect("--connect");
        assert_eq!(a[c + 1], "tcp/127.0.0.1:7001");
        let a = run_args(2, &e, &m, 100, p, 10);
        let c = a.iter().position(|x| x == "--connect").expect("--connect");
        assert_eq!(a[c + 1], "tcp/127.0.0.1:7000,tcp/127.0.0.1:7001");
    }
}
