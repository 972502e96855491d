//! `swarm-node operator`: publishes one map update into a running mission and waits until every live
//! drone plans on it (docs/protocol.md, "Map updates").
//!
//! The operator joins as a zenoh peer without a listener, learns the live drones from their liveliness
//! tokens and the update each plans on from its state messages (`State::update`), publishes the update
//! under the operator's key every `--repeat-ms`, and stops once every live drone reports a version at
//! least its own (exit 0), or at `--timeout-s` (exit 1, naming the drones that did not). In secure
//! mode every update carries the operator credential's signature ([`key`]).

pub mod args;
pub mod key;

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use swarm_proto::{
    Body, DroneId, Envelope, Header, MAX_MESSAGE_BYTES, MapUpdate, OPERATOR_ID, PROTOCOL_VERSION,
    frame, topics,
};

use crate::drone::transport::{zenoh_config, zenoh_error};
use crate::secure::{Credentials, Role, Security};
pub use args::OperatorArgs;

/// How long the operator listens before choosing a default version, ms: a few ticks of the drones.
const LISTEN_FIRST_MS: u64 = 1500;

/// A drone whose state arrived this recently counts as live even before its token is seen.
const STATE_LIVE: Duration = Duration::from_secs(2);

/// What the operator heard: live drones (id -> incarnation) and the update version each reported.
#[derive(Debug, Default)]
struct Heard {
    live: BTreeMap<DroneId, u64>,
    /// Per drone, the version its latest state reported, and when it arrived.
    versions: BTreeMap<DroneId, (u64, Instant)>,
    /// The highest round any drone reported.
    round: u32,
}

impl Heard {
    /// The live drones (a liveliness token, or a state in the last [`STATE_LIVE`]) that report `version`
    /// or later, and those that do not (yet).
    fn acks(&self, version: u64, now: Instant) -> (Vec<DroneId>, Vec<DroneId>) {
        let recent = self
            .versions
            .iter()
            .filter(|(_, (_, t))| now.duration_since(*t) < STATE_LIVE)
            .map(|(&id, _)| id);
        let ids: std::collections::BTreeSet<DroneId> =
            self.live.keys().copied().chain(recent).collect();
        ids.into_iter()
            .partition(|id| self.versions.get(id).is_some_and(|&(v, _)| v >= version))
    }

    /// The highest version any drone reported.
    fn highest(&self) -> u64 {
        self.versions.values().map(|&(v, _)| v).max().unwrap_or(0)
    }
}

/// What the operator did, printed on stdout.
#[derive(Debug, serde::Serialize)]
pub struct OperatorReport {
    /// The update's version.
    pub version: u64,
    /// The highest round a drone had reported when it was first published.
    pub round: u32,
    /// What it does.
    pub update: String,
    /// Times it was published.
    pub published: u32,
    /// Live drones that planned on it (or on a later one).
    pub acknowledged: Vec<DroneId>,
    /// Live drones that did not by the timeout.
    pub missing: Vec<DroneId>,
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// Runs `swarm-node operator`: `Ok(true)` once every live drone acknowledged the update.
pub fn operate(args: OperatorArgs) -> Result<bool> {
    let mission = args.mission.load()?;
    let layer = args.layer(&mission)?;
    let security = match &args.secure {
        Some(dir) => Security::Mutual {
            creds: Credentials::load(dir, Role::Operator)?,
            acl: None,
        },
        None => Security::Open { insecure: false },
    };
    let mut cfg = zenoh_config(&[], &args.connect, 1000, &security)?;
    // Without a listener nobody dials the operator: it dials every drone gossip tells it of (a drone's
    // "greater-zid" rule would leave out those of a smaller id), so it hears every drone's state.
    cfg.insert_json5(
        "scouting/gossip/autoconnect_strategy",
        r#"{ "peer": { "to_router": "always", "to_peer": "always" } }"#,
    )
    .map_err(|e| zenoh_error("zenoh config", e))?;
    let report = crate::tokio_main(async {
        let session = zenoh::open(cfg)
            .await
            .map_err(|e| zenoh_error("opening zenoh", e))?;
        let heard = Arc::new(Mutex::new(Heard::default()));
        let fp = mission.fingerprint;
        let _subs = listen(&session, fp, &heard).await?;
        let deadline = Instant::now() + Duration::from_secs(args.timeout_s);
        tokio::time::sleep(Duration::from_millis(LISTEN_FIRST_MS)).await;
        if let Some(r) = args.at_round {
            while lock(&heard).round < r && Instant::now() < deadline {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
        let highest = lock(&heard).highest();
        let version = args
            .version
            .unwrap_or_else(|| now_ms().max(highest.saturating_add(1)));
        let mut update = OperatorArgs::update(&mission.grid, layer, version)?;
        if let Security::Mutual { creds, .. } = &security {
            // Signed, so a drone that relays it in a snapshot cannot change it (nor make one up).
            key::sign(&mut update, fp, &creds.key)?;
        }
        let r = publish_until_acked(&session, fp, &update, &heard, &args, deadline).await;
        let _ = session.close().await;
        r
    })?;
    println!("{}", serde_json::to_string(&report)?);
    if report.missing.is_empty() && !report.acknowledged.is_empty() {
        eprintln!(
            "operator: update {} applied by drones {:?}",
            report.update, report.acknowledged
        );
        Ok(true)
    } else {
        eprintln!(
            "operator: update {} not acknowledged by drones {:?} within {} s (acknowledged: {:?})",
            report.update, report.missing, args.timeout_s, report.acknowledged
        );
        Ok(false)
    }
}

fn lock(h: &Mutex<Heard>) -> std::sync::MutexGuard<'_, Heard> {
    h.lock().unwrap_or_else(|p| p.into_inner())
}

/// Subscribes to the drones' states (alone, or in tick frames) and liveliness tokens.
async fn listen(
    session: &zenoh::Session,
    fp: u64,
    heard: &Arc<Mutex<Heard>>,
) -> Result<(
    Vec<zenoh::pubsub::Subscriber<()>>,
    zenoh::pubsub::Subscriber<()>,
)> {
    let mut states = Vec::new();
    // `<kind>/**`: a tiled mission's states and frames come under their tile (`<kind>/<tx>/<ty>/<id>`).
    for kind in ["state", frame::FRAME_KIND] {
        let h = heard.clone();
        let sub = session
            .declare_subscriber(topics::kind_all(fp, kind))
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                let key = s.key_expr().as_str();
                for env in frame::messages_under(key, &bytes, fp) {
                    if let Body::State(st) = env.body {
                        let mut heard = lock(&h);
                        heard
                            .versions
                            .insert(env.header.sender, (st.update, Instant::now()));
                        heard.round = heard.round.max(st.round);
                    }
                }
            })
            .await
            .map_err(|e| zenoh_error("subscribing", e))?;
        states.push(sub);
    }
    let h = heard.clone();
    let alive = session
        .liveliness()
        .declare_subscriber(topics::alive_all(fp))
        .history(true)
        .callback(move |s| {
            let Some((id, inc)) = topics::parse_alive(fp, s.key_expr().as_str()) else {
                return;
            };
            let mut heard = lock(&h);
            match s.kind() {
                zenoh::sample::SampleKind::Put => {
                    heard.live.insert(id, inc);
                }
                zenoh::sample::SampleKind::Delete => {
                    if heard.live.get(&id) == Some(&inc) {
                        heard.live.remove(&id);
                    }
                }
            }
        })
        .await
        .map_err(|e| zenoh_error("liveliness subscriber", e))?;
    Ok((states, alive))
}

/// Publishes `update` every `--repeat-ms` until every live drone reports it (or a later one), or the
/// timeout.
async fn publish_until_acked(
    session: &zenoh::Session,
    fp: u64,
    update: &MapUpdate,
    heard: &Mutex<Heard>,
    args: &OperatorArgs,
    deadline: Instant,
) -> Result<OperatorReport> {
    let bytes = Envelope {
        header: Header {
            version: PROTOCOL_VERSION,
            mission: fp,
            sender: OPERATOR_ID,
            incarnation: now_ms(),
        },
        body: Body::MapUpdate(update.clone()),
    }
    .encode();
    if bytes.len() > MAX_MESSAGE_BYTES {
        bail!(
            "the update is {} bytes, over the protocol's {MAX_MESSAGE_BYTES}: use clues on a map this large",
            bytes.len()
        );
    }
    let mut published = 0;
    let round = lock(heard).round;
    loop {
        session
            .put(topics::update(fp), bytes.clone())
            .await
            .map_err(|e| zenoh_error("publishing the update", e))?;
        published += 1;
        tokio::time::sleep(Duration::from_millis(args.repeat_ms)).await;
        let (acknowledged, missing) = lock(heard).acks(update.version, Instant::now());
        if (!acknowledged.is_empty() && missing.is_empty()) || Instant::now() >= deadline {
            return Ok(OperatorReport {
                version: update.version,
                round,
                update: args::describe(update),
                published,
                acknowledged,
                missing,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_live_drones_at_the_version_or_later_acknowledge() {
        let now = Instant::now();
        let long_ago = now - 2 * STATE_LIVE;
        let mut h = Heard::default();
        h.live.insert(0, 1);
        h.live.insert(1, 1);
        h.live.insert(2, 1);
        h.versions.insert(0, (5, now));
        h.versions.insert(1, (4, now));
        // Drone 3 has no token (yet) but a recent state: live. Drone 4 was heard long ago only.
        h.versions.insert(3, (9, now));
        h.versions.insert(4, (1, long_ago));
        assert_eq!(h.acks(5, now), (vec![0, 3], vec![1, 2]));
        assert_eq!(h.acks(4, now), (vec![0, 1, 3], vec![2]));
        assert_eq!(h.highest(), 9);
    }
}
