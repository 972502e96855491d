//! Secure mode against intruders: real `swarm-node` processes with mutual TLS and access control, and an
//! intruder (`swarm-lab inject --forge`) that publishes, in the live drones' names, messages marking
//! every cell as searched. Accepted, they would end the mission at once with most of the map unsearched.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use swarm_tests::{Procs, drone_run, free_ports, read_json, scratch, swarm_node};

const DRONES: usize = 3;
/// Cells of the bundled 30x30 map.
const CELLS: u64 = 900;

fn make_keys(dir: &Path, agents: u16) -> PathBuf {
    let out = dir.join(format!("keys-{agents}"));
    let st = Command::new(swarm_node())
        .args(["keys", "--out"])
        .arg(&out)
        .args(["--agents", &agents.to_string()])
        .output()
        .expect("run swarm-node keys");
    assert!(st.status.success(), "keys failed: {st:?}");
    out
}

/// How the intruder attacks.
struct Intruder<'a> {
    /// `inject` arguments beyond listen/connect/report (credentials).
    args: Vec<String>,
    /// Its listen endpoint's scheme.
    scheme: &'a str,
}

impl Intruder<'_> {
    /// No credential: plain TCP to the drones' ports.
    fn plain() -> Self {
        Intruder {
            args: vec![],
            scheme: "tcp",
        }
    }

    /// With the credential of `who` (`drone:ID` or `observer`) from `keys`, over TLS.
    fn holding(keys: &Path, who: &str) -> Self {
        Intruder {
            args: vec![
                "--secure".into(),
                keys.display().to_string(),
                "--as".into(),
                who.into(),
            ],
            scheme: "tls",
        }
    }
}

/// Runs `DRONES` drones (secure when `keys` is given) with the intruders attacking during the mission;
/// returns the drones' reports and the intruders'.
fn mission(name: &str, keys: Option<&Path>, intruders: &[Intruder]) -> (Vec<Value>, Vec<Value>) {
    let dir = scratch(name);
    let ports = free_ports(DRONES + intruders.len());
    let mut procs = Procs::default();
    let reports: Vec<_> = (0..DRONES)
        .map(|i| dir.join(format!("drone-{i}.json")))
        .collect();
    for (i, r) in reports.iter().enumerate() {
        procs.node(&drone_run(i, &ports[..DRONES], r, keys));
    }
    let mut intruder_reports = Vec::new();
    for (j, who) in intruders.iter().enumerate() {
        let report = dir.join(format!("intruder-{j}.json"));
        let mut a: Vec<String> = vec![
            "inject".into(),
            "--forge".into(),
            "--listen".into(),
            format!("{}/127.0.0.1:{}", who.scheme, ports[DRONES + j]),
            "--connect".into(),
            // A plain intruder dials the drones' TLS ports in plain TCP: its only way in.
            format!(
                "{0}/127.0.0.1:{1},{0}/127.0.0.1:{2}",
                who.scheme, ports[0], ports[1]
            ),
            "--victim".into(),
            "1".into(),
            "--rounds".into(),
            "40".into(),
            "--report".into(),
            report.display().to_string(),
        ];
        a.extend(who.args.iter().cloned());
        procs.lab(&a);
        intruder_reports.push(report);
    }
    for s in procs.wait_all(Duration::from_secs(60)) {
        assert!(s.success(), "a process failed: {s}");
    }
    let drones: Vec<Value> = reports.iter().map(|p| read_json(p)).collect();
    let intruders = intruder_reports.iter().map(|p| read_json(p)).collect();
    let _ = std::fs::remove_dir_all(&dir);
    (drones, intruders)
}

fn n(v: &Value, what: &str) -> u64 {
    v[what]
        .as_u64()
        .unwrap_or_else(|| panic!("{what} missing in {v}"))
}

/// The mission completed on the drones' own work: identical maps, no cell searched that no drone flew
/// to, and no drone credited with more landings than moves.
fn assert_uncorrupted(drones: &[Value]) {
    let moves: u64 = drones.iter().map(|r| n(r, "moves")).sum();
    for r in drones {
        assert_eq!(r["success"], true, "{r}");
        assert_eq!(r["map_hash"], drones[0]["map_hash"], "final maps differ");
        assert!(
            n(r, "searched_cells") <= moves + DRONES as u64,
            "forged cells were merged: {} searched by {moves} moves",
            n(r, "searched_cells")
        );
        for (id, landings) in r["landings"]
            .as_array()
            .expect("landings")
            .iter()
            .filter_map(|l| Some((l.get(0)?.as_u64()?, l.get(1)?.as_u64()?)))
        {
            let own = drones
                .iter()
                .find(|d| n(d, "id") == id)
                .map_or(0, |d| n(d, "moves"));
            assert!(
                landings <= own + 1,
                "drone {id} credited with {landings} landings for {own} moves"
            );
        }
    }
}

#[test]
fn the_forging_intruder_corrupts_an_open_mission() {
    // The control: without secure mode the very same attack succeeds, so the tests below can fail.
    let (drones, intruders) = mission("sec-open", None, &[Intruder::plain()]);
    assert!(n(&intruders[0], "received") > 0);
    let corrupted = drones.iter().any(|r| n(r, "searched_cells") == CELLS);
    assert!(corrupted, "the forged digests were not merged: {drones:?}");
}

#[test]
fn intruders_without_mission_credentials_cannot_join() {
    let dir = scratch("sec-nocred-keys");
    let keys = make_keys(&dir, 4);
    // A credential named drone-1 but signed by another CA, and no credential at all (plain TCP).
    let foreign = make_keys(&dir.join("foreign"), 4);
    let (drones, intruders) = mission(
        "sec-nocred",
        Some(&keys),
        &[Intruder::holding(&foreign, "drone:1"), Intruder::plain()],
    );
    assert_uncorrupted(&drones);
    for i in &intruders {
        assert_eq!(n(i, "received"), 0, "an outsider heard the mission: {i}");
        assert_eq!(i["victims"], serde_json::json!({}), "{i}");
        assert!(n(i, "published") > 0);
    }
    for r in &drones {
        assert_eq!(n(r, "peers_seen"), DRONES as u64 - 1, "{r}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stolen_drone_credential_cannot_speak_for_another_drone() {
    let dir = scratch("sec-stolen-keys");
    // Drone 3's credential exists but drone 3 does not fly: the intruder holds it.
    let keys = make_keys(&dir, 4);
    let (drones, intruders) = mission(
        "sec-stolen",
        Some(&keys),
        &[Intruder::holding(&keys, "drone:3")],
    );
    assert_uncorrupted(&drones);
    let i = &intruders[0];
    assert!(n(i, "received") > 0, "a mission credential may read: {i}");
    assert_eq!(
        i["victims"].as_object().map(|v| v.len()),
        Some(DRONES),
        "{i}"
    );
    // Forgeries under the victims' keys never arrive (access control); those under drone 3's own key
    // with a victim's header arrive and are refused by the node's header check.
    let impersonation: u64 = drones
        .iter()
        .map(|r| n(&r["dropped"], "impersonation"))
        .sum();
    assert!(impersonation > 0, "no impersonation counted: {drones:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_observer_credential_reads_but_cannot_publish() {
    let dir = scratch("sec-observer-keys");
    let keys = make_keys(&dir, 3);
    let (drones, intruders) = mission(
        "sec-observer",
        Some(&keys),
        &[Intruder::holding(&keys, "observer")],
    );
    assert_uncorrupted(&drones);
    let i = &intruders[0];
    assert!(
        n(i, "received") > 0,
        "the observer must see the mission: {i}"
    );
    assert!(n(i, "published") > 0);
    for r in &drones {
        assert_eq!(n(&r["dropped"], "impersonation"), 0, "{r}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn open_mode_refuses_a_non_loopback_address_without_insecure() {
    let out = Command::new(swarm_node())
        .args(["run", "--id", "0", "--listen", "tcp/192.0.2.1:7447"])
        .output()
        .expect("run swarm-node");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--insecure") && err.contains("--secure"),
        "{err}"
    );
}
