//! Spatial interest on the wire (`--tile-cells T`, docs/scale.md "Spatial interest"): a drone publishes
//! its states, claims and tick frames under its current tile (`swarm/v6/<mission>/<kind>/<tx>/<ty>/<id>`) and
//! subscribes to its own tile and the ring around it (`coordinator_free::interest`), re-declaring as it
//! moves; searched deltas, digests, snapshots and map updates keep their global keys and subscribers,
//! and so do done drones' states (`state/<id>`, which every tiled drone also subscribes to).

use std::collections::BTreeMap;
use std::sync::Arc;

use anyhow::Result;
use coordinator_free::grid::Cell;
use coordinator_free::interest::{tile_of, tiles_near};
use swarm_proto::topics;
use zenoh::sample::Sample;

use super::transport::zenoh_error;

/// The kinds that keep their global key under tiles: everything but [`topics::SPATIAL_KINDS`].
pub const GLOBAL_KINDS: [&str; 4] = ["searched", "digest", "snapshot", "update"];

/// A mission's tiles: their side and the grid they cut.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tiling {
    /// Cells per tile side.
    pub side: u16,
    /// Grid width, cells.
    pub width: usize,
    /// Grid height, cells.
    pub height: usize,
}

impl Tiling {
    /// The tile a drone at `c` publishes its states and claims under.
    pub fn tile_of(&self, c: Cell) -> (u16, u16) {
        tile_of(c, self.side)
    }
}

/// What a data subscriber does with each sample (one callback for every subscriber of a drone).
pub type OnSample = Arc<dyn Fn(Sample) + Send + Sync>;

/// The subscriptions of a tiled drone: the global kinds, and the tiles near it.
pub struct TileSubscriptions {
    tiling: Tiling,
    fp: u64,
    session: zenoh::Session,
    on_sample: OnSample,
    _global: Vec<zenoh::pubsub::Subscriber<()>>,
    near: BTreeMap<(u16, u16), zenoh::pubsub::Subscriber<()>>,
}

async fn subscribe(
    session: &zenoh::Session,
    key: String,
    on_sample: &OnSample,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    let f = Arc::clone(on_sample);
    session
        .declare_subscriber(key)
        .callback(move |s| f(s))
        .await
        .map_err(|e| zenoh_error("subscribing", e))
}

impl TileSubscriptions {
    /// Subscribes to the global kinds and to the tiles near `pos`.
    pub async fn open(
        session: &zenoh::Session,
        fp: u64,
        tiling: Tiling,
        pos: Cell,
        on_sample: OnSample,
    ) -> Result<Self> {
        let mut global = Vec::with_capacity(GLOBAL_KINDS.len() + 1);
        for kind in GLOBAL_KINDS {
            global.push(subscribe(session, topics::kind_all(fp, kind), &on_sample).await?);
        }
        // Done drones' states, which go out under their flat key (`topics::goes_under_tile`).
        global.push(subscribe(session, topics::flat_all(fp, "state"), &on_sample).await?);
        let mut subs = TileSubscriptions {
            tiling,
            fp,
            session: session.clone(),
            on_sample,
            _global: global,
            near: BTreeMap::new(),
        };
        subs.follow(pos).await?;
        Ok(subs)
    }

    /// Subscribes to the tiles near `pos` it lacks, then drops those no longer near (so a tile that
    /// stays near is never without a subscriber).
    pub async fn follow(&mut self, pos: Cell) -> Result<()> {
        let t = self.tiling;
        let want = tiles_near(pos, t.side, t.width, t.height);
        for &tile in &want {
            if !self.near.contains_key(&tile) {
                let key = topics::tile(self.fp, tile);
                let s = subscribe(&self.session, key, &self.on_sample).await?;
                self.near.insert(tile, s);
            }
        }
        // Dropping a subscriber undeclares it.
        self.near.retain(|tile, _| want.contains(tile));
        Ok(())
    }

    /// The tiling these subscriptions follow.
    pub fn tiling(&self) -> Tiling {
        self.tiling
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_is_either_global_or_spatial() {
        for kind in [
            "state", "searched", "claim", "tick", "digest", "snapshot", "update",
        ] {
            let global = GLOBAL_KINDS.contains(&kind);
            assert_ne!(global, topics::is_spatial(kind), "{kind}");
        }
    }
}
