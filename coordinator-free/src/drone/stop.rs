//! When a done drone may stop: every peer holds its map, or fell silent for the grace.

use swarm_proto::{DroneId, Mode};

use super::DroneCore;
use super::confirm::MapMark;
use crate::membership::Peer;

/// How long a done drone waits for a peer it no longer hears before it may stop without that peer's
/// confirmation, in leases (see [`DroneCore::may_stop`]). A killed drone never comes back; one cut off
/// by a stalled link or a partition usually does: zenoh closes the link after one lease and retries the
/// connection at least once a second, but under heavy loss (20% of the packets, `--netns`) getting a TCP
/// connection and zenoh's handshake through took up to 3-4 s, so the grace is 5 leases.
pub const STOP_GRACE_LEASES: u64 = 5;

/// The latest digest (or snapshot) a peer incarnation sent: its round and its whole searched set, and
/// with a snapshot the hash of its whole map.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct PeerDigest {
    pub(super) incarnation: u64,
    pub(super) round: u32,
    pub(super) searched: u32,
    pub(super) bits: Vec<u8>,
    /// With a snapshot that carried exactly this drone's map (counters included: what the launcher
    /// compares for "identical maps"), the [`MapMark`] of that map; `None` for a digest, which carries
    /// only the bits, and for a snapshot that differed. No peer's map is kept: a map holds a counter per
    /// cell per drone, so keeping every peer's (64 KiB per drone on a 128 x 128 grid) cost N^2 x 64 KiB
    /// per drone: 290 MB at 64 drones, and at 128 drones the kernel's OOM killer ended drones at ~1 GB
    /// each (measured 2026-12-15, docs/scale.md).
    pub(super) map_mark: Option<MapMark>,
}

/// Why a done drone may stop (see [`DroneCore::stop_check`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// Every peer it heard is done with exactly its map.
    Synced,
    /// Some peer was only silent for the grace (killed, or cut off that long): its map is unconfirmed.
    Grace,
}

impl StopReason {
    /// The name reports use (`stopped_by`).
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Synced => "synced",
            StopReason::Grace => "grace",
        }
    }
}

impl DroneCore {
    /// Whether this drone, done, may stop now without taking a searched cell away from the swarm.
    ///
    /// The rule, for every peer ever heard (its current incarnation) and every drone the mission
    /// expects ([`DroneCore::expecting`]):
    /// - it is *synced*: its latest state is `done`, and its latest message about its map is a
    ///   snapshot, of that state's round or later (so sent after its last move), holding exactly this
    ///   drone's whole map, searched set and every visit counter: maps only grow, so the peer holds at
    ///   least all this drone has; or
    /// - it was heard since this drone's first tick, its liveliness token is gone (or was never seen)
    ///   and went with its process rather than by its link timing out ([`DroneCore::peer_gone_at`]:
    ///   a killed or leaving process closes its links at once, a cut-off one's link lapses a lease or
    ///   more after its last message), and it has been silent for [`STOP_GRACE_LEASES`] leases while
    ///   this drone was listening: it was killed or left. A peer whose token is still held is
    ///   reachable: however long it is silent, it holds this drone back (the caller's cap bounds that
    ///   wait). Silence is counted from this drone's last tick after a gap longer than the lease, if
    ///   later: a drone that was hung, starved or blocked heard nothing meanwhile, and what its peers
    ///   sent may still wait in its inbox (issue 15). It is also counted from the last time another
    ///   drone's snapshot brought a landing of the peer this drone lacked: the peer's map is still
    ///   reaching it through others.
    ///
    /// A peer heard only before this drone's first tick, an expected one never heard, or one whose link
    /// timed out holds it back until it is heard again or the caller's cap (issue 15, `--netns` at 30%
    /// loss). At the start barrier links are still coming up, and under heavy loss one may take longer
    /// than the barrier: a drone left by the grace 5.2 s into the mission without the last 12 landings
    /// of a peer it had not heard since the barrier, which was still flying (seed 8). A peer whose link
    /// timed out may fly on: drone 0 flew 215 rounds cut off while four peers left by the grace with 70
    /// of its landings (seed 6). Neither silence says the peer is gone.
    ///
    /// A digest never makes a peer synced: it carries the searched set alone, and two drones can agree
    /// on that while a counter differs (issue 15: a drone left with a peer's counter at 56 of 58).
    /// A peer whose token comes back (a healed partition, a resumed process) must send a new snapshot
    /// first: what it sent before it went no longer counts ([`DroneCore::peer_alive`]). A peer that is
    /// live but not done, or done with a different map, holds this drone back; a done drone answers a
    /// differing digest or snapshot, or a map that grew, with its snapshot (see [`DroneCore::tick`]),
    /// so two done drones that can talk converge within a tick or two. The wait is not bounded here:
    /// the caller stops anyway some time after [`DroneCore::done_for`] (the node: `--linger-ticks`).
    pub fn may_stop(&self, now: u64) -> bool {
        self.stop_check(now).is_some()
    }

    /// [`DroneCore::may_stop`], saying why: `Some(Synced)` when every peer holds exactly this map,
    /// `Some(Grace)` when some peer counted only by having been silent for the grace.
    pub fn stop_check(&self, now: u64) -> Option<StopReason> {
        if !self.done || self.expected_unheard() {
            return None;
        }
        let grace = self.cfg.lease_ms.saturating_mul(STOP_GRACE_LEASES);
        let flying_since = self.flying_since.unwrap_or(now);
        let mut reason = StopReason::Synced;
        let mine = self.map_mark();
        for (id, p) in self.members.all() {
            if !self.synced(id, p, mine) {
                // A token still held says the transport still reaches the peer: its silence is a
                // stuck process or a lossy link, not a departure, so it holds this drone back.
                let reachable = p.confirmed && !p.gone;
                // Heard only at the barrier: its link may never have come up (see above). Or its
                // token went with its link timing out, not with its process: it may still fly.
                let unheard = p.last_heard < flying_since || p.cut_off;
                // Silence counts only while this drone was listening (see `awake_since`), and not
                // while the peer's landings still arrive through others.
                let relayed = self.relayed.get(&id).copied().unwrap_or(0);
                let silent = now.saturating_sub(p.last_heard.max(self.awake_since).max(relayed));
                if reachable || unheard || silent <= grace {
                    return None;
                }
                reason = StopReason::Grace;
            }
        }
        Some(reason)
    }

    /// Whether peer `id` is done and its latest snapshot or summary, sent after its last move, showed
    /// exactly this drone's map, whose mark is `mine` (see [`DroneCore::may_stop`], and `summary.rs`
    /// for why a summary proves it).
    fn synced(&self, id: DroneId, p: &Peer, mine: MapMark) -> bool {
        p.state.is_some_and(|s| {
            s.mode == Mode::Done
                && (self.digests.get(&id).is_some_and(|d| {
                    d.incarnation == p.incarnation && d.round >= s.round && d.map_mark == Some(mine)
                }) || self.summary_confirms(id, p.incarnation, s.round))
        })
    }

    /// Whether some peer this drone still hears (its token not withdrawn, a message from it within the
    /// last lease) has not confirmed exactly this drone's map. The caller's cap must not end the wait for
    /// such a peer: it talks, so the two maps are still converging, however slowly (issue 16: at 256
    /// drones on 2 cores, messages ran 23 s late and drones left by the cap with maps that differed).
    /// The cap is for peers that hold this drone back in silence (a token held by a stuck process).
    ///
    /// A peer hands this drone its map only in a snapshot or a summary with counters. One whose such
    /// messages this drone has refused for longer than the grace ([`STOP_GRACE_LEASES`] leases from
    /// the first refusal, none taken since) is not converging, however much it talks: this drone joined
    /// under way and never saw its token (`Unvouched`), or its maps fail the growth bound. It no longer holds the cap, or
    /// it would hold this drone until `--max-seconds` (issue 16, the late-joiner hole). A refusal can
    /// be passing (a token seen late, a rate limit), hence the grace, as for a silent peer.
    pub fn hears_unconfirmed(&self, now: u64) -> bool {
        let mine = self.map_mark();
        let grace = self.cfg.lease_ms.saturating_mul(STOP_GRACE_LEASES);
        self.members.all().any(|(id, p)| {
            let heard = now.saturating_sub(p.last_heard) <= self.cfg.lease_ms;
            let refusing = self.refused.get(&id).is_some_and(|&(inc, since)| {
                inc == p.incarnation && now.saturating_sub(since) > grace
            });
            !p.gone && heard && !refusing && !self.synced(id, p, mine)
        })
    }

    /// A snapshot or a summary with counters under header `h` was taken (`taken`) or refused at `now`: a refusal of the sender's
    /// current incarnation starts its wait (see [`DroneCore::hears_unconfirmed`]) unless one already
    /// runs; one taken ends it.
    pub(super) fn note_map_taken(&mut self, h: swarm_proto::Header, taken: bool, now: u64) {
        let current = self
            .members
            .peer(h.sender)
            .is_some_and(|p| p.incarnation == h.incarnation);
        if taken {
            self.refused.remove(&h.sender);
        } else if current {
            let since = self.refused.entry(h.sender).or_insert((h.incarnation, now));
            if since.0 != h.incarnation {
                *since = (h.incarnation, now);
            }
        }
    }

    /// Some drone the mission expects was never heard of at all (see [`DroneCore::expecting`]).
    fn expected_unheard(&self) -> bool {
        (0..self.expected)
            .filter_map(|i| DroneId::try_from(i).ok())
            .any(|id| id != self.cfg.id && self.members.peer(id).is_none())
    }

    /// How long (ms) this drone has been done, counted from its first tick as done.
    pub fn done_for(&self, now: u64) -> Option<u64> {
        self.done_at.map(|t| now.saturating_sub(t))
    }
}
