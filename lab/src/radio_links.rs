//! `swarm-lab radio-links`: the radio of `launch --netns --radio-range R`. A link between two drones is
//! up only while they are within `R` cells of each other (`coordinator_free::radio::in_range`, the rule
//! the simulator and the deterministic simulation use).
//!
//! It runs in the launch's hub namespace, on the bridge's own address, and listens to the drones as
//! zenoh *clients*, one session per drone, each subscribed to that drone's own states only. A client is
//! a leaf: it has one link and routes nothing, so the watcher can carry no drone's message to another
//! in either `--zenoh-mode` (as a peer linked to every drone it did: zenoh routers routed copies through
//! it, 7.0 messages received per message sent against 1.17, docs/reliability.md "Multi-hop"). From the
//! states it learns where the drones are, and as soon as a move takes a pair in or out of range it
//! raises or cuts their link with the kernel rules of [`crate::netns::Plan::radio_changes`] (nftables set
//! elements in both drones' namespaces, sent over netlink by [`crate::nft_netlink`]), so a link follows
//! a move within the tick. It counts the changes in `--count-file` for the launcher's summary.

use std::io::Write;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use coordinator_free::grid::Cell;
use coordinator_free::radio::in_range;
use node::drone::transport::{attach_as_client, zenoh_config, zenoh_error};
use node::secure::Security;
use swarm_proto::{Body, Envelope, topics};

use crate::netns::{Plan, RADIO_SET, RADIO_TABLE};
use crate::nft_netlink::NsSet;

/// How long one watcher session waits for its drone before it says so and dials again (the radio
/// starts before the drones, and a killed drone's replacement takes a while).
const DIAL_WAIT_MS: u64 = 10_000;

/// `swarm-lab radio-links` (started by the launcher inside the hub namespace).
#[derive(Args, Clone, Debug)]
pub struct RadioLinksArgs {
    /// Link range in cells (Euclidean), above 0.
    #[arg(long, value_parser = positive_range)]
    pub range: f64,
    /// The launch's namespace prefix (`swarm<pid>`).
    #[arg(long)]
    pub prefix: String,
    /// Drones in the launch.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub agents: u16,
    /// The mission fingerprint, 16 hex digits (the drones' topics).
    #[arg(long, value_parser = fingerprint)]
    pub mission: u64,
    /// Rewritten with the number of links raised or cut so far after every change.
    #[arg(long, value_name = "FILE")]
    pub count_file: PathBuf,
}

fn positive_range(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 10_000.0 => Ok(v),
        _ => Err("must be a number of cells in (0, 10000]".into()),
    }
}

fn fingerprint(s: &str) -> Result<u64, String> {
    u64::from_str_radix(s.trim(), 16).map_err(|e| format!("must be 16 hex digits: {e}"))
}

/// Which pairs of drones hear each other, from the positions heard so far. A drone not heard yet keeps
/// its links up (every drone starts on the one spawn cell).
#[derive(Clone, Debug)]
pub struct Links {
    range: f64,
    pos: Vec<Option<Cell>>,
    /// up[a][b] for a < b.
    up: Vec<Vec<bool>>,
    /// Links raised or cut so far.
    pub changes: u64,
}

impl Links {
    /// Every link of `n` drones up, none heard yet.
    pub fn new(n: usize, range: f64) -> Self {
        Links {
            range,
            pos: vec![None; n],
            up: vec![vec![true; n]; n],
            changes: 0,
        }
    }

    /// Drone `id` is at `at`: the links that must change, as (a, b, up) with a < b.
    pub fn moved(&mut self, id: usize, at: Cell) -> Vec<(usize, usize, bool)> {
        if id >= self.pos.len() || self.pos[id] == Some(at) {
            return Vec::new();
        }
        self.pos[id] = Some(at);
        let mut out = Vec::new();
        for other in (0..self.pos.len()).filter(|&o| o != id) {
            let Some(p) = self.pos[other] else {
                continue;
            };
            let (a, b) = (id.min(other), id.max(other));
            let want = in_range(at, p, self.range);
            if self.up[a][b] != want {
                self.up[a][b] = want;
                self.changes += 1;
                out.push((a, b, want));
            }
        }
        out
    }

    /// Whether drones `a` and `b` hear each other now.
    pub fn is_up(&self, a: usize, b: usize) -> bool {
        self.up[a.min(b)][a.max(b)]
    }
}

/// Runs the radio until the launcher kills it.
pub async fn radio_links(args: RadioLinksArgs) -> Result<()> {
    let plan = Plan {
        prefix: args.prefix.clone(),
        n: args.agents as usize,
    };
    let sets = (0..plan.n)
        .map(|i| NsSet::open(&plan.ns(i), RADIO_TABLE, RADIO_SET))
        .collect::<Result<Vec<_>>>()
        .context("the radio's nftables sockets")?;
    let (tx, rx) = mpsc::channel::<(usize, Cell, Instant)>();
    for i in 0..plan.n {
        tokio::spawn(watch(plan.endpoint(i), args.mission, i, tx.clone()));
    }
    drop(tx);
    let follow_plan = plan.clone();
    tokio::task::spawn_blocking(move || follow(&follow_plan, &args, sets, &rx))
        .await
        .context("the radio's link thread")?
}

/// Follows drone `id`'s own states (`state/**/<id>`) through a zenoh client session to the drone at
/// `endpoint`, sending each position to the link thread; dials again while the drone is not up. Holds
/// the session for as long as the radio runs.
async fn watch(endpoint: String, fp: u64, id: usize, tx: mpsc::Sender<(usize, Cell, Instant)>) {
    // The namespaces' addresses are not loopback; no route leaves them.
    let security = Security::Open { insecure: true };
    // Only this drone's own states (tiled or not): its drone passes on nothing else to this client.
    let key = format!("{}/state/**/{id}", topics::root(fp));
    loop {
        let tx = tx.clone();
        let opened = async {
            let mut cfg = zenoh_config(&[], std::slice::from_ref(&endpoint), 1000, &security)?;
            attach_as_client(&mut cfg, DIAL_WAIT_MS)?;
            let session = zenoh::open(cfg)
                .await
                .map_err(|e| zenoh_error("opening a watcher session", e))?;
            let sub = session
                .declare_subscriber(key.as_str())
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes();
                    if let Ok(Envelope {
                        header,
                        body: Body::State(s),
                    }) = Envelope::decode(&bytes, fp)
                        && header.sender as usize == id
                    {
                        let at = Cell::new(s.x as i32, s.y as i32);
                        let _ = tx.send((id, at, Instant::now()));
                    }
                })
                .await
                .map_err(|e| zenoh_error("subscribing", e))?;
            anyhow::Ok((session, sub))
        };
        match opened.await {
            // A client session redials its drone by itself once it is open.
            Ok(held) => {
                std::future::pending::<()>().await;
                drop(held);
            }
            Err(e) => tracing::warn!("radio: drone {id} at {endpoint} not reached yet: {e:#}"),
        }
    }
}

/// Applies every move's link changes as they come. For each batch of states that changed links it
/// appends to [`latency_file`] how long (us) from the first such state's arrival here to the last of
/// their rules applied (what "within one tick of the move" is measured by), and how many links changed.
fn follow(
    plan: &Plan,
    args: &RadioLinksArgs,
    mut sets: Vec<NsSet>,
    rx: &mpsc::Receiver<(usize, Cell, Instant)>,
) -> Result<()> {
    let mut links = Links::new(plan.n, args.range);
    write_count(&args.count_file, 0)?;
    let path = latency_file(&args.count_file);
    let mut latency =
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    while let Ok(first) = rx.recv() {
        // Every state queued meanwhile too, their changes applied together: one batch per namespace.
        let mut changes = Vec::new();
        let mut heard = None;
        for (id, at, t) in std::iter::once(first).chain(rx.try_iter()) {
            let moved = links.moved(id, at);
            if !moved.is_empty() {
                heard.get_or_insert(t);
            }
            changes.extend(moved);
        }
        apply(&mut sets, &plan.radio_changes(&changes)).context("radio links")?;
        // Taken before the count file's rewrite, which is bookkeeping, not the link (until commit
        // f3f9475 the latency included it).
        let applied = heard.map(|h| h.elapsed().as_micros());
        if let Some(us) = applied {
            write_count(&args.count_file, links.changes)?;
            writeln!(latency, "{us} {}", changes.len())
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
}

/// Sends every namespace's changes first, then waits for their acks, so the namespaces' kernels apply
/// them side by side.
fn apply(
    sets: &mut [NsSet],
    by_ns: &std::collections::BTreeMap<usize, Vec<crate::nft_netlink::Change>>,
) -> Result<()> {
    let mut sent = Vec::new();
    for (&i, changes) in by_ns {
        let set = sets.get_mut(i).context("a drone outside the launch")?;
        sent.push((i, set.send(changes)?));
    }
    for (i, s) in sent {
        sets[i].acks(&s)?;
    }
    Ok(())
}

/// Where the helper writes, one line per batch of states that changed links, the microseconds from the
/// first one's arrival to their rules applied and how many links they changed: beside the count file.
pub fn latency_file(count_file: &std::path::Path) -> PathBuf {
    count_file.with_extension("latency")
}

/// Writes the count whole (a temporary file renamed over it), so the launcher never reads half of it.
fn write_count(path: &std::path::Path, n: u64) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, n.to_string()).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_follow_moves_in_and_out_of_range() {
        let mut l = Links::new(3, 2.0);
        assert!(
            l.moved(0, Cell::new(0, 0)).is_empty(),
            "nobody else heard yet"
        );
        assert!(l.moved(1, Cell::new(1, 1)).is_empty(), "in range: stays up");
        assert_eq!(l.moved(1, Cell::new(3, 0)), vec![(0, 1, false)]);
        assert!(!l.is_up(1, 0));
        assert!(l.moved(1, Cell::new(3, 0)).is_empty(), "no move, no change");
        assert_eq!(
            l.moved(2, Cell::new(2, 0)),
            Vec::<(usize, usize, bool)>::new()
        );
        assert_eq!(
            l.moved(0, Cell::new(5, 0)),
            vec![(0, 1, true), (0, 2, false)]
        );
        assert_eq!(l.changes, 3);
        assert!(
            l.moved(9, Cell::new(0, 0)).is_empty(),
            "an id outside the launch is ignored"
        );
    }
}
