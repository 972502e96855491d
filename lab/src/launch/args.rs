//! The options of `swarm-lab launch`.

use std::path::PathBuf;

use clap::Args;
use clap::builder::TypedValueParser;
use node::drone::args::bounded;
use node::drone::link_protocol::LinkProtocol;
use node::drone::zenoh_mode::ZenohMode;
use node::mission::MissionArgs;

use crate::chaos::Chaos;

use super::operator::OperatorAt;

fn tick_ms(s: &str) -> Result<u64, String> {
    bounded(s, 1, node::drone::args::MAX_MS, "milliseconds")
}

fn timeout_s(s: &str) -> Result<u64, String> {
    bounded(s, 1, node::drone::args::MAX_SECONDS, "seconds")
}

/// The most drones one launch starts: each drone is a process of ~20 MiB and 3 threads, so 512 already
/// ask ~10 GiB and 1,500 threads of one machine (more fly on more machines, e.g. `docker/run.sh`).
pub const MAX_AGENTS: usize = 512;

/// Parses `--agents` (also `bench --sizes`): 1 ..= [`MAX_AGENTS`].
pub fn agents(s: &str) -> Result<usize, String> {
    let n = bounded(s, 1, u64::MAX, "drones")?;
    if n > MAX_AGENTS as u64 {
        return Err(format!(
            "{n} drones are more than one machine runs: a launch starts at most {MAX_AGENTS} (each drone is a process)"
        ));
    }
    Ok(n as usize)
}

/// Options of `launch`.
#[derive(Args, Clone, Debug)]
pub struct LaunchArgs {
    /// Number of drones (at most 512: each is a process on this machine).
    #[arg(long, default_value_t = 4, value_parser = agents)]
    pub agents: usize,
    /// The mission.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Milliseconds per tick.
    #[arg(long, default_value_t = 100, value_parser = tick_ms)]
    pub tick_ms: u64,
    /// Kill every drone after this many seconds.
    #[arg(long, default_value_t = 300, value_parser = timeout_s)]
    pub timeout_s: u64,
    /// Zenoh's link lease, ms, on both ends of every link (drones and routers; `swarm-node run
    /// --link-lease-ms`): a link silent this long is closed and dialled again. Default: the tick's
    /// membership lease (3 ticks, at least 1000), or 4000 under --netns loss.
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(1000..=3_600_000))]
    pub link_lease_ms: Option<u64>,
    /// Write the summary JSON here (missing folders are created; checked before any drone starts, written
    /// after the summary is printed).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write each drone's track and the searched area here, in WGS84: mission.geojson (RFC 7946),
    /// mission.gpx (GPX 1.1), mission.kml (KML 2.2), drone-<id>.plan (QGroundControl, waypoints at
    /// --alt-m), georef.json and heatmap.csv (the grid flown, for the observer's --heatmap). Needs a
    /// geo-referenced --heatmap (a GeoTIFF); checked before any drone flies.
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
    /// Keep the per-drone reports in this directory (default: a temporary one, removed afterwards).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Print only the JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    /// Inject faults, comma-separated (rounds count from the first tick):
    /// `kill:N@R` kill -9 N drones at round R; `stop:N@A-B` SIGSTOP N drones at round A, SIGCONT at B;
    /// `restart:N@R` start N killed drones again under the same id (a new incarnation);
    /// `partition:0-3|4-7@A-B` the two groups cannot hear each other from round A to B;
    /// `loss:P%` P% of the messages between drones are lost;
    /// `delay:MS` or `delay:MS~JITTER` messages arrive MS ms late (plus a seeded 0..JITTER ms).
    /// Kill, stop and restart are always real signals and processes. Without --netns, partition, loss
    /// and delay are simulated inside each receiving drone (it drops or holds the samples itself; the
    /// links stay up). With --netns they are real kernel faults on the drones' links: loss by nftables,
    /// delay by tc netem (where the kernel lacks sch_netem: an NFQUEUE rule and a helper that holds
    /// each packet in the kernel for the delay; `faults_applied` says which), partition by blackhole
    /// routes, healed at round B. With --chaos the drones run as `swarm-lab drone` (the drone library
    /// with the lab's filters and recorder in its fault seam), otherwise as plain `swarm-node run`.
    /// Example (quote it: `|` is the shell's pipe): 'kill:2@10,stop:1@8-20,restart:1@18,partition:0-3|4-7@12-24,loss:10%'
    /// on 8 drones, which reach the target at about round 40.
    #[arg(long, value_name = "SPEC", verbatim_doc_comment)]
    pub chaos: Option<Chaos>,
    /// Seed of the chaos choices (which drones, which messages); default: the mission's --seed.
    #[arg(long)]
    pub chaos_seed: Option<u64>,
    /// With --chaos, first run the same mission without chaos and report its rounds to target.
    #[arg(long)]
    pub compare: bool,
    /// Secure mode: every drone talks mutual TLS with its credential from DIR (`swarm-node keys --out DIR
    /// --agents N`) and accepts only what each peer's credential allows.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Run every drone in its own network namespace (needs root and iproute2): drone i listens on
    /// tcp/10.201.0.(i+10):7447 on a veth linked to a bridge in a hub namespace `swarm<pid>-hub`; no
    /// route leaves these namespaces and the host's own network is not touched. Makes the partition,
    /// loss and delay chaos faults real. Every namespace is removed on exit, on error and on
    /// Ctrl-C; ones left by a launcher killed with -9 are removed by the next --netns launch.
    #[arg(long, verbatim_doc_comment)]
    pub netns: bool,
    /// Start K zenoh routers (`swarm-node router`, 1 to 64), linked in a full mesh, and attach the
    /// drones to them as clients in regions: drone i to router i mod K, failing over to router
    /// i+1 mod K. Without it the drones form one flat peer mesh (docs/scale.md). With --netns each
    /// router is a ground station in a namespace of its own on the drones' bridge
    /// (tcp/10.201.254.(k+10):7447); not with --radio-range or a partition there.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u16).range(1..=64).map(usize::from))]
    pub routers: Option<usize>,
    /// Radio range in cells (Euclidean), 0 to 10000; 0 = unlimited. With --netns a link between two
    /// drones is up only while they are within this range: the launcher learns their positions from
    /// their state messages (a read-only subscriber in the hub namespace) and cuts or raises each pair's
    /// link with nftables rules in their namespaces. Not with --secure yet.
    #[arg(long, value_name = "R", default_value_t = 0.0, value_parser = radio_range, requires = "netns", conflicts_with = "secure")]
    pub radio_range: f64,
    /// The drones' zenoh link: tcp (tls in secure mode), quic (needs --secure: QUIC is always TLS) or
    /// udp (zenoh's reliable UDP, open mode only). docs/reliability.md compares them under loss.
    #[arg(long, value_enum, default_value_t = LinkProtocol::Tcp)]
    pub transport: LinkProtocol,
    /// The drones' zenoh role in their mesh (`swarm-node run --zenoh-mode`): peer (the map crosses hops
    /// through the drones' digests and snapshots; states, claims and liveliness reach only the drones
    /// in range) or router (every drone a zenoh router: zenoh relays everything over several hops).
    /// docs/reliability.md compares them under --radio-range. Not with --routers or --secure.
    #[arg(long, value_enum, default_value_t = ZenohMode::Peer, conflicts_with_all = ["routers", "secure"])]
    pub zenoh_mode: ZenohMode,
    /// Drone 0 listens on this loopback port (the observer's endpoint), so an observer can be started
    /// first, with `--connect tcp/127.0.0.1:PORT`, and watch from the first round; default: a free port.
    #[arg(long, value_name = "PORT", conflicts_with = "netns", value_parser = clap::value_parser!(u16).range(1..))]
    pub observer_port: Option<u16>,
    /// Fire an operator's map update at mission round ROUND (repeatable): ARGS are `swarm-node
    /// operator`'s own options, e.g. '10:--clue-cell 25,25 --radius-cells 4 --weight 50' or
    /// '10:--heatmap new.csv'. The operator's output lands in the summary's `operator_runs`.
    #[arg(
        long = "operator-at",
        value_name = "ROUND:ARGS",
        conflicts_with = "netns"
    )]
    pub operator_at: Vec<OperatorAt>,
}

/// A radio range in cells, in [0, 10000] (0: unlimited).
fn radio_range(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=10_000.0).contains(&v) => Ok(v),
        _ => Err("must be a number of cells in [0, 10000] (0: unlimited)".into()),
    }
}

impl LaunchArgs {
    /// The radio range, if limited.
    pub fn radio(&self) -> Option<f64> {
        (self.radio_range > 0.0).then_some(self.radio_range)
    }

    /// The bundled mission `swarm-lab` runs with no arguments: 4 drones, default map and policy.
    pub fn default_mission() -> Self {
        #[derive(clap::Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: LaunchArgs,
        }
        <Wrapper as clap::Parser>::parse_from(["swarm-lab"]).args
    }

    /// The same options as `launch` arguments, to hand to a `swarm-lab launch` process.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![
            "launch".to_string(),
            "--agents".into(),
            self.agents.to_string(),
            "--tick-ms".into(),
            self.tick_ms.to_string(),
            "--timeout-s".into(),
            self.timeout_s.to_string(),
        ];
        a.extend(self.mission.to_args());
        let path = |flag: &str, p: &Option<PathBuf>| {
            p.iter()
                .flat_map(|p| [flag.to_string(), p.display().to_string()])
                .collect::<Vec<_>>()
        };
        a.extend(path("--report", &self.report));
        a.extend(path("--dir", &self.dir));
        a.extend(path("--export", &self.export));
        a.extend(path("--secure", &self.secure));
        if let Some(c) = &self.chaos {
            a.extend(["--chaos".into(), c.spec.clone()]);
        }
        if let Some(s) = self.chaos_seed {
            a.extend(["--chaos-seed".into(), s.to_string()]);
        }
        for o in &self.operator_at {
            a.extend(["--operator-at".into(), o.to_string()]);
        }
        if let Some(k) = self.routers {
            a.extend(["--routers".into(), k.to_string()]);
        }
        if let Some(p) = self.observer_port {
            a.extend(["--observer-port".into(), p.to_string()]);
        }
        if let Some(ms) = self.link_lease_ms {
            a.extend(["--link-lease-ms".into(), ms.to_string()]);
        }
        if self.radio_range > 0.0 {
            a.extend(["--radio-range".into(), self.radio_range.to_string()]);
        }
        if self.transport != LinkProtocol::Tcp {
            a.extend(["--transport".into(), self.transport.name().into()]);
        }
        if self.zenoh_mode != ZenohMode::Peer {
            a.extend(["--zenoh-mode".into(), self.zenoh_mode.name().into()]);
        }
        for (on, flag) in [
            (self.json, "--json"),
            (self.compare, "--compare"),
            (self.netns, "--netns"),
        ] {
            if on {
                a.push(flag.into());
            }
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        launch: LaunchArgs,
    }

    #[test]
    fn launch_arguments_round_trip() {
        let mut a = LaunchArgs::default_mission();
        a.agents = 6;
        a.chaos = Some("kill:1@5,loss:10%".parse().expect("spec"));
        a.chaos_seed = Some(7);
        a.netns = true;
        a.transport = LinkProtocol::Udp;
        a.zenoh_mode = ZenohMode::Router;
        a.dir = Some("/tmp/x".into());
        let mut r = a.clone();
        r.netns = false;
        r.zenoh_mode = ZenohMode::Peer;
        r.routers = Some(3);
        r.observer_port = Some(7600);
        r.link_lease_ms = Some(30_000);
        let back = Cli::try_parse_from(
            std::iter::once("swarm-lab").chain(r.to_args()[1..].iter().map(String::as_str)),
        )
        .expect("parses")
        .launch;
        assert_eq!(
            (back.routers, back.observer_port, back.link_lease_ms),
            (Some(3), Some(7600), Some(30_000))
        );
        let args = a.to_args();
        let back = Cli::try_parse_from(
            std::iter::once("swarm-lab").chain(args[1..].iter().map(String::as_str)),
        )
        .expect("parses")
        .launch;
        assert_eq!(back.to_args(), args);
        assert_eq!(back.chaos, a.chaos);
        assert_eq!(back.transport, LinkProtocol::Udp);
        assert_eq!(back.zenoh_mode, ZenohMode::Router);
    }

    #[test]
    fn zero_ticks_timeouts_and_drones_are_refused() {
        for bad in [
            &["--tick-ms", "0"][..],
            &["--timeout-s", "0"],
            &["--timeout-s", "18446744073709551615"],
            &["--agents", "0"],
            &["--agents", "513"],
            &["--agents", "10000"],
            &["--radio-range", "3"],
            &["--netns", "--radio-range", "-1"],
            &["--netns", "--radio-range", "nan"],
            &["--netns", "--radio-range", "3", "--secure", "/tmp"],
            &["--routers", "0"],
            &["--routers", "65"],
            &["--zenoh-mode", "router", "--routers", "2"],
            &["--zenoh-mode", "router", "--secure", "/tmp"],
            &["--zenoh-mode", "relay"],
        ] {
            let e = Cli::try_parse_from(std::iter::once(&"swarm-lab").chain(bad))
                .err()
                .unwrap_or_else(|| panic!("{bad:?} accepted"));
            assert_eq!(e.exit_code(), 2);
        }
    }
}
