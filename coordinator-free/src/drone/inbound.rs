//! Messages in: decoding, validation against the grid, and merging into the map, claims and membership.

use swarm_proto::frame::{FRAME_KIND, Packet, TickFrame};
use swarm_proto::{
    Body, ClaimMsg, DecodeError, DroneId, Envelope, Header, MapUpdate, OPERATOR_ID,
    PROTOCOL_VERSION, Snapshot,
};

use super::growth::GrowthNote;
use super::stop::PeerDigest;
use super::{DroneCore, DropReason};
use crate::claims::{ClaimEntry, ClaimKind};
use crate::grid::Cell;
use crate::map_layer::{self, LayerError, MapLayer};
use crate::membership::Refusal;

impl DroneCore {
    /// Decodes and handles bytes from the network; a drop is counted and returned.
    pub fn handle_bytes(&mut self, bytes: &[u8], now: u64) -> Result<(), DropReason> {
        let env = self.decode(bytes)?;
        self.handle(env, now)
    }

    /// Decodes bytes from the network without handling them; a failure is counted and returned.
    pub fn decode(&mut self, bytes: &[u8]) -> Result<Envelope, DropReason> {
        Envelope::decode(bytes, self.cfg.mission).map_err(|e| self.undecoded(e))
    }

    /// Counts and returns the drop a decoding failure stands for.
    fn undecoded(&mut self, e: DecodeError) -> DropReason {
        let r = match e {
            DecodeError::Version(v) => DropReason::Version(v),
            DecodeError::Mission { got, .. } => DropReason::Mission(got),
            e => DropReason::Undecodable(e.to_string()),
        };
        self.dropped.count(&r);
        r
    }

    /// Decodes bytes that arrived under the key expression `key`, and checks that the key is the one the
    /// header's sender publishes this kind under (`swarm/v6/<mission>/<kind>/<sender>`, or for a state
    /// or claim `.../<kind>/<tx>/<ty>/<sender>` under any tile). In secure mode the network lets a drone
    /// publish only under its own id, so this check binds the header to the authenticated publisher; in
    /// open mode it still stops a sender from speaking under two names. A key that only *ends* as the
    /// sender's does is one zenoh relabelled on the way (`topics::KeyMatch::Relabelled`): it is taken
    /// and counted in [`DroneCore::relabelled_keys`], not dropped.
    pub fn decode_from(&mut self, key: &str, bytes: &[u8]) -> Result<Envelope, DropReason> {
        let env = self.decode(bytes)?;
        self.check_key(env.body.kind(), env.header.sender, key)?;
        Ok(env)
    }

    /// Decodes a sample that arrived under `key`: a tick frame under a `tick` key
    /// (`swarm_proto::frame`), anything else as one message ([`DroneCore::decode_from`]). A frame is
    /// checked as a whole, like one message: its key binds its header, which every message in it
    /// shares (under another drone's `tick` key it is an impersonation, not an undecodable message).
    pub fn decode_packet_from(&mut self, key: &str, bytes: &[u8]) -> Result<Packet, DropReason> {
        if !swarm_proto::topics::is_frame_key(self.cfg.mission, key) {
            return self.decode_from(key, bytes).map(Packet::One);
        }
        let frame = TickFrame::decode(bytes, self.cfg.mission).map_err(|e| self.undecoded(e))?;
        self.check_key(FRAME_KIND, frame.header.sender, key)?;
        Ok(Packet::Frame(frame))
    }

    /// Whether `key` is one `sender` publishes `kind` under (a relabelled key is counted and taken).
    fn check_key(&mut self, kind: &str, sender: DroneId, key: &str) -> Result<(), DropReason> {
        use swarm_proto::topics::{KeyMatch, key_match};
        match key_match(self.cfg.mission, kind, sender, key) {
            KeyMatch::Own => Ok(()),
            KeyMatch::Relabelled => {
                self.relabelled_keys += 1;
                Ok(())
            }
            KeyMatch::Other => {
                self.dropped.count(&DropReason::Impersonation);
                Err(DropReason::Impersonation)
            }
        }
    }

    /// Handles a decoded message; a drop is counted and returned, and leaves the map untouched.
    pub fn handle(&mut self, env: Envelope, now: u64) -> Result<(), DropReason> {
        // A summary with counters is refused as a snapshot is (unvouched), so both start or end the
        // wait of `hears_unconfirmed`; a bare summary can be taken from a peer whose maps are refused.
        let map = carries_map(&env.body).then_some(env.header);
        let r = self.try_handle(env, now);
        if let Some(h) = map {
            self.note_map_taken(h, r.is_ok(), now);
        }
        if let Err(e) = &r {
            self.dropped.count(e);
        }
        r
    }

    fn refusal(r: Refusal) -> DropReason {
        match r {
            Refusal::Conflict => DropReason::Conflict,
            Refusal::Stale => DropReason::Stale,
        }
    }

    fn try_handle(&mut self, env: Envelope, now: u64) -> Result<(), DropReason> {
        let h = env.header;
        if h.version != PROTOCOL_VERSION {
            return Err(DropReason::Version(h.version));
        }
        if h.mission != self.cfg.mission {
            return Err(DropReason::Mission(h.mission));
        }
        if let Body::MapUpdate(u) = env.body {
            // Not a drone's message: no membership, budget or growth applies, only who may send it.
            return self.take_update(h.sender, u);
        }
        if h.sender == self.cfg.id {
            // Our own echo is harmless; another process using our id is a conflict.
            return if h.incarnation == self.cfg.incarnation {
                Ok(())
            } else {
                Err(DropReason::Conflict)
            };
        }
        // The budget first, so a flood costs one bucket look-up a message (an unknown id has none, and
        // is refused below as unknown).
        if (h.sender as usize) < self.cfg.agents && !self.rates.spend(h.sender as usize, now) {
            return Err(DropReason::RateLimited);
        }
        // Validate everything before touching any state, so a bad message changes nothing.
        self.validate(&env.body)?;
        self.check_ids(h.sender, &env.body)?;
        if carries_map(&env.body)
            && self.clock.bound(now).is_none()
            && !self.vouched(h.sender, h.incarnation)
            && !self.members.went(h.sender, h.incarnation)
        {
            // A drone that cannot bound growth by its clock yet (it joined under way, or has not heard a
            // flying peer) takes a whole map only from the incarnation whose token the transport vouches
            // for: otherwise a second process with a stolen credential that speaks first would hand it
            // any map. What it refuses, the token holder's digests and snapshots bring later.
            return Err(DropReason::Unvouched);
        }
        // A relayed update is the operator's only with the operator's signature, whoever relays it:
        // checked before anything of the snapshot merges (a forged one is dropped with its snapshot).
        if let Body::Snapshot(Snapshot {
            update: Some(u), ..
        }) = &env.body
        {
            self.check_signed(u)?;
        }
        let grid = &self.grid;
        let note = GrowthNote::of(&env.body, h.sender, |i| grid.cell(i as usize));
        // Every kind, snapshots included, passes the one-live-incarnation check: a second process with a
        // live drone's credential and a made-up incarnation is a conflict whatever it sends.
        if let Err(r) = self.members.accept(h.sender, h.incarnation, now) {
            // A message of an incarnation whose token went (killed or cut off, sent before that): what it
            // searched still counts for the map, never for liveness, positions or claims.
            if self.members.went(h.sender, h.incarnation) {
                self.check_growth(&h, &env.body, now)?;
                match env.body {
                    Body::Searched(s) => {
                        for v in s.visits {
                            self.map.merge_visit(h.sender, v);
                        }
                    }
                    Body::Reached(c) => {
                        self.map.mark(c.cell as usize);
                    }
                    Body::Digest(d) => {
                        self.map.merge_bits(&d.bits);
                        self.note_digest(h, d.round, d.searched, d.bits, None);
                    }
                    // Its final map (a done drone's last answer may arrive after its token went).
                    Body::Snapshot(s) => self.merge_snapshot_map(h, &s, now),
                    Body::Summary(s) => self.merge_summary_map(h, &s, now),
                    _ => return Err(DropReason::Stale),
                }
                self.note_growth(&h, &note, now);
                self.check_done();
                return Ok(());
            }
            return Err(Self::refusal(r));
        }
        // After the identity checks (a forger is a conflict whatever it claims): no more growth than
        // the sender, and every drone it relays, could have flown.
        self.check_growth(&h, &env.body, now)?;
        self.apply(h, env.body, now)?;
        self.note_growth(&h, &note, now);
        self.check_done();
        Ok(())
    }

    /// Checks every cell and bitset of a message against the grid.
    fn validate(&self, body: &Body) -> Result<(), DropReason> {
        let n = self.grid.len();
        let on_grid = |c: u32| (c as usize) < n;
        let bits_ok = |b: &[u8]| b.len() == n.div_ceil(8);
        match body {
            Body::State(s) => {
                let c = Cell::new(s.x as i32, s.y as i32);
                if !self.grid.contains(c) || s.target.is_some_and(|t| !on_grid(t)) {
                    return Err(DropReason::OffGrid);
                }
            }
            Body::Searched(s) => {
                if !s.visits.iter().all(|v| on_grid(v.cell)) {
                    return Err(DropReason::OffGrid);
                }
            }
            Body::Claim(c) | Body::Release(c) | Body::Reached(c) => {
                // A target of the mission's map or of the operator's update: a drone releases (or
                // reaches) a target the update has just zeroed, and one that has not heard it yet
                // still claims by the old map.
                let prior = self.map.prior(&self.grid);
                let i = c.cell as usize;
                if !on_grid(c.cell) || (self.grid.weights()[i] <= 0.0 && prior.weights()[i] <= 0.0)
                {
                    return Err(DropReason::UnknownPoi);
                }
            }
            Body::Digest(d) => {
                if !bits_ok(&d.bits) {
                    return Err(DropReason::OffGrid);
                }
            }
            Body::Snapshot(s) => {
                // At most one counter and one claim per drone, and one visit per cell in a counter: a
                // larger snapshot repeats entries only to cost memory and time.
                let agents = self.cfg.agents;
                if s.counts.len() > agents
                    || s.claims.len() > agents
                    || s.counts.iter().any(|d| d.visits.len() > n)
                {
                    return Err(DropReason::Oversized);
                }
                let cells_ok = s
                    .counts
                    .iter()
                    .all(|d| d.visits.iter().all(|v| on_grid(v.cell)));
                if !bits_ok(&s.bits) || !cells_ok || !s.claims.iter().all(|c| on_grid(c.3)) {
                    return Err(DropReason::OffGrid);
                }
                if let Some(u) = &s.update {
                    map_layer::check(&self.grid, u).map_err(Self::layer_refusal)?;
                }
            }
            Body::Summary(s) => {
                // As for a snapshot: one entry per drone, one visit per cell, one mention per cell; and its
                // buckets, all of them.
                let agents = self.cfg.agents;
                if s.buckets.len() != swarm_proto::SUMMARY_BUCKETS
                    || s.landings.len() > agents
                    || s.counts.len() > agents
                    || s.unlanded.len() > n
                    || s.counts.iter().any(|d| d.visits.len() > n)
                {
                    return Err(DropReason::Oversized);
                }
                let cells_ok = s
                    .counts
                    .iter()
                    .all(|d| d.visits.iter().all(|v| on_grid(v.cell)));
                if !cells_ok || !s.unlanded.iter().all(|&c| on_grid(c)) {
                    return Err(DropReason::OffGrid);
                }
            }
            // Handled before validation (`take_update`).
            Body::MapUpdate(_) => {}
        }
        Ok(())
    }

    /// Checks that the sender and every drone a message names are drones of the mission.
    fn check_ids(&self, sender: DroneId, body: &Body) -> Result<(), DropReason> {
        let known = |id: DroneId| (id as usize) < self.cfg.agents;
        let named_ok = match body {
            Body::Snapshot(s) => {
                s.counts.iter().all(|d| known(d.drone)) && s.claims.iter().all(|c| known(c.0))
            }
            Body::Summary(s) => {
                s.counts.iter().all(|d| known(d.drone)) && s.landings.iter().all(|l| known(l.drone))
            }
            _ => true,
        };
        if known(sender) && named_ok {
            Ok(())
        } else {
            Err(DropReason::UnknownDrone)
        }
    }

    /// Applies a validated message of a live incarnation.
    fn apply(&mut self, h: Header, body: Body, now: u64) -> Result<(), DropReason> {
        match body {
            Body::State(s) => {
                self.members.set_state(h.sender, s).map_err(Self::refusal)?;
                // The state renews the claim's lease; it also carries the claim, for a drone that
                // missed the claim message itself.
                if let Some(t) = s.target
                    && self.map.prior(&self.grid).weights()[t as usize] > 0.0
                {
                    self.claims.apply(
                        h.sender,
                        ClaimEntry {
                            incarnation: h.incarnation,
                            // The state of round r comes from the tick that played round r - 1, where
                            // the claim was decided (and where a Release or new Claim would carry r - 1).
                            round: s.round.saturating_sub(1),
                            kind: ClaimKind::Claim,
                            cell: t,
                        },
                    );
                }
            }
            Body::Searched(s) => {
                for v in s.visits {
                    self.map.merge_visit(h.sender, v);
                }
            }
            Body::Claim(c) => self.apply_claim(h, ClaimKind::Claim, c),
            Body::Release(c) => self.apply_claim(h, ClaimKind::Release, c),
            Body::Reached(c) => {
                self.apply_claim(h, ClaimKind::Reached, c);
                self.map.mark(c.cell as usize);
            }
            Body::Digest(d) => {
                self.map.merge_bits(&d.bits);
                self.note_digest(h, d.round, d.searched, d.bits, None);
            }
            Body::Snapshot(s) => {
                self.merge_snapshot_map(h, &s, now);
                for (holder, incarnation, round, cell) in s.claims {
                    let w = self.map.prior(&self.grid).weights()[cell as usize];
                    if holder != self.cfg.id && w > 0.0 {
                        self.claims.apply(
                            holder,
                            ClaimEntry {
                                incarnation,
                                round,
                                kind: ClaimKind::Claim,
                                cell,
                            },
                        );
                    }
                }
            }
            Body::MapUpdate(u) => self.take_update(h.sender, u)?,
            Body::Summary(s) => self.take_summary(h, s, now),
        }
        Ok(())
    }

    /// Merges a snapshot's searched set, counters and layer (not its claims), and keeps it as the
    /// sender's digest.
    fn merge_snapshot_map(&mut self, h: Header, s: &Snapshot, now: u64) {
        // A relayed update is how a late joiner learns it; one that fails as a layer (checked
        // structurally already) is counted, and the rest of the snapshot still merges.
        let mut layer = None;
        if let Some(u) = &s.update {
            match MapLayer::new(&self.grid, u.clone()) {
                Ok(l) => {
                    layer = Some(l.rank());
                    self.adopt(&l);
                }
                Err(_) => self.dropped.count(&DropReason::BadUpdate),
            }
        }
        self.map.merge_bits(&s.bits);
        let searched = s.bits.iter().map(|b| b.count_ones()).sum();
        for d in &s.counts {
            let before = self.map.landings_of(d.drone);
            for &v in &d.visits {
                self.map.merge_visit(d.drone, v);
            }
            if d.drone != h.sender && self.map.landings_of(d.drone) > before {
                // Another drone carried landings of this one that never reached here directly: its
                // map is still spreading to this drone, so its silence here is no departure.
                self.relayed.insert(d.drone, now);
            }
        }
        // Compared once merged whole, so with this drone's map counters included.
        let same = self.snapshot_is_my_map(s, layer);
        self.note_digest(h, s.round, searched, s.bits.clone(), Some(same));
    }

    /// Keeps a peer's digest (or snapshot) if it is its current incarnation's newest: a later round, or
    /// the same round with more cells (a map only grows). A done peer's round no longer changes, so a
    /// digest of the round of its `done` state was sent after its last move. `same` says, for a
    /// snapshot, whether it carried exactly this drone's map (counters included; `None`: a digest, whose
    /// bits are compared). When the two differ, a done drone answers with its own snapshot on its next
    /// tick.
    fn note_digest(
        &mut self,
        h: Header,
        round: u32,
        searched: u32,
        bits: Vec<u8>,
        same: Option<bool>,
    ) {
        if self
            .members
            .all()
            .all(|(id, p)| id != h.sender || p.incarnation != h.incarnation)
        {
            return;
        }
        let differs = match same {
            Some(same) => !same,
            None => bits.as_slice() != self.map.bits_ref(),
        };
        if differs {
            self.answer = true;
        }
        // A digest that lacks some of this map's cells is answered with this drone's digest too: a
        // summary carries no searched set, and a flying peer plans on it (see `owe_digest`).
        if same.is_none() && lacks_some(&bits, self.map.bits_ref()) {
            self.owe_digest = true;
        }
        // A snapshot that differs from this map never matches it later (the map holds all of it
        // already and only grows), so it is kept like a digest: confirming nothing.
        let map_mark = (same == Some(true)).then(|| self.map_mark());
        let newer = self.digests.get(&h.sender).is_none_or(|d| {
            d.incarnation != h.incarnation || (round, searched) >= (d.round, d.searched)
        });
        if newer {
            self.digests.insert(
                h.sender,
                PeerDigest {
                    incarnation: h.incarnation,
                    round,
                    searched,
                    bits,
                    map_mark,
                },
            );
        }
    }

    /// A map update: only the operator may send one (in secure mode the network lets only the
    /// `operator` credential publish under the operator's key, and `decode_from` binds the header to the
    /// key). An older one than the layer held is stale; the same one again changes nothing.
    fn take_update(&mut self, sender: DroneId, u: MapUpdate) -> Result<(), DropReason> {
        if sender != OPERATOR_ID {
            return Err(DropReason::Unauthorised);
        }
        self.check_signed(&u)?;
        if self.map.layer().is_some_and(|l| l.version() > u.version) {
            return Err(DropReason::Stale);
        }
        let layer = MapLayer::new(&self.grid, u).map_err(Self::layer_refusal)?;
        self.adopt(&layer);
        self.check_done();
        Ok(())
    }

    /// In a secure mission (an operator key), an update must carry the operator's signature over it and
    /// this mission. The update this drone holds was checked when it came, so the same bytes again (the
    /// operator repeats it, every peer relays it) cost no second check.
    fn check_signed(&self, u: &MapUpdate) -> Result<(), DropReason> {
        let Some(key) = &self.operator_key else {
            return Ok(());
        };
        let held = self.map.layer().is_some_and(|l| l.update() == u);
        if held || key.signed(self.cfg.mission, u) {
            Ok(())
        } else {
            Err(DropReason::BadSignature)
        }
    }

    /// Merges a layer in and counts it when it won.
    fn adopt(&mut self, layer: &MapLayer) {
        if self.map.merge_layer(layer) {
            self.updates += 1;
            self.update_round = Some(self.round);
            self.replanned = None;
            // Maps that differ now only in their layers must be told apart by done drones too.
            self.answer = true;
        }
    }

    fn layer_refusal(e: LayerError) -> DropReason {
        match e {
            LayerError::WrongLength { .. } | LayerError::TooManyClues(_) => DropReason::Oversized,
            LayerError::ClueOffGrid { .. } => DropReason::OffGrid,
            _ => DropReason::BadUpdate,
        }
    }

    fn apply_claim(&mut self, h: Header, kind: ClaimKind, c: ClaimMsg) {
        self.claims.apply(
            h.sender,
            ClaimEntry {
                incarnation: h.incarnation,
                round: c.round,
                kind,
                cell: c.cell,
            },
        );
    }

    /// A peer's liveliness token appeared.
    pub fn peer_alive(
        &mut self,
        id: DroneId,
        incarnation: u64,
        now: u64,
    ) -> Result<(), DropReason> {
        if id == self.cfg.id {
            return if incarnation == self.cfg.incarnation {
                Ok(())
            } else {
                self.dropped.conflict += 1;
                Err(DropReason::Conflict)
            };
        }
        if (id as usize) >= self.cfg.agents {
            // A token under an id the mission does not have: no peer entry for it, whatever it holds.
            self.dropped.count(&DropReason::UnknownDrone);
            return Err(DropReason::UnknownDrone);
        }
        let revived = self.members.went(id, incarnation);
        self.members.confirm(id, incarnation, now).map_err(|r| {
            let r = Self::refusal(r);
            self.dropped.count(&r);
            r
        })?;
        if revived {
            // Back from a partition or a hang: it may hold cells this drone never saw, so only a digest
            // sent from now on says whether the two maps agree.
            self.digests.remove(&id);
            self.forget_summary(id);
            self.answer = true;
            self.owe_digest = true;
        }
        Ok(())
    }

    /// A peer's liveliness token was withdrawn: it is gone and its claims lapse at once.
    pub fn peer_gone(&mut self, id: DroneId, incarnation: u64) {
        self.members.gone(id, incarnation);
    }

    /// [`DroneCore::peer_gone`], seen at `now`: a token that goes half a lease or more after the
    /// peer's last message marks a link that timed out, not a process that ended, and such a peer
    /// holds a done drone back until it is heard again (see `may_stop`).
    pub fn peer_gone_at(&mut self, id: DroneId, incarnation: u64, now: u64) {
        self.members.gone_at(id, incarnation, now);
    }
}

/// Whether bitset `theirs` lacks a cell that `mine` has.
fn lacks_some(theirs: &[u8], mine: &[u8]) -> bool {
    mine.iter()
        .enumerate()
        .any(|(i, &m)| m & !theirs.get(i).copied().unwrap_or(0) != 0)
}

/// Whether `body` hands over (part of) a peer's map: a snapshot, or a summary carrying counters or
/// unlanded cells. Only these are refused from a peer whose token is not vouched for.
fn carries_map(body: &Body) -> bool {
    match body {
        Body::Snapshot(_) => true,
        Body::Summary(s) => !s.counts.is_empty() || !s.unlanded.is_empty(),
        _ => false,
    }
}
