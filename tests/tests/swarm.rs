//! Real `swarm-node` processes on free loopback ports, started as `swarm-lab launch` starts them.

use std::time::Duration;

use swarm_tests::{Procs, drone_run, free_ports, read_json, scratch, test_launch};

#[test]
fn four_drones_complete_a_mission_with_identical_maps() {
    let dir = scratch("four");
    let ports = free_ports(4);
    let mut procs = Procs::default();
    let reports: Vec<_> = (0..4)
        .map(|i| dir.join(format!("drone-{i}.json")))
        .collect();
    for (i, r) in reports.iter().enumerate() {
        procs.node(&drone_run(i, &ports, r, None));
    }
    for s in procs.wait_all(Duration::from_secs(50)) {
        assert!(s.success(), "a drone failed: {s}");
    }
    let reports: Vec<_> = reports.iter().map(|p| read_json(p)).collect();
    let hash = reports[0]["map_hash"].clone();
    for r in &reports {
        assert_eq!(r["success"], true, "{r}");
        assert!(r["found"].as_f64().expect("found") >= 0.8);
        assert_eq!(r["map_hash"], hash, "final maps differ");
        assert_eq!(r["peers_seen"], 3);
        assert!(r["moves"].as_u64().expect("moves") > 0);
        assert_eq!(r["dropped"]["undecodable"], 0);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_network_input_is_dropped_counted_and_harmless() {
    let dir = scratch("bad");
    let ports = free_ports(3);
    let drones = &ports[..2];
    let mut procs = Procs::default();
    let reports: Vec<_> = (0..2)
        .map(|i| dir.join(format!("drone-{i}.json")))
        .collect();
    for (i, r) in reports.iter().enumerate() {
        procs.node(&drone_run(i, drones, r, None));
    }
    procs.lab(&[
        "inject".into(),
        "--listen".into(),
        format!("tcp/127.0.0.1:{}", ports[2]),
        "--connect".into(),
        format!("tcp/127.0.0.1:{}", ports[0]),
        "--victim".into(),
        "1".into(),
        "--rounds".into(),
        "15".into(),
    ]);
    for s in procs.wait_all(Duration::from_secs(50)) {
        assert!(s.success(), "a process failed: {s}");
    }
    let reports: Vec<_> = reports.iter().map(|p| read_json(p)).collect();
    assert_eq!(
        reports[0]["map_hash"], reports[1]["map_hash"],
        "final maps differ"
    );
    for r in &reports {
        assert_eq!(r["success"], true, "{r}");
        let d = &r["dropped"];
        for what in [
            "undecodable",
            "version",
            "mission",
            "off_grid",
            "unknown_poi",
            "conflict",
        ] {
            assert!(
                d[what].as_u64().expect(what) > 0,
                "no {what} drop counted: {d}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn launch_summarizes_a_mission() {
    let dir = scratch("launch");
    let summary = dir.join("summary.json");
    let mut procs = Procs::default();
    procs.lab(&test_launch(3, 40, Some(summary.clone())).to_args());
    for s in procs.wait_all(Duration::from_secs(55)) {
        assert!(s.success(), "launch failed: {s}");
    }
    let s = read_json(&summary);
    assert_eq!(s["success"], true);
    assert_eq!(s["agents"], 3);
    assert_eq!(s["alive_at_end"], 3);
    assert_eq!(s["maps_identical"], true);
    assert!(s["found"].as_f64().expect("found") >= 0.8);
    assert!(s["rounds_to_target"].as_u64().expect("rounds") > 0);
    assert!(s["messages"].as_u64().expect("messages") > 0);
    assert!(s["bytes"].as_u64().expect("bytes") > 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_late_joiner_catches_up_from_snapshots() {
    let dir = scratch("late");
    let ports = free_ports(3);
    let mut procs = Procs::default();
    let reports: Vec<_> = (0..3)
        .map(|i| dir.join(format!("drone-{i}.json")))
        .collect();
    // Two drones of a mission of three start on their own (the third is late). Drone 0 waits for it only
    // 500 ms and starts the mission; drone 1 waits longer, so it is the one that finds the mission under
    // way (whichever of two equal waits ran out first would otherwise make the other a late joiner, a race
    // on a busy machine).
    for (i, r) in reports.iter().enumerate().take(2) {
        let mut args = drone_run(i, &ports[..2], r, None);
        let n = args
            .iter()
            .position(|a| a == "--agents-expected")
            .expect("--agents-expected");
        args[n + 1] = "3".into();
        let wait_ms = if i == 0 { "500" } else { "3000" };
        args.extend(["--wait-ms".into(), wait_ms.into()]);
        procs.node(&args);
    }
    std::thread::sleep(Duration::from_secs(2));
    // ...and a third, expecting three, joins it while it is under way.
    procs.node(&drone_run(2, &ports, &reports[2], None));
    for s in procs.wait_all(Duration::from_secs(50)) {
        assert!(s.success(), "a drone failed: {s}");
    }
    let reports: Vec<_> = reports.iter().map(|p| read_json(p)).collect();
    assert_eq!(reports[2]["late_join"], true, "{}", reports[2]);
    assert!(reports[2]["snapshot_replies"].as_u64().expect("replies") >= 1);
    assert_eq!(reports[0]["late_join"], false);
    for r in &reports {
        assert_eq!(r["success"], true, "{r}");
        assert_eq!(r["map_hash"], reports[0]["map_hash"], "final maps differ");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
