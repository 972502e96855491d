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
