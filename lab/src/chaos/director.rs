//! The director: applies a chaos spec's process faults (real signals to the launcher's children) and,
//! with `--netns`, cuts and heals partitions in the kernel, at their rounds; then sums up what they cost.
//!
//! The mission ends when the first drone's merged map shows the target (its reached file): a fault
//! still due then is not applied but reported as such, a stopped drone is resumed and a kernel cut
//! healed, so a late fault neither changes nor fails a mission that is already over.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Child;

use anyhow::Result;
use node::drone::DroneReport;
use rand::Rng;

use super::spec::{Chaos, Fault};
use crate::netns::Netns;
use crate::summary::{Summary, latencies, percentile};

/// One process the launcher started: which drone, and what happened to it.
pub struct Incarnation {
    /// Drone id.
    pub id: usize,
    /// Its journal of published cells.
    pub journal: PathBuf,
    /// Killed by chaos.
    pub killed: bool,
    /// Currently stopped.
    pub stopped: bool,
}

/// Starts drone `id` again: pushes its new child and incarnation.
pub type Respawn<'a> = dyn FnMut(usize, &mut Vec<Child>, &mut Vec<Incarnation>) -> Result<()> + 'a;

/// Runs a chaos spec against the launcher's children: times rounds from the drones' start files.
pub struct Director {
    chaos: Chaos,
    rng: rand_xoshiro::Xoshiro256PlusPlus,
    tick_ms: u64,
    started_files: Vec<PathBuf>,
    t0: Option<u64>,
    /// The round the first drone's map showed the target (from the reached files), once one did.
    ended: Option<u32>,
    /// The latest round stepped.
    last_round: u32,
    done: Vec<bool>,
    /// Partitions (by fault index) whose cut is in the kernel now (`--netns`); without it, the network
    /// faults already noted as applied in every drone.
    cut: Vec<bool>,
    stop_ends: Vec<(u32, usize)>,
    /// Every process started, by child index.
    pub procs: Vec<Incarnation>,
    /// The routers' process ids, by router number (`launch --routers K`; empty for a flat mesh).
    pub router_pids: Vec<u32>,
    /// What was applied.
    pub applied: Vec<String>,
}

fn signal(pid: u32, sig: &str) {
    // `kill` from procps/util-linux: no libc binding needed for two signals.
    let _ = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status();
}

/// Where a lab drone writes the time its merged map first showed the target (`swarm-lab drone
/// --reached-file`): beside its start file, `reached-<id>` for `started-<id>`.
pub fn reached_file(started_file: &Path) -> PathBuf {
    let name = started_file
        .file_name()
        .map_or_else(|| "started".into(), |n| n.to_string_lossy().into_owned());
    started_file.with_file_name(name.replacen("started", "reached", 1))
}

/// The earliest wall-clock millisecond in any of `files` (each holds one), if one exists yet.
fn earliest_stamp(files: impl Iterator<Item = PathBuf>) -> Option<u64> {
    files
        .filter_map(|p| std::fs::read_to_string(p).ok()?.trim().parse::<u64>().ok())
        .min()
}

/// The cells a journal lists (none if it is missing: that incarnation published nothing).
/// The cells of a flight log, in the order they were published.
fn journal_cells(p: &Path) -> Vec<u32> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect()
}

/// What the incarnations' flight logs say was published.
struct Published {
    /// Every cell some copy of may have left a process: what no survivor may lack.
    all: BTreeSet<u32>,
    /// Every cell a killed incarnation journaled.
    by_dead: BTreeSet<u32>,
    /// Killed incarnations' last journaled cells that nobody else published: handed to zenoh, but
    /// `kill -9` may land before zenoh sends them, and no copy left the process, which nothing can
    /// repair (docs/reliability.md, "Not done yet"). Counted apart, not as lost.
    in_flight: BTreeSet<u32>,
}

impl Published {
    /// From each incarnation's journaled cells (in order) and whether it was killed.
    fn of(journals: impl IntoIterator<Item = (Vec<u32>, bool)>) -> Published {
        let (mut all, mut by_dead, mut last_of_dead) =
            (BTreeSet::new(), BTreeSet::new(), BTreeSet::new());
        for (mut cells, killed) in journals {
            if killed {
                by_dead.extend(cells.iter().copied());
                last_of_dead.extend(cells.pop());
            }
            all.extend(cells);
        }
        let in_flight = last_of_dead.difference(&all).copied().collect();
        Published {
            all,
            by_dead,
            in_flight,
        }
    }
}

/// How many of `cells` the hex bitset `bits` (a report's `searched_bits`) lacks.
fn missing(cells: &BTreeSet<u32>, bits: &str) -> usize {
    let bytes: Vec<u8> = (0..bits.len() / 2)
        .filter_map(|i| u8::from_str_radix(&bits[2 * i..2 * i + 2], 16).ok())
        .collect();
    let has = |c: u32| {
        bytes
            .get(c as usize / 8)
            .is_some_and(|b| b & (1 << (c % 8)) != 0)
    };
    cells.iter().filter(|&&c| !has(c)).count()
}

impl Director {
    /// A director for `chaos`, seeded.
    pub fn new(chaos: Chaos, seed: u64, tick_ms: u64, started_files: Vec<PathBuf>) -> Self {
        use rand::SeedableRng;
        let n = chaos.faults.len();
        Director {
            chaos,
            rng: rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed),
            tick_ms: tick_ms.max(1),
            started_files,
            t0: None,
            ended: None,
            last_round: 0,
            done: vec![false; n],
            cut: vec![false; n],
            stop_ends: Vec::new(),
            procs: Vec::new(),
            router_pids: Vec::new(),
            applied: Vec::new(),
        }
    }

    fn round_at(&self, ms: u64) -> Option<u32> {
        let t0 = self.t0?;
        Some((ms.saturating_sub(t0) / self.tick_ms) as u32)
    }

    fn round(&mut self) -> Option<u32> {
        if self.t0.is_none() {
            self.t0 = earliest_stamp(self.started_files.iter().cloned());
        }
        self.round_at(node::drone::clock::wall_us() / 1000)
    }

    /// The round the mission ended at, once some drone's map showed the target.
    fn mission_end(&mut self) -> Option<u32> {
        if self.ended.is_none() {
            let reached = earliest_stamp(self.started_files.iter().map(|p| reached_file(p)));
            self.ended = reached.and_then(|ms| self.round_at(ms));
        }
        self.ended
    }

    fn running(&self, exited: &[Option<bool>], i: usize) -> bool {
        !self.procs[i].killed && exited.get(i).is_some_and(Option::is_none)
    }

    /// Applies every fault due; `spawn(id)` starts drone `id` again. With `net` (`--netns`) partitions
    /// are cut and healed in the kernel here; loss and delay were set up before the drones started.
    pub fn step(
        &mut self,
        children: &mut Vec<Child>,
        exited: &[Option<bool>],
        net: Option<&Netns>,
        spawn: &mut Respawn<'_>,
    ) -> Result<()> {
        let Some(round) = self.round() else {
            return Ok(());
        };
        self.last_round = round;
        if let Some(end) = self.mission_end() {
            return self.end_mission(end, round, children, net);
        }
        self.resume_stopped(children, exited, round);
        for f in 0..self.chaos.faults.len() {
            if self.done[f] {
                continue;
            }
            let fault = self.chaos.faults[f].clone();
            let (n, at) = match fault {
                Fault::Kill { n, at } | Fault::Restart { n, at } => (n, at),
                Fault::Stop { n, from, .. } => (n, from),
                Fault::KillRouter { router, at } => {
                    self.kill_router(f, router, at, round);
                    continue;
                }
                _ => {
                    self.network_fault(f, &fault, round, net)?;
                    continue;
                }
            };
            if round < at {
                continue;
            }
            self.done[f] = true;
            for _ in 0..n {
                let applied = match fault {
                    Fault::Restart { .. } => self.restart_one(round, children, spawn)?,
                    _ => self.signal_one(&fault, round, children, exited),
                };
                if !applied {
                    break;
                }
            }
        }
        Ok(())
    }

    /// The mission is over: resumes every stopped drone and heals a kernel cut (the drones confirm
    /// their maps with each other before they stop), and leaves every fault still due unapplied.
    fn end_mission(
        &mut self,
        end: u32,
        round: u32,
        children: &[Child],
        net: Option<&Netns>,
    ) -> Result<()> {
        for (_, i) in std::mem::take(&mut self.stop_ends) {
            signal(children[i].id(), "-CONT");
            self.procs[i].stopped = false;
            self.applied.push(format!(
                "round {round}: SIGCONT drone {} (the mission ended at round {end})",
                self.procs[i].id
            ));
        }
        for f in 0..self.chaos.faults.len() {
            if let (Fault::Partition { a, b, .. }, Some(net)) = (&self.chaos.faults[f], net)
                && self.cut[f]
                && !self.done[f]
            {
                net.partition(a, b, false)?;
                self.done[f] = true;
                self.applied.push(format!(
                    "round {round}: healed the partition (the mission ended at round {end})"
                ));
            }
        }
        Ok(())
    }

    /// The faults that never acted, each with why; a partition cut but not healed before the mission
    /// ended is noted as ended with the mission.
    pub fn not_applied(&self) -> Vec<String> {
        let why = match self.ended {
            Some(r) => format!("mission ended at round {r}"),
            None => format!("the drones stopped by round {}", self.last_round),
        };
        let mut out = Vec::new();
        for (f, fault) in self.chaos.faults.iter().enumerate() {
            if self.done[f] {
                continue;
            }
            match fault {
                Fault::Partition { from, to, .. } => {
                    let began = self.ended.unwrap_or(self.last_round) >= *from;
                    out.push(match began {
                        true => format!(
                            "{fault}: healed early, with the mission ({why}, before round {to})"
                        ),
                        false => format!("{fault}: not applied ({why})"),
                    });
                }
                Fault::Loss { .. } | Fault::Delay { .. } => {}
                _ => out.push(format!("{fault}: not applied ({why})")),
            }
        }
        out
    }

    /// SIGCONTs the stopped drones whose stop ended; once nobody else is running, all of them next step.
    fn resume_stopped(&mut self, children: &[Child], exited: &[Option<bool>], round: u32) {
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
            (0..self.procs.len()).any(|i| self.running(exited, i) && !self.procs[i].stopped);
        if !others_running {
            for s in &mut self.stop_ends {
                s.0 = 0;
            }
        }
    }

    /// A partition, loss or delay: in the kernel with `net`, else noted as applied in every drone.
    fn network_fault(
        &mut self,
        f: usize,
        fault: &Fault,
        round: u32,
        net: Option<&Netns>,
    ) -> Result<()> {
        match (fault, net) {
            (Fault::Partition { a, b, from, to }, Some(net)) => {
                if round >= *from && !self.cut[f] {
                    net.partition(a, b, true)?;
                    self.cut[f] = true;
                    self.applied.push(format!(
                        "round {round}: {fault} cut in the kernel (blackhole routes)"
                    ));
                }
                if round >= *to && self.cut[f] {
                    net.partition(a, b, false)?;
                    self.done[f] = true;
                    self.applied
                        .push(format!("round {round}: healed the partition"));
                }
            }
            // In the kernel (or noted as in-node) since before the drones started.
            (_, Some(_)) => self.done[f] = true,
            (_, None) => {
                // Applied by every drone itself, from its first tick; a partition is over at its end.
                if !self.cut[f] {
                    self.cut[f] = true;
                    self.applied
                        .push(format!("in every node, at the receiver: {fault}"));
                }
                self.done[f] = match fault {
                    Fault::Partition { to, .. } => round >= *to,
                    _ => true,
                };
            }
        }
        Ok(())
    }

    /// Kills router `router` with -9 once round `at` is reached: its drones must fail over.
    fn kill_router(&mut self, f: usize, router: usize, at: u32, round: u32) {
        if round < at {
            return;
        }
        self.done[f] = true;
        match self.router_pids.get(router) {
            Some(&pid) => {
                signal(pid, "-KILL");
                self.applied
                    .push(format!("round {round}: kill -9 router {router}"));
            }
            None => self
                .applied
                .push(format!("round {round}: no router {router} to kill")),
        }
    }

    /// Kills or stops one live drone chosen by the seeded generator; `false` when none is left.
    fn signal_one(
        &mut self,
        fault: &Fault,
        round: u32,
        children: &mut [Child],
        exited: &[Option<bool>],
    ) -> bool {
        let live: Vec<usize> = (0..self.procs.len())
            .filter(|&i| self.running(exited, i) && !self.procs[i].stopped)
            .collect();
        if live.is_empty() {
            self.applied
                .push(format!("round {round}: {fault}: no live drone left"));
            return false;
        }
        let i = live[self.rng.random_range(0..live.len())];
        let id = self.procs[i].id;
        if let Fault::Stop { to, .. } = fault {
            signal(children[i].id(), "-STOP");
            self.procs[i].stopped = true;
            self.stop_ends.push((*to, i));
            self.applied
                .push(format!("round {round}: SIGSTOP drone {id}"));
        } else {
            let _ = children[i].kill();
            self.procs[i].killed = true;
            self.applied
                .push(format!("round {round}: kill -9 drone {id}"));
        }
        true
    }

    /// Starts one killed drone (that has no live incarnation) again; `false` when there is none.
    fn restart_one(
        &mut self,
        round: u32,
        children: &mut Vec<Child>,
        spawn: &mut Respawn<'_>,
    ) -> Result<bool> {
        let live_ids: BTreeSet<usize> = self
            .procs
            .iter()
            .filter(|p| !p.killed)
            .map(|p| p.id)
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
            return Ok(false);
        }
        let id = dead[self.rng.random_range(0..dead.len())];
        spawn(id, children, &mut self.procs)?;
        self.applied.push(format!(
            "round {round}: restart drone {id} (new incarnation)"
        ));
        Ok(true)
    }

    /// A restarted drone numbers its deltas from 0 again, so its deltas and its earlier incarnation's
    /// share keys in the latency traces and pair one's send with the other's merge (seen as a p50 of
    /// 0.00 ms): the latency counts only the drones that were never restarted.
    fn restarts_keep_latency_honest(&self, s: &mut Summary) {
        let restarted: BTreeSet<usize> = self
            .procs
            .iter()
            .filter(|p| self.procs.iter().filter(|q| q.id == p.id).count() > 1)
            .map(|p| p.id)
            .collect();
        if restarted.is_empty() {
            return;
        }
        let once: Vec<DroneReport> = s
            .drones
            .iter()
            .filter(|r| !restarted.contains(&usize::from(r.id)))
            .cloned()
            .collect();
        let lat = latencies(&once);
        s.latency_p50_ms = percentile(&lat, 50.0);
        s.latency_p99_ms = percentile(&lat, 99.0);
    }

    /// Fills the chaos part of a summary from the journals and the survivors' reports.
    pub fn summarize(&self, s: &mut Summary, spec: &str) {
        let journals = self
            .procs
            .iter()
            .map(|p| (journal_cells(&p.journal), p.killed));
        let Published {
            all,
            by_dead,
            in_flight,
        } = Published::of(journals);
        let survivors: BTreeSet<usize> = self
            .procs
            .iter()
            .filter(|p| !p.killed)
            .map(|p| p.id)
            .collect();
        let ids: BTreeSet<usize> = self.procs.iter().map(|p| p.id).collect();
        let worst = |cells: &BTreeSet<u32>| {
            s.drones
                .iter()
                .map(|r| missing(cells, &r.searched_bits))
                .max()
                .unwrap_or(0)
        };
        let cells_lost = worst(&all);
        s.chaos.cells_in_flight_at_kill = worst(&in_flight);
        let same = |f: fn(&DroneReport) -> &String| {
            s.drones
                .first()
                .is_some_and(|a| s.drones.iter().all(|r| f(r) == f(a)))
        };
        s.maps_identical = same(|r| &r.map_hash);
        s.searched_identical = same(|r| &r.searched_hash);
        s.chaos.chaos = Some(spec.to_string());
        s.chaos.faults_applied = self.applied.clone();
        s.chaos.faults_not_applied = self.not_applied();
        self.restarts_keep_latency_honest(s);
        s.chaos.drones_lost = ids.len() - survivors.len();
        s.chaos.cells_by_dead = by_dead.len();
        s.chaos.cells_lost = cells_lost;
        s.chaos.repair_ms = s
            .drones
            .iter()
            .filter_map(|r| {
                r.faults
                    .get("repair_ms")
                    .and_then(serde_json::Value::as_u64)
            })
            .max();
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
    fn cells_missing_from_a_searched_bitset_are_counted() {
        let cells: BTreeSet<u32> = [0, 3, 8, 9].into_iter().collect();
        // Cells 0 and 3 in byte 0 (0b0000_1001), cell 9 in byte 1 (0b10): cell 8 is missing.
        assert_eq!(missing(&cells, "0902"), 1);
        assert_eq!(missing(&cells, ""), 4);
        assert_eq!(missing(&cells, "ff03"), 0);
    }

    #[test]
    fn only_a_killed_incarnations_last_cell_is_in_flight_and_only_if_nobody_else_published_it() {
        let p = Published::of([
            (vec![1, 2, 3], true),  // killed: 3 may not have left
            (vec![4, 5], true),     // killed: 5 did leave, drone 2 published it too
            (vec![5, 6, 7], false), // a survivor's last cell is published as any other
            (vec![], true),         // killed before it published anything
        ]);
        let set = |v: &[u32]| v.iter().copied().collect::<BTreeSet<u32>>();
        assert_eq!(p.all, set(&[1, 2, 4, 5, 6, 7]));
        assert_eq!(p.by_dead, set(&[1, 2, 3, 4, 5]));
        assert_eq!(p.in_flight, set(&[3]));
    }

    #[test]
    fn faults_due_after_the_mission_ended_are_not_applied() {
        let dir = std::env::temp_dir().join(format!("director-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        let started = dir.join("started-0");
        assert_eq!(reached_file(&started), dir.join("reached-0"));
        let now = node::drone::clock::wall_us() / 1000;
        // The swarm started 50 rounds of 10 ms ago and reached the target at round 30.
        std::fs::write(&started, (now - 500).to_string()).expect("start file");
        std::fs::write(reached_file(&started), (now - 200).to_string()).expect("reached file");
        let chaos: Chaos = "kill:1@40,restart:1@45,partition:0|1@20-60,loss:5%,partition:2|3@35-60"
            .parse()
            .expect("spec");
        let mut d = Director::new(chaos, 1, 10, vec![started]);
        let mut spawn = |_: usize, _: &mut Vec<Child>, _: &mut Vec<Incarnation>| -> Result<()> {
            panic!("restarted a drone after the mission ended")
        };
        d.step(&mut Vec::new(), &[], None, &mut spawn)
            .expect("step");
        assert_eq!(
            d.not_applied(),
            [
                "kill:1@40: not applied (mission ended at round 30)",
                "restart:1@45: not applied (mission ended at round 30)",
                "partition:0|1@20-60: healed early, with the mission (mission ended at round 30, before round 60)",
                "partition:2|3@35-60: not applied (mission ended at round 30)",
            ]
        );
        assert!(d.applied.is_empty(), "{:?}", d.applied);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
