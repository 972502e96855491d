//! Messages and payload bytes per message kind, sent and received: where a drone's traffic goes
//! (issue 16: which kinds grow with the swarm's size).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use swarm_proto::Body;
use swarm_proto::frame::{FRAME_KIND, Packet};

/// The name a kind is counted under: finer than the topic segment ([`Body::kind`]), which files
/// claims, releases and reached notices under one key.
pub fn kind_name(body: &Body) -> &'static str {
    match body {
        Body::State(_) => "state",
        Body::Searched(_) => "searched",
        Body::Claim(_) => "claim",
        Body::Release(_) => "release",
        Body::Reached(_) => "reached",
        Body::Digest(_) => "digest",
        Body::Snapshot(_) => "snapshot",
        Body::MapUpdate(_) => "update",
        Body::Summary(_) => "summary",
    }
}

/// The name a payload is counted under: its message's kind, or `tick` for a tick frame (whose
/// messages are not counted apart: its bytes are one payload).
pub fn packet_kind_name(p: &Packet) -> &'static str {
    match p {
        Packet::One(e) => kind_name(&e.body),
        Packet::Frame(_) => FRAME_KIND,
    }
}

/// What arrived but did not decode (or was bound to a key it does not belong to) is counted here.
pub const UNDECODED: &str = "undecoded";

/// Snapshots sent as answers to a late joiner's query: not published, so not in `bytes_sent`.
pub const SNAPSHOT_REPLY: &str = "snapshot_reply";

/// One kind's counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KindTraffic {
    /// Messages published.
    pub sent: u64,
    /// Payload bytes published.
    pub sent_bytes: u64,
    /// Messages received (and not lost to the fault seam).
    pub received: u64,
    /// Payload bytes received.
    pub received_bytes: u64,
}

impl KindTraffic {
    /// Adds another drone's (or kind's) counters.
    pub fn add(&mut self, o: &KindTraffic) {
        self.sent += o.sent;
        self.sent_bytes += o.sent_bytes;
        self.received += o.received;
        self.received_bytes += o.received_bytes;
    }
}

/// Per kind name, its counters.
pub type Traffic = BTreeMap<String, KindTraffic>;

/// Updates the counters of `kind` with `f`: found without a new `String` when they exist (every
/// message is counted, and all but a drone's first of each kind find them).
fn update(t: &mut Traffic, kind: &str, f: impl FnOnce(&mut KindTraffic)) {
    match t.get_mut(kind) {
        Some(k) => f(k),
        None => f(t.entry(kind.to_string()).or_default()),
    }
}

/// Counts one message of `kind` sent, `bytes` long.
pub fn count_sent(t: &mut Traffic, kind: &str, bytes: usize) {
    update(t, kind, |k| {
        k.sent += 1;
        k.sent_bytes += bytes as u64;
    });
}

/// Counts one message of `kind` received, `bytes` long.
pub fn count_received(t: &mut Traffic, kind: &str, bytes: usize) {
    update(t, kind, |k| {
        k.received += 1;
        k.received_bytes += bytes as u64;
    });
}

/// Sums the traffic of many drones, kind by kind.
pub fn total<'a>(all: impl IntoIterator<Item = &'a Traffic>) -> Traffic {
    let mut sum = Traffic::new();
    for t in all {
        for (k, v) in t {
            sum.entry(k.clone()).or_default().add(v);
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_proto::ClaimMsg;

    #[test]
    fn kinds_are_counted_apart_and_summed_across_drones() {
        let mut a = Traffic::new();
        let release = Body::Release(ClaimMsg { round: 1, cell: 2 });
        count_sent(&mut a, kind_name(&release), 10);
        count_sent(&mut a, kind_name(&release), 12);
        count_received(&mut a, UNDECODED, 5);
        let mut b = Traffic::new();
        count_received(&mut b, "release", 7);
        let sum = total([&a, &b]);
        assert_eq!(
            sum["release"],
            KindTraffic {
                sent: 2,
                sent_bytes: 22,
                received: 1,
                received_bytes: 7
            }
        );
        assert_eq!(sum[UNDECODED].received_bytes, 5);
        assert!(!sum.contains_key("claim"), "a release is not a claim");
    }
}
