//! Who is in the swarm: liveliness events, leases renewed by messages, and one incarnation per drone id.
//!
//! A peer is live while its liveliness token has not been withdrawn and it was heard within the lease. A
//! drone id has one live incarnation at a time: messages from a second, different incarnation while the
//! first is still live are a conflict (one drone claiming two positions at once) and are dropped. Once the
//! first is gone, a later incarnation takes the id over (a restart).
//!
//! Tokens and messages rank each other so that neither alone can hold an id against a real drone, which
//! has both. An incarnation only heard through messages yields to one whose token appears (a forger who
//! speaks first). One only seen through its token is live for one lease from its sighting, since a
//! token never renews a lease, and once that lease is out without a word from it any speaking or
//! token-holding incarnation takes the id, whatever its number (a forger who declares a token with a
//! made-up incarnation before the real drone starts and holds it: issue 14). A real drone speaks within
//! a tick of its token, so it never meets that rule; a token alone has sent nothing anyone merged, so
//! it loses nothing by yielding. The incarnation that lost the id never takes it back. Every other
//! incarnation is a conflict while the holder is live (a second process with a stolen credential).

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
    /// Local time (ms) it was last heard (a message, or its token's first sighting).
    pub last_heard: u64,
    /// Its liveliness token was withdrawn.
    pub gone: bool,
    /// Its latest state.
    pub state: Option<State>,
    /// Its liveliness token was seen: the transport vouches for this incarnation, not just its messages.
    pub confirmed: bool,
    /// A message of this incarnation was accepted: it is a speaking process, not a token alone.
    pub spoke: bool,
    /// Its token went half a lease or more after it was last heard: its link timed out (a cut, a
    /// stall, a hung process), where a process that dies or leaves closes its links at once.
    pub cut_off: bool,
    /// The incarnation this one took the id from while that one was live: it never takes it back.
    ousted: Option<u64>,
    /// The last other incarnation whose token was refused while this one held the id: if it is the one
    /// that then speaks and takes over, its token was already seen.
    refused_token: Option<u64>,
}

impl Peer {
    /// A newly heard incarnation, with no state yet.
    fn new(incarnation: u64, now: u64, confirmed: bool, spoke: bool) -> Self {
        Peer {
            incarnation,
            last_heard: now,
            gone: false,
            state: None,
            confirmed,
            spoke,
            cut_off: false,
            ousted: None,
            refused_token: None,
        }
    }

    fn live(&self, now: u64, lease: u64) -> bool {
        !self.gone && now.saturating_sub(self.last_heard) <= lease
    }

    /// `incarnation` takes the id over from this one (heard through a token or a message at `now`).
    fn taken_over(&self, incarnation: u64, now: u64, token: bool) -> Peer {
        let confirmed = token || self.refused_token == Some(incarnation);
        Peer::new(incarnation, now, confirmed, !token)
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

    /// Registers a message from `(id, incarnation)` at `now`.
    pub fn accept(&mut self, id: DroneId, incarnation: u64, now: u64) -> Result<(), Refusal> {
        let lease = self.lease_ms;
        let Some(p) = self.peers.get_mut(&id) else {
            self.peers
                .insert(id, Peer::new(incarnation, now, false, true));
            return Ok(());
        };
        if p.incarnation == incarnation {
            if p.gone {
                // Its token went: only a new token brings it back (see `confirm`); a late message
                // must not keep a dead drone's claims alive.
                return Err(Refusal::Stale);
            }
            p.last_heard = p.last_heard.max(now);
            p.spoke = true;
            return Ok(());
        }
        if p.ousted == Some(incarnation) || p.live(now, lease) {
            Err(Refusal::Conflict)
        } else if !p.spoke || incarnation > p.incarnation {
            // A held token that never spoke passes its standing on: a next token from whoever held it
            // must not take the id back from the drone that speaks.
            let held = !p.spoke && !p.gone && p.confirmed;
            let mut next = p.taken_over(incarnation, now, false);
            next.confirmed |= held;
            *p = next;
            Ok(())
        } else {
            Err(Refusal::Stale)
        }
    }

    /// The liveliness token of `(id, incarnation)` appeared. It takes the id over from an incarnation only
    /// heard through messages (a forgery, or a predecessor whose token is already gone); against another
    /// live token it is a conflict, as for messages. A token never renews a lease: only messages do, so a
    /// token held without a process behind it lapses.
    pub fn confirm(&mut self, id: DroneId, incarnation: u64, now: u64) -> Result<(), Refusal> {
        let lease = self.lease_ms;
        let Some(p) = self.peers.get_mut(&id) else {
            self.peers
                .insert(id, Peer::new(incarnation, now, true, false));
            return Ok(());
        };
        if p.incarnation == incarnation {
            if p.gone {
                // The token of an incarnation that went is back: a partition healed or a hung process
                // resumed (a killed process never declares one again). It is live again.
                p.gone = false;
                p.cut_off = false;
                p.last_heard = p.last_heard.max(now);
            }
            p.confirmed = true;
            return Ok(());
        }
        if p.ousted == Some(incarnation) {
            return Err(Refusal::Conflict);
        }
        let live = p.live(now, lease);
        if live && !p.confirmed {
            let ousted = p.incarnation;
            *p = p.taken_over(incarnation, now, true);
            p.ousted = Some(ousted);
            Ok(())
        } else if !live && (!p.spoke || incarnation > p.incarnation) {
            *p = p.taken_over(incarnation, now, true);
            Ok(())
        } else if live {
            p.refused_token = Some(incarnation);
            Err(Refusal::Conflict)
        } else {
            Err(Refusal::Stale)
        }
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

    /// The liveliness token of `(id, incarnation)` was withdrawn at `now`: if that is half a lease or
    /// more after it was last heard, its link timed out rather than closed ([`Peer::cut_off`]).
    pub fn gone_at(&mut self, id: DroneId, incarnation: u64, now: u64) {
        let half = self.lease_ms / 2;
        if let Some(p) = self.peers.get_mut(&id)
            && p.incarnation == incarnation
        {
            p.cut_off |= !p.gone && now.saturating_sub(p.last_heard) >= half;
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
            .is_some_and(|p| p.live(now, self.lease_ms))
    }

    /// The live peers and what is known of them.
    pub fn live(&self, now: u64) -> impl Iterator<Item = (DroneId, &Peer)> + '_ {
        self.peers
            .iter()
            .filter(move |&(&id, _)| self.is_live(id, now))
            .map(|(&id, p)| (id, p))
    }

    /// What is known of `id`, if it was ever heard of.
    pub fn peer(&self, id: DroneId) -> Option<&Peer> {
        self.peers.get(&id)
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
            update: 0,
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
    fn a_held_token_that_never_speaks_yields_to_the_drone_that_does() {
        let mut m = Membership::new(1000);
        // A forger declares drone 3's token with the greatest incarnation before drone 3 starts.
        assert_eq!(m.confirm(3, u64::MAX, 0), Ok(()));
        // Its token alone never renews the lease, however often it is seen again.
        assert_eq!(m.confirm(3, u64::MAX, 900), Ok(()));
        assert!(!m.is_live(3, 1001));
        // The real drone, started later with a smaller incarnation, speaks: it takes the id.
        assert_eq!(m.accept(3, 50, 5000), Ok(()));
        assert_eq!(m.accept(3, 50, 5100), Ok(()));
        assert!(m.is_live(3, 5100));
        // The forger cannot take it back: not by its held token, a new token, or a message.
        assert_eq!(m.confirm(3, u64::MAX, 5200), Err(Refusal::Conflict));
        assert_eq!(m.confirm(3, 77, 5200), Err(Refusal::Conflict));
        assert_eq!(m.accept(3, u64::MAX, 5300), Err(Refusal::Conflict));
        assert_eq!(m.accept(3, 50, 5400), Ok(()));
    }

    #[test]
    fn a_real_token_after_a_lapsed_forged_token_takes_the_id() {
        let mut m = Membership::new(1000);
        assert_eq!(m.confirm(3, u64::MAX, 0), Ok(()));
        // The real drone's token, a lease later, wins whatever the incarnations' order.
        assert_eq!(m.confirm(3, 50, 2000), Ok(()));
        assert_eq!(m.accept(3, 50, 2010), Ok(()));
        assert_eq!(m.accept(3, u64::MAX, 2020), Err(Refusal::Conflict));
        // A forged token that was declared and withdrawn leaves no claim to the id either.
        assert_eq!(m.confirm(4, u64::MAX, 0), Ok(()));
        m.gone(4, u64::MAX);
        assert_eq!(m.accept(4, 50, 10), Ok(()));
    }

    #[test]
    fn a_drone_starting_within_a_forged_tokens_lease_is_heard_once_it_lapses() {
        let mut m = Membership::new(1000);
        assert_eq!(m.confirm(3, u64::MAX, 0), Ok(()));
        // Within the forged token's one lease, the real drone's token and messages are conflicts...
        assert_eq!(m.confirm(3, 50, 100), Err(Refusal::Conflict));
        assert_eq!(m.accept(3, 50, 200), Err(Refusal::Conflict));
        // ...then its messages take the id, with the token already seen: a new forged token cannot
        // take it away.
        assert_eq!(m.accept(3, 50, 1001), Ok(()));
        assert_eq!(m.confirm(3, 60, 1100), Err(Refusal::Conflict));
        assert_eq!(m.accept(3, 50, 1200), Ok(()));
    }

    #[test]
    fn a_restart_and_a_stolen_credential_still_behave() {
        let mut m = Membership::new(1000);
        assert_eq!(m.confirm(1, 10, 0), Ok(()));
        assert_eq!(m.accept(1, 10, 10), Ok(()));
        // A second process under the live id (a stolen credential): its token and messages conflict.
        assert_eq!(m.confirm(1, 99, 20), Err(Refusal::Conflict));
        assert_eq!(m.accept(1, 99, 30), Err(Refusal::Conflict));
        // Killed without its token going yet: the restart is refused until the old lease runs out,
        // then takes over by speaking, its token already seen.
        assert_eq!(m.confirm(1, 20, 500), Err(Refusal::Conflict));
        assert_eq!(m.accept(1, 20, 600), Err(Refusal::Conflict));
        assert_eq!(m.accept(1, 20, 1011), Ok(()));
        assert_eq!(m.confirm(1, 99, 1100), Err(Refusal::Conflict));
        assert_eq!(m.accept(1, 10, 1100), Err(Refusal::Conflict));
        // A clean restart: the token goes, the next incarnation's token takes over at once.
        m.gone(1, 20);
        assert_eq!(m.confirm(1, 30, 1200), Ok(()));
        assert_eq!(m.accept(1, 30, 1210), Ok(()));
        assert_eq!(m.accept(1, 20, 1220), Err(Refusal::Conflict));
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
