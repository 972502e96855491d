//! `launch --netns`: every drone in its own Linux network namespace, so chaos faults are real kernel faults.
//!
//! Topology: one hub namespace `swarm<pid>-hub` holds a bridge `br0`; drone `i` lives in `swarm<pid>-<i>`
//! with one interface `eth0` (address `10.201.x.y/16`), the other end of its veth pair `v<i>` on the bridge.
//! With `--routers K`, router `k` (a ground station) lives in `swarm<pid>-r<k>` the same way (veth `r<k>`,
//! address `10.201.254.(k+10)`).
//! Nothing is created in the root namespace, so no route, interface or firewall rule of the host changes,
//! and no namespace has a default route: packets can only reach the other drones.
//!
//! Faults, all applied inside the drones' namespaces:
//! - loss: an nftables rule on the drone's output, `numgen random` drops P% of the packets it sends on
//!   `eth0` (each drone-to-drone packet leaves through exactly one such rule);
//! - delay: `tc qdisc ... netem delay MS JITTER` on each drone's `eth0` when the kernel has sch_netem;
//!   otherwise an iptables `NFQUEUE` rule on the drone's output and a `swarm-lab delay-queue` helper in
//!   its namespace that accepts each queued packet once its delay is over (`crate::delay_queue`); only if
//!   both fail, the in-node delay, and the summary says so;
//! - partition: `ip route add blackhole <peer>/32` in every namespace of one group for every address of
//!   the other, removed at the heal; TCP links across the cut stall until zenoh's lease closes them.
//!
//! The command lists are built by pure functions (tested without root); [`Netns`] runs them and tears
//! everything down when dropped. [`cleanup_prefix`] removes whatever a launcher left behind (by name).

use std::net::Ipv4Addr;
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};

/// The zenoh port every drone listens on inside its own namespace (each has its own address).
pub const PORT: u16 = 7447;

/// The nftables table (family `inet`) of the radio's rules in every drone namespace ([`Plan::radio_table`]).
pub const RADIO_TABLE: &str = "swarm_radio";

/// The set, in [`RADIO_TABLE`], of the peers a drone cannot hear.
pub const RADIO_SET: &str = "cut";

/// One shell-free command: the program and its arguments.
pub type Cmd = Vec<String>;

fn cmd(parts: &[&str]) -> Cmd {
    parts.iter().map(|s| s.to_string()).collect()
}

/// The names and addresses of one launch's namespaces: `swarm<pid>-hub` and `swarm<pid>-<i>`.
#[derive(Clone, Debug)]
pub struct Plan {
    /// `swarm<pid>`: every namespace name starts with it and a dash.
    pub prefix: String,
    /// Number of drones.
    pub n: usize,
}

impl Plan {
    /// The plan of this process's launch of `n` drones.
    pub fn for_this_process(n: usize) -> Self {
        Plan {
            prefix: prefix_of(std::process::id()),
            n,
        }
    }

    /// The hub namespace (the bridge).
    pub fn hub(&self) -> String {
        format!("{}-hub", self.prefix)
    }

    /// Drone `i`'s namespace.
    pub fn ns(&self, i: usize) -> String {
        format!("{}-{i}", self.prefix)
    }

    /// Drone `i`'s address in 10.201.0.0/16 (host part i + 10, so drone 0 is 10.201.0.10). The /16 exists
    /// only inside these namespaces: it cannot collide with a route of the host.
    pub fn addr(&self, i: usize) -> Ipv4Addr {
        let h = i + 10;
        Ipv4Addr::new(10, 201, (h >> 8) as u8, (h & 0xff) as u8)
    }

    /// Drone `i`'s zenoh endpoint.
    pub fn endpoint(&self, i: usize) -> String {
        format!("tcp/{}:{PORT}", self.addr(i))
    }

    /// Creates the hub, the drones' namespaces and their veth links, in order.
    pub fn setup(&self) -> Vec<Cmd> {
        let hub = self.hub();
        let mut c = vec![
            cmd(&["ip", "netns", "add", &hub]),
            cmd(&["ip", "-n", &hub, "link", "set", "lo", "up"]),
            cmd(&["ip", "-n", &hub, "link", "add", "br0", "type", "bridge"]),
            cmd(&["ip", "-n", &hub, "link", "set", "br0", "up"]),
        ];
        for i in 0..self.n {
            c.extend(self.attach(&self.ns(i), &format!("v{i}"), self.addr(i)));
        }
        c
    }

    /// Creates namespace `ns` and links it to the hub's bridge: veth `veth` in the hub, `eth0` with
    /// address `addr` in `ns`.
    fn attach(&self, ns: &str, veth: &str, addr: Ipv4Addr) -> Vec<Cmd> {
        let hub = self.hub();
        let a = format!("{addr}/16");
        vec![
            cmd(&["ip", "netns", "add", ns]),
            cmd(&["ip", "-n", ns, "link", "set", "lo", "up"]),
            // Created inside the hub with the peer end straight into the namespace: the root
            // namespace never sees either end, so parallel launches cannot clash on names.
            cmd(&[
                "ip", "-n", &hub, "link", "add", veth, "type", "veth", "peer", "name", "eth0",
                "netns", ns,
            ]),
            cmd(&["ip", "-n", &hub, "link", "set", veth, "master", "br0"]),
            cmd(&["ip", "-n", &hub, "link", "set", veth, "up"]),
            cmd(&["ip", "-n", ns, "addr", "add", &a, "dev", "eth0"]),
            cmd(&["ip", "-n", ns, "link", "set", "eth0", "up"]),
        ]
    }

    /// Router `k`'s namespace (`launch --netns --routers K`: one per ground station).
    pub fn router_ns(&self, k: usize) -> String {
        format!("{}-r{k}", self.prefix)
    }

    /// Router `k`'s address, 10.201.254.(k+10): above every drone's (at most 512 drones end at
    /// 10.201.2.9) and apart from the hub's 10.201.0.2. `k` is below 64 (`--routers` allows 1 to 64).
    pub fn router_addr(&self, k: usize) -> Ipv4Addr {
        Ipv4Addr::new(10, 201, 254, u8::try_from(k + 10).unwrap_or(u8::MAX))
    }

    /// Router `k`'s zenoh endpoint.
    pub fn router_endpoint(&self, k: usize) -> String {
        format!("tcp/{}:{PORT}", self.router_addr(k))
    }

    /// Creates router `k`'s namespace on the bridge (veth `r<k>` in the hub). The drones' faults
    /// (loss, delay, radio) are rules in the drones' own namespaces, so they reach a drone's link to
    /// its router from the drone's side only, and never the links between routers.
    pub fn router_setup(&self, k: usize) -> Vec<Cmd> {
        self.attach(&self.router_ns(k), &format!("r{k}"), self.router_addr(k))
    }

    /// The command prefix that runs a program in router `k`'s namespace (in place: the pid is the
    /// router's, so `kill-router` reaches it).
    pub fn exec_router(&self, k: usize) -> Cmd {
        cmd(&["ip", "netns", "exec", &self.router_ns(k)])
    }

    /// Drops `percent`% of the packets drone `i` sends to the others (nftables, in its namespace).
    pub fn loss(&self, i: usize, percent: f64) -> Cmd {
        // numgen draws 0..10000, so the share has 0.01% resolution.
        let below = (percent * 100.0).round().clamp(0.0, 10_000.0) as u32;
        let script = format!(
            "add table inet swarm_chaos; \
             add chain inet swarm_chaos out {{ type filter hook output priority 0; policy accept; }}; \
             add rule inet swarm_chaos out oifname \"eth0\" numgen random mod 10000 < {below} drop"
        );
        cmd(&["ip", "netns", "exec", &self.ns(i), "nft", &script])
    }

    /// Delays every packet drone `i` sends by `ms` (plus up to `jitter_ms`), netem on its `eth0`.
    pub fn delay(&self, i: usize, ms: u64, jitter_ms: u64) -> Cmd {
        let mut c = cmd(&[
            "tc",
            "-n",
            &self.ns(i),
            "qdisc",
            "add",
            "dev",
            "eth0",
            "root",
            "netem",
            "limit",
            "100000",
            "delay",
            &format!("{ms}ms"),
        ]);
        if jitter_ms > 0 {
            c.push(format!("{jitter_ms}ms"));
        }
        c
    }

    /// Hands every packet drone `i` sends to netfilter queue 0 (iptables, in its namespace); with
    /// `--queue-bypass` packets pass undelayed while no helper holds the queue.
    pub fn queue_rule(&self, i: usize) -> Cmd {
        cmd(&[
            "ip",
            "netns",
            "exec",
            &self.ns(i),
            "iptables",
            "-w",
            "-A",
            "OUTPUT",
            "-o",
            "eth0",
            "-j",
            "NFQUEUE",
            "--queue-num",
            "0",
            "--queue-bypass",
        ])
    }

    /// The helper that delays drone `i`'s queued packets (`swarm-lab delay-queue`, in its namespace).
    pub fn queue_helper(&self, i: usize, exe: &str, ms: u64, jitter_ms: u64, seed: u64) -> Cmd {
        let mut c = self.exec(i);
        c.extend(cmd(&[
            exe,
            "delay-queue",
            "--queue",
            "0",
            "--ms",
            &ms.to_string(),
            "--jitter-ms",
            &jitter_ms.to_string(),
            "--seed",
            &seed.wrapping_add(i as u64).to_string(),
        ]));
        c
    }

    /// Cuts (`cut`) or heals the links between groups `a` and `b`: a blackhole route for every address of
    /// the other side in each drone's namespace. Ids beyond the launch are ignored.
    pub fn partition(&self, a: &[u16], b: &[u16], cut: bool) -> Vec<Cmd> {
        let verb = if cut { "add" } else { "del" };
        let valid = |g: &[u16]| -> Vec<usize> {
            g.iter()
                .map(|&i| i as usize)
                .filter(|&i| i < self.n)
                .collect()
        };
        let (a, b) = (valid(a), valid(b));
        let mut c = Vec::new();
        for (from, to) in [(&a, &b), (&b, &a)] {
            for &i in from {
                for &j in to {
                    let dst = format!("{}/32", self.addr(j));
                    c.push(cmd(&[
                        "ip",
                        "-n",
                        &self.ns(i),
                        "route",
                        verb,
                        "blackhole",
                        &dst,
                    ]));
                }
            }
        }
        c
    }

    /// The hub's own address on the bridge, 10.201.0.2: where the launcher's read-only radio watcher
    /// (`swarm-lab radio-links`) dials the drones from, as one zenoh client of each.
    pub fn hub_addr(&self) -> Ipv4Addr {
        Ipv4Addr::new(10, 201, 0, 2)
    }

    /// Gives the hub's bridge its address (for the radio watcher).
    pub fn hub_address(&self) -> Cmd {
        let a = format!("{}/16", self.hub_addr());
        cmd(&["ip", "-n", &self.hub(), "addr", "add", &a, "dev", "br0"])
    }

    /// The radio's kernel rules in drone `i`'s namespace: an nftables set of the peers it cannot hear
    /// (empty: every link up) and a rule dropping every packet to or from them. Its own table, so it
    /// never meets the loss rule or a partition's routes.
    pub fn radio_table(&self, i: usize) -> Cmd {
        let (t, set) = (RADIO_TABLE, RADIO_SET);
        let script = format!(
            "add table inet {t}; add set inet {t} {set} {{ type ipv4_addr; }}; \
             add chain inet {t} out {{ type filter hook output priority -1; policy accept; }}; \
             add chain inet {t} in {{ type filter hook input priority -1; policy accept; }}; \
             add rule inet {t} out ip daddr @{set} drop; add rule inet {t} in ip saddr @{set} drop"
        );
        cmd(&["ip", "netns", "exec", &self.ns(i), "nft", &script])
    }

    /// The radio links of `changes` ((a, b, up) in order) as set element changes per drone namespace
    /// they touch (its index), in order: `(true, addr)` adds the peer at `addr` to that namespace's
    /// [`RADIO_SET`] (cuts the link), `(false, addr)` deletes it. `radio-links` sends each namespace's
    /// list as one nftables batch over netlink ([`crate::nft_netlink`]).
    pub fn radio_changes(
        &self,
        changes: &[(usize, usize, bool)],
    ) -> std::collections::BTreeMap<usize, Vec<(bool, Ipv4Addr)>> {
        let mut by_ns: std::collections::BTreeMap<usize, Vec<(bool, Ipv4Addr)>> =
            Default::default();
        for &(a, b, up) in changes {
            for (i, j) in [(a, b), (b, a)] {
                by_ns.entry(i).or_default().push((!up, self.addr(j)));
            }
        }
        by_ns
    }

    /// The command prefix that runs a program in drone `i`'s namespace (`ip netns exec` execs in place,
    /// so the child's pid is the drone's: kill and stop reach it directly).
    pub fn exec(&self, i: usize) -> Cmd {
        cmd(&["ip", "netns", "exec", &self.ns(i)])
    }
}

/// The namespace name prefix of the launcher with this pid.
pub fn prefix_of(pid: u32) -> String {
    format!("swarm{pid}")
}

/// Runs one command; the error names it and carries its stderr.
pub fn run(c: &Cmd) -> Result<()> {
    let (prog, args) = c.split_first().context("an empty command")?;
    let out = Command::new(prog)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("running `{}`", c.join(" ")))?;
    if !out.status.success() {
        bail!(
            "`{}` failed ({}): {}",
            c.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// Why `--netns` cannot work here, if it cannot: it needs root (to create namespaces) and iproute2's `ip`.
pub fn check_possible() -> Result<()> {
    let status = std::fs::read_to_string("/proc/self/status")
        .context("--netns needs Linux: /proc/self/status is unreadable")?;
    let euid = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .unwrap_or("?");
    if euid != "0" {
        bail!(
            "--netns needs root to create network namespaces (effective uid {euid}); run as root or without --netns"
        );
    }
    let ok = Command::new("ip")
        .args(["netns", "list"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    match ok {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => bail!("--netns: `ip netns list` failed ({s}): network namespaces are unavailable"),
        Err(e) => bail!("--netns needs iproute2's `ip` command: {e}"),
    }
}

/// Namespace names from `ip netns list` (each line: `name` or `name (id: N)`).
fn list_namespaces() -> Vec<String> {
    Command::new("ip")
        .args(["netns", "list"])
        .stderr(Stdio::null())
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter_map(|l| l.split_whitespace().next().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// Kills every process left in the namespaces named `<prefix>-*` and deletes them (their veths go
/// with them). Best effort: it runs on error paths and from the signal handler.
pub fn cleanup_prefix(prefix: &str) {
    let want = format!("{prefix}-");
    for ns in list_namespaces()
        .into_iter()
        .filter(|n| n.starts_with(&want))
    {
        if let Ok(o) = Command::new("ip").args(["netns", "pids", &ns]).output() {
            for pid in String::from_utf8_lossy(&o.stdout).split_whitespace() {
                let _ = Command::new("kill").args(["-9", pid]).status();
            }
        }
        let _ = Command::new("ip")
            .args(["netns", "del", &ns])
            .stderr(Stdio::null())
            .status();
    }
}

/// Deletes the namespaces of earlier launchers that died without cleaning up (kill -9): names
/// `swarm<pid>-*` whose pid no longer runs.
pub fn sweep_stale() {
    let mut dead = std::collections::BTreeSet::new();
    for ns in list_namespaces() {
        if let Some(pid) = ns
            .strip_prefix("swarm")
            .and_then(|r| r.split_once('-'))
            .and_then(|(p, _)| p.parse::<u32>().ok())
            && pid != std::process::id()
            && !std::path::Path::new(&format!("/proc/{pid}")).exists()
        {
            dead.insert(pid);
        }
    }
    for pid in dead {
        tracing::warn!(
            pid,
            "removing network namespaces a dead launcher left behind"
        );
        cleanup_prefix(&prefix_of(pid));
    }
}

/// How a delay was applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DelayHow {
    /// tc netem on each drone's link.
    Netem,
    /// NFQUEUE and a `delay-queue` helper per drone.
    Queue,
}

/// The namespaces of one launch, deleted when dropped (processes in them are killed first).
pub struct Netns {
    /// Names and addresses.
    pub plan: Plan,
    /// The `delay-queue` helpers, one per drone when they delay.
    helpers: Vec<std::process::Child>,
}

impl Netns {
    /// Creates the namespaces, the bridge and the links for `n` drones. On failure, removes what it made.
    pub fn create(n: usize) -> Result<Netns> {
        check_possible()?;
        sweep_stale();
        let net = Netns {
            plan: Plan::for_this_process(n),
            helpers: Vec::new(),
        };
        // A leftover of an earlier launcher with this very pid (pids are reused).
        cleanup_prefix(&net.plan.prefix);
        for c in net.plan.setup() {
            run(&c).context("setting up the drones' network namespaces")?;
        }
        Ok(net)
    }

    /// Loss on every drone's outgoing link.
    pub fn set_loss(&self, percent: f64) -> Result<()> {
        for i in 0..self.plan.n {
            run(&self.plan.loss(i, percent)).context("loss: nftables in a drone's namespace")?;
        }
        Ok(())
    }

    /// Delay on every drone's outgoing link: netem, or where the kernel has no sch_netem, NFQUEUE and a
    /// helper per drone. `Ok(None)` when neither works (the caller falls back to the in-node delay and
    /// says why: the returned text).
    pub fn set_delay(
        &mut self,
        ms: u64,
        jitter_ms: u64,
        exe: &std::path::Path,
        seed: u64,
    ) -> Result<std::result::Result<DelayHow, String>> {
        match run(&self.plan.delay(0, ms, jitter_ms)) {
            Ok(()) => {
                for i in 1..self.plan.n {
                    run(&self.plan.delay(i, ms, jitter_ms))
                        .context("delay: netem on a drone's link")?;
                }
                return Ok(Ok(DelayHow::Netem));
            }
            Err(e) if format!("{e:#}").contains("qdisc kind is unknown") => {}
            Err(e) => return Err(e.context("delay: netem on a drone's link")),
        }
        let exe = exe.display().to_string();
        for i in 0..self.plan.n {
            if let Err(e) = self.start_helper(i, &exe, ms, jitter_ms, seed) {
                return Ok(Err(format!(
                    "this kernel has no sch_netem and the NFQUEUE delay failed: {e:#}"
                )));
            }
        }
        Ok(Ok(DelayHow::Queue))
    }

    /// Starts drone `i`'s delay helper, waits until it holds the queue, then queues the drone's packets.
    fn start_helper(
        &mut self,
        i: usize,
        exe: &str,
        ms: u64,
        jitter_ms: u64,
        seed: u64,
    ) -> Result<()> {
        use std::io::BufRead;
        let c = self.plan.queue_helper(i, exe, ms, jitter_ms, seed);
        let mut child = Command::new(&c[0])
            .args(&c[1..])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting `{}`", c.join(" ")))?;
        let mut line = String::new();
        if let Some(out) = child.stdout.take() {
            let _ = std::io::BufReader::new(out).read_line(&mut line);
        }
        let bound = line.trim() == "bound";
        self.helpers.push(child);
        if !bound {
            bail!(
                "`{}` did not bind its queue (its error is above)",
                c.join(" ")
            );
        }
        run(&self.plan.queue_rule(i)).context("delay: the NFQUEUE rule in a drone's namespace")
    }

    /// Creates the namespaces of `k` routers on the bridge (`launch --netns --routers K`).
    pub fn add_routers(&self, k: usize) -> Result<()> {
        for r in 0..k {
            for c in self.plan.router_setup(r) {
                run(&c).context("setting up the routers' network namespaces")?;
            }
        }
        Ok(())
    }

    /// Cuts or heals the links between two groups.
    pub fn partition(&self, a: &[u16], b: &[u16], cut: bool) -> Result<()> {
        for c in self.plan.partition(a, b, cut) {
            run(&c).context(if cut {
                "cutting a partition"
            } else {
                "healing a partition"
            })?;
        }
        Ok(())
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for h in &mut self.helpers {
            let _ = h.kill();
            let _ = h.wait();
        }
        cleanup_prefix(&self.plan.prefix);
    }
}

/// On SIGINT, SIGTERM or SIGHUP: remove this launcher's namespaces (killing the drones in them) and
/// exit 130, since a signal skips the destructors that normally do it. Installed once per process.
pub fn cleanup_on_signal() -> Result<()> {
    static INSTALLED: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    if INSTALLED.get().is_some() {
        return Ok(());
    }
    use tokio::signal::unix::{SignalKind, signal};
    let prefix = prefix_of(std::process::id());
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("a runtime for the signal handler")?;
    let (mut int, mut term, mut hup) = {
        let _in_rt = rt.enter();
        let s = |k| signal(k).context("installing a signal handler");
        (
            s(SignalKind::interrupt())?,
            s(SignalKind::terminate())?,
            s(SignalKind::hangup())?,
        )
    };
    std::thread::spawn(move || {
        let which = rt.block_on(async {
            tokio::select! {
                _ = int.recv() => "SIGINT",
                _ = term.recv() => "SIGTERM",
                _ = hup.recv() => "SIGHUP",
            }
        });
        eprintln!("{which}: removing the network namespaces {prefix}-* and their drones");
        cleanup_prefix(&prefix);
        std::process::exit(130);
    });
    let _ = INSTALLED.set(());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> Plan {
        Plan {
            prefix: "swarm42".into(),
            n: 3,
        }
    }

    #[test]
    fn names_and_addresses_are_unique_and_private() {
        let p = plan();
        assert_eq!(p.hub(), "swarm42-hub");
        assert_eq!(p.ns(2), "swarm42-2");
        assert_eq!(p.endpoint(0), "tcp/10.201.0.10:7447");
        let big = Plan {
            prefix: "s".into(),
            n: 600,
        };
        let addrs: std::collections::BTreeSet<_> = (0..600).map(|i| big.addr(i)).collect();
        assert_eq!(addrs.len(), 600);
        assert!(addrs.iter().all(|a| a.is_private()));
        assert_eq!(big.addr(300), Ipv4Addr::new(10, 201, 1, 54));
    }

    #[test]
    fn setup_builds_a_bridge_in_the_hub_and_one_veth_per_drone() {
        let c = plan().setup();
        let s: Vec<String> = c.iter().map(|c| c.join(" ")).collect();
        assert_eq!(s[0], "ip netns add swarm42-hub");
        assert!(s.contains(&"ip -n swarm42-hub link add br0 type bridge".to_string()));
        assert!(s.contains(
            &"ip -n swarm42-hub link add v1 type veth peer name eth0 netns swarm42-1".to_string()
        ));
        assert!(s.contains(&"ip -n swarm42-2 addr add 10.201.0.12/16 dev eth0".to_string()));
        // Nothing touches the root namespace, and nobody gets a default route.
        assert!(c.iter().all(|c| c[1] == "-n" || c[1] == "netns"));
        assert!(!s.iter().any(|c| c.contains("default")));
        // The namespace of a drone exists before its veth end is moved into it.
        let add = s.iter().position(|c| c == "ip netns add swarm42-1");
        let veth = s
            .iter()
            .position(|c| c.contains("peer name eth0 netns swarm42-1"));
        assert!(add < veth);
    }

    #[test]
    fn routers_get_namespaces_of_their_own_on_the_bridge_apart_from_every_drone() {
        let p = plan();
        assert_eq!(p.router_ns(1), "swarm42-r1");
        assert_eq!(p.router_endpoint(0), "tcp/10.201.254.10:7447");
        let big = Plan {
            prefix: "s".into(),
            n: 512,
        };
        let drones: std::collections::BTreeSet<_> = (0..512).map(|i| big.addr(i)).collect();
        let routers: std::collections::BTreeSet<_> = (0..64).map(|k| big.router_addr(k)).collect();
        assert_eq!(routers.len(), 64);
        assert!(routers.is_disjoint(&drones) && !routers.contains(&big.hub_addr()));
        let s: Vec<String> = p.router_setup(2).iter().map(|c| c.join(" ")).collect();
        assert_eq!(s[0], "ip netns add swarm42-r2");
        assert!(s.contains(
            &"ip -n swarm42-hub link add r2 type veth peer name eth0 netns swarm42-r2".to_string()
        ));
        assert!(s.contains(&"ip -n swarm42-hub link set r2 master br0".to_string()));
        assert!(s.contains(&"ip -n swarm42-r2 addr add 10.201.254.12/16 dev eth0".to_string()));
        assert_eq!(p.exec_router(0).join(" "), "ip netns exec swarm42-r0");
    }

    #[test]
    fn faults_become_nft_tc_and_route_commands() {
        let p = plan();
        let l = p.loss(1, 10.0);
        assert_eq!(&l[..5], &["ip", "netns", "exec", "swarm42-1", "nft"]);
        assert!(l[5].ends_with("oifname \"eth0\" numgen random mod 10000 < 1000 drop"));
        assert_eq!(
            p.delay(0, 30, 0).join(" "),
            "tc -n swarm42-0 qdisc add dev eth0 root netem limit 100000 delay 30ms"
        );
        assert!(p.delay(0, 30, 5).join(" ").ends_with("delay 30ms 5ms"));
        assert_eq!(
            p.queue_rule(1).join(" "),
            "ip netns exec swarm42-1 iptables -w -A OUTPUT -o eth0 -j NFQUEUE --queue-num 0 --queue-bypass"
        );
        assert_eq!(
            p.queue_helper(2, "/bin/swarm-lab", 30, 5, 7).join(" "),
            "ip netns exec swarm42-2 /bin/swarm-lab delay-queue --queue 0 --ms 30 --jitter-ms 5 --seed 9"
        );
        let cut: Vec<String> = p
            .partition(&[0], &[1, 2, 9], true)
            .iter()
            .map(|c| c.join(" "))
            .collect();
        assert_eq!(
            cut,
            [
                "ip -n swarm42-0 route add blackhole 10.201.0.11/32",
                "ip -n swarm42-0 route add blackhole 10.201.0.12/32",
                "ip -n swarm42-1 route add blackhole 10.201.0.10/32",
                "ip -n swarm42-2 route add blackhole 10.201.0.10/32",
            ]
        );
        let heal = p.partition(&[0], &[1], false);
        assert_eq!(heal[0][4], "del");
        assert_eq!(p.exec(2).join(" "), "ip netns exec swarm42-2");
    }

    #[test]
    fn radio_links_become_nft_set_elements_in_both_namespaces() {
        let p = plan();
        let t = p.radio_table(1);
        assert_eq!(&t[..5], &["ip", "netns", "exec", "swarm42-1", "nft"]);
        assert!(t[5].contains("ip daddr @cut drop") && t[5].contains("ip saddr @cut drop"));
        let a = |i: usize| p.addr(i);
        let batch = p.radio_changes(&[(0, 2, false), (1, 2, false), (0, 2, true)]);
        assert_eq!(
            batch.into_iter().collect::<Vec<_>>(),
            [
                (0, vec![(true, a(2)), (false, a(2))]),
                (1, vec![(true, a(2))]),
                (2, vec![(true, a(0)), (true, a(1)), (false, a(0))]),
            ]
        );
        assert_eq!(a(2).to_string(), "10.201.0.12");
        assert_eq!(
            p.hub_address().join(" "),
            "ip -n swarm42-hub addr add 10.201.0.2/16 dev br0"
        );
    }

    #[test]
    fn a_failing_command_is_named_in_the_error() {
        let e = run(&cmd(&["false", "--flag"])).expect_err("false fails");
        assert!(format!("{e:#}").contains("`false --flag` failed"), "{e:#}");
        let e = run(&cmd(&["/nonexistent/prog"])).expect_err("missing");
        assert!(format!("{e:#}").contains("/nonexistent/prog"), "{e:#}");
    }
}
