//! Which zenoh role a meshing drone's session takes (`--zenoh-mode`): a peer, or a zenoh router.
//!
//! Since zenoh 1.9 peers do not relay for each other: in peer mode a message reaches only the drones a
//! drone has a link to, and across hops only the map travels (digests and snapshots, which every drone
//! merges and sends on). In router mode each drone is a zenoh router: routers relay for each other
//! (linkstate routing over the links they hold), so states, claims and liveliness cross hops too.
//! docs/reliability.md ("Multi-hop: zenoh routers against the map's relay") measures both.

use anyhow::{Result, bail};

use super::transport::zenoh_error;

/// The zenoh mode of a drone that meshes with the others (not a client of `swarm-node router`s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ZenohMode {
    /// A zenoh peer: it hears only the drones it has a link to; the map crosses hops through the drones.
    #[default]
    Peer,
    /// A zenoh router: it routes every message between the drones it links, over several hops.
    Router,
}

impl ZenohMode {
    /// The name `--zenoh-mode` takes (and zenoh's `mode`).
    pub fn name(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Router => "router",
        }
    }

    /// Sets this mode on a drone's configuration from `transport::zenoh_config`, which keeps its explicit
    /// listen and connect endpoints and multicast off. A router dials only its configured endpoints
    /// (zenoh's default `scouting/gossip/autoconnect` for routers is empty), so the mesh is the
    /// launcher's links as the radio leaves them, and zenoh's linkstate routes over it. Refused in
    /// secure mode: a drone's access control lets each drone's link write only under that drone's own
    /// id, so a relayed message of a third drone would be denied at the next hop.
    pub fn apply(self, cfg: &mut zenoh::Config, secure: bool) -> Result<()> {
        if self == ZenohMode::Peer {
            return Ok(());
        }
        if secure {
            bail!(
                "--zenoh-mode router does not work with --secure: each drone's access control lets a link write only under its own drone's id, so a message relayed for a third drone would be denied (use `swarm-node router`s and --client for routing in secure mode)"
            );
        }
        cfg.insert_json5("mode", r#""router""#)
            .map_err(|e| zenoh_error("zenoh config mode", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drone::transport::zenoh_config;
    use crate::secure::Security;

    #[test]
    fn a_router_drone_keeps_its_endpoints_and_multicast_off() {
        let open = Security::Open { insecure: false };
        let listen = ["tcp/127.0.0.1:7501".to_string()];
        let connect = ["tcp/127.0.0.1:7500".to_string()];
        let mut cfg = zenoh_config(&listen, &connect, 1000, &open).expect("config");
        ZenohMode::Router.apply(&mut cfg, false).expect("router");
        let get = |k: &str| cfg.get_json(k).expect(k);
        assert_eq!(get("mode"), r#""router""#);
        assert_eq!(get("listen/endpoints"), r#"["tcp/127.0.0.1:7501"]"#);
        assert_eq!(get("connect/endpoints"), r#"["tcp/127.0.0.1:7500"]"#);
        assert_eq!(get("scouting/multicast/enabled"), "false");
        let mut peer = zenoh_config(&listen, &connect, 1000, &open).expect("config");
        ZenohMode::Peer.apply(&mut peer, true).expect("peer");
        assert_eq!(peer.get_json("mode").expect("mode"), r#""peer""#);
    }

    #[test]
    fn a_router_drone_is_refused_in_secure_mode() {
        let open = Security::Open { insecure: false };
        let mut cfg = zenoh_config(&[], &[], 1000, &open).expect("config");
        let e = ZenohMode::Router
            .apply(&mut cfg, true)
            .expect_err("secure router drone");
        assert!(e.to_string().contains("--secure"), "{e}");
    }
}
