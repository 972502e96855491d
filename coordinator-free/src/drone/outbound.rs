//! Messages out: this drone's state, digest, snapshot and claim releases.

use swarm_proto::{
    Body, ClaimMsg, Digest, Envelope, Header, Mode, PROTOCOL_VERSION, Snapshot, State,
};

use super::DroneCore;
use crate::battery::Mode as BatteryMode;
use crate::grid::Cell;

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
