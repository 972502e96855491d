//! `swarm-node inject`: publishes every kind of bad input into a mission, for tests of the drones'
//! defences. It joins as a plain zenoh peer, never as a drone.

use std::time::Duration;

use anyhow::{Result, anyhow};
use clap::Args;
use swarm_proto::{
    Body, ClaimMsg, Digest, Envelope, Header, Mode, PROTOCOL_VERSION, Searched, State, Visit,
    topics,
};

use crate::mission::MissionArgs;
use crate::run::zenoh_config;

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

/// Publishes the bad batches, then exits.
pub async fn inject(args: InjectArgs) -> Result<()> {
    let mission = args.mission.load()?;
    let fp = mission.fingerprint;
    let cells = mission.grid.len() as u32;
    let zero = (0..cells).find(|&i| mission.grid.weights()[i as usize] <= 0.0);
    let session = zenoh::open(zenoh_config(
        std::slice::from_ref(&args.listen),
        &args.connect,
        1000,
    )?)
    .await
    .map_err(|e| anyhow!("opening zenoh: {e}"))?;
    // Let gossip connect us to the drones first.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    for round in 0..args.rounds {
        for (key, bytes) in bad_batch(fp, cells, zero, args.victim, round) {
            if let Err(e) = session.put(key, bytes).await {
                tracing::warn!("inject publish failed: {e}");
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let _ = session.close().await;
    Ok(())
}
