//! The JSON report one drone writes when it stops (`run --report`).

use coordinator_free::drone::Dropped;
use serde::{Deserialize, Serialize};

/// Dropped-input counters as they appear in a report: the core's, by reason, plus the node's own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    /// Drops the core counted (undecodable, version, mission, off_grid, unknown_poi, conflict, stale,
    /// ...); its `oversized` also counts the payloads over `swarm_proto::MAX_MESSAGE_BYTES` that the
    /// node's zenoh callback dropped before copying them.
    #[serde(flatten)]
    pub core: Dropped,
    /// Messages dropped because a local queue was full (the inbox, or the samples the fault seam holds).
    pub overflow: u64,
}

impl DropCounts {
    /// From the core's counters plus the node's own: full queues, and payloads too large to copy.
    pub fn new(mut core: Dropped, overflow: u64, oversized: u64) -> Self {
        core.oversized += oversized;
        DropCounts { core, overflow }
    }

    /// Total dropped.
    pub fn total(&self) -> u64 {
        self.core.total() + self.overflow
    }

    /// Adds another drone's counters.
    pub fn add(&mut self, o: &DropCounts) {
        self.core.add(&o.core);
        self.overflow += o.overflow;
    }
}

/// What one drone reports when it stops.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DroneReport {
    /// Drone id.
    pub id: u16,
    /// Incarnation.
    pub incarnation: u64,
    /// Mission fingerprint, hex.
    pub mission: String,
    /// Its merged map reached the target.
    pub success: bool,
    /// Found share of its merged map at the end.
    pub found: f64,
    /// Rounds played.
    pub rounds: u32,
    /// Its own round count when its merged map first showed the target (a restarted drone counts from
    /// its own start, a hung one skips the rounds it slept: the swarm figure uses the ticks below).
    pub rounds_to_target: Option<u32>,
    /// Its first mission tick on the swarm's clock: Unix ms / --tick-ms (drones tick in phase with it).
    #[serde(default)]
    pub first_tick: Option<u64>,
    /// The tick, on the same clock, at which its merged map first showed the target.
    #[serde(default)]
    pub reached_tick: Option<u64>,
    /// Moves made.
    pub moves: u32,
    /// Searched cells in its merged map.
    pub searched_cells: u32,
    /// Hash of its merged searched set.
    pub searched_hash: String,
    /// Hash of its whole merged map (searched set and every drone's counters).
    pub map_hash: String,
    /// Landings per drone in its merged map: (drone, sum of that drone's visit counters).
    pub landings: Vec<(u16, u32)>,
    /// Its own landings, in order: (cell index, tick on the swarm's clock, as `first_tick`); `launch`
    /// rolls the simulated survivor's detection over them.
    #[serde(default)]
    pub passes: Vec<(u32, u64)>,
    /// Landings not kept in `passes` (it is bounded, as `path` is).
    #[serde(default)]
    pub passes_dropped: u64,
    /// Messages published.
    pub messages_sent: u64,
    /// Payload bytes published.
    pub bytes_sent: u64,
    /// Messages received.
    pub messages_received: u64,
    /// Payload bytes received.
    pub bytes_received: u64,
    /// Messages and payload bytes per kind, sent and received (`snapshot_reply`: answers to late
    /// joiners' queries, not in `bytes_sent`; `undecoded`: what failed to decode or its key check).
    #[serde(default)]
    pub traffic: super::traffic::Traffic,
    /// Dropped inputs.
    pub dropped: DropCounts,
    /// Messages taken under a key zenoh relabelled on the way (`DroneCore::relabelled_keys`).
    #[serde(default)]
    pub relabelled_keys: u64,
    /// It joined a mission already under way (and queried the others' snapshots).
    pub late_join: bool,
    /// Snapshot replies it received as a late joiner.
    pub snapshot_replies: u32,
    /// Times it found itself presumed dead (hung past the lease) and rejoined.
    #[serde(default)]
    pub rejoins: u32,
    /// What the fault seam reports (`null` for a drone without faults).
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub faults: serde_json::Value,
    /// Its final merged searched set, as the digest bitset in hex.
    #[serde(default)]
    pub searched_bits: String,
    /// Distinct peers seen.
    pub peers_seen: usize,
    /// Peers live when it stopped.
    pub peers_live_at_end: usize,
    /// Why it left: `synced` (every peer holds its map), `grace` (some peer only silent for 5 leases: its
    /// map unconfirmed), `cap` (done for the longest wait without either), `deadline` (--max-seconds);
    /// empty in older reports (whose `synced` also covered `grace`).
    #[serde(default)]
    pub stopped_by: String,
    /// Milliseconds spent waiting for the expected peers.
    pub wait_ms: u64,
    /// Milliseconds from the first tick to the end.
    pub mission_ms: u64,
    /// CPU time (user + system) of the whole process, ms, when the platform tells.
    pub cpu_ms: Option<u64>,
    /// Peak resident memory of the whole process, KiB (`VmHWM`), when the platform tells: what tests
    /// and summaries hold against a ceiling.
    #[serde(default)]
    pub peak_rss_kib: Option<u64>,
    /// Its searched deltas: (seq, wall-clock microseconds when published); the first
    /// `shell::TRACE` of them.
    pub sent_at: Vec<(u32, u64)>,
    /// Deltas merged from others: (sender, seq, wall-clock microseconds when merged); the first
    /// `shell::TRACE` of them.
    pub merged_at: Vec<(u16, u32, u64)>,
    /// Entries of `sent_at` and `merged_at` not kept (the traces are bounded).
    #[serde(default)]
    pub traces_dropped: u64,
    /// Ticks whose `--journal` lines were dropped because the disk was behind.
    #[serde(default)]
    pub journal_dropped: u64,
    /// The operator's map updates as this drone saw them.
    #[serde(default)]
    pub operator: OperatorSeen,
    /// Its own path, grid cells (x, y): the spawn, then each cell it moved to (the first
    /// `shell::PATH`); the track `swarm-lab launch --export` writes.
    #[serde(default)]
    pub path: Vec<(i32, i32)>,
    /// Cells of its path not kept (the path is bounded).
    #[serde(default)]
    pub path_dropped: u64,
}

/// The operator's map updates as one drone saw them (docs/model.md, "Operator updates").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OperatorSeen {
    /// Updates it adopted (each that outranked the one it held).
    pub updates: u32,
    /// The version it planned on at the end (0: none).
    pub version: u64,
    /// Its round when it adopted the latest one.
    pub update_round: Option<u32>,
    /// The round of its first claim after that (the re-plan), and the target it claimed, as X,Y.
    pub replanned_round: Option<u32>,
    /// That target.
    pub replanned_target: Option<(i32, i32)>,
}

impl OperatorSeen {
    /// What `core` saw of the operator.
    pub fn of(core: &coordinator_free::drone::DroneCore) -> Self {
        let (update_round, replanned) = core.replan();
        OperatorSeen {
            updates: core.updates_applied(),
            version: core.update_version(),
            update_round,
            replanned_round: replanned.map(|(r, _)| r),
            replanned_target: replanned.and_then(|(_, t)| t).map(|c| (c.x, c.y)),
        }
    }
}

/// This process's peak resident memory so far, KiB: `VmHWM` of /proc/self/status (Linux); `None`
/// elsewhere.
pub fn peak_rss_kib() -> Option<u64> {
    vm_hwm_kib(&std::fs::read_to_string("/proc/self/status").ok()?)
}

/// The `VmHWM:   1234 kB` line of a /proc/PID/status text, in KiB.
fn vm_hwm_kib(status: &str) -> Option<u64> {
    let v = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    v.trim().strip_suffix("kB")?.trim().parse().ok()
}

/// Writes JSON atomically (a temporary file, then a rename), so a reader never sees half a report.
pub fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    use anyhow::Context;
    swarm_files::atomic_file::write(path, &serde_json::to_vec_pretty(value)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// Makes sure `path` can be written atomically later: creates its parent folders and checks that a file
/// can be created beside it (atomic writes rename a sibling into place), and that it is not a folder.
pub fn check_writable(path: &std::path::Path) -> anyhow::Result<()> {
    use anyhow::Context;
    if path.is_dir() {
        anyhow::bail!("{} is a folder, not a file", path.display());
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    tempfile::NamedTempFile::new_in(parent)
        .with_context(|| format!("{} cannot be written", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_memory_is_read_from_the_status_high_water_mark() {
        let status =
            "Name:\tswarm-node\nVmPeak:\t  900000 kB\nVmHWM:\t   23456 kB\nVmRSS:\t 20000 kB\n";
        assert_eq!(vm_hwm_kib(status), Some(23456));
        assert_eq!(vm_hwm_kib("VmRSS:\t 20000 kB\n"), None);
        assert_eq!(vm_hwm_kib("VmHWM:\t 12 MB\n"), None);
        if cfg!(target_os = "linux") {
            assert!(peak_rss_kib().is_some_and(|k| k > 0));
        }
    }

    #[test]
    fn output_paths_get_their_folders_and_bad_ones_are_refused() {
        let t = tempfile::tempdir().expect("tempdir");
        let deep = t.path().join("out/a/mission.json");
        check_writable(&deep).expect("parents are created");
        assert!(t.path().join("out/a").is_dir());
        assert!(!deep.exists(), "the check leaves no file");
        let e = check_writable(t.path()).expect_err("a folder");
        assert!(e.to_string().contains("is a folder"), "{e}");
        let file = t.path().join("plain");
        std::fs::write(&file, b"x").expect("write");
        let e = check_writable(&file.join("mission.json")).expect_err("under a file");
        assert!(format!("{e:#}").contains("creating"), "{e:#}");
    }
}
