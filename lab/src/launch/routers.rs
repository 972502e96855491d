//! `launch --routers K`: K zenoh routers (`swarm-node router`), linked in a full mesh, and the drones
//! attached to them in regions: drone i to router i mod K, with router i+1 mod K as its failover.
//! With `--netns` each router is a ground station in a namespace of its own on the drones' bridge.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use super::drones::{Binaries, Children, tie_to_launcher};

/// How long the launcher waits for every router to listen before it gives up (no drone started yet).
const READY_WITHIN: Duration = Duration::from_secs(30);

/// The routers of a launch: where each listens, by number.
#[derive(Clone, Debug, PartialEq)]
pub struct RouterPlan {
    /// Router k's endpoint.
    pub endpoints: Vec<String>,
}

impl RouterPlan {
    /// The routers drone `id` attaches to, in order: its region's router, then the next one (none
    /// more with one router).
    pub fn for_drone(&self, id: usize) -> Vec<String> {
        let k = self.endpoints.len();
        let mut r = vec![self.endpoints[id % k].clone()];
        if k > 1 {
            r.push(self.endpoints[(id + 1) % k].clone());
        }
        r
    }

    /// The routers router `k` dials: those numbered below it, so each pair of the full mesh is
    /// linked once (two routers dialling each other at once would race for the one session).
    pub fn links_of(&self, k: usize) -> &[String] {
        &self.endpoints[..k]
    }

    /// Router `k`'s `swarm-node router` arguments.
    pub fn router_args(
        &self,
        k: usize,
        lease_ms: u64,
        secure: Option<&Path>,
        ready: &Path,
    ) -> Vec<String> {
        let mut a = vec![
            "router".to_string(),
            "--id".into(),
            k.to_string(),
            "--listen".into(),
            self.endpoints[k].clone(),
            "--lease-ms".into(),
            lease_ms.to_string(),
            "--ready-file".into(),
            ready.display().to_string(),
        ];
        if k > 0 {
            a.extend(["--connect".into(), self.links_of(k).join(",")]);
        }
        if let Some(d) = secure {
            a.extend(["--secure".into(), d.display().to_string()]);
        }
        a
    }
}

/// The running routers: their processes (killed when dropped) and their process ids, by number.
pub struct Routers {
    /// The plan they run.
    pub plan: RouterPlan,
    /// Their processes, by number (kept unwaited while the launch runs, so a pid stays theirs).
    pub children: Children,
}

impl Routers {
    /// The routers' process ids, by number.
    pub fn pids(&self) -> Vec<u32> {
        self.children
            .0
            .iter()
            .map(std::process::Child::id)
            .collect()
    }

    /// CPU time the routers used so far, ms, all together (a killed router's no longer counts).
    pub fn cpu_ms(&self) -> u64 {
        self.pids()
            .iter()
            .filter_map(|p| node::drone::clock::cpu_ms_of(&p.to_string()))
            .sum()
    }
}

/// Starts every router of `plan` from `bins` and waits until each listens (its ready file), before
/// any drone starts: a client that finds no router gives up. With `net` (`--netns`), router k runs
/// in its own namespace ([`crate::netns::Plan::router_ns`]), in open mode off loopback.
pub fn start(
    bins: &Binaries,
    plan: RouterPlan,
    lease_ms: u64,
    secure: Option<&Path>,
    dir: &Path,
    net: Option<&crate::netns::Plan>,
) -> Result<Routers> {
    let mut children = Children::default();
    let mut ready = Vec::new();
    for k in 0..plan.endpoints.len() {
        let file = dir.join(format!("router-{k}.ready"));
        let _ = std::fs::remove_file(&file);
        let mut cmd = match net {
            Some(n) => {
                let pre = n.exec_router(k);
                let mut c = Command::new(&pre[0]);
                c.args(&pre[1..]).arg(&bins.node);
                c
            }
            None => Command::new(&bins.node),
        };
        cmd.args(plan.router_args(k, lease_ms, secure, &file))
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        if net.is_some() && secure.is_none() {
            // The namespaces' addresses are not loopback, and nothing outside them can reach them.
            cmd.arg("--insecure");
        }
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "warn,zenoh=off");
        }
        // A router carries a whole region's traffic: zenoh's own threads, not the drones' one worker.
        cmd.env_remove("ZENOH_RUNTIME");
        tie_to_launcher(&mut cmd);
        let child = cmd
            .spawn()
            .with_context(|| format!("starting router {k} ({})", bins.node.display()))?;
        children.0.push(child);
        ready.push(file);
    }
    wait_ready(&mut children, &ready)?;
    Ok(Routers { plan, children })
}

/// Waits for every ready file; fails, naming the router, if one exits first or [`READY_WITHIN`] passes.
fn wait_ready(children: &mut Children, ready: &[PathBuf]) -> Result<()> {
    let until = Instant::now() + READY_WITHIN;
    loop {
        for (k, c) in children.0.iter_mut().enumerate() {
            if let Ok(Some(status)) = c.try_wait() {
                bail!("router {k} exited before it listened ({status}); its stderr says why");
            }
        }
        if ready.iter().all(|f| f.exists()) {
            return Ok(());
        }
        if Instant::now() > until {
            let late: Vec<String> = (0..ready.len())
                .filter(|&k| !ready[k].exists())
                .map(|k| k.to_string())
                .collect();
            bail!(
                "routers {} did not listen within {READY_WITHIN:?}",
                late.join(", ")
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(k: usize) -> RouterPlan {
        RouterPlan {
            endpoints: (0..k)
                .map(|i| format!("tcp/127.0.0.1:{}", 7600 + i))
                .collect(),
        }
    }

    #[test]
    fn drones_attach_to_their_regions_router_and_fail_over_to_the_next() {
        let p = plan(3);
        assert_eq!(p.for_drone(0), ["tcp/127.0.0.1:7600", "tcp/127.0.0.1:7601"]);
        assert_eq!(p.for_drone(4), ["tcp/127.0.0.1:7601", "tcp/127.0.0.1:7602"]);
        assert_eq!(p.for_drone(5), ["tcp/127.0.0.1:7602", "tcp/127.0.0.1:7600"]);
        assert_eq!(plan(1).for_drone(7), ["tcp/127.0.0.1:7600"]);
    }

    #[test]
    fn routers_link_in_a_full_mesh_each_pair_once() {
        let p = plan(4);
        let mut pairs = std::collections::BTreeSet::new();
        for k in 0..4 {
            for e in p.links_of(k) {
                let j = p.endpoints.iter().position(|x| x == e).expect("a router");
                assert!(pairs.insert((j.min(k), j.max(k))), "pair {j}-{k} twice");
            }
        }
        assert_eq!(pairs.len(), 4 * 3 / 2);
        let a = p.router_args(2, 1000, None, Path::new("r")).join(" ");
        assert!(a.contains("--listen tcp/127.0.0.1:7602"), "{a}");
        assert!(
            a.contains("--connect tcp/127.0.0.1:7600,tcp/127.0.0.1:7601"),
            "{a}"
        );
        assert!(
            !plan(2)
                .router_args(0, 1000, None, Path::new("r"))
                .contains(&"--connect".into())
        );
    }
}
