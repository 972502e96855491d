//! Drones attached to zenoh routers (`swarm-lab launch --routers K`): a mission through routers, one
//! where a router is killed mid-mission and its drones fail over to another, and the same in secure
//! mode. Every run must end with every drone at the target, identical maps and zero cells lost. The
//! runs take turns (one swarm at a time; nextest puts this binary in the chaos test group).

use std::time::Duration;

use swarm_tests::{Procs, make_keys, read_json, scratch, test_launch};

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `launch --routers <routers>` with `agents` drones (and `chaos`, and credentials when
/// `secure`), asserts success, identical maps and no cell lost, and returns the summary.
fn routed(
    name: &str,
    agents: usize,
    routers: usize,
    chaos: Option<&str>,
    secure: bool,
) -> serde_json::Value {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(name);
    let summary = dir.join("summary.json");
    let mut a = test_launch(agents, 60, Some(summary.clone()));
    a.routers = Some(routers);
    a.chaos = chaos.map(|c| c.parse().expect("a chaos spec"));
    a.chaos_seed = Some(7);
    if secure {
        a.secure = Some(make_keys(&dir, u16::try_from(agents).expect("agents")));
    }
    let mut procs = Procs::default();
    procs.lab(&a.to_args());
    for s in procs.wait_all(Duration::from_secs(90)) {
        assert!(
            s.success(),
            "launch --routers {routers} --chaos {chaos:?} failed: {s}"
        );
    }
    let s = read_json(&summary);
    eprintln!(
        "{name}: routers {} | {} | cells_lost {} rounds {}..{} ready {} ms wall {} s",
        s["routers"],
        s["faults_applied"],
        s["cells_lost"],
        s["rounds_to_target"],
        s["rounds_to_target_max"],
        s["ready_ms_max"],
        s["wall_s"]
    );
    assert_eq!(s["routers"], routers, "{s}");
    assert_eq!(s["zenoh_mode"], "client", "{s}");
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["alive_at_end"], agents, "{s}");
    assert_eq!(s["maps_identical"], true, "{s}");
    assert_eq!(s["searched_identical"], true, "{s}");
    assert!(s["found"].as_f64().expect("found") >= 0.8, "{s}");
    let _ = std::fs::remove_dir_all(&dir);
    s
}

/// Every drone of `s` that saw all its peers: the routers carried every drone's liveliness and data.
fn all_saw_everyone(s: &serde_json::Value, agents: u64) {
    for d in s["drones"].as_array().expect("drones") {
        assert_eq!(d["peers_seen"].as_u64(), Some(agents - 1), "{d}");
    }
}

#[test]
fn eight_drones_fly_one_mission_through_two_routers() {
    let s = routed("routers-plain", 8, 2, None, false);
    all_saw_everyone(&s, 8);
}

#[test]
fn a_router_killed_mid_mission_loses_nothing() {
    let s = routed("routers-kill", 8, 2, Some("kill-router:0@10"), false);
    let applied = s["faults_applied"].to_string();
    assert!(applied.contains("kill -9 router 0"), "{applied}");
    assert_eq!(s["cells_lost"], 0, "{s}");
    assert_eq!(s["drones_lost"], 0, "{s}");
    all_saw_everyone(&s, 8);
}

/// Ignored in the suite: zenoh-link-tls 1.10.2 reads and writes one rustls connection from two tasks
/// at once (eclipse-zenoh/zenoh#2557, open), and when a router dies under TLS that race once aborted a
/// surviving process ("memory allocation of 140485763187728 bytes failed" inside rustls, 1 run of 4 on a
/// loaded machine). Until zenoh fixes it this test would fail CI by chance, not by our code; run it with
/// `--run-ignored ignored-only` (docs/reliability.md, "Known issues").
#[test]
#[ignore = "zenoh-link-tls data race (eclipse-zenoh/zenoh#2557) can abort a process when a TLS router dies"]
fn secure_drones_fail_over_between_authenticated_routers() {
    let s = routed("routers-secure", 6, 2, Some("kill-router:1@10"), true);
    assert_eq!(s["cells_lost"], 0, "{s}");
    assert!(
        s["faults_applied"].to_string().contains("kill -9 router 1"),
        "{s}"
    );
}

/// A stolen drone credential attached to a router: the router's access control (`--secure`) checks
/// what it writes, as the drones do in a flat mesh, so its forgeries in the other drones' names under
/// their keys never reach a drone, and those under its own key with a victim's header are refused by
/// the drones' header check.
#[test]
fn a_router_stops_a_stolen_credential_speaking_for_another_drone() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("routers-stolen");
    // Drone 3's credential exists but drone 3 does not fly: the intruder holds it.
    let keys = make_keys(&dir, 4);
    let ports = swarm_tests::free_ports(2);
    let summary = dir.join("summary.json");
    let mut a = test_launch(3, 60, Some(summary.clone()));
    a.tick_ms = 100;
    a.routers = Some(2);
    a.observer_port = Some(ports[0]);
    a.secure = Some(keys.clone());
    let mut procs = Procs::default();
    procs.lab(&a.to_args());
    let report = dir.join("intruder.json");
    let intruder: Vec<String> = [
        "inject",
        "--listen",
        &format!("tls/127.0.0.1:{}", ports[1]),
        "--connect",
        &format!("tls/127.0.0.1:{}", ports[0]),
        "--report",
        &report.display().to_string(),
        "--victim",
        "1",
        "--rounds",
        "40",
        "--forge",
        "--secure",
        &keys.display().to_string(),
        "--as",
        "drone:3",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    procs.lab(&intruder);
    for s in procs.wait_all(Duration::from_secs(90)) {
        assert!(s.success(), "a process failed: {s}");
    }
    let s = read_json(&summary);
    let i = read_json(&report);
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["maps_identical"], true, "{s}");
    assert!(
        i["received"].as_u64().expect("received") > 0,
        "a mission credential may read: {i}"
    );
    let drones = s["drones"].as_array().expect("drones");
    let moves: u64 = drones
        .iter()
        .map(|d| d["moves"].as_u64().expect("moves"))
        .sum();
    let impersonation: u64 = drones
        .iter()
        .map(|d| {
            d["dropped"]["impersonation"]
                .as_u64()
                .expect("impersonation")
        })
        .sum();
    for d in drones {
        let searched = d["searched_cells"].as_u64().expect("searched_cells");
        assert!(
            searched <= moves + 3,
            "forged cells were merged: {searched} for {moves} moves"
        );
    }
    // What the forgeries under the victims' own keys would have been counted as, had the router let
    // them through (the open-mode control in security.rs sees them there).
    let implausible: u64 = drones
        .iter()
        .map(|d| d["dropped"]["implausible"].as_u64().expect("implausible"))
        .sum();
    assert_eq!(
        implausible, 0,
        "forgeries under the victims' keys arrived: {s}"
    );
    assert!(
        impersonation > 0,
        "the intruder's own-key forgeries never arrived: {s}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
