//! `swarm-lab launch`: starts N drone processes on free loopback ports (or, with `--netns`, each in its
//! own network namespace: `crate::netns`) and watches them.
//!
//! The launcher only starts and watches processes and reads their reports when they end; no mission data
//! passes through it while they fly. Drones run as plain `swarm-node run`; with `--chaos` as
//! `swarm-lab drone`, the same drone with the lab's filters and recorder in its fault seam.

pub mod args;
pub mod drones;
pub mod files;
pub mod interrupt;
pub mod operator;
pub mod routers;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use coordinator_free::detection::Detection;
use node::drone::DroneReport;
use node::drone::link_protocol::LinkProtocol;

pub use args::{LaunchArgs, MAX_AGENTS};
pub use drones::{
    Binaries, Children, DroneFlags, ZENOH_RUNTIME, free_ports, loopback_endpoints, tie_to_launcher,
};
pub use files::{Scratch, check_writable, write_summary};
pub use interrupt::Interrupted;

use crate::chaos::director::{Director, Incarnation};
use crate::chaos::{Chaos, Fault};
use crate::netns::{DelayHow, Netns};
use crate::summary::{Summary, summarize};

/// One launch under way: where its files go, its network, and how its drones are started.
struct Launch<'a> {
    args: &'a LaunchArgs,
    bins: &'a Binaries,
    dir: PathBuf,
    /// Declared before the children, so it is dropped (namespaces deleted) after they are killed.
    net: Option<Netns>,
    endpoints: Vec<String>,
    chaos_seed: u64,
    /// The delay the drones apply themselves (none when the kernel does it).
    node_delay: Option<(u64, u64)>,
    started_files: Vec<PathBuf>,
    /// `--radio-range`: the `radio-links` helper in the hub namespace, and the file it counts in.
    radio: Option<(Child, PathBuf)>,
    /// `--routers K`: where the routers listen (drones attach to them instead of meshing).
    router_plan: Option<routers::RouterPlan>,
    /// The routers, once started: they outlive the drones (this is dropped after `fly`'s children).
    routers: Option<routers::Routers>,
}

/// Zenoh's link lease under kernel loss, ms. Measured 2026-12-15 (`ss -tnio` in the drones' namespaces
/// at 30% loss, 50~20 ms delay): TCP's retransmission timeout was 300-400 ms and backed off to 2.4-13 s;
/// with the 1 s lease zenoh closed a link whenever one segment was lost twice running (17 leases out
/// in one 6-drone mission, every drone stopped by the grace with maps that differed). 4 s outlasts
/// three retransmissions of one segment; the membership lease (claims) stays --lease-ms.
pub const LOSSY_LINK_LEASE_MS: u64 = 4000;

/// Zenoh's handshake deadline under kernel loss, ms (`swarm-node run --handshake-ms`): at 30% loss most
/// dials missed the 2 s default ("deadline has elapsed" in zenoh's log), and after 10 s at the start
/// barrier drones had heard 1 to 5 of their 5 peers. 10 s lets TCP retransmit a lost SYN twice and a
/// lost handshake message once at its 3 s fallback timeout. Safe here: the namespaces hold no one else.
pub const LOSSY_HANDSHAKE_MS: u64 = 10_000;

/// Starts the drones (found next to this executable), waits for them and summarizes.
pub fn launch(args: &LaunchArgs) -> Result<Summary> {
    launch_with(args, &Binaries::beside_current_exe()?)
}

/// Starts the drones from `bins`, waits for them and summarizes. Writes no file: the caller prints the
/// summary first and then writes `args.report` ([`write_summary`]), so a bad path cannot lose it; the
/// path is checked (and its folders created) here, before any drone flies. A SIGINT or SIGTERM ends
/// the drones and returns [`Interrupted`] with the summary of those that had reported; so does an error
/// while they fly.
pub fn launch_with(args: &LaunchArgs, bins: &Binaries) -> Result<Summary> {
    bins.check()?;
    interrupt::catch()?;
    if let Some(p) = &args.report {
        check_writable(p)?;
    }
    // Check the mission here once, so a bad file fails before N processes start.
    let mission = args.mission.load()?;
    if args.export.is_some() {
        crate::field::check_exportable(&mission)?;
    }
    if let Some(c) = &args.chaos {
        c.check(args.agents, mission.cap_rounds)?;
        c.check_routers(args.routers.unwrap_or(0))?;
    }
    if args.netns && args.routers.is_some() {
        refuse_drone_to_drone_faults_behind_routers(args)?;
    }
    // Fails now, naming the option, if the link cannot be had in this mode (QUIC without credentials).
    args.transport
        .endpoint("tcp/127.0.0.1:1", args.secure.is_some())?;
    if args.radio().is_some() && args.transport != LinkProtocol::Tcp {
        bail!(
            "--radio-range follows the drones over tcp only (its helper dials them over tcp); drop --transport"
        );
    }
    if let Some(dir) = &args.secure {
        let last = u16::try_from(args.agents - 1).context("--agents is too large")?;
        node::secure::Credentials::load(dir, node::secure::Role::Drone(last))?;
        if let Some(k) = args.routers {
            let last = u16::try_from(k - 1).context("--routers is too large")?;
            node::secure::Credentials::load(dir, node::secure::Role::Router(last))?;
        }
    }
    let rounds_without_chaos = match (&args.chaos, args.compare) {
        (Some(_), true) => {
            let clean = LaunchArgs {
                chaos: None,
                compare: false,
                report: None,
                dir: None,
                export: None,
                ..args.clone()
            };
            launch_with(&clean, bins)?.rounds_to_target
        }
        _ => None,
    };
    // Dropped last, after the drones are gone, however this ends.
    let scratch = Scratch::create(args.dir.as_deref())?;
    let mut l = Launch::prepare(args, bins, scratch.dir.clone())?;
    l.announce(mission.fingerprint, mission.detection);
    let kernel_notes = l.kernel_faults()?;
    l.start_radio(mission.fingerprint)?;
    l.start_routers()?;
    let mut summary = l.fly(kernel_notes, mission.target)?;
    let (grid, seed) = (&mission.grid, args.mission.seed);
    let reports = &summary.drones;
    (summary.survivor).place_survivor(grid, mission.detection, seed, mission.spawn, reports);
    summary.chaos.rounds_without_chaos = rounds_without_chaos.filter(|_| args.chaos.is_some());
    summary.field = crate::field::FieldSummary::of(
        &mission,
        summary.rounds_to_target,
        summary.rounds_to_target_max,
    );
    if let Some(dir) = &args.export {
        let written = crate::field::export(dir, &mission, &summary.drones)?;
        summary.field.exported = written.iter().map(|p| p.display().to_string()).collect();
    }
    Ok(summary)
}

/// `--netns --routers`: the drones talk through their ground stations, so faults that cut or lose
/// packets between two drones' namespaces would not touch a drone's traffic there; refused rather
/// than silently doing nothing.
fn refuse_drone_to_drone_faults_behind_routers(args: &LaunchArgs) -> Result<()> {
    if args.radio().is_some() {
        bail!(
            "--radio-range cuts links between drones; with --routers the drones talk to their routers only: drop one"
        );
    }
    if let Some(c) = &args.chaos
        && c.partition_arg().is_some()
    {
        bail!(
            "chaos partition under --netns cuts routes between drones; with --routers their traffic goes through the routers: use it without --netns, or kill-router"
        );
    }
    Ok(())
}

/// `n` loopback ports: the first on `--observer-port` when given (checked free now, so a taken port
/// fails before any drone starts), the others on free ports. The observer's is drone 0's, or router
/// 0's with `--routers`.
fn loopback_ports(args: &LaunchArgs, n: usize) -> Result<Vec<u16>> {
    let Some(first) = args.observer_port else {
        return free_ports(n);
    };
    std::net::TcpListener::bind(("127.0.0.1", first))
        .with_context(|| format!("--observer-port {first}: the port is not free on 127.0.0.1"))?;
    let mut ports = vec![first];
    ports.extend(
        free_ports(n)?
            .into_iter()
            .filter(|&p| p != first)
            .take(n - 1),
    );
    Ok(ports)
}

impl<'a> Launch<'a> {
    /// The network (namespaces or loopback ports) and the endpoints on it.
    fn prepare(args: &'a LaunchArgs, bins: &'a Binaries, dir: PathBuf) -> Result<Self> {
        let net = match args.netns {
            true => {
                crate::netns::cleanup_on_signal()?;
                let n = Netns::create(args.agents)?;
                n.add_routers(args.routers.unwrap_or(0))?;
                Some(n)
            }
            false => None,
        };
        let secure = args.secure.is_some();
        let endpoints: Vec<String> = match &net {
            Some(n) => (0..args.agents).map(|i| n.plan.endpoint(i)).collect(),
            None if args.routers.is_some() => loopback_endpoints(&free_ports(args.agents)?, secure),
            None => loopback_endpoints(&loopback_ports(args, args.agents)?, secure),
        };
        if args.routers.is_some() && args.transport != LinkProtocol::Tcp {
            bail!(
                "--routers: `swarm-node router` listens on tcp (tls with --secure) only; drop --transport"
            );
        }
        let router_plan = match (args.routers, &net) {
            (Some(k), Some(n)) => Some(routers::RouterPlan {
                endpoints: (0..k)
                    .map(|r| args.transport.endpoint(&n.plan.router_endpoint(r), secure))
                    .collect::<Result<_>>()?,
            }),
            (Some(k), None) => Some(routers::RouterPlan {
                endpoints: loopback_endpoints(&loopback_ports(args, k)?, secure),
            }),
            (None, _) => None,
        };
        // Secure drones speak TLS on the same addresses (listen, seeds and the observer's alike); every
        // endpoint is written for the link protocol (`--transport`).
        let endpoints = endpoints
            .iter()
            .map(|e| args.transport.endpoint(e, secure))
            .collect::<Result<Vec<_>>>()?;
        let started_files = (0..args.agents)
            .map(|id| dir.join(format!("started-{id}")))
            .collect();
        Ok(Launch {
            args,
            bins,
            dir,
            net,
            endpoints,
            chaos_seed: args.chaos_seed.unwrap_or(args.mission.seed),
            node_delay: args.chaos.as_ref().and_then(Chaos::delay),
            started_files,
            radio: None,
            router_plan,
            routers: None,
        })
    }

    /// Where an observer or operator joins: router 0 with `--routers`, else drone 0.
    fn entry_endpoint(&self) -> &str {
        match &self.router_plan {
            Some(p) => &p.endpoints[0],
            None => &self.endpoints[0],
        }
    }

    /// With `--routers K`: starts the routers and waits until they listen, before any drone.
    fn start_routers(&mut self) -> Result<()> {
        let Some(plan) = self.router_plan.clone() else {
            return Ok(());
        };
        let secure = self.args.secure.as_deref();
        // The drones' link lease (`swarm-node run --link-lease-ms`, else its default for this tick), so
        // both ends of a link agree.
        let lease = self
            .link_lease_ms()
            .unwrap_or_else(|| node::drone::leases::lease_ms(self.args.tick_ms));
        let net = self.net.as_ref().map(|n| &n.plan);
        self.routers = Some(routers::start(
            self.bins, plan, lease, secure, &self.dir, net,
        )?);
        Ok(())
    }

    /// Where an observer (`observer/`: `python -m swarm_observer --connect ...`) can join, before any
    /// drone starts: drone 0's address; the mission fingerprint tells this mission apart from others,
    /// and below P = 1 the POD is what the observer needs for its `--pod` (it is not on the wire).
    fn announce(&self, fingerprint: u64, detection: Detection) {
        let shown = self.entry_endpoint();
        let pod = match detection.is_certain() {
            true => String::new(),
            false => format!(", --pod {detection}"),
        };
        let credentials = match &self.args.secure {
            Some(d) => format!(", credentials --secure {}", d.display()),
            None => String::new(),
        };
        let place = match (&self.net, &self.router_plan) {
            (Some(n), Some(_)) => format!(" in network namespace {}", n.plan.router_ns(0)),
            (Some(n), None) => format!(" in network namespace {}", n.plan.ns(0)),
            (None, _) => String::new(),
        };
        let line = format!(
            "observer endpoint: {shown}{place} (mission {fingerprint:016x}{pod}{credentials})"
        );
        if self.args.json {
            eprintln!("{line}");
        } else {
            println!("{line}");
        }
    }

    /// With --netns, loss and delay go into the kernel before any drone starts; a delay the kernel
    /// cannot apply (no sch_netem, no NFQUEUE) falls back to the in-drone one. Returns what was done.
    fn kernel_faults(&mut self) -> Result<Vec<String>> {
        let mut notes = Vec::new();
        let (Some(n), Some(c)) = (self.net.as_mut(), &self.args.chaos) else {
            return Ok(notes);
        };
        if let Some(p) = c.loss() {
            n.set_loss(p)?;
            notes.push(format!(
                "in the kernel: loss {p}% of the packets each drone sends (nftables)"
            ));
        }
        if let Some((ms, j)) = c.delay() {
            match n.set_delay(ms, j, &self.bins.lab, self.chaos_seed)? {
                Ok(how) => {
                    self.node_delay = None;
                    let how = match how {
                        DelayHow::Netem => "tc netem",
                        DelayHow::Queue => {
                            "NFQUEUE + delay-queue helper: this kernel has no sch_netem"
                        }
                    };
                    notes.push(format!(
                        "in the kernel: delay {ms}~{j} ms of the packets each drone sends ({how})"
                    ));
                }
                Err(why) => notes.push(format!(
                    "delay {ms}~{j} ms simulated in each receiving node: {why}"
                )),
            }
        }
        Ok(notes)
    }

    /// With `--radio-range`: the radio's kernel rules in every drone's namespace (every link up: all
    /// drones start on the spawn), and the `radio-links` helper that follows their moves, started in the
    /// hub namespace before any drone.
    fn start_radio(&mut self, fingerprint: u64) -> Result<()> {
        let (Some(n), Some(range)) = (self.net.as_ref(), self.args.radio()) else {
            return Ok(());
        };
        let plan = &n.plan;
        crate::netns::run(&plan.hub_address()).context("radio: the hub's address")?;
        for i in 0..plan.n {
            crate::netns::run(&plan.radio_table(i))
                .context("radio: nftables in a drone's namespace")?;
        }
        let count = self.dir.join("radio-link-changes");
        let mut cmd = Command::new("ip");
        cmd.args(["netns", "exec", &plan.hub()])
            .arg(&self.bins.lab)
            .args([
                "radio-links",
                "--range",
                &range.to_string(),
                "--prefix",
                &plan.prefix,
            ])
            .args([
                "--agents",
                &plan.n.to_string(),
                "--mission",
                &format!("{fingerprint:016x}"),
            ])
            .arg("--count-file")
            .arg(&count)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .env("RUST_LOG", "warn,zenoh=off");
        tie_to_launcher(&mut cmd);
        let child = cmd
            .spawn()
            .context("starting the radio (swarm-lab radio-links)")?;
        self.radio = Some((child, count));
        Ok(())
    }

    /// Stops the radio helper; the links it raised or cut (`None` without a radio, or if it never
    /// counted).
    fn stop_radio(&mut self) -> Option<u64> {
        let (child, count) = self.radio.as_mut()?;
        let _ = child.kill();
        let _ = child.wait();
        std::fs::read_to_string(count).ok()?.trim().parse().ok()
    }

    /// Zenoh's link lease for the drones, when not their membership lease: `--link-lease-ms`, else
    /// [`LOSSY_LINK_LEASE_MS`] (or the tick's lease, if longer) while the kernel drops packets
    /// (`--netns` with `loss:`); the handshake deadline follows it.
    fn link_lease_ms(&self) -> Option<u64> {
        let lossy = self.args.chaos.as_ref().and_then(Chaos::loss).is_some();
        let lease = node::drone::leases::lease_ms(self.args.tick_ms).max(LOSSY_LINK_LEASE_MS);
        self.args
            .link_lease_ms
            .or((self.net.is_some() && lossy).then_some(lease))
    }

    /// The program and arguments of drone `id`'s `k`-th process, and its journal.
    fn drone_command(&self, id: usize, k: usize) -> (PathBuf, Vec<String>, PathBuf) {
        let flags = DroneFlags {
            endpoints: &self.endpoints,
            mission: &self.args.mission,
            tick_ms: self.args.tick_ms,
            max_seconds: self.args.timeout_s,
            secure: self.args.secure.as_deref(),
            insecure: self.net.is_some(),
            routers: self.router_plan.as_ref(),
        };
        let report = self.dir.join(format!("drone-{id}.json"));
        let journal = self.dir.join(format!("drone-{id}-{k}.journal"));
        let mut link = vec!["--transport".to_string(), self.args.transport.name().into()];
        if self.router_plan.is_none() {
            link.extend(["--zenoh-mode".into(), self.args.zenoh_mode.name().into()]);
        }
        if let Some(ms) = self.link_lease_ms() {
            link.extend(["--link-lease-ms".into(), ms.to_string()]);
            link.extend(["--handshake-ms".into(), LOSSY_HANDSHAKE_MS.to_string()]);
        }
        let Some(c) = &self.args.chaos else {
            let a = std::iter::once("run".to_string())
                .chain(flags.for_drone(id, &report))
                .chain(link)
                .collect();
            return (self.bins.node.clone(), a, journal);
        };
        let mut a = vec!["drone".to_string()];
        a.extend(flags.for_drone(id, &report));
        a.extend(link);
        a.extend([
            "--journal".into(),
            journal.display().to_string(),
            "--chaos-seed".into(),
            self.chaos_seed.to_string(),
            "--started-file".into(),
            self.started_files[id].display().to_string(),
            "--reached-file".into(),
            crate::chaos::director::reached_file(&self.started_files[id])
                .display()
                .to_string(),
        ]);
        if let Some(p) = c.loss().filter(|_| self.net.is_none()) {
            a.extend(["--chaos-loss".into(), p.to_string()]);
        }
        if let Some((ms, j)) = self.node_delay {
            a.extend([
                "--chaos-delay-ms".into(),
                ms.to_string(),
                "--chaos-jitter-ms".into(),
                j.to_string(),
            ]);
        }
        if let Some(p) = c.partition_arg() {
            a.extend(["--chaos-partition".into(), p]);
            if self.net.is_some() {
                // The kernel cuts; the drone only measures the repair.
                a.push("--chaos-partition-real".into());
            }
        }
        (self.bins.lab.clone(), a, journal)
    }

    /// Starts drone `id`'s `k`-th process: the binary itself, or `ip netns exec <its namespace> <binary>`.
    fn spawn(&self, id: usize, k: usize) -> Result<(Child, Incarnation)> {
        let (program, args, journal) = self.drone_command(id, k);
        let mut cmd = match &self.net {
            Some(n) => {
                let pre = n.plan.exec(id);
                let mut c = Command::new(&pre[0]);
                c.args(&pre[1..]).arg(&program);
                c
            }
            None => Command::new(&program),
        };
        // A process resumed after SIGSTOP can deadlock zenoh's session teardown when every zenoh runtime
        // is handed over to one worker thread (seen in 3 of 6 `stop` runs): stop faults keep zenoh's own
        // threads. So do real network faults (`--netns`): under 20% kernel loss a drone on the one
        // worker could stay cut off from every peer for the whole mission (docs/reliability.md).
        let stops = self
            .args
            .chaos
            .as_ref()
            .is_some_and(|c| c.faults.iter().any(|f| matches!(f, Fault::Stop { .. })));
        if stops || self.net.is_some() {
            cmd.env_remove("ZENOH_RUNTIME");
        } else {
            cmd.env("ZENOH_RUNTIME", ZENOH_RUNTIME);
        }
        cmd.args(args).stdin(Stdio::null()).stdout(Stdio::null());
        if std::env::var_os("RUST_LOG").is_none() {
            // zenoh logs ~10 harmless errors when many peers stop at once; keep them out of the way.
            cmd.env("RUST_LOG", "warn,zenoh=off");
        }
        tie_to_launcher(&mut cmd);
        let child = cmd
            .spawn()
            .with_context(|| format!("starting drone {id} ({})", program.display()))?;
        let inc = Incarnation {
            id,
            journal,
            killed: false,
            stopped: false,
        };
        Ok((child, inc))
    }

    /// Starts every drone, runs the chaos, waits for the drones' exits and summarizes their reports.
    fn fly(mut self, kernel_notes: Vec<String>, target: f64) -> Result<Summary> {
        let args = self.args;
        let started = Instant::now();
        let mut director = args.chaos.clone().map(|c| {
            let files = self.started_files.clone();
            let mut d = Director::new(c, self.chaos_seed, args.tick_ms, files);
            d.applied.extend(kernel_notes);
            d.router_pids = self.routers.as_ref().map(|r| r.pids()).unwrap_or_default();
            d
        });
        let mut children = Children::default();
        let mut procs = Vec::new();
        for id in 0..args.agents {
            let _ = std::fs::remove_file(self.dir.join(format!("drone-{id}.json")));
            let (child, inc) = self.spawn(id, 0)?;
            children.0.push(child);
            procs.push(inc);
        }
        if let Some(d) = director.as_mut() {
            d.procs = procs;
        }
        let operators = self.start_operators()?;
        let watched = self.watch(&mut children, director.as_mut(), started);
        drop(children);
        let router_cpu_ms = self.routers.as_ref().map(routers::Routers::cpu_ms);
        let operator_runs = operators
            .into_iter()
            .map(|o| o.finish(Duration::from_secs(2)))
            .collect();
        let link_changes = self.stop_radio();
        // The namespaces go only once every drone in them is gone.
        self.net = None;
        let wall_s = started.elapsed().as_secs_f64();
        let ids: Vec<usize> = match &director {
            Some(d) => d.procs.iter().map(|p| p.id).collect(),
            None => (0..args.agents).collect(),
        };
        let reports = self.read_reports(&ids);
        let mut summary = summarize(args.agents, reports, target, wall_s);
        summary.operator_runs = operator_runs;
        summary.radio_range = args.radio().filter(|_| self.radio.is_some());
        summary.link_changes = link_changes;
        summary.routers = args.routers;
        summary.zenoh_mode = Some(crate::summary::zenoh_mode(args.routers, args.zenoh_mode).into());
        summary.router_cpu = router_cpu_ms.map(|ms| ms as f64 / (wall_s * 1000.0).max(1.0));
        if let (Some(d), Some(c)) = (&director, &args.chaos) {
            d.summarize(&mut summary, &c.spec);
        }
        let cause = match (watched, interrupt::caught()) {
            (Err(e), _) => interrupt::Cause::Error(e),
            (Ok(()), Some(signal)) => interrupt::Cause::Signal(signal),
            (Ok(()), None) => return Ok(summary),
        };
        Err(Interrupted {
            cause,
            summary: Box::new(summary),
        }
        .into())
    }

    /// Starts one operator per `--operator-at`, against drone 0 (each waits for its round itself).
    fn start_operators(&self) -> Result<Vec<operator::Operator>> {
        let a = self.args;
        a.operator_at
            .iter()
            .enumerate()
            .map(|(k, at)| {
                operator::start(&self.bins.node, at, k, self.entry_endpoint(), a, &self.dir)
            })
            .collect()
    }

    /// Polls the children until all exited (or the timeout, or a SIGINT or SIGTERM), stepping the
    /// director.
    fn watch(
        &self,
        children: &mut Children,
        mut director: Option<&mut Director>,
        started: Instant,
    ) -> Result<()> {
        let deadline = started + Duration::from_secs(self.args.timeout_s + 5);
        let mut exited = vec![None; children.0.len()];
        while exited.iter().any(Option::is_none)
            && Instant::now() < deadline
            && interrupt::caught().is_none()
        {
            if let Some(d) = director.as_deref_mut() {
                let mut respawn =
                    |id: usize, kids: &mut Vec<Child>, procs: &mut Vec<Incarnation>| {
                        let k = procs.iter().filter(|p| p.id == id).count();
                        let (child, inc) = self
                            .spawn(id, k)
                            .with_context(|| format!("restarting drone {id}"))?;
                        kids.push(child);
                        procs.push(inc);
                        Ok(())
                    };
                d.step(&mut children.0, &exited, self.net.as_ref(), &mut respawn)?;
                exited.resize(children.0.len(), None);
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
        Ok(())
    }

    /// Every report the drones `ids` wrote, one per drone, whatever their exit: a drone stopped by the
    /// round cap or its deadline exits 1 but still reports what it found. Killed processes write none
    /// (each drone's file was removed before its first start).
    fn read_reports(&self, ids: &[usize]) -> Vec<DroneReport> {
        let mut reports = Vec::new();
        let unique: std::collections::BTreeSet<usize> = ids.iter().copied().collect();
        for id in unique {
            let p = self.dir.join(format!("drone-{id}.json"));
            if !p.exists() {
                continue;
            }
            match read_report(&p) {
                Ok(r) => reports.push(r),
                Err(e) => tracing::warn!(drone = id, "no readable report: {e:#}"),
            }
        }
        reports
    }
}

/// Reads one drone's JSON report.
pub fn read_report(p: &Path) -> Result<DroneReport> {
    let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: not a drone report", p.display()))
}
