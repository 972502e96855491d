//! The fault seam: the one place where something outside the drone (a test lab) may decide what happens
//! to the drone's inbound samples and watch its ticks. A flying drone uses [`NoFaults`].
//!
//! Every hook runs on the drone's own task, in order, so an implementation needs no locks; hooks must
//! not block (hand slow work such as file writes to a thread of their own).

use std::time::Instant;

use coordinator_free::drone::{DroneCore, Tick};
use swarm_proto::Envelope;

/// What happens to one inbound data sample as it arrives from the network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// Hand it on now.
    Deliver,
    /// Lose it.
    Drop,
    /// Hold it until this instant, then hand it on (later samples may overtake it).
    HoldUntil(Instant),
}

/// Faults and observation hooks around one drone's core.
pub trait Faults: Send {
    /// An inbound data sample arrived (before it is decoded or counted as received).
    fn arrival(&mut self, _key: &str, _payload: &[u8]) -> Fate {
        Fate::Deliver
    }

    /// A decoded message is about to reach the core (after any hold): `false` discards it.
    fn admit(&mut self, _core: &DroneCore, _msg: &Envelope) -> bool {
        true
    }

    /// The core has ticked and its messages have been handed to zenoh.
    fn after_tick(&mut self, _core: &DroneCore, _tick: &Tick) {}

    /// Counters for the drone's report (its `faults` field); `Null` when there is nothing to report.
    fn report(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

/// The production seam: every sample delivered, nothing watched.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoFaults;

impl Faults for NoFaults {}
