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
