//! Chaos on real drone processes through `swarm-lab launch --chaos`: every run must end with the
//! mission reached by every survivor and zero cells lost. The runs take turns (one swarm at a time), so
//! a 2-core machine keeps up with the 50 ms ticks.

use swarm_tests::chaos_launch;

fn launch(name: &str, agents: usize, chaos: &str) -> serde_json::Value {
    chaos_launch(name, agents, chaos, false)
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
        .map(|d| d["faults"]["dropped"].as_u64().expect("faults.dropped"))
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

#[test]
fn thirty_ms_delay_with_jitter_in_the_node() {
    let s = launch("delay", 4, "delay:30~20");
    let applied = s["faults_applied"].to_string();
    assert!(applied.contains("delay:30~20"), "{applied}");
    // Every merged delta waited at least the delay.
    assert!(s["latency_p50_ms"].as_f64().expect("p50") >= 30.0, "{s}");
    assert_eq!(s["maps_identical"], true, "{s}");
}

#[test]
fn a_fault_the_mission_never_reaches_is_reported_not_applied() {
    // 4 drones reach the target in about 60 rounds: the restart at round 800 never comes.
    let s = launch("late", 4, "kill:1@5,restart:1@800");
    let not_applied = s["faults_not_applied"].to_string();
    assert!(
        not_applied.contains("restart:1@800: not applied (mission ended at round"),
        "{s}"
    );
    assert_eq!(s["drones_lost"], 1, "{s}");
    assert_eq!(s["alive_at_end"], 3, "{s}");
}

#[test]
fn a_fault_naming_drones_that_do_not_exist_is_refused_up_front() {
    let started = std::time::Instant::now();
    let out = std::process::Command::new(swarm_tests::swarm_lab())
        .args([
            "launch",
            "--agents",
            "4",
            "--chaos",
            "kill:1@5,partition:0-3|4-7@5-9",
        ])
        .output()
        .expect("run swarm-lab launch");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("partition:0-3|4-7@5-9") && err.contains("no drone 4-7"),
        "{err}"
    );
    // Refused before any drone started: no endpoint announced, no mission flown.
    assert!(!String::from_utf8_lossy(&out.stdout).contains("observer endpoint"));
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
}
