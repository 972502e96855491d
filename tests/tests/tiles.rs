//! `--tile-cells`: states and claims go out under each drone's tile and reach only the drones near it,
//! while searched cells still reach every drone. The same mission flown flat and tiled both succeed with
//! identical final maps, and the tiled drones receive less (the far drones' states never reach them).

use std::process::{Command, Output};

use swarm_tests::{TICK_MS, swarm_lab};

/// `swarm-lab launch --json` of 6 drones on the bundled 30 x 30 map, with `extra` flags.
fn launch(extra: &[&str]) -> (Output, serde_json::Value) {
    let tick = TICK_MS.to_string();
    let o = Command::new(swarm_lab())
        .args([
            "launch",
            "--agents",
            "6",
            "--tick-ms",
            &tick,
            "--timeout-s",
            "90",
        ])
        .args(["--json"])
        .args(extra)
        .output()
        .expect("run swarm-lab launch");
    let s = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON summary ({e}): {}",
            String::from_utf8_lossy(&o.stderr)
        )
    });
    (o, s)
}

/// Messages every drone received per message a drone sent, over the swarm: about the number of peers
/// each message reaches. Unlike a count per round it does not depend on how long the mission or its
/// linger at the end took, which a loaded machine stretches.
fn reach(s: &serde_json::Value) -> f64 {
    let drones = s["drones"].as_array().expect("drone reports");
    let sum = |k: &str| -> u64 { drones.iter().map(|d| d[k].as_u64().expect(k)).sum() };
    sum("messages_received") as f64 / sum("messages_sent").max(1) as f64
}

#[test]
fn a_tiled_swarm_succeeds_with_identical_maps_and_hears_less() {
    let (flat_out, flat) = launch(&[]);
    assert!(flat_out.status.success(), "flat: {flat}");
    // 2-cell tiles (the smallest that keeps the observation whole): a drone hears the states and claims
    // of the drones within 2 to 3 cells only.
    let (tiled_out, tiled) = launch(&["--tile-cells", "2"]);
    assert!(tiled_out.status.success(), "tiled: {tiled}");
    for s in [&flat, &tiled] {
        assert_eq!(s["success"], true, "{s}");
        assert_eq!(s["maps_identical"], true, "{s}");
        assert_eq!(s["alive_at_end"], 6, "{s}");
    }
    // No drone took a tiled key for an impersonation (the observer-side check has its own test).
    let impersonations: u64 = tiled["drones"]
        .as_array()
        .expect("drone reports")
        .iter()
        .map(|d| {
            d["dropped"]["impersonation"]
                .as_u64()
                .expect("impersonation count")
        })
        .sum();
    assert_eq!(impersonations, 0, "{tiled}");
    let (f, t) = (reach(&flat), reach(&tiled));
    eprintln!("each message reached {f:.2} drones flat, {t:.2} tiled");
    // Flat, every message reaches the 5 other drones; tiled, a state or claim (most of the traffic)
    // reaches only the drones in the tiles around its sender's.
    assert!(
        t < 0.9 * f,
        "tiled: each message reached {t:.2} drones, flat {f:.2}"
    );
}
