//! Who is in the swarm: liveliness events, leases renewed by messages, and one incarnation per drone id.
//!
//! A peer is live while its liveliness token has not been withdrawn and it was heard within the lease. A
//! drone id has one live incarnation at a time: messages from a second, different incarnation while the
//! first is still live are a conflict (one drone claiming two positions at once) and are dropped. Once the
//! first is gone, a later incarnation takes the id over (a restart).

use std::collections::BTreeMap;

use swarm_proto::{DroneId, State};

/// Why a peer's message was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// Another incarnation of the id is live, or the same round came with another position.
    Conflict,
    /// From an incarnation already gone or superseded.
    Stale,
}

/// What is known about one peer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Peer {
    /// Its current incarnation.
    pub incarnation: u64,
    /// Local time (ms) it was last heard.
    pub last_heard: u64,
    /// Its liveliness token was withdrawn.
    pub gone: bool,
    /// Its latest state.
    pub state: Option<State>,
    /// Its liveliness token was seen: the transport vouches for this incarnation, not just its messages.
    pub confirmed: bool,
}

impl Peer {
    /// A newly heard incarnation, with no state yet.
    fn new(incarnation: u64, now: u64, confirmed: bool) -> Self {
        Peer {
            incarnation,
            last_heard: now,
            gone: false,
            state: None,
            confirmed,
        }
    }
}

/// Every peer heard of, by id.
#[derive(Clone, Debug)]
pub struct Membership {
    peers: BTreeMap<DroneId, Peer>,
    lease_ms: u64,
}

impl Membership {
    /// Peers expire `lease_ms` after they were last heard.
    pub fn new(lease_ms: u64) -> Self {
        Membership {
            peers: BTreeMap::new(),
            lease_ms,
        }
    }

    /// Registers a message or liveliness token from `(id, incarnation)` at `now`.
    pub fn accept(&mut self, id: DroneId, incarnation: u64, now: u64) -> Result<(), Refusal> {
        let lease = self.lease_ms;
        match self.peers.get_mut(&id) {
            None => {
                self.peers.insert(id, Peer::new(incarnation, now, false));
                Ok(())
            }
            Some(p) if p.incarnation == incarnation => {
                if p.gone {
                    // Its token went: only a new token brings it back (see `confirm`); a late message
                    // must not keep a dead drone's claims alive.
                    return Err(Refusal::Stale);
                }
                p.last_heard = p.last_heard.max(now);
                Ok(())
            }
            Some(p) => {
                let live = !p.gone && now.saturating_sub(p.last_heard) <= lease;
                if live {
                    Err(Refusal::Conflict)
                } else if incarnation > p.incarnation {
                    *p = Peer::new(incarnation, now, false);
                    Ok(())
                } else {
                    Err(Refusal::Stale)
                }
            }
        }
    }

    /// The liveliness token of `(id, incarnation)` appeared. It takes the id over from an incarnation only
    /// heard through messages (a forgery, or a predecessor whose token is already gone); against another
    /// confirmed live incarnation it is a conflict, as for messages.
    pub fn confirm(&mut self, id: DroneId, incarnation: u64, now: u64) -> Result<(), Refusal> {
        let lease = self.lease_ms;
        if let Some(p) = self.peers.get_mut(&id)
            && p.incarnation == incarnation
            && p.gone
        {
            // The token of an incarnation that went is back: a partition healed or a hung process
            // resumed (a killed process never declares one again). It is live again.
            p.gone = false;
            p.last_heard = p.last_heard.max(now);
            p.confirmed = true;
            return Ok(());
        }
        if let Some(p) = self.peers.get_mut(&id)
            && p.incarnation != incarnation
            && !p.confirmed
            && !p.gone
            && now.saturating_sub(p.last_heard) <= lease
        {
            *p = Peer::new(incarnation, now, true);
            return Ok(());
        }
        self.accept(id, incarnation, now)?;
        if let Some(p) = self.peers.get_mut(&id) {
            p.confirmed = true;
        }
        Ok(())
    }

    /// Whether `(id, incarnation)` is the current incarnation of `id` and its token went.
    pub fn went(&self, id: DroneId, incarnation: u64) -> bool {
        self.peers
            .get(&id)
            .is_some_and(|p| p.incarnation == incarnation && p.gone)
    }

    /// The liveliness token of `(id, incarnation)` was withdrawn.
    pub fn gone(&mut self, id: DroneId, incarnation: u64) {
        if let Some(p) = self.peers.get_mut(&id)
            && p.incarnation == incarnation
        {
            p.gone = true;
        }
    }

    /// Records a state (call after [`Membership::accept`]). A state of an older round is ignored; the same
    /// round at another position is a conflict.
    pub fn set_state(&mut self, id: DroneId, s: State) -> Result<(), Refusal> {
        let Some(p) = self.peers.get_mut(&id) else {
            return Err(Refusal::Stale);
        };
        match p.state {
            Some(old) if old.round == s.round && (old.x, old.y) != (s.x, s.y) => {
                Err(Refusal::Conflict)
            }
            Some(old) if old.round > s.round => Ok(()),
            _ => {
                p.state = Some(s);
                Ok(())
            }
        }
    }

    /// Whether `id` is live at `now`.
    pub fn is_live(&self, id: DroneId, now: u64) -> bool {
        self.peers
            .get(&id)
            .is_some_and(|p| !p.gone && now.saturating_sub(p.last_heard) <= self.lease_ms)
    }

    /// The live peers and what is known of them.
    pub fn live(&self, now: u64) -> impl Iterator<Item = (DroneId, &Peer)> + '_ {
        self.peers
            .iter()
            .filter(move |&(&id, _)| self.is_live(id, now))
            .map(|(&id, p)| (id, p))
    }

    /// Every peer ever heard of.
    pub fn all(&self) -> impl Iterator<Item = (DroneId, &Peer)> + '_ {
        self.peers.iter().map(|(&id, p)| (id, p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_proto::Mode;

    fn st(round: u32, x: u16) -> State {
        State {
            round,
            x,
            y: 0,
            battery: None,
            mode: Mode::Searching,
            target: None,
        }
    }

    #[test]
    fn lease_liveliness_and_incarnations() {
        let mut m = Membership::new(1000);
        assert_eq!(m.accept(1, 10, 0), Ok(()));
        assert!(m.is_live(1, 1000));
        assert!(!m.is_live(1, 1001), "the lease ran out");
        // A second incarnation while the first is live: a conflict.
        assert_eq!(m.accept(1, 11, 500), Err(Refusal::Conflict));
        m.gone(1, 10);
        assert!(!m.is_live(1, 600));
        // After the first is gone, a later incarnation takes over; an earlier one never does.
        assert_eq!(m.accept(1, 9, 600), Err(Refusal::Stale));
        assert_eq!(m.accept(1, 11, 600), Ok(()));
        assert!(m.is_live(1, 700));
        assert_eq!(m.accept(1, 10, 700), Err(Refusal::Conflict));
        // A gone incarnation is not revived by a late message, only by its token coming back (a healed
        // partition, a resumed process).
        m.gone(1, 11);
        assert!(!m.is_live(1, 800));
        assert_eq!(m.accept(1, 11, 800), Err(Refusal::Stale));
        assert!(m.went(1, 11));
        assert_eq!(m.confirm(1, 11, 900), Ok(()));
        assert!(m.is_live(1, 900));
    }

    #[test]
    fn a_liveliness_token_beats_a_forged_incarnation() {
        let mut m = Membership::new(1000);
        // A forger speaks first for drone 3; the real drone's token then takes the id over.
        assert_eq!(m.accept(3, 1, 0), Ok(()));
        assert_eq!(m.confirm(3, 50, 10), Ok(()));
        assert_eq!(m.accept(3, 1, 20), Err(Refusal::Conflict));
        assert_eq!(m.accept(3, 50, 20), Ok(()));
        // A second token for a confirmed live drone is a conflict.
        assert_eq!(m.confirm(3, 60, 30), Err(Refusal::Conflict));
    }

    #[test]
    fn two_positions_in_one_round_conflict() {
        let mut m = Membership::new(1000);
        m.accept(2, 1, 0).expect("accept");
        assert_eq!(m.set_state(2, st(3, 4)), Ok(()));
        assert_eq!(m.set_state(2, st(3, 4)), Ok(()), "a duplicate is fine");
        assert_eq!(m.set_state(2, st(3, 5)), Err(Refusal::Conflict));
        assert_eq!(m.set_state(2, st(2, 9)), Ok(()), "an old state is ignored");
        assert_eq!(m.live(0).next().and_then(|(_, p)| p.state), Some(st(3, 4)));
    }
}
