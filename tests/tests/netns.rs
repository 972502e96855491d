//! Real network faults: `swarm-lab launch --netns` puts every drone in its own network namespace and
//! the kernel applies the chaos (nftables loss; tc netem delay, or NFQUEUE + `swarm-lab delay-queue`
//! where the kernel has no netem; blackhole-route partitions). Needs root, so every test here is
//! ignored by default: `scripts/test.sh` runs them (`--run-ignored ignored-only`) when it is root, and
//! once run they fail, not skip, where namespaces cannot be made.

use swarm_tests::{chaos_launch, namespaces_named, require_netns};

/// The launcher's namespaces are named `swarm<pid>-*`: after a run none may be left, whoever made them.
fn assert_no_namespace_left() {
    let left: Vec<String> = namespaces_named("swarm")
        .into_iter()
        .filter(|n| {
            n.strip_prefix("swarm")
                .and_then(|r| r.split_once('-'))
                .and_then(|(p, _)| p.parse::<u32>().ok())
                .is_some_and(|pid| !std::path::Path::new(&format!("/proc/{pid}")).exists())
        })
        .collect();
    assert!(left.is_empty(), "namespaces left behind: {left:?}");
}

#[test]
#[ignore = "needs root: network namespaces, nftables, tc (scripts/test.sh runs it as root)"]
fn six_drones_over_real_loss_and_delay() {
    require_netns();
    let s = chaos_launch("netns-loss", 6, "loss:10%,delay:30", true);
    let applied = s["faults_applied"].to_string();
    assert!(applied.contains("in the kernel: loss 10%"), "{applied}");
    assert!(
        applied.contains("in the kernel: delay 30~0 ms"),
        "{applied}"
    );
    // Every delta crossed a link 30 ms long (netem, or NFQUEUE where the kernel has no netem).
    assert!(s["latency_p50_ms"].as_f64().expect("p50") >= 30.0, "{s}");
    assert_eq!(s["maps_identical"], true, "{s}");
    assert_eq!(s["alive_at_end"], 6);
    assert_no_namespace_left();
}

#[test]
#[ignore = "needs root: network namespaces, blackhole routes (scripts/test.sh runs it as root)"]
fn a_real_partition_heals_and_both_sides_repair() {
    require_netns();
    let s = chaos_launch(
        "netns-partition",
        6,
        "partition:0-2|3-5@10-30,loss:5%",
        true,
    );
    let applied = s["faults_applied"].to_string();
    assert!(applied.contains("blackhole routes"), "{applied}");
    assert!(applied.contains("healed the partition"), "{applied}");
    assert!(s["repair_ms"].as_u64().is_some(), "no repair measured: {s}");
    assert_eq!(s["maps_identical"], true, "{s}");
    assert_eq!(s["alive_at_end"], 6);
    assert_no_namespace_left();
}

/// `--radio-range 3`: links follow the drones' positions (nftables sets in their namespaces, raised and
/// cut by the launcher's read-only `radio-links` watcher). Links must actually change and every drone
/// must still reach the target on its own map. Identical final maps are not asserted: a drone that
/// finishes out of everyone's range leaves with its own map (docs/reliability.md "Radio range").
#[test]
#[ignore = "needs root: network namespaces, nftables (scripts/test.sh runs it as root)"]
fn a_limited_radio_range_cuts_and_raises_links_and_every_drone_finishes() {
    require_netns();
    let dir = swarm_tests::scratch("netns-radio");
    let summary = dir.join("summary.json");
    let mut a = swarm_tests::test_launch(6, 60, Some(summary.clone()));
    a.netns = true;
    a.radio_range = 3.0;
    let mut procs = swarm_tests::Procs::default();
    procs.lab(&a.to_args());
    for st in procs.wait_all(std::time::Duration::from_secs(90)) {
        assert!(st.success(), "launch --netns --radio-range 3 failed: {st}");
    }
    let s = swarm_tests::read_json(&summary);
    eprintln!(
        "radio range 3: {} link changes, rounds {}..{}, maps identical {}, wall {} s",
        s["link_changes"],
        s["rounds_to_target"],
        s["rounds_to_target_max"],
        s["maps_identical"],
        s["wall_s"]
    );
    assert_eq!(s["radio_range"], 3.0, "{s}");
    assert_eq!(s["zenoh_mode"], "peer", "{s}");
    assert!(s["link_changes"].as_u64().expect("link_changes") > 0, "{s}");
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["alive_at_end"], 6);
    assert_eq!(s["dropped"]["implausible"], 0, "{s}");
    let _ = std::fs::remove_dir_all(&dir);
    assert_no_namespace_left();
}

/// `--netns --routers 2`: two ground stations, each a zenoh router in a namespace of its own on the
/// drones' bridge; the drones attach to them as clients. Router 0 is killed at round 10 with 5% kernel
/// loss on the drones' links: its drones fail over to router 1 and nothing is lost.
#[test]
#[ignore = "needs root: network namespaces, nftables (scripts/test.sh runs it as root)"]
fn a_ground_station_router_killed_in_its_namespace_loses_nothing() {
    require_netns();
    let dir = swarm_tests::scratch("netns-routers");
    let summary = dir.join("summary.json");
    let mut a = swarm_tests::test_launch(6, 60, Some(summary.clone()));
    a.netns = true;
    a.routers = Some(2);
    a.chaos = Some("kill-router:0@10,loss:5%".parse().expect("a chaos spec"));
    a.chaos_seed = Some(7);
    let mut procs = swarm_tests::Procs::default();
    procs.lab(&a.to_args());
    for st in procs.wait_all(std::time::Duration::from_secs(90)) {
        assert!(st.success(), "launch --netns --routers 2 failed: {st}");
    }
    let s = swarm_tests::read_json(&summary);
    eprintln!(
        "netns routers: {} | cells_lost {} rounds {}..{} wall {} s",
        s["faults_applied"],
        s["cells_lost"],
        s["rounds_to_target"],
        s["rounds_to_target_max"],
        s["wall_s"]
    );
    let applied = s["faults_applied"].to_string();
    assert!(applied.contains("kill -9 router 0"), "{applied}");
    assert!(applied.contains("in the kernel: loss 5%"), "{applied}");
    assert_eq!(s["routers"], 2, "{s}");
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["alive_at_end"], 6, "{s}");
    assert_eq!(s["cells_lost"], 0, "{s}");
    assert_eq!(s["maps_identical"], true, "{s}");
    for d in s["drones"].as_array().expect("drones") {
        assert_eq!(d["peers_seen"].as_u64(), Some(5), "{d}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert_no_namespace_left();
}

/// The radio's netlink path (`swarm_lab::nft_netlink`) against a real kernel: a batch adds and deletes
/// set elements in the namespace it was opened in, and a change the kernel refuses (deleting an
/// element that is not there) is an error naming the namespace and the rule, not a silent loss.
#[test]
#[ignore = "needs root: network namespaces, nftables (scripts/test.sh runs it as root)"]
fn the_radio_sets_links_over_netlink_and_a_refused_change_is_named() {
    use swarm_lab::netns::{Plan, RADIO_SET, RADIO_TABLE, cleanup_prefix, prefix_of, run};
    use swarm_lab::nft_netlink::NsSet;
    require_netns();
    let plan = Plan {
        prefix: prefix_of(std::process::id()),
        n: 3,
    };
    let ns = plan.ns(0);
    run(&["ip", "netns", "add", ns.as_str()]
        .map(String::from)
        .to_vec())
    .expect("ip netns add");
    run(&plan.radio_table(0)).expect("the radio's table");
    let set = || {
        let o = std::process::Command::new("ip")
            .args([
                "netns",
                "exec",
                &ns,
                "nft",
                "list",
                "set",
                "inet",
                RADIO_TABLE,
                RADIO_SET,
            ])
            .output()
            .expect("nft list set");
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut s =
            NsSet::open(&ns, RADIO_TABLE, RADIO_SET).expect("a netlink socket in the namespace");
        let (a1, a2) = (plan.addr(1), plan.addr(2));
        let sent = s
            .send(&[(true, a1), (true, a2), (false, a1)])
            .expect("send");
        s.acks(&sent).expect("acks");
        let listed = set();
        assert!(
            listed.contains(&a2.to_string()) && !listed.contains(&a1.to_string()),
            "{listed}"
        );
        let sent = s.send(&[(false, a1)]).expect("send");
        let e = format!(
            "{:#}",
            s.acks(&sent).expect_err("deleting an absent element")
        );
        assert!(
            e.contains(&ns)
                && e.contains(&format!("delete element inet swarm_radio cut {{ {a1} }}")),
            "{e}"
        );
        // The socket still works after a refused batch.
        let sent = s.send(&[(false, a2)]).expect("send");
        s.acks(&sent).expect("acks after a refusal");
        assert!(!set().contains(&a2.to_string()), "{}", set());
    }));
    cleanup_prefix(&plan.prefix);
    if let Err(p) = result {
        std::panic::resume_unwind(p);
    }
    assert_no_namespace_left();
}
