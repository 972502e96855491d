//! Messages out: this drone's state, digest, snapshot and claim releases.

use swarm_proto::{
    Body, ClaimMsg, Digest, DroneId, Envelope, Header, Mode, PROTOCOL_VERSION, Snapshot, State,
};

use super::DroneCore;
use crate::battery::Mode as BatteryMode;
use crate::grid::Cell;

/// The swarm size the digest period is set for: up to this many drones each sends its digest (and a
/// done drone its periodic snapshot) every `digest_every` rounds; a larger swarm stretches each
/// drone's period so the swarm as a whole still sends about this many per `digest_every` rounds. A
/// digest repairs what a peer missed, and any drone's digest repairs it, so what sets how soon a
/// loss is repaired is the swarm-wide rate, which this keeps; what each drone receives then stops
/// growing with N (2 KiB per digest on a 128 x 128 map, from every drone: issue 16).
pub const DIGEST_SWARM: usize = 16;

impl DroneCore {
    pub(super) fn header(&self) -> Header {
        Header {
            version: PROTOCOL_VERSION,
            mission: self.cfg.mission,
            sender: self.cfg.id,
            incarnation: self.cfg.incarnation,
        }
    }

    pub(super) fn envelope(&self, body: Body) -> Envelope {
        Envelope {
            header: self.header(),
            body,
        }
    }

    pub(super) fn mode(&self) -> Mode {
        if self.done {
            return Mode::Done;
        }
        if self.dead {
            return Mode::Dead;
        }
        match self.battery.map(|b| b.mode) {
            Some(BatteryMode::Returning) => Mode::Returning,
            Some(BatteryMode::Charging(_)) => Mode::Charging,
            Some(BatteryMode::Dead) => Mode::Dead,
            _ => Mode::Searching,
        }
    }

    /// This drone's state message.
    pub fn state(&self) -> Envelope {
        self.envelope(Body::State(State {
            round: self.round,
            x: self.pos.x as u16,
            y: self.pos.y as u16,
            battery: self.battery.map(|b| b.level),
            mode: self.mode(),
            target: self.target.map(|t| self.grid.index(t) as u32),
            update: self.map.layer().map_or(0, |l| l.version()),
        }))
    }

    /// This drone's state before its first move: waiting for its peers, or `ready` (it has heard them all).
    pub fn waiting_state(&self, ready: bool) -> Envelope {
        let mut env = self.state();
        if let Body::State(s) = &mut env.body {
            s.mode = if ready { Mode::Ready } else { Mode::Waiting };
        }
        env
    }

    /// Whether the `count`-th round (or idle tick) is one of this drone's periodic ones (a digest
    /// while flying, a snapshot while done): every `digest_every` rounds up to [`DIGEST_SWARM`] live
    /// drones, every `k * digest_every` rounds with `k = ceil(drones / DIGEST_SWARM)` beyond, the
    /// drones taking turns by id in groups of `DIGEST_SWARM` (group `g` at offset `g * digest_every`),
    /// so the swarm sends about `DIGEST_SWARM` per `digest_every` rounds, spread over the period.
    pub(super) fn periodic_due(&self, count: u32, now: u64) -> bool {
        let drones = self.members.live(now).count() + 1;
        periodic(count, self.cfg.digest_every, drones, self.cfg.id)
    }

    /// A digest of the merged searched set.
    pub fn digest(&self) -> Envelope {
        self.envelope(Body::Digest(Digest {
            round: self.round,
            searched: self.map.searched_count(),
            bits: self.map.bits(),
        }))
    }

    /// The whole merged map and the live claims, for a late joiner.
    pub fn snapshot(&self, now: u64) -> Envelope {
        let mut claims: Vec<_> = self
            .claims
            .entries()
            .filter(|&(h, e)| e.claimed().is_some() && self.members.is_live(h, now))
            .map(|(h, e)| (h, e.incarnation, e.round, e.cell))
            .collect();
        if let Some(t) = self.target {
            claims.push((
                self.cfg.id,
                self.cfg.incarnation,
                self.round.saturating_sub(1),
                self.grid.index(t) as u32,
            ));
        }
        self.envelope(Body::Snapshot(Snapshot {
            round: self.round,
            bits: self.map.bits(),
            counts: self.map.drone_counts(),
            claims,
            update: self.map.layer().map(|l| l.update().clone()),
        }))
    }

    pub(super) fn release(&self, t: Cell) -> Envelope {
        self.envelope(Body::Release(ClaimMsg {
            round: self.round,
            cell: self.grid.index(t) as u32,
        }))
    }
}

/// [`DroneCore::periodic_due`] for drone `id` among `drones` live drones (itself included).
fn periodic(count: u32, every: u32, drones: usize, id: DroneId) -> bool {
    if every == 0 {
        return false;
    }
    let k = u32::try_from(drones.div_ceil(DIGEST_SWARM))
        .unwrap_or(u32::MAX)
        .max(1);
    let group = (u32::from(id) / DIGEST_SWARM as u32) % k;
    let period = every.saturating_mul(k);
    count % period == (group * every) % period
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How many of `drones` drones are due at `count`.
    fn due(count: u32, every: u32, drones: usize) -> usize {
        (0..drones as DroneId)
            .filter(|&id| periodic(count, every, drones, id))
            .count()
    }

    #[test]
    fn small_swarms_keep_the_fixed_period() {
        for drones in [1, 4, 16] {
            for id in 0..drones as DroneId {
                for count in 1..60 {
                    assert_eq!(
                        periodic(count, 10, drones, id),
                        count.is_multiple_of(10),
                        "{drones} drones, drone {id}, round {count}"
                    );
                }
            }
        }
        assert!(!periodic(10, 0, 4, 0), "digest_every 0: never");
    }

    #[test]
    fn large_swarms_keep_the_swarm_wide_rate_and_each_drone_sends_once_a_period() {
        for drones in [17usize, 64, 128, 256] {
            let k = drones.div_ceil(DIGEST_SWARM) as u32;
            // Over one period every drone sends once, and no round has more than DIGEST_SWARM.
            let per_period: usize = (1..=10 * k).map(|c| due(c, 10, drones)).sum();
            assert_eq!(per_period, drones, "{drones}: each drone once per period");
            assert!((1..=10 * k).all(|c| due(c, 10, drones) <= DIGEST_SWARM));
            for id in 0..drones as DroneId {
                let sends = (1..=10 * k)
                    .filter(|&c| periodic(c, 10, drones, id))
                    .count();
                assert_eq!(sends, 1, "{drones} drones, drone {id}");
            }
        }
    }
}
