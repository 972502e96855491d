//! Golden wire-format vectors: one `.bin` (postcard bytes) and one `.json` (the same message as JSON) per
//! message kind under `tests/golden/`, plus `index.txt` (name and hex per line). The test checks the encoder
//! still produces them, so an accidental layout change fails here; observers in other languages decode the
//! same files. A missing file fails too; `UPDATE_GOLDEN=1 cargo test -p swarm-proto --test golden` writes
//! them all.

use std::path::{Path, PathBuf};

use swarm_proto::*;

fn header() -> Header {
    Header {
        version: PROTOCOL_VERSION,
        mission: 0x0123_4567_89ab_cdef,
        sender: 3,
        incarnation: 1_765_000_000_000,
    }
}

fn vectors() -> Vec<(&'static str, Body)> {
    vec![
        (
            "state",
            Body::State(State {
                round: 12,
                x: 4,
                y: 29,
                battery: Some(88),
                mode: Mode::Searching,
                target: Some(905),
                update: 0,
            }),
        ),
        (
            "searched",
            Body::Searched(Searched {
                seq: 13,
                round: 12,
                visits: vec![Visit {
                    cell: 874,
                    count: 1,
                }],
            }),
        ),
        (
            "claim",
            Body::Claim(ClaimMsg {
                round: 12,
                cell: 905,
            }),
        ),
        (
            "release",
            Body::Release(ClaimMsg {
                round: 13,
                cell: 905,
            }),
        ),
        (
            "reached",
            Body::Reached(ClaimMsg {
                round: 14,
                cell: 905,
            }),
        ),
        (
            "digest",
            Body::Digest(Digest {
                round: 20,
                searched: 3,
                bits: vec![0b0000_0111, 0],
            }),
        ),
        (
            "snapshot",
            Body::Snapshot(Snapshot {
                round: 20,
                bits: vec![0b0000_0011],
                counts: vec![DroneCounts {
                    drone: 3,
                    visits: vec![Visit { cell: 0, count: 2 }, Visit { cell: 1, count: 1 }],
                }],
                claims: vec![(3, 1_765_000_000_000, 20, 5)],
                update: Some(MapUpdate {
                    version: 2,
                    layer: Layer::Heatmap(vec![0.0, 1.5]),
                    signature: vec![0x30, 0x06, 0x02, 0x01, 0x01, 0x02, 0x01, 0x02],
                }),
            }),
        ),
        (
            "summary",
            Body::Summary(Summary {
                round: 20,
                searched: 3,
                layer: Some((2, 0x0123_4567_89ab_cdef)),
                buckets: {
                    // Drones 1 and 3's counters; only bucket 1 (drone 1's) is detailed.
                    let one = counter_word(0, 3).wrapping_add(counter_word(9, 1));
                    let three = counter_word(2, 3);
                    let mut b = vec![0; SUMMARY_BUCKETS];
                    b[summary_bucket(1)] = drone_word(1, one);
                    b[summary_bucket(3)] = drone_word(3, three);
                    b
                },
                detailed: 1 << summary_bucket(1),
                landings: vec![Landings {
                    drone: 1,
                    total: 4,
                    counters_hash: counter_word(0, 3).wrapping_add(counter_word(9, 1)),
                }],
                counts: vec![DroneCounts {
                    drone: 1,
                    visits: vec![Visit { cell: 0, count: 3 }, Visit { cell: 9, count: 1 }],
                }],
                unlanded: vec![5],
            }),
        ),
        (
            "update",
            Body::MapUpdate(MapUpdate {
                version: 1_765_000_123_456,
                layer: Layer::Clues(vec![Clue {
                    x: 12,
                    y: 20,
                    radius: 3,
                    weight: 5.0,
                }]),
                signature: vec![0x30, 0x06, 0x02, 0x01, 0x03, 0x02, 0x01, 0x04],
            }),
        ),
    ]
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Whether this run rewrites the golden files instead of checking them.
fn updating() -> bool {
    std::env::var_os("UPDATE_GOLDEN").is_some_and(|v| v == "1")
}

/// With `UPDATE_GOLDEN=1` writes `data` to `path`; otherwise checks the file exists and is unchanged.
fn golden(path: &Path, data: &[u8]) {
    if updating() {
        std::fs::write(path, data).expect("write golden file");
        return;
    }
    match std::fs::read(path) {
        Ok(old) => assert_eq!(
            old,
            data,
            "{} changed: the wire format moved (rerun with UPDATE_GOLDEN=1 if that is intended, and bump \
             PROTOCOL_VERSION if old drones cannot read it)",
            path.display()
        ),
        Err(e) => panic!(
            "{}: cannot read golden file: {e} (it belongs in the repository; regenerate with \
             `UPDATE_GOLDEN=1 cargo test -p swarm-proto --test golden` and commit it)",
            path.display()
        ),
    }
}

#[test]
fn golden_vectors_are_stable() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    if updating() {
        std::fs::create_dir_all(&dir).expect("create golden dir");
    }
    let mut index = Vec::new();
    for (name, body) in vectors() {
        let env = Envelope {
            header: header(),
            body,
        };
        let bytes = env.encode();
        assert_eq!(Envelope::decode(&bytes, header().mission), Ok(env.clone()));
        golden(&dir.join(format!("{name}.bin")), &bytes);
        let json = serde_json::to_string_pretty(&env).expect("json") + "\n";
        golden(&dir.join(format!("{name}.json")), json.as_bytes());
        index.push(format!("{name} {}", hex(&bytes)));
    }
    // A tick frame: the claim, searched and state above under one header (`frame::pack` of a tick).
    let frame = frame::TickFrame {
        header: header(),
        bodies: vectors()
            .into_iter()
            .filter(|(name, _)| ["claim", "searched", "state"].contains(name))
            .map(|(_, body)| body)
            .collect(),
    };
    let bytes = frame.encode();
    assert_eq!(
        frame::TickFrame::decode(&bytes, header().mission),
        Ok(frame.clone())
    );
    golden(&dir.join("tick.bin"), &bytes);
    let json = serde_json::to_string_pretty(&frame).expect("json") + "\n";
    golden(&dir.join("tick.json"), json.as_bytes());
    index.push(format!("tick {}", hex(&bytes)));
    let listing = index.join("\n") + "\n";
    golden(&dir.join("index.txt"), listing.as_bytes());
    // The header: version 6, mission as a varint, sender 3, incarnation as a varint; then the variant tag.
    let claim = index
        .iter()
        .find(|l| l.starts_with("claim "))
        .expect("claim");
    assert_eq!(claim, "claim 06ef9bafcdf8acd191010380e4ca91af33020c8907");
}
