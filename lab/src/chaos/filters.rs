//! The in-drone faults (loss, delay, partition, all at the receiver and seeded so a run repeats) and the
//! lab's instrumentation (the start and reached files the director times rounds and the mission's end
//! from), plugged into the drone
//! library's fault seam by `swarm-lab drone`. (The journal of published cells behind `cells_lost` is the
//! drone's own `--journal`.)

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use clap::Args;
use coordinator_free::drone::{DroneCore, Tick};
use node::faults::{Fate, Faults};
use swarm_proto::{Body, Envelope};

use super::spec::{Chaos, Fault};

/// The in-drone fault spec the launcher passes to `swarm-lab drone`.
#[derive(Args, Clone, Debug, Default)]
pub struct FaultArgs {
    /// Drop this percentage of received data samples (seeded by --chaos-seed and the id).
    #[arg(long, value_parser = percent)]
    pub chaos_loss: Option<f64>,
    /// Seed of the drop and delay decisions.
    #[arg(long, default_value_t = 1)]
    pub chaos_seed: u64,
    /// Hold every received data sample this many ms before the core sees it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=10_000))]
    pub chaos_delay_ms: Option<u64>,
    /// Plus a seeded 0..=this many ms per sample.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(..=10_000))]
    pub chaos_jitter_ms: u64,
    /// Ignore messages between two groups during mission rounds FROM..TO: `A|B@FROM-TO`.
    #[arg(long)]
    pub chaos_partition: Option<String>,
    /// The kernel cuts the --chaos-partition (`launch --netns`): drop nothing, only measure the repair.
    #[arg(long)]
    pub chaos_partition_real: bool,
    /// Write the wall-clock millisecond of the first tick here (the director times rounds from it).
    #[arg(long)]
    pub started_file: Option<PathBuf>,
    /// Write the wall-clock millisecond at which this drone's merged map first showed the target here
    /// (the director applies no fault after it).
    #[arg(long)]
    pub reached_file: Option<PathBuf>,
}

fn percent(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(p) if (0.0..=100.0).contains(&p) => Ok(p),
        _ => Err(format!("{s:?} is not a percentage between 0 and 100")),
    }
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
    n: u64,
    /// Samples dropped.
    pub dropped: u64,
}

impl LossFilter {
    /// Drops `percent`% of samples.
    pub fn new(percent: f64, seed: u64, id: u16) -> Self {
        LossFilter {
            share: percent / 100.0,
            seed: drone_seed(seed, id),
            n: 0,
            dropped: 0,
        }
    }

    /// Whether to drop the next sample.
    pub fn drop_next(&mut self) -> bool {
        let d = unit(self.seed, self.n) < self.share;
        self.n += 1;
        self.dropped += u64::from(d);
        d
    }
}

/// The receiver-side delay: how long to hold each sample, with seeded jitter, so a run repeats.
pub struct Delay {
    ms: u64,
    jitter_ms: u64,
    seed: u64,
    n: u64,
}

impl Delay {
    /// Holds each sample `ms` plus 0..=`jitter_ms` ms.
    pub fn new(ms: u64, jitter_ms: u64, seed: u64, id: u16) -> Self {
        Delay {
            ms,
            jitter_ms,
            // A different stream from the loss filter's, which uses the same seed.
            seed: drone_seed(seed, id).rotate_left(17) ^ 0xD1B5_4A32_D192_ED03,
            n: 0,
        }
    }

    /// How long to hold the next sample.
    pub fn next_hold(&mut self) -> Duration {
        let j = (unit(self.seed, self.n) * (self.jitter_ms + 1) as f64) as u64;
        self.n += 1;
        Duration::from_millis(self.ms + j.min(self.jitter_ms))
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
    healed_at: Option<Instant>,
    pending: BTreeSet<u16>,
    /// Milliseconds from the heal until a digest or snapshot of every peer of the other side merged here.
    pub repair_ms: Option<u64>,
    /// The kernel cuts the links (`launch --netns`): drop nothing here, only measure the repair.
    real: bool,
}

impl Partition {
    /// Parses `A|B@FROM-TO` for drone `me` (`real`: the kernel cuts); `None` when `me` is in neither group.
    pub fn parse(spec: &str, me: u16, real: bool) -> Result<Option<Partition>> {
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
            real,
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

    /// Whether a message from `sender` is cut off in mission round `round` (counted if so).
    pub fn cuts_at(&mut self, round: u32, sender: u16) -> bool {
        let cut =
            !self.real && round >= self.from && round < self.to && self.other.contains(&sender);
        self.dropped += u64::from(cut);
        cut
    }

    /// Notices the heal in mission round `round`; `other_side` lists the peers this side expects to
    /// repair from (the live ones of the other side, or all of them when the kernel cut).
    fn healed_at_round(&mut self, round: u32, other_side: impl Iterator<Item = (u16, bool)>) {
        if self.healed_at.is_some() || round < self.to {
            return;
        }
        self.heal(other_side);
    }

    /// Ends the cut now and starts timing the repair. With no live peer of the other side to repair
    /// from nothing is measured: `repair_ms` stays `None` rather than a 0 that means nothing.
    fn heal(&mut self, other_side: impl Iterator<Item = (u16, bool)>) {
        self.healed_at = Some(Instant::now());
        // A real cut outlasting the lease makes the other side look gone here: wait for all of it.
        self.pending = other_side
            .filter(|&(id, gone)| self.other.contains(&id) && (self.real || !gone))
            .map(|(id, _)| id)
            .collect();
    }

    /// The mission ended (this drone's map shows the target) in mission round `round`, before the heal:
    /// the cut ends with it, so the drones can confirm their maps and stop (a done drone's round no
    /// longer advances). A cut that never began has nothing to repair.
    fn mission_ended(&mut self, round: u32, other_side: impl Iterator<Item = (u16, bool)>) {
        if self.healed_at.is_some() {
            return;
        }
        let began = round >= self.from;
        self.to = self.from;
        match began {
            true => self.heal(other_side),
            false => self.healed_at = Some(Instant::now()),
        }
    }

    /// Called every tick: notices the heal, or the mission's end before it.
    pub fn tick(&mut self, core: &DroneCore) {
        let others = core.members().all().map(|(id, p)| (id, p.gone));
        if core.reached_round().is_some() {
            self.mission_ended(Self::round(core), others);
        } else {
            self.healed_at_round(Self::round(core), others);
        }
    }

    /// A digest, snapshot or summary from `sender` merged.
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

/// Hands a time stamp file's write (fsync'd) to a thread of its own, so the drone's async worker never
/// waits on a disk.
fn write_stamp_file(p: PathBuf, ms: u64) {
    let shown = p.display().to_string();
    let spawned = std::thread::Builder::new()
        .name("lab-stamp-file".into())
        .spawn(move || {
            // A restarted drone keeps the first stamp: the director reads the earliest.
            if !p.exists()
                && let Err(e) = swarm_files::atomic_file::write(&p, ms.to_string().as_bytes())
            {
                tracing::warn!("writing the stamp file {}: {e}", p.display());
            }
        });
    if let Err(e) = spawned {
        tracing::warn!("no thread for the stamp file {shown}: {e}");
    }
}

/// The lab's fault seam implementation: in-drone loss, delay and partition, plus the start file.
pub struct LabFaults {
    loss: Option<LossFilter>,
    delay: Option<Delay>,
    partition: Option<Partition>,
    started_file: Option<PathBuf>,
    reached_file: Option<PathBuf>,
}

impl LabFaults {
    /// The faults `a` asks for, for drone `id`.
    pub fn new(a: &FaultArgs, id: u16) -> Result<LabFaults> {
        let partition = match &a.chaos_partition {
            Some(spec) => Partition::parse(spec, id, a.chaos_partition_real)?,
            None => None,
        };
        Ok(LabFaults {
            loss: a.chaos_loss.map(|p| LossFilter::new(p, a.chaos_seed, id)),
            delay: a
                .chaos_delay_ms
                .map(|ms| Delay::new(ms, a.chaos_jitter_ms, a.chaos_seed, id)),
            partition,
            started_file: a.started_file.clone(),
            reached_file: a.reached_file.clone(),
        })
    }
}

impl Faults for LabFaults {
    fn arrival(&mut self, _key: &str, _payload: &[u8]) -> Fate {
        if self.loss.as_mut().is_some_and(LossFilter::drop_next) {
            return Fate::Drop;
        }
        match self.delay.as_mut() {
            Some(d) => Fate::HoldUntil(Instant::now() + d.next_hold()),
            None => Fate::Deliver,
        }
    }

    fn admit(&mut self, core: &DroneCore, msg: &Envelope) -> bool {
        let Some(p) = self.partition.as_mut() else {
            return true;
        };
        let sender = msg.header.sender;
        if p.cuts_at(Partition::round(core), sender) {
            return false;
        }
        if matches!(
            msg.body,
            Body::Digest(_) | Body::Snapshot(_) | Body::Summary(_)
        ) {
            p.merged_repair(sender);
        }
        true
    }

    fn after_tick(&mut self, core: &DroneCore, _tick: &Tick) {
        if let Some(p) = self.started_file.take()
            && core.round() <= 1
        {
            write_stamp_file(p, node::drone::clock::wall_us() / 1000);
        }
        if core.reached_round().is_some()
            && let Some(p) = self.reached_file.take()
        {
            write_stamp_file(p, node::drone::clock::wall_us() / 1000);
        }
        if let Some(p) = self.partition.as_mut() {
            p.tick(core);
        }
    }

    fn report(&self) -> serde_json::Value {
        let loss = self.loss.as_ref().map_or(0, |l| l.dropped);
        let cut = self.partition.as_ref().map_or(0, |p| p.dropped);
        serde_json::json!({
            "dropped": loss + cut,
            "loss_dropped": loss,
            "partition_dropped": cut,
            "repair_ms": self.partition.as_ref().and_then(|p| p.repair_ms),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_is_seeded_and_within_its_jitter() {
        let mut a = Delay::new(30, 10, 7, 1);
        let mut b = Delay::new(30, 10, 7, 1);
        let ha: Vec<_> = (0..2000).map(|_| a.next_hold().as_millis()).collect();
        let hb: Vec<_> = (0..2000).map(|_| b.next_hold().as_millis()).collect();
        assert_eq!(ha, hb);
        assert!(ha.iter().all(|&h| (30..=40).contains(&h)));
        assert!(ha.contains(&30) && ha.contains(&40));
        let mut flat = Delay::new(30, 0, 7, 1);
        assert!((0..100).all(|_| flat.next_hold().as_millis() == 30));
    }

    #[test]
    fn a_simulated_partition_cuts_only_the_other_side_within_its_window() {
        let mut p = Partition::parse("0|1,2@5-9", 0, false)
            .expect("parse")
            .expect("drone 0 is in a group");
        assert!(!p.cuts_at(4, 1), "before the window");
        assert!(p.cuts_at(5, 1) && p.cuts_at(8, 2), "inside the window");
        assert!(!p.cuts_at(6, 0), "its own side");
        assert!(!p.cuts_at(9, 1), "healed");
        assert_eq!(p.dropped, 2);
        assert!(
            Partition::parse("0|1@5-9", 3, false)
                .expect("parse")
                .is_none()
        );
        assert!(Partition::parse("0|1", 0, false).is_err());
    }

    #[test]
    fn a_real_partition_drops_nothing_but_measures_the_repair() {
        let mut p = Partition::parse("0|1,2@5-9", 0, true)
            .expect("parse")
            .expect("drone 0 is in a group");
        assert!((0..20).all(|r| !p.cuts_at(r, 1)));
        assert_eq!(p.dropped, 0);
        // At the heal both peers of the other side are pending, even one that looks gone after the cut.
        p.healed_at_round(8, [(1, false), (2, true)].into_iter());
        assert!(p.healed_at.is_none(), "not healed before round 9");
        p.healed_at_round(9, [(1, false), (2, true), (0, false)].into_iter());
        p.merged_repair(1);
        assert_eq!(p.repair_ms, None, "drone 2 has not repaired yet");
        p.merged_repair(2);
        assert!(p.repair_ms.is_some());
    }

    #[test]
    fn a_simulated_partition_does_not_wait_for_peers_already_gone() {
        let mut p = Partition::parse("0|1,2@5-9", 0, false)
            .expect("parse")
            .expect("drone 0 is in a group");
        p.healed_at_round(9, [(1, true), (2, true)].into_iter());
        assert!(p.healed_at.is_some());
        assert_eq!(p.repair_ms, None, "nobody to repair from: nothing measured");
        p.merged_repair(1);
        assert_eq!(p.repair_ms, None);
    }

    #[test]
    fn a_partition_ends_with_the_mission() {
        let mut p = Partition::parse("0|1,2@5-90", 0, false)
            .expect("parse")
            .expect("drone 0 is in a group");
        assert!(p.cuts_at(20, 1));
        p.mission_ended(21, [(1, false), (2, false)].into_iter());
        assert!(!p.cuts_at(21, 1), "cut after the mission ended");
        p.merged_repair(1);
        p.merged_repair(2);
        assert!(p.repair_ms.is_some());
        let mut early = Partition::parse("0|1@50-90", 0, false)
            .expect("parse")
            .expect("drone 0 is in a group");
        early.mission_ended(36, [(1, false)].into_iter());
        assert!(!early.cuts_at(60, 1), "a cut after the mission ended");
        early.merged_repair(1);
        assert_eq!(early.repair_ms, None, "a cut that never began was repaired");
    }

    #[test]
    fn loss_is_seeded_and_near_its_share() {
        let mut a = LossFilter::new(10.0, 7, 1);
        let mut b = LossFilter::new(10.0, 7, 1);
        let da: Vec<bool> = (0..10_000).map(|_| a.drop_next()).collect();
        let db: Vec<bool> = (0..10_000).map(|_| b.drop_next()).collect();
        assert_eq!(da, db);
        let n = da.iter().filter(|&&d| d).count();
        assert!((800..1200).contains(&n), "{n}");
        assert_eq!(a.dropped, n as u64);
    }

    #[test]
    fn lab_faults_drop_hold_and_report() {
        let args = FaultArgs {
            chaos_loss: Some(50.0),
            chaos_delay_ms: Some(30),
            ..Default::default()
        };
        let mut f = LabFaults::new(&args, 1).expect("faults");
        let before = Instant::now();
        let fates: Vec<Fate> = (0..1000).map(|_| f.arrival("k", b"")).collect();
        let dropped = fates.iter().filter(|x| **x == Fate::Drop).count();
        assert!((400..600).contains(&dropped), "{dropped}");
        assert!(fates.iter().all(|x| match x {
            Fate::HoldUntil(t) => *t >= before + Duration::from_millis(30),
            Fate::Drop => true,
            Fate::Deliver => false,
        }));
        assert_eq!(f.report()["dropped"], dropped as u64);
        let none = LabFaults::new(&FaultArgs::default(), 1).expect("faults");
        assert_eq!(none.report()["dropped"], 0);
    }
}
