//! An operator re-tasks a live mission: `swarm-lab launch --operator-at` starts `swarm-node operator`
//! beside real drone processes; every drone must adopt the update, re-plan on it within 3 ticks (its
//! first claim after it lies in the new map's mass), and the mission must end on the updated map.

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use swarm_tests::{TICK_MS, make_keys, read_json, scratch, swarm_lab, swarm_node};

/// The new heatmap: the bundled 30x30 map's size, all the weight in its east third (x >= 20).
fn east_third(path: &Path) {
    let row = (0..30)
        .map(|x| if x >= 20 { "5" } else { "0" })
        .collect::<Vec<_>>()
        .join(",");
    let text = vec![row; 30].join("\n") + "\n";
    std::fs::write(path, text).expect("write the new heatmap");
}

/// Launches 4 drones with the operator's new heatmap fired at round 5; returns the summary.
fn launch_with_update(name: &str, secure: Option<&Path>) -> Value {
    let dir = scratch(name);
    let heatmap = dir.join("east.csv");
    east_third(&heatmap);
    let summary = dir.join("summary.json");
    let mut cmd = Command::new(swarm_lab());
    // A longer mission than the tests' usual (target 0.95, 100 ms ticks): the operator listens for 1.5 s
    // before it publishes, and the update must find the drones flying.
    cmd.args(["launch", "--agents", "4", "--json", "--timeout-s", "90"])
        .args(["--tick-ms", &(2 * TICK_MS).to_string(), "--target", "0.95"])
        .arg("--operator-at")
        .arg(format!("5:--heatmap {}", heatmap.display()))
        .arg("--report")
        .arg(&summary);
    if let Some(k) = secure {
        cmd.arg("--secure").arg(k);
    }
    let out = cmd.output().expect("run swarm-lab launch");
    assert!(
        out.status.success(),
        "launch failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let s = read_json(&summary);
    let _ = std::fs::remove_dir_all(&dir);
    s
}

fn assert_applied_and_replanned(s: &Value) {
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["maps_identical"], true, "{s}");
    assert_eq!(
        s["operator_updates"], 1,
        "not every drone applied the update: {s}"
    );
    let runs = s["operator_runs"].as_array().expect("operator_runs");
    let run: Value = serde_json::from_str(runs[0].as_str().expect("a line"))
        .unwrap_or_else(|e| panic!("the operator's output {runs:?}: {e}"));
    assert_eq!(run["missing"], serde_json::json!([]), "{run}");
    assert_eq!(
        run["acknowledged"].as_array().map(Vec::len),
        Some(4),
        "{run}"
    );
    let version = run["version"].as_u64().expect("version");
    let mut replanned = 0;
    for d in s["drones"].as_array().expect("drones") {
        let op = &d["operator"];
        assert_eq!(op["version"].as_u64(), Some(version), "{d}");
        let (Some(at), Some(re)) = (op["update_round"].as_u64(), op["replanned_round"].as_u64())
        else {
            // A drone that adopted the update only once done claims nothing more.
            continue;
        };
        assert!(
            re <= at + 3,
            "drone {} re-planned {} rounds after the update",
            d["id"],
            re - at
        );
        let x = op["replanned_target"][0].as_i64().expect("a target");
        assert!(
            x >= 20,
            "drone {} re-planned to x = {x}, outside the new mass",
            d["id"]
        );
        replanned += 1;
    }
    assert!(
        replanned >= 3,
        "only {replanned} drones were still flying: {s}"
    );
}

#[test]
fn an_operator_update_is_applied_by_every_drone_of_a_live_mission() {
    assert_applied_and_replanned(&launch_with_update("operator-open", None));
}

#[test]
fn in_secure_mode_the_operator_credential_re_tasks_the_swarm() {
    let dir = scratch("operator-secure-keys");
    let keys = make_keys(&dir, 4);
    assert_applied_and_replanned(&launch_with_update("operator-secure", Some(&keys)));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `swarm-node operator` with `args`: its exit code and stderr.
fn operator(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(swarm_node())
        .args([
            "operator",
            "--connect",
            "tcp/127.0.0.1:9",
            "--timeout-s",
            "1",
        ])
        .args(args)
        .output()
        .expect("run swarm-node operator");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_operator_options_exit_2_naming_what_is_wrong() {
    let dir = scratch("operator-flags");
    let small = dir.join("small.csv");
    std::fs::write(&small, "1,2\n3,4\n").expect("write");
    let small = small.display().to_string();
    for (args, says) in [
        (
            &["--clue", "46.5,7.9", "--radius-m", "200"][..],
            "needs a geo-referenced map",
        ),
        (
            &["--heatmap", &small],
            "a 2x2 map, but the mission's map is 30x30",
        ),
        (
            &["--clue-cell", "3,4", "--weight", "2"],
            "--radius-cells is required",
        ),
        (
            &[
                "--clue-cell",
                "30,4",
                "--radius-cells",
                "1",
                "--weight",
                "2",
            ],
            "off the mission's 30x30 grid",
        ),
        (
            &[
                "--clue-cell",
                "3,4",
                "--radius-cells",
                "1",
                "--weight",
                "1e9",
            ],
            "--weight",
        ),
        (
            &[
                "--clue-cell",
                "3,4",
                "--radius-cells",
                "99999",
                "--weight",
                "2",
            ],
            "--radius-cells",
        ),
        (
            &[
                "--version",
                "0",
                "--clue-cell",
                "3,4",
                "--radius-cells",
                "1",
                "--weight",
                "2",
            ],
            "--version",
        ),
        (&[], "give --clue-cell"),
    ] {
        let (code, err) = operator(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
