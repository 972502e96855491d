//! Secure mode against intruders: real `swarm-node` processes with mutual TLS and access control, and an
//! intruder (`swarm-lab inject --forge`) that publishes, in the live drones' names, messages marking
//! every cell as searched. Accepted, they would end the mission at once with most of the map unsearched.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use swarm_tests::{Procs, drone_run, free_ports, make_keys, read_json, scratch, swarm_node};

const DRONES: usize = 3;
/// Cells of the bundled 30x30 map.
const CELLS: u64 = 900;

/// How the intruder attacks.
struct Intruder<'a> {
    /// `inject` arguments beyond listen/connect/report: the attack and the credential.
    args: Vec<String>,
    /// Its listen endpoint's scheme.
    scheme: &'a str,
}

impl Intruder<'_> {
    /// No credential: plain TCP to the drones' ports, forging in the live drones' names.
    fn plain() -> Self {
        Intruder {
            args: vec!["--forge".into()],
            scheme: "tcp",
        }
    }

    /// With the credential of `who` (`drone:ID` or `observer`) from `keys`, over TLS.
    fn holding(keys: &Path, who: &str) -> Self {
        Intruder {
            args: vec![
                "--forge".into(),
                "--secure".into(),
                keys.display().to_string(),
                "--as".into(),
                who.into(),
            ],
            scheme: "tls",
        }
    }

    /// `swarm-lab inject --attack <attack>` (with `extra` arguments) instead of `--forge`.
    fn attack(mut self, attack: &str, extra: &[&str]) -> Self {
        self.args.retain(|a| a != "--forge");
        self.args
            .extend(["--attack".to_string(), attack.to_string()]);
        self.args.extend(extra.iter().map(|a| a.to_string()));
        self
    }
}

/// A mission under attack: `drones` drones (secure when `keys` is given), those in `late` started
/// [`LATE`] after the others, and the intruders, started first.
struct Plan<'a> {
    name: &'a str,
    keys: Option<&'a Path>,
    drones: usize,
    late: &'a [usize],
    /// `--wait-ms` of the drones on time (default: the node's, long enough for the late ones).
    wait_ms: Option<u64>,
    intruders: &'a [Intruder<'a>],
}

/// How much later the late drones start.
const LATE: Duration = Duration::from_secs(3);

/// What a mission under attack left: the drones' reports, the intruders', and each drone's peak
/// resident memory (KiB, `VmHWM`).
struct Outcome {
    drones: Vec<Value>,
    intruders: Vec<Value>,
    peak_kib: Vec<u64>,
}

/// The peak resident memory (KiB) of a running process, from `/proc/<pid>/status`.
fn vm_hwm_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Waits for every process (at most `timeout`); returns the peak memory each reached while it ran
/// (sampled until it exited: the peak only grows, so the last sample is the peak).
fn wait_sampling(procs: &mut Procs, timeout: Duration) -> Vec<u64> {
    let start = std::time::Instant::now();
    let mut peak = vec![0; procs.0.len()];
    let mut running = vec![true; procs.0.len()];
    while running.iter().any(|&r| r) {
        assert!(
            start.elapsed() < timeout,
            "processes still running after {timeout:?}"
        );
        for (i, c) in procs.0.iter_mut().enumerate() {
            if !running[i] {
                continue;
            }
            if let Some(kib) = vm_hwm_kib(c.id()) {
                peak[i] = peak[i].max(kib);
            }
            if let Some(s) = c.try_wait().expect("poll child") {
                assert!(s.success(), "a process failed: {s}");
                running[i] = false;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    peak
}

/// The `inject` command line of an intruder listening on `port`, dialling the drones' first two ports.
fn inject_args(who: &Intruder, port: u16, drone_ports: &[u16], report: &Path) -> Vec<String> {
    let mut a: Vec<String> = vec![
        "inject".into(),
        "--listen".into(),
        format!("{}/127.0.0.1:{port}", who.scheme),
        "--connect".into(),
        // A plain intruder dials the drones' TLS ports in plain TCP: its only way in.
        format!(
            "{0}/127.0.0.1:{1},{0}/127.0.0.1:{2}",
            who.scheme, drone_ports[0], drone_ports[1]
        ),
        "--report".into(),
        report.display().to_string(),
    ];
    // Drone 1 the victim, 40 batches: unless the attack says otherwise.
    for (flag, default) in [("--victim", "1"), ("--rounds", "40")] {
        if !who.args.iter().any(|x| x == flag) {
            a.extend([flag.to_string(), default.to_string()]);
        }
    }
    a.extend(who.args.iter().cloned());
    a
}

/// Runs the plan; returns the drones' reports, the intruders' and the drones' peak memory.
fn run(plan: &Plan) -> Outcome {
    let dir = scratch(plan.name);
    let ports = free_ports(plan.drones + plan.intruders.len());
    let drone_ports = &ports[..plan.drones];
    let mut procs = Procs::default();
    let mut intruder_reports = Vec::new();
    for (j, who) in plan.intruders.iter().enumerate() {
        let report = dir.join(format!("intruder-{j}.json"));
        procs.lab(&inject_args(
            who,
            ports[plan.drones + j],
            drone_ports,
            &report,
        ));
        intruder_reports.push(report);
    }
    let reports: Vec<_> = (0..plan.drones)
        .map(|i| dir.join(format!("drone-{i}.json")))
        .collect();
    let mut order: Vec<usize> = (0..plan.drones)
        .filter(|i| !plan.late.contains(i))
        .collect();
    let on_time = order.len();
    order.extend(plan.late);
    let mut drone_slots = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        if k == on_time {
            std::thread::sleep(LATE);
        }
        drone_slots.push((i, procs.0.len()));
        let mut args = drone_run(i, drone_ports, &reports[i], plan.keys);
        if let Some(w) = plan.wait_ms.filter(|_| k < on_time) {
            args.extend(["--wait-ms".into(), w.to_string()]);
        }
        procs.node(&args);
    }
    let peaks = wait_sampling(&mut procs, Duration::from_secs(90));
    drone_slots.sort();
    let outcome = Outcome {
        drones: reports.iter().map(|p| read_json(p)).collect(),
        intruders: intruder_reports.iter().map(|p| read_json(p)).collect(),
        peak_kib: drone_slots.iter().map(|&(_, slot)| peaks[slot]).collect(),
    };
    let _ = std::fs::remove_dir_all(&dir);
    outcome
}

/// Runs `DRONES` drones (secure when `keys` is given) with the intruders attacking during the mission;
/// returns the drones' reports and the intruders'.
fn mission(name: &str, keys: Option<&Path>, intruders: &[Intruder]) -> (Vec<Value>, Vec<Value>) {
    let o = run(&Plan {
        name,
        keys,
        drones: DRONES,
        late: &[],
        wait_ms: None,
        intruders,
    });
    (o.drones, o.intruders)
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
fn the_forging_intruder_reaches_an_open_mission() {
    // The control: without secure mode the very same forgeries reach every drone's core, so the tests
    // below (where they never arrive) can fail. They used to end the mission with every cell searched;
    // the growth bound now drops them as more than their senders could have flown.
    let (drones, intruders) = mission("sec-open", None, &[Intruder::plain()]);
    assert!(n(&intruders[0], "received") > 0);
    for r in &drones {
        assert!(
            n(&r["dropped"], "implausible") > 0,
            "the forged every-cell messages did not reach drone {}: {r}",
            r["id"]
        );
        assert!(n(r, "searched_cells") < CELLS, "{r}");
    }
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

/// Made-up drone ids and the peak memory they may cost: under every attack below no drone's resident
/// memory may exceed twice a normal mission's drone (about 20-25 MiB on the bundled map).
const PEAK_KIB: u64 = 2 * 25 * 1024;

fn dropped(drones: &[Value], reason: &str) -> u64 {
    drones.iter().map(|r| n(&r["dropped"], reason)).sum()
}

fn assert_peak(o: &Outcome) {
    eprintln!("peak resident memory of the drones, KiB: {:?}", o.peak_kib);
    for (i, &kib) in o.peak_kib.iter().enumerate() {
        assert!(kib > 0, "no memory sample of drone {i}");
        assert!(
            kib <= PEAK_KIB,
            "drone {i} peaked at {kib} KiB (ceiling {PEAK_KIB})"
        );
    }
}

#[test]
fn a_stolen_credential_cannot_end_a_mission_with_a_forged_snapshot() {
    let dir = scratch("sec-snapshot-keys");
    let keys = make_keys(&dir, 4);
    // Drone 3 flies while a second process holds its credential and publishes (and answers the late
    // joiner's query with) a snapshot of every cell searched under a made-up incarnation.
    let o = run(&Plan {
        name: "sec-snapshot",
        keys: Some(&keys),
        drones: 4,
        late: &[2],
        wait_ms: Some(500),
        intruders: &[Intruder::holding(&keys, "drone:3").attack("snapshot", &[])],
    });
    assert_uncorrupted(&o.drones);
    assert!(
        dropped(&o.drones, "conflict") > 0,
        "no conflict counted: {:?}",
        o.drones
    );
    let thief = &o.intruders[0];
    assert!(n(thief, "published") > 0, "{thief}");
    // Whether the thief's queryable is declared before the joiner's query goes out is a race this test
    // does not force; the joiner's filter (replies only from token holders) is what it relies on either
    // way, and `DroneCore::vouched`'s unit test pins it.
    if n(thief, "replies") == 0 {
        eprintln!("the thief answered no snapshot query this run: {thief}");
    }
    assert_eq!(o.drones[2]["late_join"], true, "{}", o.drones[2]);
    assert!(n(&o.drones[2], "snapshot_replies") >= 1, "{}", o.drones[2]);
    assert_peak(&o);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stolen_credential_of_a_drone_not_flying_cannot_mark_more_than_it_could_fly() {
    let dir = scratch("sec-absent-keys");
    let keys = make_keys(&dir, 4);
    // Keys for 4, drones 0-2 fly; the thief *is* drone 3 (nobody else speaks for it) and publishes
    // every-cell snapshots as it. Before the growth bound this marked all 900 cells by round 29.
    let thief = Intruder::holding(&keys, "drone:3")
        .attack("snapshot", &["--patience-ms", "0", "--rounds", "40"]);
    let o = run(&Plan {
        name: "sec-absent",
        keys: Some(&keys),
        drones: 3,
        late: &[],
        wait_ms: Some(500),
        intruders: &[thief],
    });
    assert_uncorrupted(&o.drones);
    assert!(
        dropped(&o.drones, "implausible") > 0,
        "the thief's snapshots were not judged: {:?}",
        o.drones
    );
    assert!(n(&o.intruders[0], "published") > 0);
    assert_peak(&o);
    let _ = std::fs::remove_dir_all(&dir);
}

fn fake_id_flood(name: &str, keys: Option<&Path>, intruder: Intruder) -> Outcome {
    let o = run(&Plan {
        name,
        keys,
        drones: DRONES,
        late: &[],
        wait_ms: None,
        intruders: &[intruder.attack("fake-ids", &[])],
    });
    assert_uncorrupted(&o.drones);
    assert!(n(&o.intruders[0], "published") > 0);
    // The snapshot naming 65,535 ids is too large for the mission, the one naming two ids outside it
    // names unknown drones: every drone that was up drops them.
    assert!(dropped(&o.drones, "oversized") > 0, "{:?}", o.drones);
    assert!(dropped(&o.drones, "unknown_drone") > 0, "{:?}", o.drones);
    assert_peak(&o);
    o
}

#[test]
fn a_fake_id_flood_costs_an_open_mission_nothing() {
    fake_id_flood("sec-fake-open", None, Intruder::plain());
}

#[test]
fn a_fake_id_flood_with_a_stolen_credential_costs_a_secure_mission_nothing() {
    let dir = scratch("sec-fake-keys");
    // Drone 3's credential exists but drone 3 does not fly: the intruder holds it.
    let keys = make_keys(&dir, 4);
    let o = fake_id_flood(
        "sec-fake-secure",
        Some(&keys),
        Intruder::holding(&keys, "drone:3"),
    );
    // Deltas from made-up senders under drone 3's own key: their headers lie about the sender.
    assert!(dropped(&o.drones, "impersonation") > 0, "{:?}", o.drones);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_forged_liveliness_token_held_before_a_drone_starts_does_not_lock_it_out() {
    // Open mode: the intruder declares drone 2's token with a made-up incarnation before drone 2 starts,
    // and holds it for longer than the whole mission.
    let o = run(&Plan {
        name: "sec-token",
        keys: None,
        drones: DRONES,
        late: &[2],
        wait_ms: None,
        intruders: &[Intruder::plain().attack("token", &["--victim", "2", "--rounds", "250"])],
    });
    assert_uncorrupted(&o.drones);
    for r in &o.drones {
        assert_eq!(r["stopped_by"], "synced", "{r}");
        assert_eq!(n(r, "peers_seen"), DRONES as u64 - 1, "{r}");
    }
    for r in &o.drones[..2] {
        // Drone 2 was heard: its own landings are in the others' maps, and its messages were not
        // dropped (a locked-out drone's every message is a conflict or stale).
        let landings = r["landings"].as_array().expect("landings");
        assert!(
            landings
                .iter()
                .any(|l| l[0] == 2 && l[1].as_u64() > Some(0)),
            "drone 2's landings missing: {r}"
        );
        assert!(
            n(&r["dropped"], "conflict") + n(&r["dropped"], "stale") <= 2,
            "{r}"
        );
    }
    assert!(n(&o.drones[2], "moves") > 0, "{}", o.drones[2]);
}

#[test]
fn forged_operator_updates_are_counted_and_dropped() {
    let dir = scratch("sec-operator-keys");
    // Drone 3's credential, stolen (drone 3 does not fly), publishes map updates three ways.
    let keys = make_keys(&dir, 4);
    let thief = Intruder::holding(&keys, "drone:3").attack("operator", &[]);
    let (drones, intruders) = mission("sec-operator", Some(&keys), &[thief]);
    assert_uncorrupted(&drones);
    assert!(n(&intruders[0], "published") > 0);
    for r in &drones {
        // Under its own key with its own header: not the operator. With the operator's header:
        // impersonation. Under the operator's key: access control never lets it through.
        assert!(n(&r["dropped"], "unauthorised") > 0, "{r}");
        assert!(n(&r["dropped"], "impersonation") > 0, "{r}");
        assert_eq!(
            n(&r["operator"], "updates"),
            0,
            "a forged update was applied: {r}"
        );
        assert_eq!(n(&r["operator"], "version"), 0, "{r}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stolen_credential_cannot_hand_a_late_joiner_a_forged_operator_update() {
    let dir = scratch("sec-relayed-keys");
    // Keys for 4, drones 0-2 fly, drone 2 joins late; the thief *is* drone 3 (it holds drone 3's token,
    // so the joiner takes whole maps from it) and answers the joiner's snapshot query, and publishes
    // every batch, a snapshot relaying an operator update it made up (all the weight on cell 0, the
    // newest version). Trusted as far as its relaying drone, it would re-task every drone.
    let keys = make_keys(&dir, 4);
    let thief = Intruder::holding(&keys, "drone:3").attack("relayed-update", &["--rounds", "70"]);
    let o = run(&Plan {
        name: "sec-relayed",
        keys: Some(&keys),
        drones: 3,
        late: &[2],
        wait_ms: Some(500),
        intruders: &[thief],
    });
    assert_uncorrupted(&o.drones);
    assert!(n(&o.intruders[0], "published") > 0, "{}", o.intruders[0]);
    let joiner = &o.drones[2];
    assert_eq!(joiner["late_join"], true, "{joiner}");
    // The forged snapshot reached the joiner's core and was dropped there for its signature.
    assert!(n(&joiner["dropped"], "bad_signature") > 0, "{joiner}");
    for r in &o.drones {
        assert_eq!(
            n(&r["operator"], "updates"),
            0,
            "a forged update was applied: {r}"
        );
        assert_eq!(n(&r["operator"], "version"), 0, "{r}");
    }
    eprintln!(
        "bad_signature drops per drone: {:?}; thief replies {}",
        o.drones
            .iter()
            .map(|r| n(&r["dropped"], "bad_signature"))
            .collect::<Vec<_>>(),
        n(&o.intruders[0], "replies")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
