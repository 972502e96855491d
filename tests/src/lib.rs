//! Helpers for the multi-process tests: the built `swarm-node` and `swarm-lab` binaries, the lab's own
//! command-line builders (the tests start drones exactly as the launcher does), and children that never
//! outlive a test, even one that fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use node::mission::MissionArgs;
use swarm_lab::launch::{Binaries, DroneFlags, LaunchArgs, ZENOH_RUNTIME, loopback_endpoints};

/// Milliseconds per tick of the test swarms.
pub const TICK_MS: u64 = 50;

/// The binaries of this build: `target/<profile>/swarm-node` and `swarm-lab`, next to the test
/// executable's `deps/` folder. `scripts/test.sh` builds them (`cargo build --release --workspace --bins`).
pub fn binaries() -> Binaries {
    let exe = std::env::current_exe().expect("the test executable's path");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("the test executable lives in target/<profile>/deps");
    let bins = Binaries::in_dir(profile_dir);
    if let Err(e) = bins.check() {
        panic!("{e:#} (scripts/test.sh does)");
    }
    bins
}

/// The `swarm-node` binary.
pub fn swarm_node() -> PathBuf {
    binaries().node
}

/// The `swarm-lab` binary.
pub fn swarm_lab() -> PathBuf {
    binaries().lab
}

/// `n` distinct free loopback ports.
pub fn free_ports(n: usize) -> Vec<u16> {
    swarm_lab::launch::free_ports(n).expect("free loopback ports")
}

/// The bundled mission with its defaults.
pub fn default_mission() -> MissionArgs {
    LaunchArgs::default_mission().mission
}

/// The `swarm-node run` command line of drone `id` among drones listening on `ports` (loopback; TLS
/// with the credentials in `secure`), at test speed, as the launcher builds it.
pub fn drone_run(id: usize, ports: &[u16], report: &Path, secure: Option<&Path>) -> Vec<String> {
    let endpoints = loopback_endpoints(ports, secure.is_some());
    let mission = default_mission();
    let flags = DroneFlags {
        endpoints: &endpoints,
        mission: &mission,
        tick_ms: TICK_MS,
        max_seconds: 45,
        secure,
        insecure: false,
        routers: None,
    };
    std::iter::once("run".to_string())
        .chain(flags.for_drone(id, report))
        .collect()
}

/// Child processes that are killed when dropped.
#[derive(Default)]
pub struct Procs(pub Vec<Child>);

impl Procs {
    /// Starts `program` with `args` (stdout discarded, stderr kept for the test log).
    pub fn spawn(&mut self, program: &Path, args: &[String]) {
        let child = Command::new(program)
            .args(args)
            .env("ZENOH_RUNTIME", ZENOH_RUNTIME)
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG").unwrap_or_else(|_| "warn,zenoh=off".into()),
            )
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("start {}: {e}", program.display()));
        self.0.push(child);
    }

    /// Starts a `swarm-node` with `args`.
    pub fn node(&mut self, args: &[String]) {
        self.spawn(&swarm_node(), args);
    }

    /// Starts a `swarm-lab` with `args`.
    pub fn lab(&mut self, args: &[String]) {
        self.spawn(&swarm_lab(), args);
    }

    /// Waits for every child to exit, panicking (and so killing the rest) after `timeout`.
    pub fn wait_all(&mut self, timeout: Duration) -> Vec<ExitStatus> {
        let start = Instant::now();
        let mut done: Vec<Option<ExitStatus>> = vec![None; self.0.len()];
        while done.iter().any(Option::is_none) {
            assert!(
                start.elapsed() < timeout,
                "processes still running after {timeout:?}"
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

/// A fresh scratch directory under the system's temporary folder.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-tests-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}

/// A fresh mission credential directory for `agents` drones under `dir` (`swarm-node keys`).
pub fn make_keys(dir: &Path, agents: u16) -> PathBuf {
    let out = dir.join(format!("keys-{agents}"));
    let st = Command::new(swarm_node())
        .args(["keys", "--out"])
        .arg(&out)
        .args(["--agents", &agents.to_string()])
        .output()
        .expect("run swarm-node keys");
    assert!(st.status.success(), "keys failed: {st:?}");
    out
}

/// Reads a JSON file.
pub fn read_json(p: &Path) -> serde_json::Value {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("parsing {}: {e}", p.display()))
}

/// The launch options of the tests: `agents` drones at test speed, the summary written to `report`.
pub fn test_launch(agents: usize, timeout_s: u64, report: Option<PathBuf>) -> LaunchArgs {
    let mut a = LaunchArgs::default_mission();
    a.agents = agents;
    a.tick_ms = TICK_MS;
    a.timeout_s = timeout_s;
    a.report = report;
    a
}

/// Chaos swarms take turns within one test binary (nextest also puts them in one test group), so a
/// 2-core machine keeps up with the 50 ms ticks.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `swarm-lab launch --chaos <chaos>` (in network namespaces with `netns`) with `agents` drones at
/// 50 ms ticks and asserts what every chaos run must end with: the mission reached by every survivor,
/// zero cells lost, identical searched sets, and most of the map found. Returns the summary JSON.
pub fn chaos_launch(name: &str, agents: usize, chaos: &str, netns: bool) -> serde_json::Value {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(name);
    let summary = dir.join("summary.json");
    let mut a = test_launch(agents, 60, Some(summary.clone()));
    a.chaos = Some(chaos.parse().expect("a chaos spec"));
    a.chaos_seed = Some(7);
    a.netns = netns;
    let mut procs = Procs::default();
    procs.lab(&a.to_args());
    for s in procs.wait_all(Duration::from_secs(90)) {
        assert!(
            s.success(),
            "launch --chaos {chaos} (netns {netns}) failed: {s}"
        );
    }
    let s = read_json(&summary);
    eprintln!(
        "{chaos} (netns {netns}): {} | drones_lost {} cells_by_dead {} cells_lost {} repair_ms {} rounds {}..{} wall {} s",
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

/// Panics unless network namespaces can be used here (root, a working `ip netns`): the root-only tests
/// are `#[ignore]`d, so once asked to run they must not pass without having run.
pub fn require_netns() {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let euid = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .unwrap_or("?")
        .to_string();
    assert_eq!(
        euid, "0",
        "network namespaces need root (effective uid {euid})"
    );
    match Command::new("ip").args(["netns", "list"]).output() {
        Ok(o) => assert!(
            o.status.success(),
            "`ip netns list` failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => panic!("no `ip` command: {e}"),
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
