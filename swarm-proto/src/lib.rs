//! Wire messages of the drone swarm runtime, their topic names, and the mission fingerprint.
//!
//! Every message is an [`Envelope`]: a fixed header (protocol version, mission fingerprint, sender id,
//! sender incarnation) followed by one [`Body`]. The encoding is postcard (varints, no field names). The
//! header is decoded first, so a drone can reject a message of another protocol version even when that
//! version's body layout differs. This crate does no I/O and knows nothing about the network; the
//! `swarm-node` binary moves the bytes, and `coordinator-free` validates and merges what they carry.
//! `docs/protocol.md` describes every key expression, message and field.

use serde::{Deserialize, Serialize};

pub mod frame;

/// Version of the wire format below; drones of another version drop each other's messages.
pub const PROTOCOL_VERSION: u16 = 6;

/// Largest message a drone accepts, in bytes (a 4096x4096 digest bitset plus headroom).
pub const MAX_MESSAGE_BYTES: usize = 4 << 20;

/// Index of a grid cell: `y * width + x`, with y growing north (docs/model.md).
pub type CellIndex = u32;

/// Identity of a drone within a mission.
pub type DroneId = u16;

/// What every message starts with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u16,
    /// The sender's mission fingerprint (see [`Fingerprint`]).
    pub mission: u64,
    /// The sender's drone id.
    pub sender: DroneId,
    /// Unique per process start of the sender (milliseconds since the epoch at start, mixed with the pid),
    /// so a restarted drone is told apart from its dead predecessor. Later incarnations compare greater.
    pub incarnation: u64,
}

/// One message: a header and a body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Version, mission, sender.
    pub header: Header,
    /// What the message says.
    pub body: Body,
}

/// The message kinds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// The sender's state, once per tick.
    State(State),
    /// Cells the sender searched since its last delta.
    Searched(Searched),
    /// The sender claims a target cell (a POI in the claims sense).
    Claim(ClaimMsg),
    /// The sender gives up a claim.
    Release(ClaimMsg),
    /// The sender reached its claimed cell: final, the cell is searched.
    Reached(ClaimMsg),
    /// A compact digest of the sender's whole merged searched set, for repair.
    Digest(Digest),
    /// The sender's whole merged map, answering a late joiner's query.
    Snapshot(Snapshot),
    /// An operator's re-weighting of the map (sender [`OPERATOR_ID`], see [`MapUpdate`]).
    MapUpdate(MapUpdate),
    /// A done drone's summary of its merged map, so that a peer holding the same map can confirm it
    /// without a whole snapshot (published under the `digest` key: see [`Summary`]).
    Summary(Summary),
}

impl Body {
    /// The topic segment the message is published under (see [`topics::of`]).
    pub fn kind(&self) -> &'static str {
        match self {
            Body::State(_) => "state",
            Body::Searched(_) => "searched",
            Body::Claim(_) | Body::Release(_) | Body::Reached(_) => "claim",
            // A summary is a digest of the whole map: it travels with the digests, under the same key
            // (no publisher, subscriber or access rule of its own).
            Body::Digest(_) | Body::Summary(_) => "digest",
            Body::Snapshot(_) => "snapshot",
            Body::MapUpdate(_) => "update",
        }
    }
}

/// What a drone is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Waiting for the expected peers before the first move.
    Waiting,
    /// Following its policy.
    Searching,
    /// Flying home to recharge.
    Returning,
    /// Recharging at home.
    Charging,
    /// Out of charge away from home.
    Dead,
    /// Its merged map reached the mission target (or the cap): it no longer moves.
    Done,
    /// Has heard every expected peer and waits for them to be ready too (the start barrier).
    Ready,
}

/// A drone's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct State {
    /// Rounds (moves attempted) the sender has completed.
    pub round: u32,
    /// Column, 0 = west.
    pub x: u16,
    /// Row, 0 = south.
    pub y: u16,
    /// Moves left on the current charge; `None` when the mission models no battery.
    pub battery: Option<u32>,
    /// What it is doing.
    pub mode: Mode,
    /// Its current claim, repeated every tick as the claim's lease renewal.
    pub target: Option<CellIndex>,
    /// Version of the operator's map update it plans on (0: none): how an operator sees it applied.
    pub update: u64,
}

/// One drone's landings on one cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Visit {
    /// The cell.
    pub cell: CellIndex,
    /// How many times the sender itself has landed there so far (a grow-only counter: receivers keep the max).
    pub count: u32,
}

/// A searched-cells delta.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Searched {
    /// Per sender incarnation, 1, 2, 3, ...: a gap tells a receiver it missed a delta (the digest repairs it).
    pub seq: u32,
    /// The sender's round when it landed.
    pub round: u32,
    /// The cells, with the sender's own counts.
    pub visits: Vec<Visit>,
}

/// A claim, release or reached notice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClaimMsg {
    /// The sender's round; later rounds supersede earlier ones.
    pub round: u32,
    /// The claimed cell.
    pub cell: CellIndex,
}

/// A compact digest of the whole searched set.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Digest {
    /// The sender's round.
    pub round: u32,
    /// Number of searched cells in the bitset.
    pub searched: u32,
    /// Bit `i % 8` of byte `i / 8` set when cell `i` is searched; exactly `ceil(W*H / 8)` bytes.
    pub bits: Vec<u8>,
}

/// The sender's whole merged map, for a late joiner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// The sender's round.
    pub round: u32,
    /// The searched set, as in [`Digest::bits`].
    pub bits: Vec<u8>,
    /// Every drone's known per-cell counts.
    pub counts: Vec<DroneCounts>,
    /// Every live claim the sender knows: (holder, incarnation, round, cell).
    pub claims: Vec<(DroneId, u64, u32, CellIndex)>,
    /// The operator's map update the sender plans on, so a late joiner plans on it too.
    pub update: Option<MapUpdate>,
}

/// A done drone's summary of its merged map (docs/protocol.md, "summary"): enough for a peer to tell
/// whether it holds exactly that map, counters included, in a size that does not grow with the swarm,
/// and, where a peer's summary showed a difference, the landings and counters that settle it. The
/// argument that equal summaries mean equal maps is in `coordinator-free/src/drone/summary.rs`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Summary {
    /// The sender's round (it is done: the round it stopped at).
    pub round: u32,
    /// Number of searched cells in its map.
    pub searched: u32,
    /// The rank (version, content hash) of the operator's update its map holds, if any.
    pub layer: Option<(u64, u64)>,
    /// Per bucket of drones ([`summary_bucket`]), [`SUMMARY_BUCKETS`] of them: the wrapping sum of
    /// [`drone_word`] over the drones of that bucket with a landing in its map.
    pub buckets: Vec<u64>,
    /// Bit `k` set: `landings` lists every drone of bucket `k` with a landing in its map (a peer's
    /// summary differed from its map there).
    pub detailed: u8,
    /// The landings of the drones of the `detailed` buckets, in increasing id order.
    pub landings: Vec<Landings>,
    /// The whole counters of the drones a peer's detailed summary showed fewer landings of, or other
    /// counters of: the receiver merges them.
    pub counts: Vec<DroneCounts>,
    /// The searched cells of its map on which no drone's counter names a landing (a cell known from a
    /// digest before the landing's delta, and the spawn), in increasing order.
    pub unlanded: Vec<CellIndex>,
}

/// How many buckets of drones a [`Summary`] hashes its counters in: a summary shows a whole map in
/// this many hashes, and details only the buckets that differed.
pub const SUMMARY_BUCKETS: usize = 8;

/// The [`Summary`] bucket of drone `drone`.
pub fn summary_bucket(drone: DroneId) -> usize {
    usize::from(drone) % SUMMARY_BUCKETS
}

/// One drone's landings in a [`Summary`]'s map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Landings {
    /// The drone.
    pub drone: DroneId,
    /// The sum of its counters in the sender's map.
    pub total: u64,
    /// The wrapping sum of [`counter_word`] over the sender's non-zero counters of that drone.
    pub counters_hash: u64,
}

/// SplitMix64: add the golden gamma, then its finaliser. Fixed, so every drone hashes alike.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One counter's term in [`Landings::counters_hash`]: SplitMix64 of `cell << 32 | count`.
pub fn counter_word(cell: CellIndex, count: u32) -> u64 {
    splitmix((u64::from(cell) << 32) | u64::from(count))
}

/// One drone's term in its [`Summary::buckets`] entry: SplitMix64 of its counters' hash mixed with
/// SplitMix64 of its id, so two drones with the same counters add different terms.
pub fn drone_word(drone: DroneId, counters_hash: u64) -> u64 {
    splitmix(counters_hash ^ splitmix(u64::from(drone)))
}

/// The sender id of every operator message: no drone has it (a mission has at most 65535 drones).
pub const OPERATOR_ID: DroneId = DroneId::MAX;

/// Most clue disks one update may carry.
pub const MAX_CLUES: usize = 64;

/// An operator's versioned layer over the mission's prior: the highest version wins everywhere (ties
/// broken by the layer's content hash), and every drone plans on the prior through it (docs/model.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapUpdate {
    /// Greater supersedes smaller; 0 is no update.
    pub version: u64,
    /// What the update does to the prior.
    pub layer: Layer,
    /// The operator credential's ECDSA signature (ASN.1 DER; P-384 with SHA-384 for the keys
    /// `swarm-node keys` makes) over
    /// [`MapUpdate::signed_message`]; empty in open mode. It travels with the update, so a drone that
    /// relays it in a snapshot cannot change it unnoticed.
    pub signature: Vec<u8>,
}

/// The label every signed update message starts with, so the signature means nothing elsewhere.
pub const UPDATE_SIGNING_LABEL: &[u8] = b"swarm map update v3";

impl MapUpdate {
    /// The bytes the operator signs: the label, the mission fingerprint (an update signed for one
    /// mission is void in another that trusts the same operator), the version and the layer.
    pub fn signed_message(&self, mission: u64) -> Vec<u8> {
        let layer = postcard::to_stdvec(&self.layer).unwrap_or_default();
        let mut m = Vec::with_capacity(UPDATE_SIGNING_LABEL.len() + 16 + layer.len());
        m.extend_from_slice(UPDATE_SIGNING_LABEL);
        m.extend_from_slice(&mission.to_le_bytes());
        m.extend_from_slice(&self.version.to_le_bytes());
        m.extend_from_slice(&layer);
        m
    }

    /// A stable hash of the layer (not the version): the tie-break between two updates of one version.
    pub fn content_hash(&self) -> u64 {
        let bytes = postcard::to_stdvec(&self.layer).unwrap_or_default();
        Fingerprint::default().field("layer", &bytes).finish()
    }

    /// The merge order of updates: version first, then content hash; the greater wins everywhere.
    pub fn rank(&self) -> (u64, u64) {
        (self.version, self.content_hash())
    }
}

/// What an update does to the mission's prior (its heatmap's weights).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Layer {
    /// A whole new prior: one weight per cell, in cell-index order.
    Heatmap(Vec<f32>),
    /// The mission's prior with every cell inside each disk multiplied by its weight.
    Clues(Vec<Clue>),
}

/// A clue: cells within `radius` cells (Euclidean, centre to centre) of (x, y) are weighted by `weight`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clue {
    /// Column of the centre, 0 = west.
    pub x: u16,
    /// Row of the centre, 0 = south.
    pub y: u16,
    /// Radius in cells (0: the centre alone).
    pub radius: u16,
    /// Factor on the prior inside the disk (0 rules the area out, above 1 raises it).
    pub weight: f32,
}

/// One drone's visit counters.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DroneCounts {
    /// The drone.
    pub drone: DroneId,
    /// Its non-zero counters.
    pub visits: Vec<Visit>,
}

/// Why bytes from the network were not accepted.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DecodeError {
    /// Not a well-formed message of any version: which part (header or body) and postcard's reason.
    #[error("undecodable message: {0}")]
    Malformed(String),
    /// More bytes than [`MAX_MESSAGE_BYTES`].
    #[error("message of {0} bytes exceeds the limit")]
    TooLarge(usize),
    /// A well-formed header of another protocol version.
    #[error("protocol version {0}, expected {PROTOCOL_VERSION}")]
    Version(u16),
    /// A header of another mission.
    #[error("mission fingerprint {got:016x}, expected {expected:016x}")]
    Mission {
        /// What the message carried.
        got: u64,
        /// Ours.
        expected: u64,
    },
    /// Bytes left over after a complete message.
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
    /// A tick frame holding a message of a kind that is not sent every tick ([`frame::framable`]).
    #[error("a tick frame may not carry a {0} message")]
    NotFramable(&'static str),
}

/// Decodes the header every payload starts with and checks its version and mission.
pub fn decode_header(bytes: &[u8], mission: u64) -> Result<Header, DecodeError> {
    let (header, _) = postcard::take_from_bytes::<Header>(bytes)
        .map_err(|e| DecodeError::Malformed(format!("header: {e}")))?;
    if header.version != PROTOCOL_VERSION {
        return Err(DecodeError::Version(header.version));
    }
    if header.mission != mission {
        return Err(DecodeError::Mission {
            got: header.mission,
            expected: mission,
        });
    }
    Ok(header)
}

/// Postcard bytes of a payload. Serialising plain structs into a Vec cannot fail (no maps with
/// non-string keys, no I/O).
pub(crate) fn encode_payload<T: Serialize>(payload: &T) -> Vec<u8> {
    postcard::to_stdvec(payload).unwrap_or_default()
}

/// Decodes one whole payload that starts with a header: size, version and mission checked first, then
/// the rest (`part` names it in a decoding error), with nothing left over.
pub(crate) fn decode_payload<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    mission: u64,
    part: &str,
) -> Result<T, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLarge(bytes.len()));
    }
    decode_header(bytes, mission)?;
    let (payload, rest) = postcard::take_from_bytes::<T>(bytes)
        .map_err(|e| DecodeError::Malformed(format!("{part}: {e}")))?;
    if !rest.is_empty() {
        return Err(DecodeError::Trailing(rest.len()));
    }
    Ok(payload)
}

impl Envelope {
    /// Encodes to postcard bytes.
    pub fn encode(&self) -> Vec<u8> {
        encode_payload(self)
    }

    /// Decodes and checks version and mission; the body's contents (cells on the grid, ...) are the
    /// receiver's to check.
    pub fn decode(bytes: &[u8], mission: u64) -> Result<Envelope, DecodeError> {
        decode_payload(bytes, mission, "body")
    }
}

/// A stable 64-bit FNV-1a hash, the same on every platform and build (std's hasher is not).
#[derive(Clone, Copy, Debug)]
pub struct Fingerprint(u64);

impl Default for Fingerprint {
    fn default() -> Self {
        Fingerprint(0xcbf2_9ce4_8422_2325)
    }
}

impl Fingerprint {
    /// Mixes bytes in.
    pub fn bytes(mut self, data: &[u8]) -> Self {
        for &b in data {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }

    /// Mixes a labelled, length-prefixed field in, so fields cannot run into each other.
    pub fn field(self, label: &str, data: &[u8]) -> Self {
        self.bytes(label.as_bytes())
            .bytes(&(data.len() as u64).to_le_bytes())
            .bytes(data)
    }

    /// The hash.
    pub fn finish(self) -> u64 {
        self.0
    }
}

/// Key expressions. Everything of one mission lives under `swarm/v6/<mission as 16 hex digits>/`.
pub mod topics {
    use super::DroneId;

    /// Root of one mission's key space.
    pub fn root(mission: u64) -> String {
        format!("swarm/v{}/{mission:016x}", super::PROTOCOL_VERSION)
    }

    /// Every data message of a mission (what a drone subscribes to).
    pub fn all(mission: u64) -> String {
        format!("{}/**", root(mission))
    }

    /// Where drone `id` publishes messages of `kind` (`state`, `searched`, `claim`, `digest`).
    pub fn of(mission: u64, kind: &str, id: DroneId) -> String {
        format!("{}/{kind}/{id}", root(mission))
    }

    /// The kinds a drone publishes under its tile when the mission has tiles (`--tile-cells`): its
    /// position and its claims matter only to drones near it, and so does its tick frame, which under
    /// tiles carries only those (`frame::pack`). Every other kind (searched deltas, digests, snapshots,
    /// map updates) stays global, so every drone's map still merges everything.
    pub const SPATIAL_KINDS: [&str; 3] = ["state", "claim", super::frame::FRAME_KIND];

    /// Whether messages of `kind` go out under a tile when the mission has tiles.
    pub fn is_spatial(kind: &str) -> bool {
        SPATIAL_KINDS.contains(&kind)
    }

    /// Whether this message goes out under its sender's tile when the mission has tiles: one of a
    /// spatial kind, except a done drone's state, which goes under the flat `state/<id>` that every
    /// tiled drone also subscribes to ([`flat_all`]). A done drone no longer moves, and the stopping
    /// rule counts a peer as holding its map only once it has heard that peer's state say `Done`:
    /// heard only in its tile ring, no farther drone ever counted it, and every drone of a tiled
    /// mission left by the cap instead of `synced` (docs/benchmarks.md, "Tick frames").
    pub fn goes_under_tile(body: &super::Body) -> bool {
        let done = matches!(body, super::Body::State(s) if s.mode == super::Mode::Done);
        is_spatial(body.kind()) && !done
    }

    /// Every message of `kind` under its flat key (`<kind>/<id>`), none under a tile.
    pub fn flat_all(mission: u64, kind: &str) -> String {
        format!("{}/{kind}/*", root(mission))
    }

    /// Where drone `id` publishes messages of a spatial `kind` while it is in tile `(tx, ty)`.
    pub fn tiled(mission: u64, kind: &str, (tx, ty): (u16, u16), id: DroneId) -> String {
        format!("{}/{kind}/{tx}/{ty}/{id}", root(mission))
    }

    /// Every spatial message published in tile `(tx, ty)`, whatever its kind and sender.
    pub fn tile(mission: u64, (tx, ty): (u16, u16)) -> String {
        format!("{}/*/{tx}/{ty}/*", root(mission))
    }

    /// Every message of `kind`, tiled or not (`<kind>/<id>` and `<kind>/<tx>/<ty>/<id>`).
    pub fn kind_all(mission: u64, kind: &str) -> String {
        format!("{}/{kind}/**", root(mission))
    }

    /// How a key stands to the keys drone `id` publishes `kind` under ([`key_match`]).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum KeyMatch {
        /// One of them: its own [`of`], or a [`tiled`] key of any tile.
        Own,
        /// Under the mission's root and *ending* as one of them, with more in between: a key zenoh
        /// relabelled on the way. Zenoh 1.10.2, routing through routers at 128-256 drones, delivers
        /// some samples under the receiver's own declared key expression with the true key's suffix
        /// appended (`.../searched/34/state/41` at drone 34 for drone 41's `.../state/41`;
        /// docs/scale.md). The tail is the suffix zenoh carried as a string, so it names the true kind
        /// and sender; access control makes every key a drone may write end in its own id (or, for its
        /// liveliness token, in a hex incarnation after its id, which names no kind), so taking the
        /// tail binds the header to the publisher as [`KeyMatch::Own`] does.
        Relabelled,
        /// Neither.
        Other,
    }

    /// How `key` stands to the keys drone `id` publishes `kind` under: the tile only routes, it binds
    /// no more than the id does. Read in place, from the end, rather than formatted and compared: a
    /// drone checks every message it gets (~520 a tick at 128 drones), and the three strings formatted
    /// per message were 2.4% of its CPU (perf, session 10).
    pub fn key_match(mission: u64, kind: &str, id: DroneId, key: &str) -> KeyMatch {
        let Some((head, i)) = strip_root(mission, key).and_then(|r| r.rsplit_once('/')) else {
            return KeyMatch::Other;
        };
        if number(i) != Some(id) {
            return KeyMatch::Other;
        }
        // What is left of `head` once `<kind>` (or `<kind>/<tx>/<ty>`) is taken off its end.
        let spatial = || {
            let (h, ty) = head.rsplit_once('/')?;
            let (h, tx) = h.rsplit_once('/')?;
            (is_spatial(kind) && number(tx).is_some() && number(ty).is_some()).then_some(h)
        };
        let before = match head.strip_suffix(kind) {
            Some(b) if b.is_empty() || b.ends_with('/') => b,
            _ => match spatial().and_then(|h| h.strip_suffix(kind)) {
                Some(b) if b.is_empty() || b.ends_with('/') => b,
                _ => return KeyMatch::Other,
            },
        };
        if before.is_empty() {
            KeyMatch::Own
        } else {
            KeyMatch::Relabelled
        }
    }

    /// Whether `key` is a tick frame's key, of whichever drone it names (its own, a tiled one, or one
    /// zenoh relabelled): a payload under it is decoded as a frame (`frame::TickFrame`), and then its
    /// header's sender must be the drone the key names.
    pub fn is_frame_key(mission: u64, key: &str) -> bool {
        let named = key.rsplit('/').next().and_then(number);
        named.is_some_and(|id| {
            key_match(mission, super::frame::FRAME_KIND, id, key) != KeyMatch::Other
        })
    }

    /// Whether `key` is a key drone `id` publishes `kind` under ([`KeyMatch::Own`]).
    pub fn is_key_of(mission: u64, kind: &str, id: DroneId, key: &str) -> bool {
        key_match(mission, kind, id, key) == KeyMatch::Own
    }

    /// `key` after [`root`]`(mission)` and its slash, if it starts with them.
    fn strip_root(mission: u64, key: &str) -> Option<&str> {
        let (version, rest) = key.strip_prefix("swarm/v")?.split_once('/')?;
        if number(version) != Some(super::PROTOCOL_VERSION) {
            return None;
        }
        let (m, rest) = rest.split_at_checked(16)?;
        let rest = rest.strip_prefix('/')?;
        // `root` writes the mission as 16 lowercase hex digits; `from_str_radix` alone takes more.
        let hex = m
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
        (hex && u64::from_str_radix(m, 16) == Ok(mission)).then_some(rest)
    }

    /// `s` as a number written the way `u16`'s `to_string` writes one (digits only, no leading zero),
    /// if it is one.
    fn number(s: &str) -> Option<u16> {
        let digits = !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        if !digits || (s.len() > 1 && s.starts_with('0')) {
            return None;
        }
        s.parse().ok()
    }

    /// The liveliness token of one drone incarnation.
    pub fn alive(mission: u64, id: DroneId, incarnation: u64) -> String {
        format!("{}/alive/{id}/{incarnation:016x}", root(mission))
    }

    /// Every liveliness token of a mission.
    pub fn alive_all(mission: u64) -> String {
        format!("{}/alive/**", root(mission))
    }

    /// Parses `(id, incarnation)` out of a liveliness key.
    pub fn parse_alive(mission: u64, key: &str) -> Option<(DroneId, u64)> {
        let rest = key.strip_prefix(&format!("{}/alive/", root(mission)))?;
        let (id, inc) = rest.split_once('/')?;
        Some((id.parse().ok()?, u64::from_str_radix(inc, 16).ok()?))
    }

    /// Where the operator publishes map updates (the only key the `operator` credential may write).
    pub fn update(mission: u64) -> String {
        of(mission, "update", super::OPERATOR_ID)
    }

    /// The queryable of drone `id` answering snapshot queries.
    pub fn snapshot(mission: u64, id: DroneId) -> String {
        format!("{}/snapshot/{id}", root(mission))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header of mission 42 from drone 3 (the frame tests' too).
    pub(crate) fn header() -> Header {
        Header {
            version: PROTOCOL_VERSION,
            mission: 42,
            sender: 3,
            incarnation: 7,
        }
    }

    #[test]
    fn round_trips_and_rejects() {
        let env = Envelope {
            header: header(),
            body: Body::Claim(ClaimMsg { round: 5, cell: 99 }),
        };
        let bytes = env.encode();
        assert_eq!(Envelope::decode(&bytes, 42), Ok(env.clone()));
        assert!(matches!(
            Envelope::decode(&bytes, 43),
            Err(DecodeError::Mission { .. })
        ));
        assert!(matches!(
            Envelope::decode(&bytes[..bytes.len() - 1], 42),
            Err(DecodeError::Malformed(_))
        ));
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(Envelope::decode(&long, 42), Err(DecodeError::Trailing(1)));
        let mut other = env;
        other.header.version = 9;
        assert_eq!(
            Envelope::decode(&other.encode(), 42),
            Err(DecodeError::Version(9))
        );
        assert!(Envelope::decode(&[], 42).is_err());
    }

    /// The counters hash's term is SplitMix64 as published: its first output from seed 0 is a known
    /// value, so a drone built elsewhere (another language, another compiler) can match it.
    #[test]
    fn the_counter_word_is_splitmix64() {
        assert_eq!(counter_word(0, 0), 0xe220_a839_7b1d_cdaf);
        assert_ne!(counter_word(0, 1), counter_word(1, 0));
    }

    #[test]
    fn decode_errors_name_the_part_and_print_their_cause_once() {
        let env = Envelope {
            header: header(),
            body: Body::Claim(ClaimMsg { round: 5, cell: 99 }),
        };
        let bytes = env.encode();
        for (cut, part) in [(1, "header"), (bytes.len() - 1, "body")] {
            let err = Envelope::decode(&bytes[..cut], 42).expect_err("truncated");
            let text = err.to_string();
            assert!(
                text.starts_with(&format!("undecodable message: {part}: ")),
                "{text}"
            );
            // The cause is in the message only, so a printed error chain shows it once.
            assert!(std::error::Error::source(&err).is_none(), "{text}");
        }
    }

    #[test]
    fn topics_parse() {
        assert_eq!(
            topics::of(1, "state", 3),
            "swarm/v6/0000000000000001/state/3"
        );
        let k = topics::alive(0xab, 12, 0xdead);
        assert_eq!(topics::parse_alive(0xab, &k), Some((12, 0xdead)));
        assert_eq!(topics::parse_alive(0xac, &k), None);
    }

    #[test]
    fn a_frame_key_is_a_tick_key_of_any_drone() {
        let root = "swarm/v6/0000000000000001";
        for key in [
            format!("{root}/tick/3"),
            format!("{root}/tick/4/7/3"),
            format!("{root}/searched/34/tick/41"),
        ] {
            assert!(topics::is_frame_key(1, &key), "{key}");
        }
        for key in [
            format!("{root}/state/3"),
            format!("{root}/tick/03"),
            format!("{root}/tick/x"),
            "swarm/v6/0000000000000002/tick/3".to_string(),
        ] {
            assert!(!topics::is_frame_key(1, &key), "{key}");
        }
    }

    #[test]
    fn under_tiles_a_done_drones_state_goes_under_its_flat_key() {
        let state = |mode| {
            Body::State(State {
                round: 3,
                x: 1,
                y: 1,
                battery: None,
                mode,
                target: None,
                update: 0,
            })
        };
        assert!(topics::goes_under_tile(&state(Mode::Searching)));
        assert!(!topics::goes_under_tile(&state(Mode::Done)));
        assert!(topics::goes_under_tile(&Body::Release(ClaimMsg {
            round: 3,
            cell: 4
        })));
        let searched = Body::Searched(Searched {
            seq: 1,
            round: 3,
            visits: Vec::new(),
        });
        assert!(!topics::goes_under_tile(&searched));
        assert_eq!(
            topics::flat_all(1, "state"),
            "swarm/v6/0000000000000001/state/*"
        );
    }

    #[test]
    fn tiled_keys_belong_to_their_sender_only() {
        let k = topics::tiled(1, "state", (4, 7), 3);
        assert_eq!(k, "swarm/v6/0000000000000001/state/4/7/3");
        assert!(topics::is_key_of(1, "state", 3, &k));
        assert!(topics::is_key_of(1, "state", 3, &topics::of(1, "state", 3)));
        assert!(!topics::is_key_of(1, "state", 4, &k), "another sender");
        assert!(!topics::is_key_of(2, "state", 3, &k), "another mission");
        assert!(!topics::is_key_of(1, "claim", 3, &k), "another kind");
        // Only spatial kinds are tiled, and a tile is two plain numbers.
        assert!(!topics::is_key_of(
            1,
            "searched",
            3,
            "swarm/v6/0000000000000001/searched/4/7/3"
        ));
        for bad in [
            "state/4/3",
            "state/4/7/3/1",
            "state/04/7/3",
            "state/x/7/3",
            "state/4/7/",
        ] {
            let key = format!("swarm/v6/0000000000000001/{bad}");
            assert!(!topics::is_key_of(1, "state", 3, &key), "{key}");
        }
        assert_eq!(topics::tile(1, (4, 7)), "swarm/v6/0000000000000001/*/4/7/*");
    }

    #[test]
    fn a_key_relabelled_on_the_way_is_read_by_its_tail() {
        let root = "swarm/v6/0000000000000001";
        for (key, kind, id) in [
            (format!("{root}/searched/34/state/41"), "state", 41),
            (format!("{root}/alive/searched/174"), "searched", 174),
            (format!("{root}/digest/3/claim/4/7/41"), "claim", 41),
        ] {
            assert!(!topics::is_key_of(1, kind, id, &key), "{key}");
            assert_eq!(
                topics::key_match(1, kind, id, &key),
                topics::KeyMatch::Relabelled,
                "{key}"
            );
        }
        for (key, kind, id) in [
            (format!("{root}/state/41"), "state", 41),
            (format!("{root}/state/4/7/41"), "state", 41),
            (format!("{root}/x/state/41"), "state", 40),
            (format!("{root}/x/state/41"), "claim", 41),
            (format!("{root}/x/searched/4/7/41"), "searched", 41),
            (format!("{root}/x/state/4/07/41"), "state", 41),
            (format!("{root}/searched/34/41"), "searched", 41),
            (format!("{root}/alive/41/000000000000abcd"), "state", 41),
            (
                "swarm/v6/0000000000000002/x/state/41".to_string(),
                "state",
                41,
            ),
            ("state/41".to_string(), "state", 41),
        ] {
            assert_ne!(
                topics::key_match(1, kind, id, &key),
                topics::KeyMatch::Relabelled,
                "{key}"
            );
        }
    }

    /// The key check as it was, formatting the keys it compares with (the reference for the one that
    /// reads keys in place).
    fn is_key_of_formatted(mission: u64, kind: &str, id: DroneId, key: &str) -> bool {
        let prefix = format!("{}/{kind}/", topics::root(mission));
        let Some(rest) = key.strip_prefix(&prefix) else {
            return false;
        };
        let mut parts = rest.split('/');
        match (parts.next(), parts.next(), parts.next(), parts.next()) {
            (Some(i), None, _, _) => i == id.to_string(),
            (Some(tx), Some(ty), Some(i), None) if topics::is_spatial(kind) => {
                let number = |s: &str| s.parse::<u16>().is_ok_and(|n| n.to_string() == s);
                number(tx) && number(ty) && i == id.to_string()
            }
            _ => false,
        }
    }

    #[test]
    fn the_key_check_reads_keys_as_the_formatted_check_did() {
        let parts = [
            "", "0", "00", "3", "03", "+3", "-3", "65535", "65536", "99999", "x", "3a", " 3",
        ];
        let roots = [
            "swarm/v6/0000000000000001",
            "swarm/v6/00000000000000ab",
            "swarm/v6/00000000000000AB",
            "swarm/v03/0000000000000001",
            "swarm/v+3/0000000000000001",
            "swarm/v6/0000000000000001",
            "swarm/v6/000000000000001",
            "swarm/v6/+000000000000001",
            "swarm/v6/00000000000000001",
            "swarm/v6",
            "swarm/v6/0000000000000001/",
        ];
        let mut keys = Vec::new();
        for root in roots {
            for kind in ["state", "claim", "searched", "stat", "state/4"] {
                keys.push(format!("{root}/{kind}"));
                for a in parts {
                    keys.push(format!("{root}/{kind}/{a}"));
                    for b in ["4", "04", ""] {
                        keys.push(format!("{root}/{kind}/{a}/{b}/3"));
                        keys.push(format!("{root}/{kind}/{b}/{a}/3"));
                        keys.push(format!("{root}/{kind}/{b}/4/{a}"));
                        keys.push(format!("{root}/{kind}/{b}/4/{a}/1"));
                    }
                }
            }
        }
        let mut matched = 0;
        for key in &keys {
            for mission in [1, 0xab] {
                for kind in ["state", "claim", "searched", "state/4"] {
                    for id in [0, 3, 65535] {
                        let want = is_key_of_formatted(mission, kind, id, key);
                        assert_eq!(topics::is_key_of(mission, kind, id, key), want, "{key}");
                        matched += usize::from(want);
                    }
                }
            }
        }
        assert!(matched > 50, "the cases include keys that match: {matched}");
    }

    #[test]
    fn fingerprint_separates_fields() {
        let a = Fingerprint::default().field("a", b"bc").finish();
        let b = Fingerprint::default().field("ab", b"c").finish();
        assert_ne!(a, b);
        assert_eq!(a, Fingerprint::default().field("a", b"bc").finish());
    }
}
