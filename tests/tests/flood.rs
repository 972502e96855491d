//! Resource exhaustion against live 4-drone missions (`swarm-lab flood`): idle TCP connections to a
//! seed drone's port, and payloads far larger than any message of the protocol, from no credential, the
//! read-only observer's, and a drone's. Each mission must succeed with identical final maps, and no
//! drone's peak resident memory may exceed twice that of a control mission flown, without the attack,
//! in the same test (measured beside the attack, the ceiling follows this machine and this build rather
//! than a figure written down on another).

use std::path::Path;
use std::time::Duration;

use serde_json::Value;
use swarm_tests::{Procs, drone_run, free_ports, make_keys, read_json, scratch};

const DRONES: usize = 4;
/// A payload 16 times the protocol's largest message (`swarm_proto::MAX_MESSAGE_BYTES`).
const HUGE: usize = 64 << 20;
/// Just over the protocol's largest message, within what zenoh reassembles: the drones' own size
/// check drops it, counted as `oversized`.
const JUST_OVER: usize = swarm_proto::MAX_MESSAGE_BYTES + 16 * 1024;

/// Missions take turns within this binary (nextest also puts it in the chaos-swarms group), so the
/// memory and the 50 ms ticks are the mission's alone.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// What the attacker does.
enum Attack<'a> {
    /// `n` idle TCP connections to drone 0's port (a seed), held for the whole mission.
    IdleTcp(usize),
    /// `count` payloads of each size, with the credential of `who` (`observer`, `drone:ID`) if any.
    Oversized {
        sizes: &'a [usize],
        count: u32,
        who: Option<&'a str>,
    },
}

impl Attack<'_> {
    /// The `swarm-lab flood` command line against drones at `endpoints`.
    fn args(&self, endpoints: &[String], keys: Option<&Path>, report: &Path) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "flood".into(),
            "--report".into(),
            report.display().to_string(),
        ];
        match self {
            Attack::IdleTcp(n) => a.extend([
                "--idle-tcp".into(),
                n.to_string(),
                "--target".into(),
                endpoints[0].clone(),
                // The whole mission (about 4 s at 50 ms ticks) and more.
                "--hold-s".into(),
                "12".into(),
            ]),
            Attack::Oversized { sizes, count, who } => {
                let sizes: Vec<String> = sizes.iter().map(usize::to_string).collect();
                a.extend([
                    "--oversized".into(),
                    sizes.join(","),
                    "--count".into(),
                    count.to_string(),
                    "--wait-drones".into(),
                    DRONES.to_string(),
                    // No listen endpoint: it dials every drone and none dials it (the observer's
                    // client certificate cannot serve a drone's dial).
                    "--connect".into(),
                    endpoints.join(","),
                ]);
                if let (Some(k), Some(who)) = (keys, who) {
                    a.extend(["--secure".into(), k.display().to_string()]);
                    a.extend(["--as".into(), who.to_string()]);
                }
            }
        }
        a
    }
}

/// Flies `DRONES` drones (secure with `keys`), with the attacker beside them if any; returns the
/// drones' reports and the attacker's.
fn mission(
    name: &str,
    keys: Option<&Path>,
    attack: Option<&Attack>,
) -> (Vec<Value>, Option<Value>) {
    let dir = scratch(name);
    let ports = free_ports(DRONES);
    let endpoints = swarm_lab::launch::loopback_endpoints(&ports[..DRONES], keys.is_some());
    let mut procs = Procs::default();
    let reports: Vec<_> = (0..DRONES)
        .map(|i| dir.join(format!("drone-{i}.json")))
        .collect();
    let flood = dir.join("flood.json");
    // Idle connections go first: they hold drone 0's port before the other drones dial it.
    let first = match attack {
        Some(a @ Attack::IdleTcp(_)) => {
            procs.node(&drone_run(0, &ports[..DRONES], &reports[0], keys));
            wait_listening(ports[0]);
            procs.lab(&a.args(&endpoints, keys, &flood));
            // The attacker opens its connections in one sweep once the port listens (milliseconds).
            std::thread::sleep(Duration::from_secs(1));
            1
        }
        _ => 0,
    };
    for (i, r) in reports.iter().enumerate().skip(first) {
        procs.node(&drone_run(i, &ports[..DRONES], r, keys));
    }
    if let Some(a @ Attack::Oversized { .. }) = attack {
        procs.lab(&a.args(&endpoints, keys, &flood));
    }
    for s in procs.wait_all(Duration::from_secs(90)) {
        assert!(s.success(), "a process failed: {s}");
    }
    let drones = reports.iter().map(|p| read_json(p)).collect();
    let flood = attack.map(|_| read_json(&flood));
    let _ = std::fs::remove_dir_all(&dir);
    (drones, flood)
}

/// Waits (at most 30 s) until a loopback port accepts connections.
fn wait_listening(port: u16) {
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    let start = std::time::Instant::now();
    while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "port {port} never listened"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn n(v: &Value, what: &str) -> u64 {
    v[what]
        .as_u64()
        .unwrap_or_else(|| panic!("{what} missing in {v}"))
}

/// The highest peak resident memory among the drones, KiB.
fn peak_kib(drones: &[Value]) -> u64 {
    drones
        .iter()
        .map(|r| n(r, "peak_rss_kib"))
        .max()
        .unwrap_or(0)
}

/// Flies a control mission, then the attacked one; asserts that the attacked mission succeeded with
/// identical maps and that no drone's peak memory exceeded twice the control's highest. Returns the
/// attacked drones' reports and the attacker's.
fn survives(name: &str, keys: Option<&Path>, attack: &Attack) -> (Vec<Value>, Value) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (control, _) = mission(&format!("{name}-control"), keys, None);
    let ceiling = 2 * peak_kib(&control);
    let (drones, flood) = mission(name, keys, Some(attack));
    let flood = flood.expect("the attacker's report");
    eprintln!(
        "{name}: peak memory control {} KiB, attacked {:?} KiB (ceiling {ceiling}); attacker {flood}",
        peak_kib(&control),
        drones
            .iter()
            .map(|r| n(r, "peak_rss_kib"))
            .collect::<Vec<_>>()
    );
    for r in &drones {
        assert_eq!(r["success"], true, "{r}");
        assert_eq!(r["map_hash"], drones[0]["map_hash"], "final maps differ");
        assert_eq!(n(r, "peers_seen"), DRONES as u64 - 1, "the mesh split: {r}");
        // All start together: a late joiner could not reach its peers within the start barrier.
        assert_eq!(r["late_join"], false, "drone {} joined late", r["id"]);
        let peak = n(r, "peak_rss_kib");
        assert!(
            peak <= ceiling,
            "drone {} peaked at {peak} KiB, over twice the control's {} KiB",
            r["id"],
            ceiling / 2
        );
    }
    (drones, flood)
}

#[test]
fn idle_tcp_connections_to_a_seed_cannot_split_an_open_mesh() {
    let (_, flood) = survives("flood-idle", None, &Attack::IdleTcp(300));
    assert_eq!(n(&flood, "connections_opened"), 300, "{flood}");
}

#[test]
fn oversized_payloads_cannot_exhaust_an_open_mission() {
    let attack = Attack::Oversized {
        sizes: &[HUGE, JUST_OVER],
        count: 3,
        who: None,
    };
    let (drones, flood) = survives("flood-open", None, &attack);
    assert_eq!(n(&flood, "published"), 6, "{flood}");
    assert_eq!(n(&flood, "drones_seen"), DRONES as u64, "{flood}");
    // The payloads zenoh let through were dropped by the drones' size check, before any copy (at
    // least one each: the last may arrive after a drone has stopped).
    for r in &drones {
        assert!(n(&r["dropped"], "oversized") >= 1, "{r}");
    }
}

#[test]
fn oversized_payloads_with_the_observer_credential_cannot_exhaust_a_secure_mission() {
    let dir = scratch("flood-observer-keys");
    let keys = make_keys(&dir, DRONES as u16);
    let attack = Attack::Oversized {
        sizes: &[HUGE, JUST_OVER],
        count: 3,
        who: Some("observer"),
    };
    let (drones, flood) = survives("flood-observer", Some(&keys), &attack);
    assert_eq!(n(&flood, "published"), 6, "{flood}");
    assert_eq!(n(&flood, "drones_seen"), DRONES as u64, "{flood}");
    // Access control denies the observer's puts: none reaches the drones' callbacks.
    for r in &drones {
        assert_eq!(n(&r["dropped"], "oversized"), 0, "{r}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn oversized_payloads_with_a_drone_credential_cannot_exhaust_a_secure_mission() {
    let dir = scratch("flood-drone-keys");
    // Drone 4's credential exists but drone 4 does not fly: the attacker holds it.
    let keys = make_keys(&dir, DRONES as u16 + 1);
    let attack = Attack::Oversized {
        sizes: &[HUGE, JUST_OVER],
        count: 3,
        who: Some("drone:4"),
    };
    let (drones, flood) = survives("flood-drone", Some(&keys), &attack);
    assert_eq!(n(&flood, "published"), 6, "{flood}");
    assert_eq!(n(&flood, "drones_seen"), DRONES as u64, "{flood}");
    // Published under its own key, which access control lets through: the drones' size check drops
    // what zenoh reassembled (at least one each: the last may arrive after a drone has stopped).
    for r in &drones {
        assert!(n(&r["dropped"], "oversized") >= 1, "{r}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
