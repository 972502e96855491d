//! The start barrier. Phase 1: wait until data (a state) has arrived from every expected peer, which
//! proves the mesh routes their messages here (liveliness alone comes earlier). Phase 2: announce
//! "ready" and wait until every peer is ready too (or already flying), so the swarm starts within about
//! one tick. Waiting or ready states go out every tick so the peers see this drone as well.

use std::time::{Duration, Instant};

use coordinator_free::drone::DroneCore;
use swarm_proto::Mode;
use tokio::sync::mpsc;
use tracing::{info, warn};

use super::Drone;
use super::transport::Event;

/// Peers whose state (any mode) has arrived.
fn heard(core: &DroneCore) -> usize {
    core.members()
        .all()
        .filter(|(_, p)| p.state.is_some())
        .count()
}

/// Peers past waiting (ready or flying).
fn ready(core: &DroneCore) -> usize {
    core.members()
        .all()
        .filter(|(_, p)| p.state.is_some_and(|s| s.mode != Mode::Waiting))
        .count()
}

/// Some peer is already flying: the mission is under way.
fn flying(core: &DroneCore) -> bool {
    core.members().all().any(|(_, p)| {
        p.state
            .is_some_and(|s| !matches!(s.mode, Mode::Waiting | Mode::Ready))
    })
}

/// Sleeps until `due`, or forever without one.
pub(super) async fn until(due: Option<Instant>) {
    match due {
        Some(d) => tokio::time::sleep_until(tokio::time::Instant::from_std(d)).await,
        None => std::future::pending().await,
    }
}

impl Drone<'_> {
    /// Waits at the barrier (at most `--wait-ms`); returns whether the mission was already under way.
    pub(super) async fn barrier(&mut self, events: &mut mpsc::Receiver<Event>) -> bool {
        let wait_until = Instant::now() + Duration::from_millis(self.args.wait_ms());
        let mut beat = tokio::time::interval(Duration::from_millis(self.args.tick_ms));
        let expected = self.args.agents_expected.saturating_sub(1);
        // A mission already under way (a late joiner, a restart) does not wait for drones that may be dead.
        while ready(&self.core) < expected && !flying(&self.core) && Instant::now() < wait_until {
            let due = self.shell.next_due();
            tokio::select! {
                _ = beat.tick() => {
                    let st = self.core.waiting_state(heard(&self.core) >= expected);
                    self.shell.publish(&self.transport, &st).await;
                }
                Some(ev) = events.recv() => self.event(ev).await,
                _ = until(due), if due.is_some() => self.release_held(),
            }
        }
        if heard(&self.core) >= expected {
            // Peers that turn ready only now still need one ready state from us.
            let st = self.core.waiting_state(true);
            self.shell.publish(&self.transport, &st).await;
        }
        let under_way = flying(&self.core);
        let (heard, ready) = (heard(&self.core), ready(&self.core));
        // A peer already flying ends the wait on purpose: the drones whose last "ready" is still in
        // flight start with it, so only a barrier that ran out is worth a warning.
        if ready < expected && under_way {
            info!(
                heard,
                ready, expected, "a peer is already flying; starting with it"
            );
        } else if ready < expected {
            warn!(
                heard,
                ready, expected, "peers missing after the wait; starting anyway"
            );
        }
        info!(peers = self.shell.seen.len(), "starting mission");
        under_way
    }
}
