//! Which zenoh link the drones talk over (`--transport`): TCP (TLS in secure mode), QUIC, or UDP with
//! zenoh's reliability. docs/reliability.md ("Transports under heavy loss") has what each costs.

use anyhow::{Result, bail};

/// The zenoh link protocol of a drone's listen and connect endpoints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LinkProtocol {
    /// TCP (`tcp/`, `tls/` in secure mode): one stream per link, the kernel's retransmissions.
    #[default]
    Tcp,
    /// QUIC (`quic/`): TLS 1.3 over UDP with QUIC's own loss recovery; needs the mission's
    /// credentials (`--secure`), since QUIC has no unencrypted mode.
    Quic,
    /// UDP with zenoh's reliability (`udp/ADDRESS:PORT?rel=1`, which zenoh 1.10 carries as QUIC without
    /// TLS); open mode only: nothing authenticates it.
    Udp,
}

impl LinkProtocol {
    /// The name `--transport` takes.
    pub fn name(self) -> &'static str {
        match self {
            LinkProtocol::Tcp => "tcp",
            LinkProtocol::Quic => "quic",
            LinkProtocol::Udp => "udp",
        }
    }

    /// The endpoint `e` (`SCHEME/ADDRESS:PORT`, whatever its scheme; zenoh metadata after `?` and
    /// configuration after `#` are dropped) written for this protocol, in secure mode or not.
    pub fn endpoint(self, e: &str, secure: bool) -> Result<String> {
        let addr = e.split_once('/').map_or(e, |(_, a)| a);
        let addr = addr.split(['?', '#']).next().unwrap_or(addr);
        Ok(match (self, secure) {
            (LinkProtocol::Tcp, false) => format!("tcp/{addr}"),
            (LinkProtocol::Tcp, true) => format!("tls/{addr}"),
            (LinkProtocol::Quic, true) => format!("quic/{addr}"),
            (LinkProtocol::Udp, false) => format!("udp/{addr}?rel=1"),
            (LinkProtocol::Quic, false) => bail!(
                "--transport quic needs --secure DIR: QUIC is always TLS, and open mode has no certificates (create them with `swarm-node keys`)"
            ),
            (LinkProtocol::Udp, true) => bail!(
                "--transport udp is open mode only: zenoh's reliable UDP carries no TLS, so secure mode cannot authenticate it; use --transport quic or tcp with --secure"
            ),
        })
    }

    /// The zenoh link protocol secure mode allows (`transport/link/protocols`).
    pub fn secure_protocol(self) -> &'static str {
        match self {
            LinkProtocol::Quic => "quic",
            LinkProtocol::Tcp | LinkProtocol::Udp => "tls",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_written_for_the_protocol_and_mode() {
        let e = "tcp/10.201.0.10:7447";
        let w = |p: LinkProtocol, s: bool| p.endpoint(e, s).ok();
        assert_eq!(w(LinkProtocol::Tcp, false).as_deref(), Some(e));
        assert_eq!(
            w(LinkProtocol::Tcp, true).as_deref(),
            Some("tls/10.201.0.10:7447")
        );
        assert_eq!(
            w(LinkProtocol::Quic, true).as_deref(),
            Some("quic/10.201.0.10:7447")
        );
        assert_eq!(
            w(LinkProtocol::Udp, false).as_deref(),
            Some("udp/10.201.0.10:7447?rel=1")
        );
        assert_eq!(w(LinkProtocol::Quic, false), None);
        assert_eq!(w(LinkProtocol::Udp, true), None);
        // Rewriting is idempotent: an endpoint already written for the protocol stays as it is.
        let u = "udp/127.0.0.1:7500?rel=1";
        assert_eq!(
            LinkProtocol::Udp.endpoint(u, false).ok().as_deref(),
            Some(u)
        );
        assert_eq!(
            LinkProtocol::Tcp.endpoint(u, false).ok().as_deref(),
            Some("tcp/127.0.0.1:7500")
        );
    }
}
