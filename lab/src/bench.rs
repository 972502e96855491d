//! `swarm-lab bench`: the swarm runtime's measurements, printed as a Markdown section.

use anyhow::Result;
use clap::Args;

use node::mission::MissionArgs;
use trainer::eval::median;
use trainer::twin::{self, MissionSpec};

use crate::launch::{LaunchArgs, check_writable, launch};
use crate::summary::Summary;

fn tick_ms(s: &str) -> Result<u64, String> {
    node::drone::args::bounded(s, 1, node::drone::args::MAX_MS, "milliseconds")
}

/// Options of `bench`.
#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// The mission (its --seed is the first launch's; launch k uses seed + k).
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Launches of 4 drones for the parity median.
    #[arg(long, default_value_t = 10)]
    pub launches: u32,
    /// Swarm sizes to run once each.
    #[arg(long, value_delimiter = ',', default_value = "4,16,32", value_parser = crate::launch::args::agents)]
    pub sizes: Vec<usize>,
    /// Milliseconds per tick.
    #[arg(long, default_value_t = 100, value_parser = tick_ms)]
    pub tick_ms: u64,
    /// Write every summary as JSON lines here.
    #[arg(long)]
    pub json: Option<std::path::PathBuf>,
    /// Measure the cost of secure mode instead: each of --sizes, open and secure (mutual TLS + access
    /// control) alternately, --tls-repeats times each; prints medians of latency and CPU.
    #[arg(long)]
    pub tls: bool,
    /// Missions per size and mode with --tls.
    #[arg(long, default_value_t = 3)]
    pub tls_repeats: u32,
}

/// One launch of `agents` drones with the bench's mission under `seed`, secure with `secure`'s keys.
fn one(
    b: &BenchArgs,
    agents: usize,
    seed: u64,
    secure: Option<&std::path::Path>,
) -> Result<Summary> {
    let mut mission: MissionArgs = b.mission.clone();
    mission.seed = seed;
    let mut a = LaunchArgs::default_mission();
    a.agents = agents;
    a.mission = mission;
    a.tick_ms = b.tick_ms;
    a.timeout_s = 240;
    a.secure = secure.map(std::path::Path::to_path_buf);
    // The launcher then prints its observer line on stderr, keeping stdout for the tables.
    a.json = true;
    launch(&a)
}

/// `-` for none, else the value with two decimals.
fn two_places(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.2}"))
}

/// Runs the measurements and prints them.
pub fn bench(b: &BenchArgs) -> Result<()> {
    if let Some(p) = &b.json {
        check_writable(p)?;
    }
    if b.tls {
        return bench_tls(b);
    }
    let mut lines = parity(b)?;
    println!("### Swarm sizes");
    println!();
    println!(
        "| drones | success | rounds to target | bytes/drone/tick | latency p50 ms | latency p99 ms | CPU/drone (% core) | maps identical | wall s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for &n in &b.sizes {
        let s = one(b, n, b.mission.seed, None)?;
        let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
        println!(
            "| {n} | {} | {} | {:.1} | {} | {} | {} | {} | {:.1} |",
            s.success,
            s.rounds_to_target.map_or("-".into(), |r| r.to_string()),
            s.bytes_per_drone_per_tick,
            f(s.latency_p50_ms),
            f(s.latency_p99_ms),
            f(s.cpu_per_drone.map(|c| c * 100.0)),
            s.maps_identical,
            s.wall_s
        );
        lines.push(serde_json::to_string(&strip(s))?);
    }
    if let Some(p) = &b.json {
        std::fs::write(p, lines.join("\n") + "\n")?;
    }
    Ok(())
}

/// Parity: `--launches` missions of 4 drones, each beside its simulator twin (the same spawn, map, policy
/// and per-drone tie-break seeds), so the difference is what the network and the clock did, not the
/// luck of other spawns. Returns the summaries as JSON lines.
fn parity(b: &BenchArgs) -> Result<Vec<String>> {
    let mut lines = Vec::new();
    let (mut swarm, mut sim, mut rows) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..b.launches {
        let seed = b.mission.seed.wrapping_add(u64::from(k));
        let twin = twin_rounds(b, 4, seed)?;
        let s = one(b, 4, seed, None)?;
        let show = |r: Option<u32>| r.map_or("-".to_string(), |r| r.to_string());
        eprintln!(
            "parity launch {k}: success {}, rounds to target {} (simulator twin {}), maps identical {}",
            s.success,
            show(s.rounds_to_target),
            show(twin),
            s.maps_identical
        );
        if let (Some(r), Some(t)) = (s.rounds_to_target.filter(|_| s.success), twin) {
            swarm.push(r as f64);
            sim.push(t as f64);
        }
        rows.push(format!(
            "| {seed} | {} | {} | {} | {:.1}% | {} |",
            s.success,
            show(s.rounds_to_target),
            show(twin),
            s.found * 100.0,
            s.maps_identical
        ));
        lines.push(serde_json::to_string(&strip(s))?);
    }
    println!("### Parity: {} launches of 4 drones", b.launches);
    println!();
    println!("| seed | success | rounds to target | simulator twin | found | maps identical |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for r in &rows {
        println!("{r}");
    }
    let med = |v: &[f64]| median(v).map_or("-".into(), |m| format!("{m:.1}"));
    let diff: Vec<f64> = swarm.iter().zip(&sim).map(|(a, b)| a - b).collect();
    println!();
    println!(
        "median rounds to target: swarm {}, simulator twin {}; median difference swarm - twin {} ({} of {} launches succeeded)",
        med(&swarm),
        med(&sim),
        med(&diff),
        swarm.len(),
        b.launches
    );
    println!();
    Ok(lines)
}

/// The simulator's rounds to target for the mission `one` launches with `agents` drones under `seed`.
fn twin_rounds(b: &BenchArgs, agents: usize, seed: u64) -> Result<Option<u32>> {
    let mut args = b.mission.clone();
    args.seed = seed;
    let m = args.load()?;
    let spec = MissionSpec {
        agents,
        spawn: m.spawn,
        seed: m.fingerprint,
        target: m.target,
        cap_rounds: m.cap_rounds,
        battery: m.battery,
    };
    Ok(twin::rounds_to_target(&m.grid, &m.policy, &spec))
}

/// Open against secure mode, same missions: median propagation latency and CPU per drone.
fn bench_tls(b: &BenchArgs) -> Result<()> {
    let keys = tempfile::tempdir()?;
    let dir = keys.path().join("keys");
    let most = b.sizes.iter().copied().max().unwrap_or(4);
    node::keys::keys(&node::keys::KeysArgs {
        out: dir.clone(),
        agents: u16::try_from(most)?,
        days: 1,
        routers: 0,
    })?;
    println!(
        "### Secure mode cost ({} missions per row, medians)",
        b.tls_repeats
    );
    println!();
    println!(
        "| drones | mode | success | latency p50 ms | latency p99 ms | CPU/drone (% core) | peer wait ms | rounds to target | wall s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let mut lines = Vec::new();
    for &n in &b.sizes {
        let mut rows: [Vec<Summary>; 2] = [Vec::new(), Vec::new()];
        for k in 0..b.tls_repeats {
            // Alternate, so drift in the machine's load spreads over both modes alike.
            for (m, secure) in [None, Some(dir.as_path())].into_iter().enumerate() {
                let s = one(b, n, b.mission.seed.wrapping_add(u64::from(k)), secure)?;
                eprintln!(
                    "{n} drones, {}, run {k}: success {}, latency p50 {} ms, CPU per drone {}% of a core",
                    if m == 0 { "open" } else { "secure" },
                    s.success,
                    two_places(s.latency_p50_ms),
                    two_places(s.cpu_per_drone.map(|c| c * 100.0))
                );
                rows[m].push(s);
            }
        }
        for (m, runs) in rows.into_iter().enumerate() {
            let med = |f: &dyn Fn(&Summary) -> Option<f64>| {
                let v: Vec<f64> = runs.iter().filter_map(f).collect();
                median(&v).map_or("-".into(), |x| format!("{x:.2}"))
            };
            println!(
                "| {n} | {} | {}/{} | {} | {} | {} | {} | {} | {} |",
                if m == 0 {
                    "open"
                } else {
                    "secure (mTLS + ACL)"
                },
                runs.iter().filter(|s| s.success).count(),
                runs.len(),
                med(&|s| s.latency_p50_ms),
                med(&|s| s.latency_p99_ms),
                med(&|s| s.cpu_per_drone.map(|c| c * 100.0)),
                // Start-up until the mission starts: opening the mesh (TLS handshakes) and the barrier.
                med(&|s| {
                    let w: Vec<f64> = s.drones.iter().map(|d| d.wait_ms as f64).collect();
                    (!w.is_empty()).then(|| w.iter().sum::<f64>() / w.len() as f64)
                }),
                med(&|s| s.rounds_to_target.map(f64::from)),
                med(&|s| Some(s.wall_s)),
            );
            for s in runs {
                lines.push(serde_json::to_string(&strip(s))?);
            }
        }
    }
    if let Some(p) = &b.json {
        std::fs::write(p, lines.join("\n") + "\n")?;
    }
    Ok(())
}

/// Drops the per-drone reports (their latency traces are large).
fn strip(mut s: Summary) -> Summary {
    s.drones.clear();
    s
}
