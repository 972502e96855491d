//! Chaos on real `swarm-node` processes through `swarm-node launch --chaos`: every run must end with the
//! mission reached by every survivor and zero cells lost. The runs take turns (one swarm at a time), so
//! a 2-core machine keeps up with the 50 ms ticks.

use std::sync::Mutex;
use std::time::Duration;

use swarm_tests::{Procs, read_json, scratch};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn launch(name: &str, agents: usize, chaos: &str) -> serde_json::Value {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(name);
    let summary = dir.join("summary.json");
    let mut procs = Procs::default();
    procs.spawn(&[
        "launch".into(),
        "--agents".into(),
        agents.to_string(),
        "--tick-ms".into(),
        "50".into(),
        "--timeout-s".into(),
        "60".into(),
        "--chaos".into(),
        chaos.into(),
        "--chaos-seed".into(),
        "7".into(),
        "--report".into(),
        summary.display().to_string(),
    ]);
    for s in procs.wait_all(Duration::from_secs(90)) {
        assert!(s.success(), "launch --chaos {chaos} failed: {s}");
    }
    let s = read_json(&summary);
    eprintln!(
        "{chaos}: {} | drones_lost {} cells_by_dead {} cells_lost {} repair_ms {} rounds {}..{}",
        s["faults_applied"],
        s["drones_lost"],
        s["cells_by_dead"],
        s["cells_lost"],
        s["repair_ms"],
        s["rounds_to_target"],
        s["rounds_to_target_max"]
    );
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["cells_lost"], 0, "{s}");
    assert_eq!(s["searched_identical"], true, "{s}");
    assert!(s["found"].as_f64().expect("found") >= 0.8);
    let _ = std::fs::remove_dir_all(&dir);
    s
}

#[test]
fn two_of_six_killed_mid_mission() {
    let s = launch("kill", 6, "kill:2@15");
    assert_eq!(s["drones_lost"], 2);
    assert_eq!(s["alive_at_end"], 4);
    assert!(s["cells_by_dead"].as_u64().expect("cells_by_dead") > 0);
    assert_eq!(s["maps_identical"], true, "{s}");
}

#[test]
fn a_killed_drone_restarts_under_the_same_id() {
    let s = launch("restart", 4, "kill:1@10,restart:1@20");
    assert_eq!(s["drones_lost"], 0);
    assert_eq!(s["alive_at_end"], 4);
    let applied = s["faults_applied"].to_string();
    assert!(applied.contains("restart drone"), "{applied}");
    // The new incarnation joined a mission under way and merged the peers' snapshots first.
    let restarted = s["drones"]
        .as_array()
        .expect("drones")
        .iter()
        .find(|d| d["late_join"] == true)
        .unwrap_or_else(|| panic!("no drone joined late: {s}"));
    assert!(restarted["snapshot_replies"].as_u64().expect("replies") >= 1);
}

#[test]
fn ten_percent_loss() {
    let s = launch("loss", 4, "loss:10%");
    let dropped: u64 = s["drones"]
        .as_array()
        .expect("drones")
        .iter()
        .map(|d| d["chaos_dropped"].as_u64().expect("chaos_dropped"))
        .sum();
    assert!(dropped > 0, "no message was dropped");
    assert_eq!(s["maps_identical"], true, "{s}");
}

#[test]
fn a_partition_heals_and_both_sides_repair() {
    let s = launch("partition", 6, "partition:0-2|3-5@10-30");
    assert!(s["repair_ms"].as_u64().is_some(), "no repair measured: {s}");
    assert_eq!(s["maps_identical"], true, "{s}");
}

#[test]
fn a_hung_drone_resumes_and_rejoins() {
    let s = launch("stop", 4, "stop:1@10-40");
    let rejoined = s["drones"]
        .as_array()
        .expect("drones")
        .iter()
        .any(|d| d["rejoins"].as_u64().expect("rejoins") >= 1);
    assert!(rejoined, "the hung drone did not notice: {s}");
    assert_eq!(s["alive_at_end"], 4);
}
