//! The mission: tick in phase with the wall clock, merge what arrives, stop when the map is safe.

use std::time::{Duration, Instant};

use tokio::sync::mpsc;
use tracing::{debug, info, warn};

use super::Drone;
use super::barrier::until;
use super::clock::wall_us;
use super::transport::Event;

/// Where the mission loop is: how long it has been done, and for how many ticks in a row the
/// stopping rule has held.
#[derive(Default)]
struct Done {
    linger: u32,
    held: u32,
}

impl Drone<'_> {
    /// Flies until the stopping rule or `deadline`; returns why it stopped and the snapshot replies it
    /// merged after a rejoin.
    pub(super) async fn fly(
        &mut self,
        events: &mut mpsc::Receiver<Event>,
        deadline: Option<Instant>,
    ) -> (&'static str, u32) {
        // Tick in phase with the wall clock (at multiples of --tick-ms), so drones sharing a clock decide
        // together, as in the simulator's round: everyone observes, then everyone moves.
        let tick = self.args.tick_ms;
        let phase = Duration::from_micros(tick * 1000 - wall_us() % (tick * 1000));
        let mut ticker = tokio::time::interval_at(
            tokio::time::Instant::now() + phase,
            Duration::from_millis(tick),
        );
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut done = Done::default();
        let mut replies = 0;
        loop {
            let due = self.shell.next_due();
            tokio::select! {
                scheduled = ticker.tick() => {
                    let fired = Instant::now();
                    self.drain(events).await;
                    let late = fired.saturating_duration_since(scheduled.into_std());
                    replies += self.tick(events, (late, fired.elapsed())).await;
                    if let Some(why) = self.stop(&mut done) {
                        return (why, replies);
                    }
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        warn!("deadline reached; stopping");
                        return ("deadline", replies);
                    }
                }
                Some(ev) = events.recv() => {
                    let started = Instant::now();
                    self.event(ev).await;
                    // Answering a query waits for room in the outbox, which waits on zenoh.
                    if started.elapsed() > self.slow() {
                        let ms = started.elapsed().as_millis() as u64;
                        warn!(ms, "handling one message took over half the lease");
                    }
                }
                _ = until(due), if due.is_some() => self.release_held(),
            }
        }
    }

    /// Hands the core what was already queued when the tick fired. `select!` picks a ready branch at
    /// random, so after a stall (a busy machine, a blocked publish) a tick could run, and the stopping
    /// rule judge the peers silent, while their messages still waited in the inbox.
    async fn drain(&mut self, events: &mut mpsc::Receiver<Event>) {
        for _ in 0..events.len() {
            match events.try_recv() {
                Ok(ev) => self.event(ev).await,
                Err(_) => break,
            }
        }
    }

    /// One tick of the core: publish its messages; after a rejoin, catch up. Returns snapshot replies.
    /// `(late, drained)`: how late the tick fired and how long handing the inbox over took.
    async fn tick(
        &mut self,
        events: &mut mpsc::Receiver<Event>,
        (late, drained): (Duration, Duration),
    ) -> u32 {
        let started = Instant::now();
        let t = self.core.tick(self.clock.ms());
        let decided = started.elapsed();
        // Under tiles: this tick's states and claims go out under the tile it moved to (no-op without).
        self.transport.follow(self.core.pos()).await;
        self.shell.publish_tick(&self.transport, &t.out).await;
        // The seam's hook sees a tick whose messages are out (the lab journals them as published).
        self.transport.flush().await;
        let took = [late, drained, decided, started.elapsed() - decided];
        if took.iter().sum::<Duration>() > self.slow() {
            // What held this drone's loop, before its peers presume it dead: a busy machine (late,
            // decide) or zenoh (publish waits while a link's queue is full).
            let [late, drain, decide, publish] = took.map(|d| d.as_millis() as u64);
            warn!(
                late,
                drain, decide, publish, "a tick took over half the lease (ms)"
            );
        }
        self.shell.after_tick(&self.core, &t);
        let mut replies = 0;
        if t.rejoined {
            // Hung past the lease: the peers presumed this drone dead. It has announced itself
            // again; it catches up from their snapshots before its next move.
            warn!("presumed dead by the peers (hung past the lease); rejoining");
            replies = self.catch_up(events).await;
        }
        debug!(round = self.core.round(), action = ?t.action, found = self.core.found(), "tick");
        replies
    }

    /// How long one tick or one message may hold the loop before it is worth a warning: half the lease,
    /// past which the peers presume this drone dead.
    fn slow(&self) -> Duration {
        Duration::from_millis(self.args.lease_ms() / 2)
    }

    /// The stopping rule, checked after each tick: why to stop now, if so.
    ///
    /// Stop once the core has said, at more than --linger-ticks ticks in a row, that no cell would
    /// leave with this drone or be missed by it (every peer done with the same map, or gone and unheard
    /// for a few leases: see `DroneCore::may_stop`). The core sends its snapshot at each of those ticks,
    /// so the peers get this drone's final map more than once before its session closes (what is still
    /// queued then is often lost), and can confirm it in turn instead of waiting out the grace. In any
    /// case stop once done for ten times --linger-ticks ticks or twice the grace, whichever is longer,
    /// and no peer it still hears is unconfirmed, so a peer that never answers cannot hold this drone
    /// forever, while one whose messages arrive late (a swarm too large for its machine) is waited for
    /// (--max-seconds stays the last resort).
    fn stop(&mut self, done: &mut Done) -> Option<&'static str> {
        if !self.core.is_done() {
            return None;
        }
        done.linger += 1;
        let now = self.clock.ms();
        let check = self.core.stop_check(now);
        if let Some(r) = check.filter(|_| done.held == 0) {
            info!(
                ticks_done = done.linger,
                why = r.name(),
                "every peer holds this map or is gone; stopping"
            );
        }
        done.held = if check.is_some() { done.held + 1 } else { 0 };
        let linger = self.args.linger_ticks;
        let cap_ms = (u64::from(linger) * 10 * self.args.tick_ms)
            .max(2 * self.args.lease_ms() * coordinator_free::drone::STOP_GRACE_LEASES);
        if let Some(r) = check.filter(|_| done.held > linger) {
            return Some(r.name());
        }
        // A peer still heard is converging, however late its messages run: the cap is for silent
        // ones (`DroneCore::hears_unconfirmed`); --max-seconds stays the last resort.
        let waits = self.core.hears_unconfirmed(now);
        if self.core.done_for(now).is_some_and(|d| d >= cap_ms) && !waits {
            warn!(
                live = self.core.live_peers(now),
                "peers still unconfirmed after {cap_ms} ms done; stopping anyway"
            );
            return Some("cap");
        }
        None
    }
}
