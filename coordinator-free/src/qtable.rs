//! The Q-table every drone loads, and its versioned binary file format (described in docs/qtable-format.md).
//!
//! Layout (all integers little-endian):
//! ```text
//! magic "SWARMQT\0" (8) | format version u32 | header length u32 | header JSON
//! | entry count u64 | entries: key u32, q[8] f32 (keys strictly ascending) | CRC-32 of all bytes before it
//! ```

use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};

use crate::action::NUM_ACTIONS;
use crate::observation::{KEY_SPACE, ObsKey};

/// File magic.
pub const MAGIC: &[u8; 8] = b"SWARMQT\0";
/// The format version this code writes and reads.
pub const FORMAT_VERSION: u32 = 1;
const ENTRY_BYTES: usize = 4 + 4 * NUM_ACTIONS;

/// Q-values of the eight moves in one observation.
pub type QRow = [f32; NUM_ACTIONS];

/// Learning hyperparameters, recorded with the table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hyperparameters {
    /// Learning rate.
    pub alpha: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Boltzmann inverse temperature used while training.
    pub beta: f64,
}

/// How the table was trained, so anyone holding the file can reproduce it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    /// Episodes run.
    pub episodes: u64,
    /// Drones per episode.
    pub agents: usize,
    /// Base random seed.
    pub seed: u64,
    /// Heatmaps trained on (names as given).
    pub heatmaps: Vec<String>,
    /// Guidance mode the POI-direction part was fed with (e.g. "seed-pois").
    pub guidance: String,
    /// Spawn rule.
    pub spawn: String,
    /// Software that wrote the file.
    pub writer: String,
    /// Anything else worth keeping (free-form).
    #[serde(default)]
    pub notes: serde_json::Value,
}

/// The JSON header of a Q-table file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QTableMeta {
    /// Observation encoding the keys use (see `observation::ENCODING`).
    pub encoding: String,
    /// Learning hyperparameters.
    pub hyperparameters: Hyperparameters,
    /// Training provenance.
    pub training: TrainingInfo,
}

/// A sparse Q-table: unseen observations have all-zero Q-values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QTable {
    rows: FxHashMap<ObsKey, QRow>,
}

/// Why bytes are not a valid Q-table.
///
/// Each message names the source and embeds its cause's text, and no variant also hands the cause out as
/// `source()`, so a printed error chain shows every cause once.
#[derive(Debug, thiserror::Error)]
pub enum QTableError {
    /// The file does not start with the Q-table magic.
    #[error("{path}: not a Q-table file (bad magic)")]
    BadMagic {
        /// File.
        path: String,
    },
    /// A format version this build does not know.
    #[error(
        "{path}: Q-table format version {version} is not supported (this build reads {FORMAT_VERSION})"
    )]
    UnsupportedVersion {
        /// File.
        path: String,
        /// Version found.
        version: u32,
    },
    /// The file ends before a field is complete.
    #[error("{path}: truncated at byte {offset} while reading {field}")]
    Truncated {
        /// File.
        path: String,
        /// Where it ended.
        offset: usize,
        /// What was being read.
        field: &'static str,
    },
    /// The JSON header is malformed.
    #[error("{path}: header: {cause}")]
    BadHeader {
        /// File.
        path: String,
        /// The JSON parser's error (it names line and column).
        cause: serde_json::Error,
    },
    /// The checksum does not match: the file is corrupted.
    #[error(
        "{path}: checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupted"
    )]
    Checksum {
        /// File.
        path: String,
        /// Stored CRC.
        stored: u32,
        /// Computed CRC.
        computed: u32,
    },
    /// An entry is malformed.
    #[error("{path}: entry {index}: {problem}")]
    BadEntry {
        /// File.
        path: String,
        /// Entry number.
        index: u64,
        /// What is wrong.
        problem: String,
    },
    /// Bytes follow the checksum.
    #[error("{path}: {extra} unexpected bytes after the checksum")]
    TrailingBytes {
        /// File.
        path: String,
        /// How many.
        extra: usize,
    },
}

impl QTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Q-values for an observation (zeros when unseen).
    pub fn get(&self, key: ObsKey) -> QRow {
        self.rows.get(&key).copied().unwrap_or_default()
    }

    /// Q-values for an observation, created as zeros when unseen.
    pub fn row_mut(&mut self, key: ObsKey) -> &mut QRow {
        self.rows.entry(key).or_default()
    }

    /// Number of observations stored.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no observation is stored.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Serialises the table with its header.
    pub fn to_bytes(&self, meta: &QTableMeta) -> Vec<u8> {
        let header = serde_json::to_vec(meta).unwrap_or_default();
        let mut keys: Vec<ObsKey> = self.rows.keys().copied().collect();
        keys.sort_unstable();
        let mut out = Vec::with_capacity(28 + header.len() + keys.len() * ENTRY_BYTES);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&(keys.len() as u64).to_le_bytes());
        for k in keys {
            out.extend_from_slice(&k.to_le_bytes());
            for q in self.rows[&k] {
                out.extend_from_slice(&q.to_le_bytes());
            }
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Parses a table; `path` names the source in errors.
    pub fn from_bytes(path: &str, bytes: &[u8]) -> Result<(QTable, QTableMeta), QTableError> {
        let mut r = Reader {
            path,
            bytes,
            pos: 0,
        };
        if r.take(8, "magic")? != MAGIC {
            return Err(QTableError::BadMagic { path: path.into() });
        }
        let version = r.u32("format version")?;
        if version != FORMAT_VERSION {
            return Err(QTableError::UnsupportedVersion {
                path: path.into(),
                version,
            });
        }
        // Check the CRC before trusting any length field beyond the fixed prefix.
        if bytes.len() < 4 {
            return Err(r.truncated("checksum"));
        }
        let body = &bytes[..bytes.len() - 4];
        let stored = u32::from_le_bytes(
            bytes[bytes.len() - 4..]
                .try_into()
                .map_err(|_| r.truncated("checksum"))?,
        );
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(QTableError::Checksum {
                path: path.into(),
                stored,
                computed,
            });
        }
        let header_len = r.u32("header length")? as usize;
        let meta: QTableMeta =
            serde_json::from_slice(r.take(header_len, "header")?).map_err(|cause| {
                QTableError::BadHeader {
                    path: path.into(),
                    cause,
                }
            })?;
        let count = r.u64("entry count")?;
        let remaining = body.len().saturating_sub(r.pos);
        if (count as u128) * ENTRY_BYTES as u128 != remaining as u128 {
            return if (count as u128) * (ENTRY_BYTES as u128) > remaining as u128 {
                Err(r.truncated("entries"))
            } else {
                Err(QTableError::TrailingBytes {
                    path: path.into(),
                    extra: remaining - count as usize * ENTRY_BYTES,
                })
            };
        }
        let mut rows = FxHashMap::default();
        rows.reserve(count as usize);
        let mut previous: Option<ObsKey> = None;
        for index in 0..count {
            let key = r.u32("entry key")?;
            let bad = |problem: String| QTableError::BadEntry {
                path: path.into(),
                index,
                problem,
            };
            if key >= KEY_SPACE {
                return Err(bad(format!("key {key} outside the key space")));
            }
            if previous.is_some_and(|p| p >= key) {
                return Err(bad(format!("key {key} is not in ascending order")));
            }
            previous = Some(key);
            let mut row = [0f32; NUM_ACTIONS];
            for q in row.iter_mut() {
                *q = f32::from_le_bytes(r.array("entry value")?);
                if !q.is_finite() {
                    return Err(bad(format!("Q-value {q} is not finite")));
                }
            }
            rows.insert(key, row);
        }
        Ok((QTable { rows }, meta))
    }
}

/// A cursor over the file's bytes that turns running out into a `Truncated` error.
struct Reader<'a> {
    path: &'a str,
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn truncated(&self, field: &'static str) -> QTableError {
        QTableError::Truncated {
            path: self.path.into(),
            offset: self.pos,
            field,
        }
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], QTableError> {
        let end = self
            .pos
            .checked_add(n)
            .ok_or_else(|| self.truncated(field))?;
        let slice = self
            .bytes
            .get(self.pos..end)
            .ok_or_else(|| self.truncated(field))?;
        self.pos = end;
        Ok(slice)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], QTableError> {
        let s = self.take(N, field)?;
        s.try_into().map_err(|_| self.truncated(field))
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, QTableError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    fn u64(&mut self, field: &'static str) -> Result<u64, QTableError> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> QTableMeta {
        QTableMeta {
            encoding: crate::observation::ENCODING.into(),
            hyperparameters: Hyperparameters {
                alpha: 0.1,
                gamma: 0.9,
                beta: 0.6,
            },
            training: TrainingInfo {
                episodes: 3,
                agents: 4,
                seed: 1,
                heatmaps: vec!["a.csv".into()],
                guidance: "seed-pois".into(),
                spawn: "together".into(),
                writer: "test".into(),
                notes: serde_json::Value::Null,
            },
        }
    }

    fn table() -> QTable {
        let mut t = QTable::new();
        *t.row_mut(42) = [1.0, -2.0, 0.5, 0.0, 3.25, -1.0, 7.0, 0.125];
        *t.row_mut(7) = [0.0; 8];
        t.row_mut(KEY_SPACE - 1)[3] = -9.5;
        t
    }

    #[test]
    fn round_trips() {
        let bytes = table().to_bytes(&meta());
        let (t, m) = QTable::from_bytes("t", &bytes).unwrap();
        assert_eq!(t, table());
        assert_eq!(m, meta());
        assert_eq!(t.get(12345), [0.0; 8], "unseen observations are zeros");
    }

    #[test]
    fn bad_header_prints_file_position_and_cause_once() {
        let mut bytes = MAGIC.to_vec();
        bytes.extend(FORMAT_VERSION.to_le_bytes());
        bytes.extend(3u32.to_le_bytes());
        bytes.extend(b"{x}");
        bytes.extend(0u64.to_le_bytes());
        bytes.extend(crc32fast::hash(&bytes).to_le_bytes());
        let err = QTable::from_bytes("p.qtable", &bytes).expect_err("bad header");
        assert!(
            std::error::Error::source(&err).is_none(),
            "the cause is in the message"
        );
        assert_eq!(
            format!("{:#}", anyhow::Error::from(err)),
            "p.qtable: header: key must be a string at line 1 column 2"
        );
    }

    #[test]
    fn rejects_corruption() {
        let good = table().to_bytes(&meta());
        let mut bad_magic = good.clone();
        bad_magic[0] = b'X';
        assert!(matches!(
            QTable::from_bytes("f", &bad_magic),
            Err(QTableError::BadMagic { .. })
        ));
        let mut flipped = good.clone();
        let mid = good.len() / 2;
        flipped[mid] ^= 0x40;
        assert!(matches!(
            QTable::from_bytes("f", &flipped),
            Err(QTableError::Checksum { .. })
        ));
        let mut version = good.clone();
        version[8] = 9;
        assert!(matches!(
            QTable::from_bytes("f", &version),
            Err(QTableError::UnsupportedVersion { version: 9, .. })
        ));
        for cut in [0, 5, 12, 20, good.len() - 1] {
            assert!(
                QTable::from_bytes("f", &good[..cut]).is_err(),
                "cut at {cut}"
            );
        }
    }

    #[test]
    fn every_prefix_and_byte_flip_is_an_error_not_a_panic() {
        let good = table().to_bytes(&meta());
        for cut in 0..good.len() {
            assert!(QTable::from_bytes("f", &good[..cut]).is_err());
        }
        for i in 0..good.len() {
            let mut b = good.clone();
            b[i] ^= 0xFF;
            assert!(QTable::from_bytes("f", &b).is_err(), "flip at {i}");
        }
    }
}
