//! The drone: one search drone per process over Zenoh, peer to peer, no central node.
//!
//! - [`drone`]: one drone's process: options, zenoh transport, start barrier, mission loop, report.
//! - [`faults`]: the seam a test lab plugs faults into (a flying drone uses [`faults::NoFaults`]).
//! - [`mission`]: what every drone of one mission must agree on.
//! - [`operator`]: `swarm-node operator`, which publishes an operator's map update into a mission.
//! - [`router`]: `swarm-node router`, zenoh's own router for swarms past one flat mesh (docs/scale.md).
//! - [`secure`] and [`keys`]: mutual TLS, access control, and the credentials they need.

pub mod drone;
pub mod faults;
pub mod keys;
pub mod mission;
pub mod operator;
pub mod router;
pub mod secure;

/// Runs a future on a small tokio runtime (a drone needs little: one worker thread keeps CPU low).
pub fn tokio_main<T, F: std::future::Future<Output = anyhow::Result<T>>>(
    f: F,
) -> anyhow::Result<T> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?
        .block_on(f)
}

/// Logs to stderr (stdout carries summaries); RUST_LOG overrides the default level `info`.
pub fn init_logging() {
    use tracing_subscriber::EnvFilter;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .init();
}

/// Runs drone `args` with `faults` on a small runtime; every log line names the drone, so the logs of
/// a launch's drones can be told apart.
pub fn fly(
    args: drone::RunArgs,
    faults: Box<dyn faults::Faults>,
) -> anyhow::Result<drone::DroneReport> {
    use tracing::Instrument;
    let span = tracing::info_span!("drone", id = args.id);
    tokio_main(drone::run(args, faults).instrument(span))
}
