//! Chaos: faults the launcher injects into a swarm on purpose, to show that nothing is lost.
//!
//! `swarm-node launch --chaos kill:2@40,stop:1@30-60,restart:1@80,partition:0-3|4-7@50-90,loss:10%`
//!
//! - `kill:N@R`: at round R, `kill -9` N live drones (chosen with the seeded generator).
//! - `stop:N@A-B`: at round A, SIGSTOP N live drones; SIGCONT them at round B.
//! - `restart:N@R`: at round R, start N killed drones again under the same id (a new incarnation).
//! - `partition:G|G@A-B`: from round A to round B, drones of one group (ids, `0-3` or `0,2,5`) ignore every
//!   message from the other group. Simulated at the receiver: each node drops those samples itself.
//! - `loss:P%`: each node drops P% of the data samples it receives (seeded, at the receiver).
//! - `delay:MS` or `delay:MS~JITTER`: each received sample is held MS ms (plus a seeded 0..=JITTER ms)
//!   before the core sees it, so samples also reorder.
//!
//! The process faults (kill, stop, restart) are real signals to real processes. Without `--netns`,
//! partition, loss and delay are applied inside the receiving node, not in the kernel's network stack:
//! the links stay up, so zenoh's liveliness tokens stay too and peers are presumed gone by the lease
//! alone. With `launch --netns` (`crate::netns`) the kernel applies them to the drones' own links.

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;
use coordinator_free::drone::DroneCore;

/// One fault of a chaos spec.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// Kill -9 `n` drones at round `at`.
    Kill { n: usize, at: u32 },
    /// SIGSTOP `n` drones from round `from`, SIGCONT at round `to`.
    Stop { n: usize, from: u32, to: u32 },
    /// Restart `n` killed drones at round `at`.
    Restart { n: usize, at: u32 },
    /// Two groups cut off from each other from round `from` to `to`.
    Partition {
        a: Vec<u16>,
        b: Vec<u16>,
        from: u32,
        to: u32,
    },
    /// Drop this share (percent) of received samples.
    Loss { percent: f64 },
    /// Hold every received sample `ms` ms plus a seeded share of `jitter_ms`.
    Delay { ms: u64, jitter_ms: u64 },
}

/// A parsed `--chaos` spec.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Chaos {
    /// The faults, in spec order.
    pub faults: Vec<Fault>,
    /// The spec as given.
    pub spec: String,
}

fn num<T: std::str::FromStr>(s: &str, what: &str) -> Result<T> {
    s.trim()
        .parse()
        .ok()
        .with_context(|| format!("{what}: {s:?} is not a number"))
}

fn range(s: &str, what: &str) -> Result<(u32, u32)> {
    let (a, b) = s
        .split_once('-')
        .with_context(|| format!("{what}: expected FROM-TO rounds, got {s:?}"))?;
    let (a, b) = (num(a, what)?, num(b, what)?);
    if b <= a {
        bail!("{what}: the end round {b} must come after {a}");
    }
    Ok((a, b))
}

fn group(s: &str) -> Result<Vec<u16>> {
    let mut ids = Vec::new();
    for part in s.split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u16, u16) = (num(a, "partition")?, num(b, "partition")?);
                ids.extend(a..=b);
            }
            None => ids.push(num(part, "partition")?),
        }
    }
    if ids.is_empty() {
        bail!("partition: an empty group");
    }
    Ok(ids)
}

impl std::str::FromStr for Chaos {
    type Err = anyhow::Error;

    fn from_str(spec: &str) -> Result<Chaos> {
        let mut faults = Vec::new();
        // Commas separate faults, except inside a partition's groups: split on `,` followed by a letter.
        let mut items: Vec<String> = Vec::new();
        for part in spec.split(',') {
            match items.last_mut() {
                Some(last)
                    if !part.starts_with(|c: char| c.is_ascii_alphabetic())
                        && last.starts_with("partition:") =>
                {
                    last.push(',');
                    last.push_str(part);
                }
                _ => items.push(part.to_string()),
            }
        }
        for item in items.iter().map(|s| s.trim()).filter(|s| !s.is_empty()) {
            let (kind, rest) = item
                .split_once(':')
                .with_context(|| format!("chaos fault {item:?} needs KIND:ARGS"))?;
            let at = |rest: &str| -> Result<(usize, String)> {
                let (n, r) = rest
                    .split_once('@')
                    .with_context(|| format!("{kind}: expected N@ROUND, got {rest:?}"))?;
                Ok((num(n, kind)?, r.to_string()))
            };
            faults.push(match kind {
                "kill" => {
                    let (n, r) = at(rest)?;
                    Fault::Kill {
                        n,
                        at: num(&r, kind)?,
                    }
                }
                "restart" => {
                    let (n, r) = at(rest)?;
                    Fault::Restart {
                        n,
                        at: num(&r, kind)?,
                    }
                }
                "stop" => {
                    let (n, r) = at(rest)?;
                    let (from, to) = range(&r, kind)?;
                    Fault::Stop { n, from, to }
                }
                "partition" => {
                    let (groups, r) = rest.split_once('@').with_context(|| {
                        format!("partition: expected A|B@FROM-TO, got {rest:?}")
                    })?;
                    let (a, b) = groups.split_once('|').with_context(|| {
                        format!("partition: expected two groups A|B, got {groups:?}")
                    })?;
                    let (from, to) = range(r, kind)?;
                    Fault::Partition {
                        a: group(a)?,
                        b: group(b)?,
                        from,
                        to,
                    }
                }
                "loss" => {
                    let p: f64 = num(rest.trim_end_matches('%'), kind)?;
                    if !(0.0..=100.0).contains(&p) {
                        bail!("loss: {p}% is not a share between 0 and 100");
                    }
                    Fault::Loss { percent: p }
                }
                "delay" => {
                    // `~` is the documented separator (shell-safe); `±` is accepted too.
                    let r = rest.replace('±', "~");
                    let (ms, jitter) = r.split_once('~').unwrap_or((&r, "0"));
                    let ms: u64 = num(ms.trim_end_matches("ms"), kind)?;
                    let jitter_ms: u64 = num(jitter.trim_end_matches("ms"), kind)?;
                    if ms + jitter_ms > 10_000 {
                        bail!("delay: {ms}~{jitter_ms} ms is longer than 10 s");
                    }
                    Fault::Delay { ms, jitter_ms }
                }
                k => {
                    bail!("unknown chaos fault {k:?} (kill, stop, restart, partition, loss, delay)")
                }
            });
        }
        Ok(Chaos {
            faults,
            spec: spec.to_string(),
        })
    }
}

impl Chaos {
    /// The loss percentage, if any.
    pub fn loss(&self) -> Option<f64> {
        self.faults.iter().find_map(|f| match f {
            Fault::Loss { percent } => Some(*percent),
            _ => None,
        })
    }

    /// The delay and its jitter, ms, if any.
    pub fn delay(&self) -> Option<(u64, u64)> {
        self.faults.iter().find_map(|f| match f {
            Fault::Delay { ms, jitter_ms } => Some((*ms, *jitter_ms)),
            _ => None,
        })
    }

    /// The partition, in the node flag's form `A|B@FROM-TO`, if any.
    pub fn partition_arg(&self) -> Option<String> {
        self.faults.iter().find_map(|f| match f {
            Fault::Partition { a, b, from, to } => {
                let g = |v: &[u16]| {
                    v.iter()
                        .map(|i| i.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                };
                Some(format!("{}|{}@{from}-{to}", g(a), g(b)))
            }
            _ => None,
        })
    }
}

/// Hidden `run` options the launcher passes to each drone for chaos runs.
#[derive(Args, Clone, Debug, Default)]
pub struct NodeChaos {
    /// Drop this percentage of received data samples (seeded by --chaos-seed and the id).
    #[arg(long, hide = true)]
    pub chaos_loss: Option<f64>,
    /// Seed of the drop decisions.
    #[arg(long, hide = true, default_value_t = 0)]
    pub chaos_seed: u64,
    /// Hold every received data sample this many ms before the core sees it.
    #[arg(long, hide = true)]
    pub chaos_delay_ms: Option<u64>,
    /// Plus a seeded 0..=this many ms per sample.
    #[arg(long, hide = true, default_value_t = 0)]
    pub chaos_jitter_ms: u64,
    /// Ignore messages between two groups during mission rounds FROM..TO: `A|B@FROM-TO`.
    #[arg(long, hide = true)]
    pub chaos_partition: Option<String>,
    /// The kernel cuts the --chaos-partition (`launch --netns`): drop nothing, only measure the repair.
    #[arg(long, hide = true)]
    pub chaos_partition_real: bool,
    /// Write the wall-clock millisecond of the first tick here (the launcher times rounds from it).
    #[arg(long, hide = true)]
    pub started_file: Option<std::path::PathBuf>,
    /// Append every cell this drone publishes as searched, one per line (ground truth for `cells_lost`).
    #[arg(long, hide = true)]
    pub journal: Option<std::path::PathBuf>,
}

/// splitmix64 of (seed, i): a uniform share in 0..1, the same for the same inputs on every run.
fn unit(seed: u64, i: u64) -> f64 {
    let mut z = seed.wrapping_add(i.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

fn drone_seed(seed: u64, id: u16) -> u64 {
    seed ^ (id as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The receiver-side loss filter: a seeded hash of (seed, id, sample number), so a run repeats.
pub struct LossFilter {
    share: f64,
    seed: u64,
    n: AtomicU64,
    /// Samples dropped.
    pub dropped: AtomicU64,
}

impl LossFilter {
    /// Drops `percent`% of samples.
    pub fn new(percent: f64, seed: u64, id: u16) -> Self {
        LossFilter {
            share: percent / 100.0,
            seed: drone_seed(seed, id),
            n: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
        }
    }

    /// Whether to drop the next sample.
    pub fn drop_next(&self) -> bool {
        let i = self.n.fetch_add(1, Ordering::Relaxed);
        let d = unit(self.seed, i) < self.share;
        if d {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        d
    }
}

/// The receiver-side delay: how long to hold each sample, with seeded jitter, so a run repeats.
pub struct Delay {
    ms: u64,
    jitter_ms: u64,
    seed: u64,
    n: AtomicU64,
}

impl Delay {
    /// Holds each sample `ms` plus 0..=`jitter_ms` ms.
    pub fn new(ms: u64, jitter_ms: u64, seed: u64, id: u16) -> Self {
        Delay {
            ms,
            jitter_ms,
            // A different stream from the loss filter's, which uses the same seed.
            seed: drone_seed(seed, id).rotate_left(17) ^ 0xD1B5_4A32_D192_ED03,
            n: AtomicU64::new(0),
        }
    }

    /// How long to hold the next sample.
    pub fn next_hold(&self) -> std::time::Duration {
        let i = self.n.fetch_add(1, Ordering::Relaxed);
        let j = (unit(self.seed, i) * (self.jitter_ms + 1) as f64) as u64;
        std::time::Duration::from_millis(self.ms + j.min(self.jitter_ms))
    }

    /// Starts the task that hands each held item to `out` once it is due (earliest first, so jitter
    /// reorders). Returns where to put `(due, item)`; call from inside the tokio runtime. Unbounded on
    /// the way in because zenoh's callbacks must not wait; `out` stays bounded and counts overflow as
    /// the caller does.
    pub fn line<T: Send + 'static>(
        out: tokio::sync::mpsc::Sender<T>,
    ) -> tokio::sync::mpsc::UnboundedSender<(tokio::time::Instant, T)> {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(tokio::time::Instant, T)>();
        tokio::spawn(async move {
            // (due, arrival number) keeps equal due times in arrival order.
            let mut held: std::collections::BTreeMap<(tokio::time::Instant, u64), T> =
                Default::default();
            let mut k = 0u64;
            loop {
                let next = held.keys().next().map(|&(due, _)| due);
                tokio::select! {
                    item = rx.recv() => match item {
                        Some((due, t)) => {
                            held.insert((due, k), t);
                            k += 1;
                        }
                        None => break,
                    },
                    _ = tokio::time::sleep_until(next.unwrap_or_else(tokio::time::Instant::now)), if next.is_some() => {
                        while let Some(entry) = held.first_entry() {
                            if entry.key().0 > tokio::time::Instant::now() {
                                break;
                            }
                            if out.try_send(entry.remove()).is_err() {
                                // The receiver is full or gone: the sample is lost, like a full queue.
                            }
                        }
                    }
                }
            }
        });
        tx
    }
}

/// A receiver-side partition: this drone's group, the other group and the window in mission rounds.
#[derive(Clone, Debug)]
pub struct Partition {
    other: BTreeSet<u16>,
    from: u32,
    to: u32,
    /// Messages dropped by the partition.
    pub dropped: u64,
    healed_at: Option<std::time::Instant>,
    pending: BTreeSet<u16>,
    /// Milliseconds from the heal until a digest or snapshot of every peer of the other side merged here.
    pub repair_ms: Option<u64>,
    /// The kernel cuts the links (`launch --netns`): drop nothing here, only measure the repair.
    real: bool,
}

impl Partition {
    /// Parses `A|B@FROM-TO` for drone `me`; `None` when `me` is in neither group.
    /// The partition the launcher passed to drone `me`, if any.
    pub fn from_args(c: &NodeChaos, me: u16) -> Result<Option<Partition>> {
        let Some(spec) = &c.chaos_partition else {
            return Ok(None);
        };
        Ok(Self::parse(spec, me)?.map(|p| Partition {
            real: c.chaos_partition_real,
            ..p
        }))
    }

    /// Parses `A|B@FROM-TO` for drone `me`; `None` when `me` is in neither group.
    pub fn parse(spec: &str, me: u16) -> Result<Option<Partition>> {
        let c: Chaos = format!("partition:{spec}").parse()?;
        let Some(Fault::Partition { a, b, from, to }) = c.faults.into_iter().next() else {
            bail!("--chaos-partition {spec:?}");
        };
        let other = if a.contains(&me) {
            b
        } else if b.contains(&me) {
            a
        } else {
            return Ok(None);
        };
        Ok(Some(Partition {
            other: other.into_iter().collect(),
            from,
            to,
            dropped: 0,
            healed_at: None,
            pending: BTreeSet::new(),
            repair_ms: None,
            real: false,
        }))
    }

    /// The mission round as this drone knows it: its own, or the furthest a live peer reported (a
    /// restarted drone starts again at 0).
    fn round(core: &DroneCore) -> u32 {
        core.members()
            .all()
            .filter_map(|(_, p)| p.state.map(|s| s.round))
            .chain(std::iter::once(core.round()))
            .max()
            .unwrap_or(0)
    }

    /// Whether a message from `sender` is cut off now.
    pub fn cuts(&mut self, core: &DroneCore, sender: u16) -> bool {
        let r = Self::round(core);
        let cut = !self.real && r >= self.from && r < self.to && self.other.contains(&sender);
        if cut {
            self.dropped += 1;
        }
        cut
    }

    /// Called every tick: notices the heal.
    pub fn tick(&mut self, core: &DroneCore) {
        if self.healed_at.is_none() && Self::round(core) >= self.to {
            self.healed_at = Some(std::time::Instant::now());
            // A real cut outlasting the lease makes the other side look gone here: wait for all of it.
            self.pending = core
                .members()
                .all()
                .filter(|(id, p)| self.other.contains(id) && (self.real || !p.gone))
                .map(|(id, _)| id)
                .collect();
            if self.pending.is_empty() {
                self.repair_ms = Some(0);
            }
        }
    }

    /// A digest or snapshot from `sender` merged.
    pub fn merged_repair(&mut self, sender: u16) {
        if let Some(t) = self.healed_at
            && self.repair_ms.is_none()
            && self.pending.remove(&sender)
            && self.pending.is_empty()
        {
            self.repair_ms = Some(t.elapsed().as_millis() as u64);
        }
    }
}

/// What the chaos run adds to the launch summary (all zero or absent without `--chaos`).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ChaosSummary {
    /// The `--chaos` spec, if any.
    #[serde(default)]
    pub chaos: Option<String>,
    /// The faults as applied: `round R: kill drone 3`, ...
    #[serde(default)]
    pub faults_applied: Vec<String>,
    /// Drones killed and not restarted.
    #[serde(default)]
    pub drones_lost: usize,
    /// Distinct cells published as searched by drone incarnations that were killed.
    #[serde(default)]
    pub cells_by_dead: usize,
    /// Cells published as searched by any incarnation but missing from a survivor's final map (the worst
    /// survivor): must be 0.
    #[serde(default)]
    pub cells_lost: usize,
    /// Rounds to target of the same mission without chaos (`--compare`).
    #[serde(default)]
    pub rounds_without_chaos: Option<u32>,
    /// After the partition healed: the slowest drone's ms until it merged a digest or snapshot of every
    /// peer of the other side.
    #[serde(default)]
    pub repair_ms: Option<u64>,
}

/// One process the launcher started: which drone, and what happened to it.
pub struct Incarnation {
    /// Drone id.
    pub id: usize,
    /// Its journal of published cells.
    pub journal: std::path::PathBuf,
    /// Killed by chaos.
    pub killed: bool,
    /// Currently stopped.
    pub stopped: bool,
}

/// Runs a chaos spec against the launcher's children: times rounds from the drones' start files.
pub struct Director {
    chaos: Chaos,
    rng: rand_xoshiro::Xoshiro256PlusPlus,
    tick_ms: u64,
    started_files: Vec<std::path::PathBuf>,
    t0: Option<u64>,
    done: Vec<bool>,
    /// Partitions (by fault index) whose cut is in the kernel now (`--netns`).
    cut: Vec<bool>,
    stop_ends: Vec<(u32, usize)>,
    /// Every process started, by child index.
    pub procs: Vec<Incarnation>,
    /// What was applied.
    pub applied: Vec<String>,
}

fn signal(pid: u32, sig: &str) {
    // `kill` from procps/util-linux: no libc binding needed for two signals.
    let _ = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status();
}

impl Director {
    /// A director for `chaos`, seeded.
    pub fn new(
        chaos: Chaos,
        seed: u64,
        tick_ms: u64,
        started_files: Vec<std::path::PathBuf>,
    ) -> Self {
        use rand::SeedableRng;
        let n = chaos.faults.len();
        Director {
            chaos,
            rng: rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed),
            tick_ms: tick_ms.max(1),
            started_files,
            t0: None,
            done: vec![false; n],
            cut: vec![false; n],
            stop_ends: Vec::new(),
            procs: Vec::new(),
            applied: Vec::new(),
        }
    }

    fn round(&mut self) -> Option<u32> {
        if self.t0.is_none() {
            self.t0 = self
                .started_files
                .iter()
                .filter_map(|p| std::fs::read_to_string(p).ok()?.trim().parse::<u64>().ok())
                .min();
        }
        let t0 = self.t0?;
        let now = crate::run::wall_us() / 1000;
        Some((now.saturating_sub(t0) / self.tick_ms) as u32)
    }

    /// Applies every fault due; `spawn(id)` starts drone `id` again and returns its child index. With
    /// `net` (`--netns`) partitions are cut and healed in the kernel here; loss and delay were set up
    /// before the drones started.
    pub fn step(
        &mut self,
        children: &mut Vec<std::process::Child>,
        exited: &[Option<bool>],
        net: Option<&crate::netns::Netns>,
        mut spawn: impl FnMut(usize, &mut Vec<std::process::Child>, &mut Vec<Incarnation>) -> Result<()>,
    ) -> Result<()> {
        use rand::Rng;
        let Some(round) = self.round() else {
            return Ok(());
        };
        let running = |procs: &[Incarnation], i: usize| {
            !procs[i].killed && exited.get(i).is_some_and(Option::is_none)
        };
        for (k, &(to, i)) in self.stop_ends.clone().iter().enumerate().rev() {
            if round >= to {
                signal(children[i].id(), "-CONT");
                self.procs[i].stopped = false;
                self.applied
                    .push(format!("round {round}: SIGCONT drone {}", self.procs[i].id));
                self.stop_ends.remove(k);
            }
        }
        // Nobody left to wait for: resume the stopped drones now rather than at their round.
        let others_running =
            (0..self.procs.len()).any(|i| running(&self.procs, i) && !self.procs[i].stopped);
        if !others_running {
            for s in &mut self.stop_ends {
                s.0 = 0;
            }
        }
        for f in 0..self.chaos.faults.len() {
            if self.done[f] {
                continue;
            }
            let fault = self.chaos.faults[f].clone();
            let (n, at) = match fault {
                Fault::Kill { n, at } | Fault::Restart { n, at } => (n, at),
                Fault::Stop { n, from, .. } => (n, from),
                Fault::Partition { a, b, from, to } if net.is_some() => {
                    let Some(net) = net else { continue };
                    if round >= from && !self.cut[f] {
                        net.partition(&a, &b, true)?;
                        self.cut[f] = true;
                        self.applied.push(format!(
                            "round {round}: cut {a:?} from {b:?} in the kernel (blackhole routes)"
                        ));
                    }
                    if round >= to && self.cut[f] {
                        net.partition(&a, &b, false)?;
                        self.done[f] = true;
                        self.applied
                            .push(format!("round {round}: healed the partition"));
                    }
                    continue;
                }
                Fault::Loss { .. } | Fault::Delay { .. } if net.is_some() => {
                    // In the kernel (or noted as in-node) since before the drones started.
                    self.done[f] = true;
                    continue;
                }
                Fault::Partition { .. } | Fault::Loss { .. } | Fault::Delay { .. } => {
                    // Applied by every node itself, from its first tick.
                    self.done[f] = true;
                    self.applied
                        .push(format!("in every node, at the receiver: {fault:?}"));
                    continue;
                }
            };
            if round < at {
                continue;
            }
            self.done[f] = true;
            for _ in 0..n {
                match fault {
                    Fault::Kill { .. } | Fault::Stop { .. } => {
                        let live: Vec<usize> = (0..self.procs.len())
                            .filter(|&i| running(&self.procs, i) && !self.procs[i].stopped)
                            .collect();
                        if live.is_empty() {
                            self.applied
                                .push(format!("round {round}: no live drone to {fault:?}"));
                            break;
                        }
                        let i = live[self.rng.random_range(0..live.len())];
                        let id = self.procs[i].id;
                        if let Fault::Stop { to, .. } = fault {
                            signal(children[i].id(), "-STOP");
                            self.procs[i].stopped = true;
                            self.stop_ends.push((to, i));
                            self.applied
                                .push(format!("round {round}: SIGSTOP drone {id}"));
                        } else {
                            let _ = children[i].kill();
                            self.procs[i].killed = true;
                            self.applied
                                .push(format!("round {round}: kill -9 drone {id}"));
                        }
                    }
                    Fault::Restart { .. } => {
                        let live_ids: BTreeSet<usize> = (0..self.procs.len())
                            .filter(|&i| !self.procs[i].killed)
                            .map(|i| self.procs[i].id)
                            .collect();
                        let dead: Vec<usize> = self
                            .procs
                            .iter()
                            .filter(|p| p.killed && !live_ids.contains(&p.id))
                            .map(|p| p.id)
                            .collect::<BTreeSet<_>>()
                            .into_iter()
                            .collect();
                        if dead.is_empty() {
                            self.applied
                                .push(format!("round {round}: no killed drone to restart"));
                            break;
                        }
                        let id = dead[self.rng.random_range(0..dead.len())];
                        spawn(id, children, &mut self.procs)?;
                        self.applied.push(format!(
                            "round {round}: restart drone {id} (new incarnation)"
                        ));
                    }
                    _ => {}
                }
            }
        }
        Ok(())
    }

    /// Fills the chaos part of a summary from the journals and the survivors' reports.
    pub fn summarise(&self, s: &mut crate::report::Summary, spec: &str) {
        let read = |p: &std::path::Path| -> BTreeSet<u32> {
            std::fs::read_to_string(p)
                .unwrap_or_default()
                .lines()
                .filter_map(|l| l.trim().parse().ok())
                .collect()
        };
        let mut all = BTreeSet::new();
        let mut by_dead = BTreeSet::new();
        for p in &self.procs {
            let cells = read(&p.journal);
            if p.killed {
                by_dead.extend(cells.iter().copied());
            }
            all.extend(cells);
        }
        let survivors: BTreeSet<usize> = self
            .procs
            .iter()
            .filter(|p| !p.killed)
            .map(|p| p.id)
            .collect();
        let ids: BTreeSet<usize> = self.procs.iter().map(|p| p.id).collect();
        let lost = ids.len() - survivors.len();
        let mut cells_lost = 0;
        for r in &s.drones {
            let bytes: Vec<u8> = (0..r.searched_bits.len() / 2)
                .filter_map(|i| u8::from_str_radix(&r.searched_bits[2 * i..2 * i + 2], 16).ok())
                .collect();
            let has = |c: u32| {
                bytes
                    .get(c as usize / 8)
                    .is_some_and(|b| b & (1 << (c % 8)) != 0)
            };
            cells_lost = cells_lost.max(all.iter().filter(|&&c| !has(c)).count());
        }
        let same = |f: fn(&crate::report::DroneReport) -> &String| {
            s.drones
                .first()
                .is_some_and(|a| s.drones.iter().all(|r| f(r) == f(a)))
        };
        s.maps_identical = same(|r| &r.map_hash);
        s.searched_identical = same(|r| &r.searched_hash);
        s.chaos.chaos = Some(spec.to_string());
        s.chaos.faults_applied = self.applied.clone();
        s.chaos.drones_lost = lost;
        s.chaos.cells_by_dead = by_dead.len();
        s.chaos.cells_lost = cells_lost;
        s.chaos.repair_ms = s.drones.iter().filter_map(|r| r.repair_ms).max();
        // Success under chaos: every survivor reported, reached the target, and lost nothing.
        s.success = s.drones.len() == survivors.len()
            && !s.drones.is_empty()
            && s.drones.iter().all(|r| r.success)
            && cells_lost == 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_issue_spec_parses() {
        let c: Chaos = "kill:2@40,stop:1@30-60,restart:1@80,partition:0-3|4-7@50-90,loss:10%"
            .parse()
            .expect("spec");
        assert_eq!(
            c.faults,
            vec![
                Fault::Kill { n: 2, at: 40 },
                Fault::Stop {
                    n: 1,
                    from: 30,
                    to: 60
                },
                Fault::Restart { n: 1, at: 80 },
                Fault::Partition {
                    a: vec![0, 1, 2, 3],
                    b: vec![4, 5, 6, 7],
                    from: 50,
                    to: 90
                },
                Fault::Loss { percent: 10.0 },
            ]
        );
        assert_eq!(c.loss(), Some(10.0));
        assert_eq!(c.partition_arg().as_deref(), Some("0,1,2,3|4,5,6,7@50-90"));
        let p: Chaos = "partition:0,2|1,3@5-9,kill:1@3".parse().expect("spec");
        assert_eq!(p.faults.len(), 2);
        assert!("kill:2".parse::<Chaos>().is_err());
        assert!("stop:1@9-3".parse::<Chaos>().is_err());
        assert!("loss:120%".parse::<Chaos>().is_err());
        assert!("smash:1@2".parse::<Chaos>().is_err());
    }

    #[test]
    fn delay_parses_with_and_without_jitter() {
        let c: Chaos = "delay:30,loss:10%".parse().expect("spec");
        assert_eq!(c.delay(), Some((30, 0)));
        let c: Chaos = "delay:30ms~10ms".parse().expect("spec");
        assert_eq!(
            c.faults,
            vec![Fault::Delay {
                ms: 30,
                jitter_ms: 10
            }]
        );
        let c: Chaos = "partition:0,1|2@3-9,delay:5±2".parse().expect("spec");
        assert_eq!(c.delay(), Some((5, 2)));
        assert_eq!(c.partition_arg().as_deref(), Some("0,1|2@3-9"));
        assert!("delay:-3".parse::<Chaos>().is_err());
        assert!("delay:abc".parse::<Chaos>().is_err());
        assert!("delay:30~x".parse::<Chaos>().is_err());
        assert!("delay:20000".parse::<Chaos>().is_err());
    }

    #[test]
    fn delay_is_seeded_and_within_its_jitter() {
        let a = Delay::new(30, 10, 7, 1);
        let b = Delay::new(30, 10, 7, 1);
        let ha: Vec<_> = (0..2000).map(|_| a.next_hold().as_millis()).collect();
        let hb: Vec<_> = (0..2000).map(|_| b.next_hold().as_millis()).collect();
        assert_eq!(ha, hb);
        assert!(ha.iter().all(|&h| (30..=40).contains(&h)));
        assert!(ha.contains(&30) && ha.contains(&40));
        let flat = Delay::new(30, 0, 7, 1);
        assert!((0..100).all(|_| flat.next_hold().as_millis() == 30));
    }

    #[tokio::test]
    async fn the_delay_line_holds_and_reorders_by_due_time() {
        let (out, mut rx) = tokio::sync::mpsc::channel(16);
        let line = Delay::line(out);
        let t = tokio::time::Instant::now();
        line.send((t + std::time::Duration::from_millis(60), "late"))
            .expect("send");
        line.send((t + std::time::Duration::from_millis(20), "early"))
            .expect("send");
        assert_eq!(rx.recv().await, Some("early"));
        assert!(t.elapsed() >= std::time::Duration::from_millis(20));
        assert_eq!(rx.recv().await, Some("late"));
        assert!(t.elapsed() >= std::time::Duration::from_millis(60));
    }

    #[test]
    fn a_real_partition_drops_nothing_in_the_node() {
        let c = NodeChaos {
            chaos_partition: Some("0|1@0-5".into()),
            chaos_partition_real: true,
            ..Default::default()
        };
        let p = Partition::from_args(&c, 0)
            .expect("parse")
            .expect("in a group");
        assert!(p.real);
        assert!(
            Partition::from_args(&NodeChaos::default(), 0)
                .expect("none")
                .is_none()
        );
    }

    #[test]
    fn loss_is_seeded_and_near_its_share() {
        let a = LossFilter::new(10.0, 7, 1);
        let b = LossFilter::new(10.0, 7, 1);
        let da: Vec<bool> = (0..10_000).map(|_| a.drop_next()).collect();
        let db: Vec<bool> = (0..10_000).map(|_| b.drop_next()).collect();
        assert_eq!(da, db);
        let n = da.iter().filter(|&&d| d).count();
        assert!((800..1200).contains(&n), "{n}");
    }
}
