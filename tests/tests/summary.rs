//! `swarm-lab summary DIR`: the summary of reports written by drones that `launch` did not start
//! (containers: `docker/run.sh` prints it).

use std::process::Command;
use std::time::Duration;

use swarm_tests::{Procs, scratch, swarm_lab, test_launch};

#[test]
fn summary_summarizes_a_folder_of_drone_reports() {
    let dir = scratch("summary");
    let mut procs = Procs::default();
    let mut launch = test_launch(2, 40, None);
    launch.dir = Some(dir.clone());
    procs.lab(&launch.to_args());
    for s in procs.wait_all(Duration::from_secs(55)) {
        assert!(s.success(), "launch failed: {s}");
    }
    let out = Command::new(swarm_lab())
        .args(["summary", "--agents", "2", "--json"])
        .arg(&dir)
        .output()
        .expect("run swarm-lab summary");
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
    let out = Command::new(swarm_lab())
        .args(["summary", "--agents", "3"])
        .arg(&dir)
        .output()
        .expect("run swarm-lab summary");
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("FAILED: 3 drones (2 reported)"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
