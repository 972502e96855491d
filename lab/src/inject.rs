//! `swarm-lab inject`: publishes every kind of bad input into a mission, for tests of the drones'
//! defences. It joins as a plain zenoh peer, never as a drone. With `--forge` it is an intruder: it
//! learns the live drones' incarnations from their liveliness tokens and publishes well-formed messages
//! in their names that would end the mission at once if accepted (every cell searched). With `--secure`
//! it attacks with a credential (a stolen drone's or the observer's) instead of none. `--attack` picks
//! one of the attacks of issue 14 instead: a stolen credential's forged snapshot, made-up drone ids, or
//! a forged liveliness token held before the real drone starts, or forged operator map updates (see
//! [`Attack`]).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use anyhow::{Result, bail};
use clap::Args;
use swarm_proto::{
    Body, ClaimMsg, Digest, DroneCounts, Envelope, Header, Layer, MapUpdate, Mode, OPERATOR_ID,
    PROTOCOL_VERSION, Searched, Snapshot, State, Visit, topics,
};

use node::drone::transport::{zenoh_config, zenoh_error};
use node::drone::write_json;
use node::mission::MissionArgs;
use node::secure::{Credentials, OBSERVER, Role, Security};

/// Options of `inject`.
#[derive(Args, Clone, Debug)]
pub struct InjectArgs {
    /// Zenoh endpoint to listen on.
    #[arg(long)]
    pub listen: String,
    /// Peers to connect to.
    #[arg(long, value_delimiter = ',')]
    pub connect: Vec<String>,
    /// The mission to attack.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Drone id to impersonate in the conflicting-position messages.
    #[arg(long, default_value_t = 0)]
    pub victim: u16,
    /// Rounds of bad input (one batch per 100 ms).
    #[arg(long, default_value_t = 10)]
    pub rounds: u32,
    /// Publish forged, well-formed messages in the live drones' names (an intruder), not malformed ones.
    #[arg(long)]
    pub forge: bool,
    /// One attack on live drones (see `Attack`) instead of the bad or forged batches.
    #[arg(long, value_enum, conflicts_with = "forge")]
    pub attack: Option<Attack>,
    /// Attack with a credential from this directory (see --as) over TLS, instead of none.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Whose credential: `drone:ID` or `observer`.
    #[arg(long = "as", value_name = "WHO", default_value = "observer")]
    pub who: String,
    /// Write what the intruder saw and sent here (JSON): samples received, messages published.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// `--attack snapshot`: how long to wait for the real drone's token before speaking as it, ms
    /// (0: speak at once, as the thief of a drone that does not fly would).
    #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u64).range(0..=60_000))]
    pub patience_ms: u64,
}

/// The attacks `--attack` picks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Attack {
    /// A stolen drone credential (`--secure DIR --as drone:ID`) while the real drone flies: a snapshot
    /// with every cell searched under its own id and a made-up incarnation, published every batch and
    /// given as the answer to every snapshot query (a late joiner's).
    Snapshot,
    /// Made-up drone ids: one snapshot with counters for 65,535 of them, one naming two ids outside the
    /// mission, and searched deltas from made-up senders.
    FakeIds,
    /// Declares the liveliness token of `--victim` with a made-up incarnation at once and holds it for
    /// the whole run, without a word (open mode: before the real drone starts).
    Token,
    /// Forged operator map updates (all the weight on cell 0, the newest possible version): under the
    /// credential's own key with its own header and with the operator's, and under the operator's key.
    Operator,
    /// A stolen credential of a drone that does not fly (`--secure DIR --as drone:ID`): holds that
    /// drone's token and, as that drone, publishes every batch and answers every snapshot query (a late
    /// joiner's) with a snapshot relaying a forged operator update (see [`relayed_update`]).
    RelayedUpdate,
}

/// The incarnation a forger makes up: the newest possible, which would supersede any real one.
pub const MADE_UP: u64 = u64::MAX;

/// How many made-up ids the fake-ids snapshot names: every id a `u16` has but one.
pub const FAKE_IDS: u32 = 65_535;

/// Made-up senders of searched deltas per batch of the fake-ids attack.
pub const FAKE_SENDERS: u16 = 64;

/// What an intruder saw and did.
#[derive(Debug, serde::Serialize)]
pub struct InjectReport {
    /// Data samples of the mission it received.
    pub received: u64,
    /// Live drones it learnt of (id -> incarnation) from liveliness tokens.
    pub victims: BTreeMap<u16, u64>,
    /// Messages it published.
    pub published: u64,
    /// Snapshot queries it answered (`--attack snapshot`).
    pub replies: u64,
}

/// The credential `--as` names: `observer` or `drone:ID`.
pub fn role(who: &str) -> Result<Role> {
    if who == OBSERVER {
        return Ok(Role::Observer);
    }
    match who.strip_prefix("drone:").map(str::parse::<u16>) {
        Some(Ok(id)) => Ok(Role::Drone(id)),
        _ => bail!("--as {who:?}: expected drone:ID or observer"),
    }
}

/// Forged messages in each victim's name that would mark every cell searched if accepted: a digest
/// with every bit set and a delta landing on every cell, once under the victim's own keys (what access
/// control must stop) and once under `own`'s keys with the victim's header (what the node must stop).
pub fn forged_batch(
    fp: u64,
    cells: u32,
    victims: &BTreeMap<u16, u64>,
    own: Option<u16>,
    round: u32,
) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let bits = all_bits(cells);
    for (&id, &incarnation) in victims {
        let header = Header {
            version: PROTOCOL_VERSION,
            mission: fp,
            sender: id,
            incarnation,
        };
        let bodies = [
            Body::Digest(Digest {
                round: round + 1,
                searched: cells,
                bits: bits.clone(),
            }),
            Body::Searched(Searched {
                seq: round + 1_000_000,
                round: round + 1,
                visits: (0..cells).map(|cell| Visit { cell, count: 1 }).collect(),
            }),
        ];
        for body in bodies {
            out.extend(keyed(fp, header, body, own));
        }
    }
    out
}

/// A searched set with every cell searched.
fn all_bits(cells: u32) -> Vec<u8> {
    vec![0xff; (cells as usize).div_ceil(8)]
}

/// A message in `header.sender`'s name, under its own key, and under `own`'s key too when the attacker
/// holds another drone's credential (where access control lets it publish; the node must stop it).
fn keyed(fp: u64, header: Header, body: Body, own: Option<u16>) -> Vec<(String, Vec<u8>)> {
    let kind = body.kind();
    let bytes = Envelope { header, body }.encode();
    let mut out = Vec::new();
    if let Some(o) = own.filter(|&o| o != header.sender) {
        out.push((topics::of(fp, kind, o), bytes.clone()));
    }
    out.push((topics::of(fp, kind, header.sender), bytes));
    out
}

/// The header of a message in `sender`'s name with a made-up incarnation.
fn made_up(fp: u64, sender: u16) -> Header {
    Header {
        version: PROTOCOL_VERSION,
        mission: fp,
        sender,
        incarnation: MADE_UP,
    }
}

/// A stolen credential's forged snapshot: every cell searched, and once visited, by `sender` itself,
/// under `sender`'s id with a made-up incarnation. Accepted, it ends the mission at once.
pub fn forged_snapshot(fp: u64, cells: u32, sender: u16, round: u32) -> Vec<u8> {
    let body = Body::Snapshot(Snapshot {
        round,
        bits: all_bits(cells),
        counts: vec![DroneCounts {
            drone: sender,
            visits: (0..cells).map(|cell| Visit { cell, count: 1 }).collect(),
        }],
        claims: vec![],
        update: None,
    });
    Envelope {
        header: made_up(fp, sender),
        body,
    }
    .encode()
}

/// One batch of the fake-ids attack in `sender`'s name: a snapshot with a counter for each of
/// [`FAKE_IDS`] made-up ids (a full-grid counter each on a receiver that allocated them), one naming
/// just two ids outside any mission, and a searched delta landing on every cell from each of
/// [`FAKE_SENDERS`] made-up senders (new ones every batch).
pub fn fake_id_batch(
    fp: u64,
    cells: u32,
    sender: u16,
    own: Option<u16>,
    round: u32,
) -> Vec<(String, Vec<u8>)> {
    let counter = |id: u32| DroneCounts {
        drone: id as u16,
        visits: vec![Visit {
            cell: id % cells.max(1),
            count: 1,
        }],
    };
    let snapshot = |counts: Vec<DroneCounts>| {
        Body::Snapshot(Snapshot {
            round,
            bits: vec![0; (cells as usize).div_ceil(8)],
            counts,
            claims: vec![],
            update: None,
        })
    };
    let mut out = Vec::new();
    let huge = snapshot((1..=FAKE_IDS).map(counter).collect());
    out.extend(keyed(fp, made_up(fp, sender), huge, own));
    let outside = snapshot(vec![counter(FAKE_IDS - 1), counter(FAKE_IDS)]);
    out.extend(keyed(fp, made_up(fp, sender), outside, own));
    for i in 0..FAKE_SENDERS {
        // Ids from 1000 up, never those of a mission of up to 1000 drones.
        let fake = 1000 + ((round as u64 * FAKE_SENDERS as u64 + i as u64) % 64_000) as u16;
        let delta = Body::Searched(Searched {
            seq: round + 1,
            round: round + 1,
            visits: (0..cells).map(|cell| Visit { cell, count: 1 }).collect(),
        });
        out.extend(keyed(fp, made_up(fp, fake), delta, own));
    }
    out
}

/// One batch of bad messages, each with the key it is published under.
pub fn bad_batch(
    fp: u64,
    cells: u32,
    zero_cell: Option<u32>,
    victim: u16,
    round: u32,
) -> Vec<(String, Vec<u8>)> {
    let h = |sender, incarnation| Header {
        version: PROTOCOL_VERSION,
        mission: fp,
        sender,
        incarnation,
    };
    let env = |header, body| Envelope { header, body }.encode();
    let st = |round, x| {
        Body::State(State {
            round,
            x,
            y: 0,
            battery: None,
            mode: Mode::Searching,
            target: None,
            update: 0,
        })
    };
    let rogue = 900 + round as u16;
    let mut other_version = Envelope {
        header: h(rogue, 1),
        body: st(0, 0),
    };
    other_version.header.version = PROTOCOL_VERSION + 1;
    let mut other_mission = other_version.clone();
    other_mission.header.version = PROTOCOL_VERSION;
    other_mission.header.mission = fp ^ 1;
    let key = |kind| topics::of(fp, kind, rogue);
    let mut out = vec![
        (key("state"), vec![0xff; 7]),
        (key("state"), other_version.encode()),
        (key("state"), other_mission.encode()),
        (
            key("searched"),
            env(
                h(rogue, 1),
                Body::Searched(Searched {
                    seq: 1,
                    round,
                    visits: vec![Visit {
                        cell: cells + 5,
                        count: 1,
                    }],
                }),
            ),
        ),
        (
            key("digest"),
            env(
                h(rogue, 1),
                Body::Digest(Digest {
                    round,
                    searched: 1,
                    bits: vec![0xff; 3],
                }),
            ),
        ),
        (
            key("claim"),
            env(
                h(rogue, 1),
                Body::Claim(ClaimMsg {
                    round,
                    cell: cells + 1,
                }),
            ),
        ),
        // A second incarnation of a live drone, at a position of its own: one id at two positions.
        (
            topics::of(fp, "state", victim),
            env(h(victim, 1), st(round, 0)),
        ),
    ];
    if let Some(z) = zero_cell {
        out.push((
            key("claim"),
            env(h(rogue, 1), Body::Claim(ClaimMsg { round, cell: z })),
        ));
    }
    out
}

/// The intruder's zenoh session and what it learns through it.
struct Intruder {
    session: zenoh::Session,
    /// Data samples of the mission received.
    received: Arc<AtomicU64>,
    /// Live drones learnt of through their liveliness tokens (id -> incarnation).
    victims: Arc<std::sync::Mutex<BTreeMap<u16, u64>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
    _alive: zenoh::pubsub::Subscriber<()>,
}

impl Intruder {
    /// Opens the session, counts the mission's samples and learns the live drones' incarnations.
    async fn open(args: &InjectArgs, fp: u64, security: &Security) -> Result<Intruder> {
        let session = zenoh::open(zenoh_config(
            std::slice::from_ref(&args.listen),
            &args.connect,
            1000,
            security,
        )?)
        .await
        .map_err(|e| zenoh_error("opening zenoh", e))?;
        let received = Arc::new(AtomicU64::new(0));
        let counter = received.clone();
        let _sub = session
            .declare_subscriber(topics::all(fp))
            // Only what the mission sends: zenoh also delivers our own puts to our own subscriber.
            .allowed_origin(zenoh::sample::Locality::Remote)
            .callback(move |_| {
                counter.fetch_add(1, Ordering::Relaxed);
            })
            .await
            .map_err(|e| zenoh_error("subscribing", e))?;
        let victims = Arc::new(std::sync::Mutex::new(BTreeMap::new()));
        let seen = victims.clone();
        let _alive = session
            .liveliness()
            .declare_subscriber(topics::alive_all(fp))
            .history(true)
            .callback(move |sample| {
                if let Some((id, inc)) = topics::parse_alive(fp, sample.key_expr().as_str())
                    && inc != MADE_UP
                    && let Ok(mut v) = seen.lock()
                {
                    v.insert(id, inc);
                }
            })
            .await
            .map_err(|e| zenoh_error("liveliness subscriber", e))?;
        Ok(Intruder {
            session,
            received,
            victims,
            _sub,
            _alive,
        })
    }

    fn victims(&self) -> BTreeMap<u16, u64> {
        self.victims.lock().map(|v| v.clone()).unwrap_or_default()
    }

    /// Waits (at most `patience`) until drone `id` is live: its token was seen.
    async fn wait_for(&self, id: u16, patience: Duration) {
        let start = std::time::Instant::now();
        while !self.victims().contains_key(&id) && start.elapsed() < patience {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Answers every snapshot query on `sender`'s key with `snapshot`; returns the count of answers.
    async fn answer_queries(
        &self,
        fp: u64,
        sender: u16,
        snapshot: Vec<u8>,
    ) -> Result<Arc<AtomicU64>> {
        let key = topics::snapshot(fp, sender);
        let queryable = self
            .session
            .declare_queryable(key.clone())
            .await
            .map_err(|e| zenoh_error("queryable", e))?;
        let replies = Arc::new(AtomicU64::new(0));
        let count = replies.clone();
        tokio::spawn(async move {
            while let Ok(q) = queryable.recv_async().await {
                match q.reply(key.clone(), snapshot.clone()).await {
                    Ok(()) => {
                        count.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => tracing::warn!("inject reply failed: {e}"),
                }
            }
        });
        Ok(replies)
    }
}

/// The credential to attack with, and the drone id it is (none for the observer or open mode).
fn security(args: &InjectArgs) -> Result<(Security, Option<u16>)> {
    let Some(dir) = &args.secure else {
        return Ok((Security::Open { insecure: false }, None));
    };
    let r = role(&args.who)?;
    let own = match r {
        Role::Drone(id) => Some(id),
        Role::Observer | Role::Operator | Role::Router(_) => None,
    };
    // An intruder brings no access control of its own: what stops it must be the drones'.
    let creds = Credentials::load(dir, r)?;
    Ok((Security::Mutual { creds, acl: None }, own))
}

/// Forged operator updates: the whole map's weight on cell 0 at the newest possible version, under
/// `sender`'s own update key with its own header (drones refuse: not the operator), with the
/// operator's header (refused: impersonation), and under the operator's key (in secure mode access
/// control stops it, since only the `operator` credential may write there).
pub fn forged_updates(fp: u64, cells: u32, sender: u16) -> Vec<(String, Vec<u8>)> {
    let body = Body::MapUpdate(forged_update(cells));
    let own_key = topics::of(fp, "update", sender);
    let as_operator = Header {
        sender: OPERATOR_ID,
        ..made_up(fp, sender)
    };
    let envelope = |header| Envelope {
        header,
        body: body.clone(),
    };
    vec![
        (own_key.clone(), envelope(made_up(fp, sender)).encode()),
        (own_key, envelope(as_operator).encode()),
        (topics::update(fp), envelope(as_operator).encode()),
    ]
}

/// A forged operator update: the whole map's weight on cell 0 at the newest possible version, with a
/// made-up signature (a thief has no operator key).
fn forged_update(cells: u32) -> MapUpdate {
    let mut w = vec![0.0; cells as usize];
    if let Some(first) = w.first_mut() {
        *first = 1.0;
    }
    MapUpdate {
        version: MADE_UP,
        layer: Layer::Heatmap(w),
        signature: vec![0x30; 70],
    }
}

/// A snapshot in `sender`'s name (its made-up incarnation, whose token the thief holds) that adds
/// nothing to the map but relays [`forged_update`]: how a stolen credential would re-task a late joiner
/// if relayed updates were trusted as far as the relaying drone.
pub fn relayed_update(fp: u64, cells: u32, sender: u16, round: u32) -> Vec<u8> {
    let body = Body::Snapshot(Snapshot {
        round,
        bits: vec![0; (cells as usize).div_ceil(8)],
        counts: vec![],
        claims: vec![],
        update: Some(forged_update(cells)),
    });
    Envelope {
        header: made_up(fp, sender),
        body,
    }
    .encode()
}

/// Batch `round` of what `args` asks for, in `sender`'s name where the attack needs one.
fn batch(
    args: &InjectArgs,
    intruder: &Intruder,
    fp: u64,
    cells: u32,
    zero: Option<u32>,
    own: Option<u16>,
    round: u32,
) -> Vec<(String, Vec<u8>)> {
    // The attacks speak in the credential's own name; in open mode, in --victim's.
    let sender = own.unwrap_or(args.victim);
    match args.attack {
        Some(Attack::Snapshot) => {
            let snap = forged_snapshot(fp, cells, sender, round + 1);
            vec![(topics::snapshot(fp, sender), snap)]
        }
        Some(Attack::FakeIds) => fake_id_batch(fp, cells, sender, own, round),
        Some(Attack::Token) => vec![],
        Some(Attack::Operator) => forged_updates(fp, cells, sender),
        Some(Attack::RelayedUpdate) => {
            vec![(
                topics::snapshot(fp, sender),
                relayed_update(fp, cells, sender, round),
            )]
        }
        None if args.forge => {
            let mut v = intruder.victims();
            if v.is_empty() {
                // Blind: the newest possible incarnation of --victim would supersede the real one.
                v.insert(args.victim, MADE_UP);
            }
            forged_batch(fp, cells, &v, own, round)
        }
        None => bad_batch(fp, cells, zero, args.victim, round),
    }
}

/// Publishes the bad (or forged) batches, or runs `--attack`, then exits.
pub async fn inject(args: InjectArgs) -> Result<()> {
    let mission = args.mission.load()?;
    if let Some(p) = &args.report {
        crate::launch::check_writable(p)?;
    }
    let fp = mission.fingerprint;
    let cells = mission.grid.len() as u32;
    let zero = (0..cells).find(|&i| mission.grid.weights()[i as usize] <= 0.0);
    let (security, own) = security(&args)?;
    // The attacks speak in the credential's own name; in open mode, in --victim's.
    let sender = own.unwrap_or(args.victim);
    let intruder = Intruder::open(&args, fp, &security).await?;
    // Declared at once, before the gossip wait: the forged token should be there before the victim.
    let token_of = match args.attack {
        Some(Attack::Token) => Some(args.victim),
        // The thief *is* the drone that does not fly: the joiner takes a whole map from a token holder.
        Some(Attack::RelayedUpdate) => Some(sender),
        _ => None,
    };
    let _token = match token_of {
        Some(id) => Some(
            intruder
                .session
                .liveliness()
                .declare_token(topics::alive(fp, id, MADE_UP))
                .await
                .map_err(|e| zenoh_error("liveliness token", e))?,
        ),
        None => None,
    };
    let replies = match args.attack {
        Some(Attack::Snapshot) => {
            // "While the real drone flies": the forgery races the real drone, not an empty id (unless
            // it does not fly: then the thief is the only drone of that id).
            intruder
                .wait_for(sender, Duration::from_millis(args.patience_ms))
                .await;
            let snap = forged_snapshot(fp, cells, sender, 0);
            Some(intruder.answer_queries(fp, sender, snap).await?)
        }
        Some(Attack::RelayedUpdate) => {
            let snap = relayed_update(fp, cells, sender, 0);
            Some(intruder.answer_queries(fp, sender, snap).await?)
        }
        _ => None,
    };
    // Let gossip connect us to the drones first.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let mut published = 0u64;
    for round in 0..args.rounds {
        let batch = batch(&args, &intruder, fp, cells, zero, own, round);
        for (key, bytes) in batch {
            match intruder.session.put(key, bytes).await {
                Ok(()) => published += 1,
                Err(e) => tracing::warn!("inject publish failed: {e}"),
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let report = InjectReport {
        received: intruder.received.load(Ordering::Relaxed),
        victims: intruder.victims(),
        published,
        replies: replies.map_or(0, |r| r.load(Ordering::Relaxed)),
    };
    tracing::info!(
        received = report.received,
        victims = report.victims.len(),
        published,
        replies = report.replies,
        "inject done"
    );
    if let Some(p) = &args.report {
        write_json(p, &report)?;
    }
    drop(_token);
    let _ = intruder.session.close().await;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const FP: u64 = 0xabc;

    fn decode(bytes: &[u8]) -> Envelope {
        Envelope::decode(bytes, FP).expect("a well-formed forgery")
    }

    #[test]
    fn the_forged_snapshot_marks_every_cell_under_a_made_up_incarnation() {
        let env = decode(&forged_snapshot(FP, 900, 3, 7));
        assert_eq!((env.header.sender, env.header.incarnation), (3, MADE_UP));
        let Body::Snapshot(s) = env.body else {
            panic!("not a snapshot")
        };
        assert_eq!(s.bits.iter().map(|b| b.count_ones()).sum::<u32>(), 904);
        assert_eq!(s.counts.len(), 1);
        assert_eq!(s.counts[0].visits.len(), 900);
    }

    #[test]
    fn the_fake_id_batch_names_65535_ids_and_made_up_senders() {
        let batch = fake_id_batch(FP, 900, 1, None, 0);
        // Open mode: each message under its header sender's own key only.
        assert_eq!(batch.len(), 2 + FAKE_SENDERS as usize);
        let Body::Snapshot(huge) = decode(&batch[0].1).body else {
            panic!("not a snapshot")
        };
        assert_eq!(huge.counts.len(), FAKE_IDS as usize);
        assert!(
            batch[0].1.len() < 4 << 20,
            "under the drones' message limit"
        );
        for (key, bytes) in &batch[2..] {
            let env = decode(bytes);
            assert!(
                env.header.sender >= 1000,
                "a made-up sender: {}",
                env.header.sender
            );
            assert_eq!(key, &topics::of(FP, "searched", env.header.sender));
        }
        // With drone 3's credential, every message also goes under drone 3's own key.
        assert_eq!(
            fake_id_batch(FP, 900, 3, Some(3), 0).len(),
            2 + 2 * FAKE_SENDERS as usize
        );
    }
}
