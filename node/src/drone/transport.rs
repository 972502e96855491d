//! The drone's zenoh side: the configuration, the session, its subscriptions, and the publishing thread.
//!
//! Zenoh callbacks only copy bytes into a bounded queue (they run on zenoh's threads and must stay
//! short). Publishes and query replies go to a thread of their own through a bounded channel: a put
//! under `CongestionControl::Block` may wait for room, and must not stall the drone's one async worker.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use swarm_proto::{DroneId, MAX_MESSAGE_BYTES, frame, topics};
use tokio::sync::mpsc;
use tracing::warn;
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::query::{ConsolidationMode, Query, QueryTarget};
use zenoh::sample::SampleKind;

use super::tiles::{OnSample, TileSubscriptions, Tiling};
use crate::secure::{Security, access_control, allow_routers, tls_link};
use coordinator_free::grid::Cell;

/// Inbound events the zenoh callbacks queue for the drone's task.
pub const INBOX: usize = 8192;

/// Outbound messages queued for the publishing thread before the drone's task waits for room.
const OUTBOX: usize = 1024;

/// What the zenoh callbacks hand to the drone's task.
pub enum Event {
    /// A data sample: the key it came under and its payload.
    Msg(String, Vec<u8>),
    /// A liveliness token appeared.
    Alive(String),
    /// A liveliness token went away.
    Gone(String),
    /// A snapshot query to answer.
    Query(Query),
}

/// What the drone's task hands to the publishing thread.
enum Outbound {
    /// Publish on this drone's publisher of a message kind (under this tile, for a tiled kind).
    Put(&'static str, Option<(u16, u16)>, Vec<u8>),
    /// Answer a snapshot query under this key.
    Reply(Query, String, Vec<u8>),
    /// Say when everything queued before has been handed to zenoh.
    Flush(tokio::sync::oneshot::Sender<()>),
}

/// Refuses listen endpoints that would expose the drone on every interface.
pub fn check_endpoint(e: &str) -> Result<()> {
    if crate::secure::endpoint_ip(e)?.is_unspecified() {
        bail!(
            "endpoint {e:?} listens on every interface; give an explicit address such as 127.0.0.1"
        );
    }
    Ok(())
}

/// Largest zenoh message a drone reassembles from fragments: the protocol's largest message plus room for
/// zenoh's own framing of it (key expression, encoding, timestamp: well under 1 KiB). Zenoh's default is
/// 1 GiB, and a message is reassembled whole before access control or the node sees it: an oversized
/// payload, even one access control then denies, took a drone from 23 to 1243 MiB.
pub const MAX_ZENOH_MESSAGE: usize = MAX_MESSAGE_BYTES + (64 << 10);

/// How long a connection may take to complete zenoh's handshake once accepted, ms (zenoh's default:
/// 10 s). A handshake on loopback takes milliseconds; 2 s leaves a loaded machine a hundredfold, while a
/// connection that says nothing gives its slot back five times sooner.
pub const ACCEPT_TIMEOUT_MS: u64 = 2000;

/// Connections accepted at once that have not finished the handshake (zenoh's default: 100); more are
/// closed on arrival, so while silent connections fill the slots no peer can join. Each slot costs a
/// socket and a small task (300 idle connections held against a drone added under 1 MiB to its peak
/// memory): 512 holds the 300 connections that delayed a mission's joins with room to spare, and stays
/// well below the 1024 file descriptors many systems give a process by default.
pub const ACCEPT_PENDING: usize = 512;

/// How long this drone waits for a peer to answer its handshake, ms (zenoh's default: 10 s): the same
/// budget as the accepting side's, so a dial a busy seed leaves unanswered is retried (each second)
/// rather than waited on for the whole start barrier.
pub const OPEN_TIMEOUT_MS: u64 = 2000;

/// Sessions a drone keeps beyond one per drone of the mission: observers, and the sessions of
/// restarted drones until their lease runs out.
pub const SPARE_SESSIONS: usize = 16;

/// Sets how long a link's handshake may take, both ways (`--handshake-ms`; default [`OPEN_TIMEOUT_MS`]
/// and [`ACCEPT_TIMEOUT_MS`]). Under 20-30% loss a TCP connection whose SYN was lost once waits 1 s
/// for the SYN again and then falls back to a 3 s retransmission timeout for its first data (Linux's
/// rule after a lost SYN), so a lost handshake message alone outlasts 2 s: most dials then failed
/// their deadline (docs/reliability.md). A longer deadline lets a silent connection hold one of the
/// [`ACCEPT_PENDING`] slots longer: it is for links known to be lossy, where the lab sets it.
pub fn set_handshake_timeout(cfg: &mut zenoh::Config, ms: u64) -> Result<()> {
    for key in ["open_timeout", "accept_timeout"] {
        cfg.insert_json5(&format!("transport/unicast/{key}"), &ms.to_string())
            .map_err(|e| zenoh_error("zenoh config", e))?;
    }
    Ok(())
}

/// Zenoh's resource limits that hold for every process of a mission: the message size it reassembles,
/// and how long and how many unfinished handshakes it tolerates (see [`limit_sessions`] for a drone's).
fn limits() -> serde_json::Value {
    serde_json::json!({
        "unicast": {
            "open_timeout": OPEN_TIMEOUT_MS,
            "accept_timeout": ACCEPT_TIMEOUT_MS,
            "accept_pending": ACCEPT_PENDING,
        },
        "link": { "rx": { "max_message_size": MAX_ZENOH_MESSAGE } },
    })
}

/// Bounds the sessions of a drone of a mission of `agents` drones (zenoh's default: 1000): one per other
/// drone, plus [`SPARE_SESSIONS`]. Each session may hold a reassembly buffer of its own.
pub fn limit_sessions(cfg: &mut zenoh::Config, agents: usize) -> Result<()> {
    let max = agents.saturating_add(SPARE_SESSIONS);
    cfg.insert_json5("transport/unicast/max_sessions", &max.to_string())
        .map_err(|e| zenoh_error("zenoh config", e))
}

/// The zenoh configuration of the working peer-to-peer setup: explicit listen address, seed peers (never
/// one of its own listen addresses),
/// gossip, multicast scouting off, zenoh's resource limits ([`limits`]); in secure mode, mutual TLS and
/// the mission's access control.
pub fn zenoh_config(
    listen: &[String],
    connect: &[String],
    lease_ms: u64,
    security: &Security,
) -> Result<zenoh::Config> {
    for e in listen {
        check_endpoint(e)?;
    }
    security.check_endpoints(listen)?;
    security.check_endpoints(connect)?;
    // A process never dials itself: a seed list shared by every drone (or router) names its own address too.
    let connect: Vec<&String> = connect.iter().filter(|c| !listen.contains(c)).collect();
    let mut link = serde_json::json!({ "tx": { "lease": lease_ms, "keep_alive": 4 } });
    let mut cfg = serde_json::json!({
        "mode": "peer",
        "listen": { "endpoints": listen },
        "connect": {
            "endpoints": connect,
            "retry": { "period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2 }
        },
        "scouting": {
            "delay": 50,
            "multicast": { "enabled": false },
            "gossip": {
                "enabled": true,
                "multihop": false,
                "autoconnect_strategy": { "peer": { "to_router": "always", "to_peer": "greater-zid" } }
            }
        },
    });
    if let Security::Mutual { creds, acl } = security {
        let protocols = secure_protocols(listen.iter().chain(connect.iter().copied()));
        if let (Some(l), serde_json::Value::Object(tls)) =
            (link.as_object_mut(), tls_link(creds, &protocols))
        {
            l.extend(tls);
        }
        if let Some(mission) = acl {
            let mut rules = access_control(*mission, creds.roster.agents);
            allow_routers(&mut rules, &topics::root(*mission), creds.roster.routers);
            cfg["access_control"] = rules;
        }
    }
    let mut transport = limits();
    if let (Some(l), serde_json::Value::Object(tx)) = (transport["link"].as_object_mut(), link) {
        l.extend(tx);
    }
    cfg["transport"] = transport;
    zenoh::Config::from_json5(&cfg.to_string()).map_err(|e| zenoh_error("zenoh config", e))
}

/// Turns a configuration from [`zenoh_config`] (no listen endpoint) into a zenoh client's of the
/// routers it connects to (`swarm-node router`): one session, to the first router that answers, in the
/// order given; when that router goes, zenoh dials the list again, so the others are its failover.
/// A client does not gossip or dial other drones: its router carries everything, and its cost does not
/// grow with the swarm's size. Opening gives up after `wait_ms` without a router.
pub fn attach_as_client(cfg: &mut zenoh::Config, wait_ms: u64) -> Result<()> {
    let set = |cfg: &mut zenoh::Config, k: &str, v: &str| {
        cfg.insert_json5(k, v)
            .map_err(|e| zenoh_error(&format!("zenoh config {k}"), e))
    };
    set(cfg, "mode", r#""client""#)?;
    set(cfg, "listen/endpoints", "[]")?;
    // Zenoh's client default (0) tries each router once: a router still starting fails the drone.
    set(cfg, "connect/timeout_ms", &wait_ms.max(1).to_string())
}

/// The TLS link protocols a secure session uses: those its endpoints name (`tls`, `quic`), or `tls`.
fn secure_protocols<'a>(endpoints: impl Iterator<Item = &'a String>) -> Vec<&'static str> {
    let mut p = Vec::new();
    for e in endpoints {
        let scheme = if e.starts_with("quic/") {
            "quic"
        } else {
            "tls"
        };
        if !p.contains(&scheme) {
            p.push(scheme);
        }
    }
    if p.is_empty() {
        p.push("tls");
    }
    p
}

/// A zenoh error as the user reads it: `what`, then zenoh's text without the source locations of the
/// machine zenoh was built on, which it appends to every cause (" at /root/.cargo/registry/.../tcp.rs:61.").
pub fn zenoh_error(what: &str, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{what}: {}", without_source_paths(&e.to_string()))
}

/// `s` without its " at PATH.rs:LINE." source locations.
pub fn without_source_paths(s: &str) -> String {
    let is_location = |t: &str| {
        t.rsplit_once(".rs:").is_some_and(|(path, line)| {
            !path.is_empty() && !line.is_empty() && line.bytes().all(|b| b.is_ascii_digit())
        })
    };
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find(" at ") {
        let after = &rest[i + 4..];
        let end = after
            .find(|c: char| c.is_whitespace() || c == ']')
            .unwrap_or(after.len());
        let kept = match is_location(after[..end].trim_end_matches('.')) {
            true => &rest[..i],
            false => &rest[..i + 4 + end],
        };
        out.push_str(kept);
        rest = &after[end..];
    }
    out.push_str(rest);
    out
}

/// One drone's open session: inbound events, the outbox, and the declarations that keep them flowing.
pub struct Transport {
    session: zenoh::Session,
    /// Inbound events dropped because `events` was full.
    overflow: Arc<AtomicU64>,
    /// Data samples dropped unread because they were larger than any message of the protocol.
    oversized: Arc<AtomicU64>,
    outbox: mpsc::Sender<Outbound>,
    publishing: std::thread::JoinHandle<()>,
    /// Under tiles: the subscriptions that follow the drone, and the tile it publishes under now.
    tiles: Option<(TileSubscriptions, (u16, u16))>,
    _declared: Declared,
}

/// The declarations that must live as long as the session is used.
struct Declared {
    /// The one subscriber to every data key, without tiles.
    _data: Option<zenoh::pubsub::Subscriber<()>>,
    _liveliness: zenoh::pubsub::Subscriber<()>,
    _snapshots: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

/// Counts a full inbox instead of waiting: callbacks run on zenoh's threads.
fn queue(tx: &mpsc::Sender<Event>, overflow: &AtomicU64, ev: Event) {
    if tx.try_send(ev).is_err() {
        overflow.fetch_add(1, Ordering::Relaxed);
    }
}

impl Transport {
    /// Opens the session of drone `id` (incarnation `incarnation`) in mission `fp` and declares its
    /// subscriptions (under `tiling`, those near the cell it starts on: see `tiles`), snapshot
    /// queryable, liveliness token and publishers; returns it with its inbound events, in arrival order.
    pub async fn open(
        cfg: zenoh::Config,
        fp: u64,
        (id, incarnation): (u16, u64),
        tiling: Option<(Tiling, Cell)>,
    ) -> Result<(Transport, mpsc::Receiver<Event>)> {
        let z = |what: &'static str| move |e: zenoh::Error| zenoh_error(what, e);
        let session = zenoh::open(cfg).await.map_err(z("opening zenoh"))?;
        let (tx, events) = mpsc::channel::<Event>(INBOX);
        let overflow = Arc::new(AtomicU64::new(0));
        let oversized = Arc::new(AtomicU64::new(0));
        let (data_tx, data_over, data_big) = (tx.clone(), overflow.clone(), oversized.clone());
        let on_sample: OnSample = Arc::new(move |s: zenoh::sample::Sample| {
            // Measured before the copy: a payload no message can be must not cost a second buffer
            // (zenoh's own reassembly is bounded by the config's max_message_size).
            if s.payload().len() > MAX_MESSAGE_BYTES {
                data_big.fetch_add(1, Ordering::Relaxed);
                return;
            }
            let key = s.key_expr().as_str().to_string();
            let ev = Event::Msg(key, s.payload().to_bytes().into_owned());
            queue(&data_tx, &data_over, ev);
        });
        let (data, tiles) = match tiling {
            None => {
                let f = on_sample;
                let data = session
                    .declare_subscriber(topics::all(fp))
                    .callback(move |s| f(s))
                    .await
                    .map_err(z("subscribing"))?;
                (Some(data), None)
            }
            Some((t, at)) => {
                let subs = TileSubscriptions::open(&session, fp, t, at, on_sample).await?;
                (None, Some((subs, t.tile_of(at))))
            }
        };
        let (live_tx, live_over) = (tx.clone(), overflow.clone());
        let liveliness = session
            .liveliness()
            .declare_subscriber(topics::alive_all(fp))
            .history(true)
            .callback(move |s| {
                let key = s.key_expr().as_str().to_string();
                let ev = match s.kind() {
                    SampleKind::Put => Event::Alive(key),
                    SampleKind::Delete => Event::Gone(key),
                };
                queue(&live_tx, &live_over, ev);
            })
            .await
            .map_err(z("liveliness subscriber"))?;
        let query_over = overflow.clone();
        let snapshots = session
            .declare_queryable(topics::snapshot(fp, id))
            .callback(move |q| queue(&tx, &query_over, Event::Query(q)))
            .await
            .map_err(z("queryable"))?;
        let token = session
            .liveliness()
            .declare_token(topics::alive(fp, id, incarnation))
            .await
            .map_err(z("liveliness token"))?;
        let publishers = declare_publishers(&session, fp, id).await?;
        let (outbox, rx) = mpsc::channel(OUTBOX);
        let tiled = TiledPuts {
            session: session.clone(),
            fp,
            id,
        };
        let publishing = std::thread::Builder::new()
            .name(format!("drone-{id}-publish"))
            .spawn(move || publish_all(publishers, tiled, rx))?;
        let t = Transport {
            session,
            overflow,
            oversized,
            outbox,
            publishing,
            tiles,
            _declared: Declared {
                _data: data,
                _liveliness: liveliness,
                _snapshots: snapshots,
                _token: token,
            },
        };
        Ok((t, events))
    }

    /// Inbound events dropped so far because the inbox was full.
    pub fn overflow(&self) -> u64 {
        self.overflow.load(Ordering::Relaxed)
    }

    /// Data samples dropped so far, unread, because they were larger than any message of the protocol.
    pub fn oversized(&self) -> u64 {
        self.oversized.load(Ordering::Relaxed)
    }

    /// Under tiles: publishes states and claims under the tile of `pos` from now on, and subscribes to
    /// the tiles near it (a failed declaration is logged; the old subscriptions stay).
    pub async fn follow(&mut self, pos: Cell) {
        if let Some((subs, tile)) = self.tiles.as_mut() {
            *tile = subs.tiling().tile_of(pos);
            if let Err(e) = subs.follow(pos).await {
                warn!("following the tiles: {e:#}");
            }
        }
    }

    /// Whether the mission has tiles (states, claims and tick frames go out under the drone's tile).
    pub fn is_tiled(&self) -> bool {
        self.tiles.is_some()
    }

    /// Queues `bytes` for this drone's publisher of `kind` (under its tile if the mission has tiles and
    /// `under_tile`: `Packet::goes_under_tile`, true only for a spatial kind); waits (asynchronously)
    /// while the outbox is full.
    pub async fn put(&self, kind: &'static str, under_tile: bool, bytes: Vec<u8>) {
        let tile = self.tiles.as_ref().map(|&(_, t)| t).filter(|_| under_tile);
        if self
            .outbox
            .send(Outbound::Put(kind, tile, bytes))
            .await
            .is_err()
        {
            warn!("the publishing thread is gone");
        }
    }

    /// Queues the answer to a snapshot query.
    pub async fn reply(&self, q: Query, key: String, bytes: Vec<u8>) {
        if self
            .outbox
            .send(Outbound::Reply(q, key, bytes))
            .await
            .is_err()
        {
            warn!("the publishing thread is gone");
        }
    }

    /// Waits (asynchronously) until everything queued so far has been handed to zenoh, as an awaited
    /// put would have been.
    pub async fn flush(&self) {
        let (tx, rx) = tokio::sync::oneshot::channel();
        if self.outbox.send(Outbound::Flush(tx)).await.is_ok() {
            let _ = rx.await;
        }
    }

    /// Queries the snapshots of `peers` (all at once); returns the replies' keys and payloads (gives up
    /// after 500 ms).
    pub async fn snapshots(&self, fp: u64, peers: &[DroneId]) -> Vec<(String, Vec<u8>)> {
        let mut pending = Vec::with_capacity(peers.len());
        for &id in peers {
            match self
                .session
                .get(topics::snapshot(fp, id))
                .target(QueryTarget::All)
                .consolidation(ConsolidationMode::None)
                .timeout(Duration::from_millis(500))
                .await
            {
                Ok(replies) => pending.push(replies),
                Err(e) => warn!(
                    "snapshot query failed: {}",
                    without_source_paths(&e.to_string())
                ),
            }
        }
        let mut out = Vec::new();
        for replies in pending {
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result() {
                    let key = sample.key_expr().as_str().to_string();
                    out.push((key, sample.payload().to_bytes().into_owned()));
                }
            }
        }
        out
    }

    /// Lets the publishing thread send what is queued, then closes the session.
    pub async fn close(self) {
        let Transport {
            session,
            outbox,
            publishing,
            tiles,
            _declared,
            ..
        } = self;
        drop(outbox);
        let _ = tokio::task::spawn_blocking(move || publishing.join()).await;
        drop(tiles);
        drop(_declared);
        let _ = session.close().await;
    }
}

async fn declare_publishers(
    session: &zenoh::Session,
    fp: u64,
    id: u16,
) -> Result<HashMap<&'static str, zenoh::pubsub::Publisher<'static>>> {
    let mut publishers = HashMap::new();
    for kind in [
        "state",
        "searched",
        "claim",
        frame::FRAME_KIND,
        "digest",
        "snapshot",
    ] {
        let p = session
            .declare_publisher(topics::of(fp, kind, id))
            .congestion_control(congestion(kind))
            .await
            .map_err(|e| zenoh_error("publisher", e))?;
        publishers.insert(kind, p);
    }
    Ok(publishers)
}

/// A state is superseded next tick, so it may be dropped under congestion; everything else waits for
/// room (zenoh's default drops after 1 ms without a free batch, which a loaded 2-core machine hits).
fn congestion(kind: &str) -> CongestionControl {
    if kind == "state" {
        CongestionControl::Drop
    } else {
        CongestionControl::Block
    }
}

/// Under tiles, where this drone's states and claims go: a put on the session under the tile's key.
/// No publisher is declared per tile, which would add a declaration to every tile change on top of the
/// subscribers'. Neither way stopped the misnamed keys seen in 64-drone tiled missions at load 100+
/// (107 with publishers, 16 and 22 with puts; docs/scale.md, "Not done"): the key check drops them.
struct TiledPuts {
    session: zenoh::Session,
    fp: u64,
    id: u16,
}

impl TiledPuts {
    /// Puts `bytes` of `kind` under this drone's key in `tile`.
    fn put(&self, kind: &'static str, tile: (u16, u16), bytes: Vec<u8>) -> zenoh::Result<()> {
        let key = topics::tiled(self.fp, kind, tile, self.id);
        self.session
            .put(key, bytes)
            .congestion_control(congestion(kind))
            .wait()
    }
}

/// The publishing thread: sends everything queued, in order, until the drone's task closes the outbox.
fn publish_all(
    publishers: HashMap<&'static str, zenoh::pubsub::Publisher<'static>>,
    tiled: TiledPuts,
    mut rx: mpsc::Receiver<Outbound>,
) {
    while let Some(o) = rx.blocking_recv() {
        match o {
            Outbound::Put(kind, tile, bytes) => {
                let sent = match (tile, publishers.get(kind)) {
                    (Some(t), _) => tiled.put(kind, t, bytes),
                    (None, Some(p)) => p.put(bytes).wait(),
                    (None, None) => Ok(()),
                };
                if let Err(e) = sent {
                    warn!("publish failed: {}", without_source_paths(&e.to_string()));
                }
            }
            Outbound::Reply(q, key, bytes) => {
                if let Err(e) = q.reply(key, bytes).wait() {
                    warn!(
                        "snapshot reply failed: {}",
                        without_source_paths(&e.to_string())
                    );
                }
            }
            Outbound::Flush(done) => {
                let _ = done.send(());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_errors_lose_the_build_machines_source_paths() {
        let raw = "Can not create a new TCP listener bound to tcp/127.0.0.1:5: [127.0.0.1:5: Address already in use (os error 98) at /root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/zenoh-link-commons-1.10.2/src/tcp.rs:61.] at /root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/zenoh-link-tcp-1.10.2/src/unicast.rs:338.";
        assert_eq!(
            zenoh_error("opening zenoh", raw).to_string(),
            "opening zenoh: Can not create a new TCP listener bound to tcp/127.0.0.1:5: [127.0.0.1:5: Address already in use (os error 98)]"
        );
        // Text that only looks a little like a location stays.
        let kept = "drone at home, retry at 10:30 at lib.rs";
        assert_eq!(without_source_paths(kept), kept);
    }

    #[test]
    fn secure_sessions_allow_the_tls_links_their_endpoints_name() {
        let e = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            secure_protocols(e(&["quic/10.0.0.1:7447"]).iter()),
            ["quic"]
        );
        assert_eq!(secure_protocols(e(&["tls/10.0.0.1:7447"]).iter()), ["tls"]);
        assert_eq!(secure_protocols(e(&[]).iter()), ["tls"]);
    }

    #[test]
    fn listen_endpoints_must_be_explicit_ip_addresses() {
        assert!(check_endpoint("tcp/127.0.0.1:7500").is_ok());
        assert!(check_endpoint("tcp/[::1]:7500").is_ok());
        assert!(check_endpoint("tcp/0.0.0.0:7500").is_err());
        assert!(check_endpoint("tcp/[::]:7500").is_err());
        assert!(check_endpoint("tcp/localhost:7500").is_err());
        assert!(check_endpoint("7500").is_err());
    }

    #[test]
    fn the_zenoh_config_turns_multicast_scouting_off() {
        let open = Security::Open { insecure: false };
        let cfg = zenoh_config(&["tcp/127.0.0.1:7500".into()], &[], 1000, &open).expect("config");
        let get = |k: &str| cfg.get_json(k).expect(k);
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("listen/endpoints"), r#"["tcp/127.0.0.1:7500"]"#);
        assert_eq!(get("mode"), r#""peer""#);
        assert!(zenoh_config(&["tcp/0.0.0.0:1".into()], &[], 1000, &open).is_err());
        let insecure = Security::Open { insecure: true };
        assert!(zenoh_config(&["tcp/0.0.0.0:1".into()], &[], 1000, &insecure).is_err());
    }

    #[test]
    fn the_zenoh_config_bounds_message_sizes_sessions_and_handshakes() {
        let open = Security::Open { insecure: false };
        let mut cfg =
            zenoh_config(&["tcp/127.0.0.1:7500".into()], &[], 1500, &open).expect("config");
        limit_sessions(&mut cfg, 4).expect("sessions");
        let mut lossy = cfg.clone();
        set_handshake_timeout(&mut lossy, 10_000).expect("handshake");
        assert_eq!(
            lossy
                .get_json("transport/unicast/open_timeout")
                .ok()
                .as_deref(),
            Some("10000")
        );
        assert_eq!(
            lossy
                .get_json("transport/unicast/accept_timeout")
                .ok()
                .as_deref(),
            Some("10000")
        );
        let get = |k: &str| cfg.get_json(k).expect(k);
        // Room for the protocol's largest message (4 MiB) and zenoh's framing (64 KiB), and no more.
        assert_eq!(get("transport/link/rx/max_message_size"), "4259840");
        assert_eq!(get("transport/unicast/max_sessions"), "20");
        assert_eq!(get("transport/unicast/accept_pending"), "512");
        assert_eq!(get("transport/unicast/accept_timeout"), "2000");
        assert_eq!(get("transport/unicast/open_timeout"), "2000");
        // The link's own settings survive beside the limits.
        assert_eq!(get("transport/link/tx/lease"), "1500");
    }

    #[test]
    fn a_client_of_routers_listens_nowhere_and_waits_for_a_router() {
        let open = Security::Open { insecure: false };
        let routers = [
            "tcp/127.0.0.1:7600".to_string(),
            "tcp/127.0.0.1:7601".into(),
        ];
        let mut cfg = zenoh_config(&[], &routers, 1000, &open).expect("config");
        attach_as_client(&mut cfg, 10_000).expect("client");
        let get = |k: &str| cfg.get_json(k).expect(k);
        assert_eq!(get("mode"), r#""client""#);
        assert_eq!(get("listen/endpoints"), "[]");
        assert_eq!(
            get("connect/endpoints"),
            r#"["tcp/127.0.0.1:7600","tcp/127.0.0.1:7601"]"#
        );
        assert_eq!(get("connect/timeout_ms"), "10000");
        assert_eq!(get("scouting/multicast/enabled"), "false");
    }
}
