//! Helpers for the multi-process tests: find the `swarm-node` binary, pick free ports, and make sure no
//! child process outlives a test, even one that fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The `swarm-node` binary of this build: `target/<profile>/swarm-node`, next to the test executable's
/// `deps/` folder. `scripts/test.sh` builds it (`cargo build --release --workspace --bins`) first.
pub fn swarm_node() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("the test executable lives in target/<profile>/deps");
    let bin = profile_dir.join(format!("swarm-node{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run `cargo build --release --workspace --bins` first (scripts/test.sh does)",
        bin.display()
    );
    bin
}

/// `n` distinct free loopback ports.
pub fn free_ports(n: usize) -> Vec<u16> {
    let listeners: Vec<std::net::TcpListener> = (0..n)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").expect("bind a loopback port"))
        .collect();
    listeners
        .iter()
        .map(|l| l.local_addr().expect("local address").port())
        .collect()
}

/// Child processes that are killed when dropped.
#[derive(Default)]
pub struct Procs(pub Vec<Child>);

impl Procs {
    /// Starts `swarm-node` with `args` (stdout discarded, stderr kept for the test log).
    pub fn spawn(&mut self, args: &[String]) {
        let child = Command::new(swarm_node())
            .args(args)
            .env("ZENOH_RUNTIME", "(rx:(handover:app),tx:(handover:app),acc:(handover:app),net:(handover:app),app:(worker_threads:1,max_blocking_threads:2))")
            .env("RUST_LOG", std::env::var("RUST_LOG").unwrap_or_else(|_| "warn,zenoh=off".into()))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .expect("start swarm-node");
        self.0.push(child);
    }

    /// Waits for every child to exit, panicking (and so killing the rest) after `timeout`.
    pub fn wait_all(&mut self, timeout: Duration) -> Vec<ExitStatus> {
        let start = Instant::now();
        let mut done: Vec<Option<ExitStatus>> = vec![None; self.0.len()];
        while done.iter().any(Option::is_none) {
            assert!(
                start.elapsed() < timeout,
                "swarm-node processes still running after {timeout:?}"
            );
            for (i, c) in self.0.iter_mut().enumerate() {
                if done[i].is_none() {
                    done[i] = c.try_wait().expect("poll child");
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        done.into_iter().flatten().collect()
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A fresh scratch directory under the target dir's tmp folder.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-tests-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}

/// Reads a JSON file.
pub fn read_json(p: &Path) -> serde_json::Value {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("parsing {}: {e}", p.display()))
}

/// The `run` arguments of drone `id` among drones listening on `ports` (seeds: the first two ports).
pub fn drone_args(id: usize, ports: &[u16], report: &Path, extra: &[&str]) -> Vec<String> {
    let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
    let seeds: Vec<String> = ports
        .iter()
        .take(2)
        .enumerate()
        .filter(|&(i, _)| i != id)
        .map(|(_, &p)| ep(p))
        .collect();
    let mut a: Vec<String> = vec![
        "run".into(),
        "--id".into(),
        id.to_string(),
        "--listen".into(),
        ep(ports[id]),
        "--connect".into(),
        seeds.join(","),
        "--agents-expected".into(),
        ports.len().to_string(),
        "--tick-ms".into(),
        "50".into(),
        "--max-seconds".into(),
        "45".into(),
        "--report".into(),
        report.display().to_string(),
    ];
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Chaos swarms take turns within one test binary (nextest also puts them in one test group), so a
/// 2-core machine keeps up with the 50 ms ticks.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `swarm-node launch --chaos <chaos>` (plus `extra` arguments) with `agents` drones at 50 ms ticks
/// and asserts what every chaos run must end with: the mission reached by every survivor, zero cells
/// lost, identical searched sets, and most of the map found. Returns the summary JSON.
pub fn chaos_launch(name: &str, agents: usize, chaos: &str, extra: &[&str]) -> serde_json::Value {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(name);
    let summary = dir.join("summary.json");
    let mut procs = Procs::default();
    let mut args: Vec<String> = vec![
        "launch".into(),
        "--agents".into(),
        agents.to_string(),
        "--tick-ms".into(),
        "50".into(),
        "--timeout-s".into(),
        "60".into(),
        "--chaos".into(),
        chaos.into(),
        "--chaos-seed".into(),
        "7".into(),
        "--report".into(),
        summary.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    procs.spawn(&args);
    for s in procs.wait_all(Duration::from_secs(90)) {
        assert!(s.success(), "launch --chaos {chaos} {extra:?} failed: {s}");
    }
    let s = read_json(&summary);
    eprintln!(
        "{chaos} {extra:?}: {} | drones_lost {} cells_by_dead {} cells_lost {} repair_ms {} rounds {}..{} wall {} s",
        s["faults_applied"],
        s["drones_lost"],
        s["cells_by_dead"],
        s["cells_lost"],
        s["repair_ms"],
        s["rounds_to_target"],
        s["rounds_to_target_max"],
        s["wall_s"]
    );
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["cells_lost"], 0, "{s}");
    assert_eq!(s["searched_identical"], true, "{s}");
    assert!(s["found"].as_f64().expect("found") >= 0.8);
    let _ = std::fs::remove_dir_all(&dir);
    s
}

/// Why network namespaces cannot be used here (not root, no `ip`), or `None` when they can.
pub fn netns_unavailable() -> Option<String> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let euid = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .unwrap_or("?")
        .to_string();
    if euid != "0" {
        return Some(format!("not root (effective uid {euid})"));
    }
    match Command::new("ip").args(["netns", "list"]).output() {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!(
            "`ip netns list` failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Some(format!("no `ip` command: {e}")),
    }
}

/// Network namespaces whose name starts with `prefix`.
pub fn namespaces_named(prefix: &str) -> Vec<String> {
    Command::new("ip")
        .args(["netns", "list"])
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter_map(|l| l.split_whitespace().next())
                .filter(|n| n.starts_with(prefix))
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default()
}
