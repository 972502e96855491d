//! Why an input was dropped, and the counters of drops by reason.

/// Why an input was dropped; every variant is counted in [`Dropped`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DropReason {
    /// Not a message (see [`DecodeError`]).
    Undecodable(String),
    /// Another protocol version.
    Version(u16),
    /// Another mission.
    Mission(u64),
    /// A cell off the grid, or a bitset of the wrong length.
    OffGrid,
    /// A claim of a cell that is no target: off the grid or of zero weight.
    UnknownPoi,
    /// One drone id at two positions (or two live incarnations) at once, or a message sent as this drone.
    Conflict,
    /// From a dead or superseded incarnation.
    Stale,
    /// Published under another drone's key than its header's sender: the key is what the network's access
    /// control checks against the publisher's credential, so the header must agree with it.
    Impersonation,
    /// Names a drone id the mission does not have (sender, counter, or claim holder).
    UnknownDrone,
    /// A snapshot or summary with more entries than the grid and the mission's drones allow (or a
    /// summary without its [`swarm_proto::SUMMARY_BUCKETS`] bucket hashes).
    Oversized,
    /// More than its sender (or a drone it relays) could have flown in the rounds elapsed: too many
    /// landings or searched cells, a round from the future, or a cell out of reach (see `growth`).
    Implausible,
    /// Its sender spent its message budget (see `rate`).
    RateLimited,
    /// A whole map from an incarnation whose token this drone has not seen, while it cannot bound
    /// growth by its clock (joined under way, or not yet heard a flying peer).
    Unvouched,
    /// A map update from anyone but the operator (its header's sender is not [`swarm_proto::OPERATOR_ID`]).
    Unauthorised,
    /// A map update that is no valid layer of the mission's grid (see [`crate::map_layer::LayerError`]).
    BadUpdate,
    /// In a secure mission, a map update (direct or relayed in a snapshot) without the operator's valid
    /// signature over it (see [`crate::operator_key`]).
    BadSignature,
}

impl DropReason {
    /// A short stable name, for counters and logs.
    pub fn name(&self) -> &'static str {
        match self {
            DropReason::Undecodable(_) => "undecodable",
            DropReason::Version(_) => "version",
            DropReason::Mission(_) => "mission",
            DropReason::OffGrid => "off_grid",
            DropReason::UnknownPoi => "unknown_poi",
            DropReason::Conflict => "conflict",
            DropReason::Stale => "stale",
            DropReason::Impersonation => "impersonation",
            DropReason::UnknownDrone => "unknown_drone",
            DropReason::Oversized => "oversized",
            DropReason::Implausible => "implausible",
            DropReason::RateLimited => "rate_limited",
            DropReason::Unvouched => "unvouched",
            DropReason::Unauthorised => "unauthorised",
            DropReason::BadUpdate => "bad_update",
            DropReason::BadSignature => "bad_signature",
        }
    }
}

impl std::fmt::Display for DropReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DropReason::Undecodable(e) => write!(f, "undecodable: {e}"),
            DropReason::Version(v) => write!(f, "protocol version {v}"),
            DropReason::Mission(m) => write!(f, "mission {m:016x}"),
            r => f.write_str(r.name()),
        }
    }
}

/// Counts of dropped inputs, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Dropped {
    /// Undecodable bytes.
    pub undecodable: u64,
    /// Another protocol version.
    pub version: u64,
    /// Another mission's fingerprint.
    pub mission: u64,
    /// Cells off the grid.
    pub off_grid: u64,
    /// Claims of cells that are no target.
    pub unknown_poi: u64,
    /// One id at two positions at once.
    pub conflict: u64,
    /// Dead or superseded incarnations.
    pub stale: u64,
    /// Header sender different from the drone id of the key it came under.
    #[serde(default)]
    pub impersonation: u64,
    /// Naming a drone id outside the mission.
    #[serde(default)]
    pub unknown_drone: u64,
    /// Snapshots larger than the grid and the mission allow.
    #[serde(default)]
    pub oversized: u64,
    /// More growth than its sender (or a relayed drone) could have flown.
    #[serde(default)]
    pub implausible: u64,
    /// Over its sender's message budget.
    #[serde(default)]
    pub rate_limited: u64,
    /// Whole maps from incarnations without a token, while growth could not be bounded.
    #[serde(default)]
    pub unvouched: u64,
    /// Map updates not from the operator.
    #[serde(default)]
    pub unauthorised: u64,
    /// Map updates that are no valid layer of the grid.
    #[serde(default)]
    pub bad_update: u64,
    /// Map updates (direct or in snapshots) without the operator's valid signature.
    #[serde(default)]
    pub bad_signature: u64,
}

impl Dropped {
    /// Total dropped.
    pub fn total(&self) -> u64 {
        self.undecodable
            + self.version
            + self.mission
            + self.off_grid
            + self.unknown_poi
            + self.conflict
            + self.stale
            + self.impersonation
            + self.unknown_drone
            + self.oversized
            + self.implausible
            + self.rate_limited
            + self.unvouched
            + self.unauthorised
            + self.bad_update
            + self.bad_signature
    }

    /// Adds another drone's counters.
    pub fn add(&mut self, o: &Dropped) {
        self.undecodable += o.undecodable;
        self.version += o.version;
        self.mission += o.mission;
        self.off_grid += o.off_grid;
        self.unknown_poi += o.unknown_poi;
        self.conflict += o.conflict;
        self.stale += o.stale;
        self.impersonation += o.impersonation;
        self.unknown_drone += o.unknown_drone;
        self.oversized += o.oversized;
        self.implausible += o.implausible;
        self.rate_limited += o.rate_limited;
        self.unvouched += o.unvouched;
        self.unauthorised += o.unauthorised;
        self.bad_update += o.bad_update;
        self.bad_signature += o.bad_signature;
    }

    pub(super) fn count(&mut self, r: &DropReason) {
        let c = match r {
            DropReason::Undecodable(_) => &mut self.undecodable,
            DropReason::Version(_) => &mut self.version,
            DropReason::Mission(_) => &mut self.mission,
            DropReason::OffGrid => &mut self.off_grid,
            DropReason::UnknownPoi => &mut self.unknown_poi,
            DropReason::Conflict => &mut self.conflict,
            DropReason::Stale => &mut self.stale,
            DropReason::Impersonation => &mut self.impersonation,
            DropReason::UnknownDrone => &mut self.unknown_drone,
            DropReason::Oversized => &mut self.oversized,
            DropReason::Implausible => &mut self.implausible,
            DropReason::RateLimited => &mut self.rate_limited,
            DropReason::Unvouched => &mut self.unvouched,
            DropReason::Unauthorised => &mut self.unauthorised,
            DropReason::BadUpdate => &mut self.bad_update,
            DropReason::BadSignature => &mut self.bad_signature,
        };
        *c += 1;
    }
}
