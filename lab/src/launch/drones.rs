//! How the launcher (and the multi-process tests) start drones: the binaries, the endpoints, each
//! drone's command line, and children that never outlive their launcher.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};

use anyhow::{Context, Result, bail};
use node::mission::MissionArgs;

/// The zenoh runtime setting that cuts each idle drone process to ~3 threads: every zenoh runtime runs
/// on one worker.
///
/// The blocking threads are not capped low: zenoh tears a closed transport down inside
/// `block_in_place`, which parks the worker and needs a fresh thread to take its place, and each
/// transport closing at the same time holds one. With `max_blocking_threads:2`, three links closing at
/// once under 20% loss (zenoh's lease) left no thread to run the tasks the teardowns waited for: the
/// process deadlocked, and when that came before its first tick it was "the drone that blocked before
/// its first tick" (all three zenoh threads in `terminate_all`). The cap leaves one thread for every
/// session a drone may hold (`MAX_AGENTS` drones plus node's `SPARE_SESSIONS`); threads are only made
/// when needed.
pub const ZENOH_RUNTIME: &str = "(rx:(handover:app),tx:(handover:app),acc:(handover:app),net:(handover:app),app:(worker_threads:1,max_blocking_threads:544))";

/// The two executables a launch needs: `swarm-node` (a drone) and `swarm-lab` (drones with in-drone
/// faults, and the delay-queue helper).
#[derive(Clone, Debug)]
pub struct Binaries {
    /// `swarm-node`.
    pub node: PathBuf,
    /// `swarm-lab`.
    pub lab: PathBuf,
}

impl Binaries {
    /// Both binaries in `dir` (as cargo builds them: `target/<profile>/`).
    pub fn in_dir(dir: &Path) -> Self {
        let exe = |name: &str| dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
        Binaries {
            node: exe("swarm-node"),
            lab: exe("swarm-lab"),
        }
    }

    /// Both binaries next to the running executable.
    pub fn beside_current_exe() -> Result<Self> {
        let exe = std::env::current_exe().context("locating the swarm-lab executable")?;
        let dir = exe
            .parent()
            .context("the swarm-lab executable has no folder")?;
        Ok(Binaries::in_dir(dir))
    }

    /// Fails, naming the file, unless both exist.
    pub fn check(&self) -> Result<()> {
        for b in [&self.node, &self.lab] {
            if !b.exists() {
                bail!(
                    "{} is missing: build both binaries (`cargo build --release --bins`)",
                    b.display()
                );
            }
        }
        Ok(())
    }
}

/// Child processes killed when dropped, so no drone outlives a failed launcher or test.
#[derive(Default)]
pub struct Children(pub Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Makes the process `cmd` starts die with the thread that starts it, even when the launcher is killed
/// with -9 (the kernel's parent-death signal), and puts it in its own process group, so a terminal's
/// Ctrl-C reaches only the launcher, which then ends every drone itself and summarizes.
pub fn tie_to_launcher(cmd: &mut Command) {
    let launcher = std::process::id();
    cmd.process_group(0);
    // SAFETY: the closure runs between fork and exec and calls only async-signal-safe functions
    // (prctl, getppid, _exit); it allocates nothing and touches no lock.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher died before the signal was armed: nobody would ever end this drone.
            if libc::getppid() as u32 != launcher {
                libc::_exit(1);
            }
            Ok(())
        });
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

/// The loopback endpoints of a launch: one free port each, `tls/` for secure drones, else `tcp/`.
pub fn loopback_endpoints(ports: &[u16], secure: bool) -> Vec<String> {
    let scheme = if secure { "tls" } else { "tcp" };
    ports
        .iter()
        .map(|p| format!("{scheme}/127.0.0.1:{p}"))
        .collect()
}

/// The peers drone `id` dials itself: every drone with a lower id (each pair has one dialer).
///
/// Zenoh retries a configured endpoint until it connects and dials it again whenever its link closes;
/// a peer it learns of by gossip it dials once per gossip message about it, and gossip goes out only
/// when some link comes or goes. With two seeds and gossip for the rest, a gossiped dial that failed
/// under 20-30% loss (zenoh's handshake deadline against TCP's 1 s and 3 s SYN retransmissions), or a
/// gossiped link that lapsed, stayed down for the rest of the mission: the drone that nobody heard
/// (docs/reliability.md, "Heavy loss"). Gossip still runs (observers find the drones through it).
pub fn seeds(endpoints: &[String], id: usize) -> Vec<String> {
    endpoints.iter().take(id).cloned().collect()
}

/// What every drone of a launch is told, whatever its id.
#[derive(Clone, Debug)]
pub struct DroneFlags<'a> {
    /// Every drone's listen endpoint, by id.
    pub endpoints: &'a [String],
    /// The mission.
    pub mission: &'a MissionArgs,
    /// Milliseconds per tick.
    pub tick_ms: u64,
    /// Each drone's `--max-seconds`.
    pub max_seconds: u64,
    /// Credentials (`--secure DIR`).
    pub secure: Option<&'a Path>,
    /// Open mode off loopback (`--insecure`; the namespaces' addresses are not loopback).
    pub insecure: bool,
    /// `launch --routers K`: the drones attach to these routers as clients instead of meshing.
    pub routers: Option<&'a super::routers::RouterPlan>,
}

impl DroneFlags<'_> {
    /// The `swarm-node run` options of drone `id`, reporting to `report` (without the `run` itself).
    pub fn for_drone(&self, id: usize, report: &Path) -> Vec<String> {
        let seeds = seeds(self.endpoints, id);
        let mut a = vec!["--id".to_string(), id.to_string()];
        match self.routers {
            Some(plan) => a.extend([
                "--client".into(),
                "--connect".into(),
                plan.for_drone(id).join(","),
            ]),
            None => a.extend(["--listen".into(), self.endpoints[id].clone()]),
        }
        a.extend([
            "--agents-expected".into(),
            self.endpoints.len().to_string(),
            "--tick-ms".into(),
            self.tick_ms.to_string(),
            "--report".into(),
            report.display().to_string(),
            "--max-seconds".into(),
            self.max_seconds.to_string(),
        ]);
        if !seeds.is_empty() && self.routers.is_none() {
            a.push("--connect".into());
            a.push(seeds.join(","));
        }
        if let Some(d) = self.secure {
            a.extend(["--secure".into(), d.display().to_string()]);
        } else if self.insecure {
            a.push("--insecure".into());
        }
        a.extend(self.mission.to_args());
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_has_a_thread_for_every_transport_it_may_tear_down_at_once() {
        let cap: usize = ZENOH_RUNTIME
            .split("max_blocking_threads:")
            .nth(1)
            .and_then(|r| r.split(')').next())
            .and_then(|n| n.parse().ok())
            .expect("max_blocking_threads in ZENOH_RUNTIME");
        let sessions = super::super::args::MAX_AGENTS + node::drone::transport::SPARE_SESSIONS;
        assert!(
            cap > sessions,
            "{cap} blocking threads for {sessions} sessions"
        );
    }

    #[test]
    fn each_drone_dials_every_drone_with_a_lower_id() {
        let m = super::super::LaunchArgs::default_mission().mission;
        let p = Path::new("r.json");
        let e = loopback_endpoints(&[7000, 7001, 7002], false);
        let f = DroneFlags {
            endpoints: &e,
            mission: &m,
            tick_ms: 100,
            max_seconds: 10,
            secure: None,
            insecure: false,
            routers: None,
        };
        // Drone 0 dials nobody: every other drone dials it.
        let a = f.for_drone(0, p);
        assert!(!a.contains(&"--connect".to_string()), "{a:?}");
        let a = f.for_drone(1, p);
        let c = a.iter().position(|x| x == "--connect").expect("--connect");
        assert_eq!(a[c + 1], "tcp/127.0.0.1:7000");
        let a = f.for_drone(2, p);
        let c = a.iter().position(|x| x == "--connect").expect("--connect");
        assert_eq!(a[c + 1], "tcp/127.0.0.1:7000,tcp/127.0.0.1:7001");
        assert!(!a.contains(&"--insecure".to_string()));
        let plan = super::super::routers::RouterPlan {
            endpoints: loopback_endpoints(&[7600, 7601], false),
        };
        let a = DroneFlags {
            routers: Some(&plan),
            ..f
        }
        .for_drone(1, p)
        .join(" ");
        assert!(
            a.contains("--client --connect tcp/127.0.0.1:7601,tcp/127.0.0.1:7600"),
            "{a}"
        );
        assert!(
            !a.contains("--listen") && a.matches("--connect").count() == 1,
            "{a}"
        );
    }

    #[test]
    fn secure_drones_listen_and_connect_over_tls() {
        let m = super::super::LaunchArgs::default_mission().mission;
        let e = loopback_endpoints(&[7000, 7001], true);
        let f = DroneFlags {
            endpoints: &e,
            mission: &m,
            tick_ms: 100,
            max_seconds: 10,
            secure: Some(Path::new("keys")),
            insecure: true,
            routers: None,
        };
        let a = f.for_drone(1, Path::new("r.json")).join(" ");
        assert!(a.contains("--listen tls/127.0.0.1:7001"), "{a}");
        assert!(a.contains("--connect tls/127.0.0.1:7000"), "{a}");
        assert!(
            a.contains("--secure keys") && !a.contains("--insecure"),
            "{a}"
        );
    }
}
