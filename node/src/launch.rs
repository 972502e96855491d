//! `swarm-node launch`: starts N `run` processes on free loopback ports and watches them.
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
    /// `partition:0-3|4-7@A-B` the two groups ignore each other's messages from round A to B;
    /// `loss:P%` every drone drops P% of the messages it receives.
    /// Kill, stop and restart are real signals and processes. Partition and loss are simulated inside
    /// each receiving node (it drops the samples itself): the links stay up.
    /// Example: kill:2@40,stop:1@30-60,restart:1@80,partition:0-3|4-7@50-90,loss:10%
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
}

/// Turns a launch's `run` arguments secure: the same endpoints speak TLS, with the credentials in `dir`.
pub fn secure_args(a: &mut Vec<String>, dir: &Path) {
    for s in a.iter_mut() {
        if s.starts_with("tcp/") {
            *s = s.replace("tcp/", "tls/");
        }
    }
    a.extend(["--secure".into(), dir.display().to_string()]);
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

/// The `run` arguments of drone `id` of a launch.
pub fn run_args(
    id: usize,
    ports: &[u16],
    mission: &MissionArgs,
    tick_ms: u64,
    report: &Path,
    max_seconds: u64,
) -> Vec<String> {
    let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
    // Two seed peers; gossip builds the rest of the mesh.
    let seeds: Vec<String> = ports
        .iter()
        .take(2)
        .enumerate()
        .filter(|&(i, _)| i != id)
        .map(|(_, &p)| ep(p))
        .collect();
    let mut a = vec![
        "run".to_string(),
        "--id".into(),
        id.to_string(),
        "--listen".into(),
        ep(ports[id]),
        "--agents-expected".into(),
        ports.len().to_string(),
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

/// Builds the summary from the drones' reports.
pub fn summarise(agents: usize, reports: Vec<DroneReport>, target: f64, wall_s: f64) -> Summary {
    let alive = reports.len();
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
        rounds_to_target: reports.iter().filter_map(|r| r.rounds_to_target).min(),
        rounds_to_target_max: reports.iter().filter_map(|r| r.rounds_to_target).max(),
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
    let ports = free_ports(args.agents)?;
    // Where an observer (`observer/`: `python -m swarm_observer --connect ...`) can join, before any drone
    // starts: drone 0's address; the mission fingerprint tells this mission apart from others on the network.
    let observer = match &args.secure {
        None => format!(
            "observer endpoint: tcp/127.0.0.1:{} (mission {:016x})",
            ports[0], mission.fingerprint
        ),
        Some(d) => format!(
            "observer endpoint: tls/127.0.0.1:{} (mission {:016x}, credentials --secure {})",
            ports[0],
            mission.fingerprint,
            d.display()
        ),
    };
    if args.json {
        eprintln!("{observer}");
    } else {
        println!("{observer}");
    }
    let started = Instant::now();
    let mut children = Children(Vec::new());
    let mut paths = Vec::new();
    let chaos_seed = args.chaos_seed.unwrap_or(args.mission.seed);
    let started_files: Vec<PathBuf> = (0..args.agents)
        .map(|id| dir.join(format!("started-{id}")))
        .collect();
    let mut director = args
        .chaos
        .clone()
        .map(|c| crate::chaos::Director::new(c, chaos_seed, args.tick_ms, started_files.clone()));
    // The `run` arguments of drone `id`'s `k`-th process, with the chaos flags when chaos is on.
    let drone_args = |id: usize, k: usize, report: &Path| {
        let mut a = run_args(
            id,
            &ports,
            &args.mission,
            args.tick_ms,
            report,
            args.timeout_s,
        );
        if let Some(d) = &args.secure {
            secure_args(&mut a, d);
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
            if let Some(p) = c.loss() {
                a.extend(["--chaos-loss".into(), p.to_string()]);
            }
            if let Some(p) = c.partition_arg() {
                a.extend(["--chaos-partition".into(), p]);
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
    let runtime = |cmd: &mut Command| {
        if one_thread {
            cmd.env("ZENOH_RUNTIME", ZENOH_RUNTIME);
        } else {
            cmd.env_remove("ZENOH_RUNTIME");
        }
    };
    let spawn_drone = |args_: Vec<String>| {
        let mut cmd = Command::new(&exe);
        runtime(&mut cmd);
        cmd.args(args_).stdin(Stdio::null()).stdout(Stdio::null());
        if std::env::var_os("RUST_LOG").is_none() {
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
        let mut cmd = Command::new(&exe);
        runtime(&mut cmd);
        cmd.args(run).stdin(Stdio::null()).stdout(Stdio::null());
        if std::env::var_os("RUST_LOG").is_none() {
            // zenoh logs ~10 harmless errors when many peers stop at once; keep them out of the way.
            cmd.env("RUST_LOG", "warn,zenoh=off");
        }
        children.0.push(
            cmd.spawn()
                .with_context(|| format!("starting drone {id}"))?,
        );
        paths.push(report);
    }
    let deadline = started + Duration::from_secs(args.timeout_s + 5);
    let mut exited = vec![None; args.agents];
    while exited.iter().any(Option::is_none) && Instant::now() < deadline {
        if let Some(d) = director.as_mut() {
            d.step(&mut children.0, &exited, |id, kids, procs| {
                let report = dir.join(format!("drone-{id}.json"));
                let k = procs.iter().filter(|p| p.id == id).count();
                let (run, journal) = drone_args(id, k, &report);
                kids.push(spawn_drone(run).with_context(|| format!("restarting drone {id}"))?);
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

    #[test]
    fn seeds_are_the_first_two_drones_but_never_oneself() {
        let m = LaunchArgs::default_mission().mission;
        let p = Path::new("r.json");
        let a = run_args(0, &[7000, 7001, 7002], &m, 100, p, 10);
        let c = a.iter().position(|x| x == "--connect").expect("--connect");
        assert_eq!(a[c + 1], "tcp/127.0.0.1:7001");
        let a = run_args(2, &[7000, 7001, 7002], &m, 100, p, 10);
        let c = a.iter().position(|x| x == "--connect").expect("--connect");
        assert_eq!(a[c + 1], "tcp/127.0.0.1:7000,tcp/127.0.0.1:7001");
    }
}
