//! `swarm-lab inject`: publishes every kind of bad input into a mission, for tests of the drones'
//! defences. It joins as a plain zenoh peer, never as a drone. With `--forge` it is an intruder: it
//! learns the live drones' incarnations from their liveliness tokens and publishes well-formed messages
//! in their names that would end the mission at once if accepted (every cell searched). With `--secure`
//! it attacks with a credential (a stolen drone's or the observer's) instead of none.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use anyhow::{Result, bail};
use clap::Args;
use swarm_proto::{
    Body, ClaimMsg, Digest, Envelope, Header, Mode, PROTOCOL_VERSION, Searched, State, Visit,
    topics,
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
    /// Attack with a credential from this directory (see --as) over TLS, instead of none.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Whose credential: `drone:ID` or `observer`.
    #[arg(long = "as", value_name = "WHO", default_value = "observer")]
    pub who: String,
    /// Write what the intruder saw and sent here (JSON): samples received, messages published.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// What an intruder saw and did.
#[derive(Debug, serde::Serialize)]
pub struct InjectReport {
    /// Data samples of the mission it received.
    pub received: u64,
    /// Live drones it learnt of (id -> incarnation) from liveliness tokens.
    pub victims: BTreeMap<u16, u64>,
    /// Messages it published.
    pub published: u64,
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
    let bits = vec![0xff; (cells as usize).div_ceil(8)];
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
            let kind = body.kind();
            let bytes = Envelope { header, body }.encode();
            if let Some(o) = own.filter(|&o| o != id) {
                out.push((topics::of(fp, kind, o), bytes.clone()));
            }
            out.push((topics::of(fp, kind, id), bytes));
        }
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

/// Publishes the bad (or forged) batches, then exits.
pub async fn inject(args: InjectArgs) -> Result<()> {
    let mission = args.mission.load()?;
    if let Some(p) = &args.report {
        crate::launch::check_writable(p)?;
    }
    let fp = mission.fingerprint;
    let cells = mission.grid.len() as u32;
    let zero = (0..cells).find(|&i| mission.grid.weights()[i as usize] <= 0.0);
    let (security, own) = match &args.secure {
        Some(dir) => {
            let r = role(&args.who)?;
            let own = match r {
                Role::Drone(id) => Some(id),
                Role::Observer => None,
            };
            // An intruder brings no access control of its own: what stops it must be the drones'.
            let creds = Credentials::load(dir, r)?;
            (Security::Mutual { creds, acl: None }, own)
        }
        None => (Security::Open { insecure: false }, None),
    };
    let session = zenoh::open(zenoh_config(
        std::slice::from_ref(&args.listen),
        &args.connect,
        1000,
        &security,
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
                && let Ok(mut v) = seen.lock()
            {
                v.insert(id, inc);
            }
        })
        .await
        .map_err(|e| zenoh_error("liveliness subscriber", e))?;
    // Let gossip connect us to the drones first.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let mut published = 0u64;
    for round in 0..args.rounds {
        let batch = if args.forge {
            let mut v = victims.lock().map(|v| v.clone()).unwrap_or_default();
            if v.is_empty() {
                // Blind: the newest possible incarnation of --victim would supersede the real one.
                v.insert(args.victim, u64::MAX);
            }
            forged_batch(fp, cells, &v, own, round)
        } else {
            bad_batch(fp, cells, zero, args.victim, round)
        };
        for (key, bytes) in batch {
            match session.put(key, bytes).await {
                Ok(()) => published += 1,
                Err(e) => tracing::warn!("inject publish failed: {e}"),
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let report = InjectReport {
        received: received.load(Ordering::Relaxed),
        victims: victims.lock().map(|v| v.clone()).unwrap_or_default(),
        published,
    };
    tracing::info!(
        received = report.received,
        victims = report.victims.len(),
        published,
        "inject done"
    );
    if let Some(p) = &args.report {
        write_json(p, &report)?;
    }
    let _ = session.close().await;
    Ok(())
}
