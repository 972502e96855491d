//! `swarm-node summary DIR`: the summary of reports written by drones that `launch` did not start
//! (containers: `docker/run.sh` prints it).

use std::process::Command;
use std::time::Duration;

use swarm_tests::{Procs, scratch, swarm_node};

#[test]
fn summary_summarises_a_folder_of_drone_reports() {
    let dir = scratch("summary");
    let mut procs = Procs::default();
    procs.spawn(&[
        "launch".into(),
        "--agents".into(),
        "2".into(),
        "--tick-ms".into(),
        "50".into(),
        "--timeout-s".into(),
        "40".into(),
        "--dir".into(),
        dir.display().to_string(),
    ]);
    for s in procs.wait_all(Duration::from_secs(55)) {
        assert!(s.success(), "launch failed: {s}");
    }
    let out = Command::new(swarm_node())
        .args(["summary", "--agents", "2", "--json"])
        .arg(&dir)
        .output()
        .expect("run swarm-node summary");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["alive_at_end"], 2);
    assert_eq!(s["maps_identical"], true);
    // One drone short: the mission does not count as a success.
    let out = Command::new(swarm_node())
        .args(["summary", "--agents", "3"])
        .arg(&dir)
        .output()
        .expect("run swarm-node summary");
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("FAILED: 3 drones (2 reported)"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
