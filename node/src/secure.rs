//! Secure mode: mutual TLS with the mission CA, and Zenoh access control that lets each credential
//! publish only under its own drone id (docs/security.md).
//!
//! Authentication is zenoh's TLS link with `enable_mtls`: a peer without a certificate signed by the
//! mission CA cannot open a link at all. Authorisation is zenoh's access control, applied by every drone
//! to what arrives on each link: the subject is the certificate's common name (`drone-<i>`, `observer`
//! or `operator`), `drone-<i>` may put, reply, declare a queryable or a liveliness token only on keys
//! ending in its own id, and `operator` may put only on the map-update key. The node then checks that a message's header names the drone its key names
//! (`DroneCore::decode_from`), which closes the chain: certificate -> key -> header.

use std::net::IpAddr;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use swarm_proto::{DroneId, topics};

/// The observer's common name.
pub const OBSERVER: &str = "observer";

/// The operator's common name: the only credential that may publish map updates.
pub const OPERATOR: &str = "operator";

/// The common name (and directory) of router `k`'s credential (`swarm-node router --id K`).
pub fn router_name(k: u16) -> String {
    format!("router-{k}")
}

/// The common name (and directory) of drone `id`'s credential.
pub fn drone_name(id: DroneId) -> String {
    format!("drone-{id}")
}

/// `roster.json`: what the mission CA signed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Roster {
    /// File format version, [`Roster::FORMAT`].
    pub format: u32,
    /// Credentials exist for drones 0 .. agents-1.
    pub agents: u16,
    /// The credentials expire at this Unix time (seconds).
    pub not_after: i64,
    /// Credentials exist for routers 0 .. routers-1 (absent in rosters written before routers: none).
    #[serde(default)]
    pub routers: u16,
}

impl Roster {
    /// The roster format this build writes and reads.
    pub const FORMAT: u32 = 1;
}

/// Who a process is in a secure mission.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// A drone: publishes under its own id.
    Drone(DroneId),
    /// The observer: reads only.
    Observer,
    /// The operator: reads, and publishes map updates under the operator's key only.
    Operator,
    /// A zenoh router (`swarm-node router`): forwards every member's messages.
    Router(u16),
}

/// One process's credential files, checked to exist.
#[derive(Clone, Debug)]
pub struct Credentials {
    /// The mission CA certificate.
    pub ca: PathBuf,
    /// This process's certificate.
    pub cert: PathBuf,
    /// Its private key.
    pub key: PathBuf,
    /// The roster the CA signed.
    pub roster: Roster,
}

impl Credentials {
    /// Loads the credential of `role` from a directory written by `swarm-node keys`.
    pub fn load(dir: &Path, role: Role) -> Result<Credentials> {
        let roster_path = dir.join("roster.json");
        let text = std::fs::read_to_string(&roster_path).with_context(|| {
            format!(
                "reading {} (create mission credentials with `swarm-node keys --out {} --agents N`)",
                roster_path.display(),
                dir.display()
            )
        })?;
        let roster: Roster = serde_json::from_str(&text)
            .with_context(|| format!("parsing {}", roster_path.display()))?;
        if roster.format != Roster::FORMAT {
            bail!(
                "{}: format {}, this build reads format {}",
                roster_path.display(),
                roster.format,
                Roster::FORMAT
            );
        }
        let name = match role {
            Role::Drone(id) if id >= roster.agents => bail!(
                "{} has credentials for drones 0..{} only, not for drone {id}",
                dir.display(),
                roster.agents.saturating_sub(1)
            ),
            Role::Drone(id) => drone_name(id),
            Role::Router(k) if k >= roster.routers => bail!(
                "{} has credentials for {} routers, not for router {k} (`swarm-node keys --routers N`)",
                dir.display(),
                roster.routers
            ),
            Role::Router(k) => router_name(k),
            Role::Observer => OBSERVER.to_string(),
            Role::Operator => OPERATOR.to_string(),
        };
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as i64);
        if roster.not_after <= now {
            bail!(
                "the credentials in {} expired; create new ones with `swarm-node keys`",
                dir.display()
            );
        }
        let c = Credentials {
            ca: dir.join("ca.pem"),
            cert: dir.join(&name).join("cert.pem"),
            key: dir.join(&name).join("key.pem"),
            roster,
        };
        for f in [&c.ca, &c.cert, &c.key] {
            std::fs::File::open(f).with_context(|| format!("opening {}", f.display()))?;
        }
        Ok(c)
    }
}

/// Zenoh's `transport/link` settings for mutual TLS with these credentials, over `protocols` (`tls`,
/// `quic`: zenoh reads the same `tls` settings for both; no other link is accepted or dialled).
///
/// Names are not verified on connect: drones find each other at whatever address they listen on
/// (gossip), so a certificate cannot name it in advance. What a link is trusted for comes from the
/// certificate's common name and the mission CA's signature, both checked; see docs/security.md.
pub fn tls_link(c: &Credentials, protocols: &[&str]) -> Value {
    let p = |p: &PathBuf| p.to_string_lossy().into_owned();
    json!({
        "protocols": protocols,
        "tls": {
            "root_ca_certificate": p(&c.ca),
            "listen_certificate": p(&c.cert),
            "listen_private_key": p(&c.key),
            "connect_certificate": p(&c.cert),
            "connect_private_key": p(&c.key),
            "enable_mtls": true,
            "verify_name_on_connect": false,
            "close_link_on_expiration": true,
        }
    })
}

/// Zenoh's `access_control` for a mission of `agents` drones: deny by default; every member may
/// subscribe and query; drone i may write only on keys ending in its id (its own, or a tile's state or
/// claim key); the observer writes nothing.
pub fn access_control(mission: u64, agents: DroneId) -> Value {
    access_control_under(&topics::root(mission), agents)
}

/// The key expression every mission's keys sit under (a router serves any mission of its roster).
pub fn any_mission_root() -> String {
    format!("swarm/v{}/*", swarm_proto::PROTOCOL_VERSION)
}

/// [`access_control`] for the missions under `root` (one mission's root, or [`any_mission_root`]).
pub fn access_control_under(root: &str, agents: DroneId) -> Value {
    let all = format!("{root}/**");
    let mut rules = vec![
        json!({
            "id": "read",
            "messages": ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"],
            "flows": ["ingress"],
            "permission": "allow",
            // Wider than the mission: an observer may listen before it knows the mission's
            // fingerprint (`swarm/v6/**`); only this mission's keys ever flow out (rule "send").
            "key_exprs": ["swarm/**"],
        }),
        json!({
            "id": "send",
            "messages": ["put", "reply", "declare_subscriber", "query", "declare_queryable",
                         "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [all],
        }),
    ];
    let mut subjects = vec![json!({ "id": OBSERVER, "cert_common_names": [OBSERVER] })];
    let mut policies =
        vec![json!({ "id": OBSERVER, "rules": ["read", "send"], "subjects": [OBSERVER] })];
    // The operator writes map updates under the operator's key and nothing else (no drone's key
    // matches it: drone ids stop below swarm_proto::OPERATOR_ID).
    rules.push(json!({
        "id": "write-operator",
        "messages": ["put"],
        "flows": ["ingress"],
        "permission": "allow",
        "key_exprs": [format!("{root}/update/{}", swarm_proto::OPERATOR_ID)],
    }));
    subjects.push(json!({ "id": OPERATOR, "cert_common_names": [OPERATOR] }));
    policies.push(json!({
        "id": OPERATOR,
        "rules": ["read", "send", "write-operator"],
        "subjects": [OPERATOR],
    }));
    for i in 0..agents {
        let name = drone_name(i);
        let write = format!("write-{i}");
        // Its own keys, and under tiles (`--tile-cells`) its states, claims and tick frames in any tile.
        let keys: Vec<String> = [format!("{root}/*/{i}"), format!("{root}/alive/{i}/*")]
            .into_iter()
            .chain(
                swarm_proto::topics::SPATIAL_KINDS
                    .iter()
                    .map(|k| format!("{root}/{k}/*/*/{i}")),
            )
            .collect();
        rules.push(json!({
            "id": write,
            "messages": ["put", "reply", "declare_queryable", "liveliness_token"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": keys,
        }));
        subjects.push(json!({ "id": name, "cert_common_names": [name] }));
        policies.push(json!({ "id": name, "rules": ["read", "send", write], "subjects": [name] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Lets the mission's `routers` forward every member's messages under `root`: a router checks each
/// drone's writes against its credential where the drone attaches (the same rules as above, applied
/// by the router), so what a router hands on was checked at the first hop.
pub fn allow_routers(acl: &mut Value, root: &str, routers: u16) {
    if routers == 0 {
        return;
    }
    let names: Vec<String> = (0..routers).map(router_name).collect();
    let mut add = |key: &str, v: Value| {
        if let Some(list) = acl[key].as_array_mut() {
            list.push(v);
        }
    };
    add(
        "rules",
        json!({
            "id": "forward",
            "messages": ["put", "reply", "declare_queryable", "liveliness_token"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [format!("{root}/**")],
        }),
    );
    add(
        "subjects",
        json!({ "id": "routers", "cert_common_names": names }),
    );
    add(
        "policies",
        json!({ "id": "routers", "rules": ["read", "send", "forward"], "subjects": ["routers"] }),
    );
}

/// The IP address of an endpoint such as `tcp/127.0.0.1:7500` (IP literals only: no name lookups).
pub fn endpoint_ip(e: &str) -> Result<IpAddr> {
    let addr = e
        .split_once('/')
        .map(|(_, a)| a)
        .ok_or_else(|| anyhow!("endpoint {e:?} must look like tcp/127.0.0.1:7500"))?;
    let addr = addr.split(['?', '#']).next().unwrap_or(addr);
    let sock: std::net::SocketAddr = addr.parse().with_context(|| {
        format!("endpoint {e:?} needs an IP literal and a port (no host names)")
    })?;
    Ok(sock.ip())
}

/// How a drone talks to its peers.
#[derive(Clone, Debug)]
pub enum Security {
    /// Plain TCP, no authentication: loopback only unless the user said `--insecure`.
    Open {
        /// The user accepted an open mission on a non-loopback address.
        insecure: bool,
    },
    /// Mutual TLS with these credentials, and the mission's access control when `acl` is set.
    Mutual {
        /// This process's credential.
        creds: Credentials,
        /// Access control for this mission fingerprint (`None`: TLS only, e.g. a test intruder).
        acl: Option<u64>,
    },
}

impl Security {
    /// Checks endpoints against the mode: `tls/` in secure mode; loopback only in open mode unless
    /// `--insecure`, because anyone who can reach an open drone can steer the mission.
    pub fn check_endpoints(&self, endpoints: &[String]) -> Result<()> {
        for e in endpoints {
            let ip = endpoint_ip(e)?;
            match self {
                Security::Mutual { .. } if !e.starts_with("tls/") && !e.starts_with("quic/") => {
                    bail!(
                        "endpoint {e:?}: secure mode (--secure) talks TLS only (tls/ or quic/); write it as tls/{}",
                        e.split_once('/').map_or(e.as_str(), |(_, a)| a)
                    )
                }
                Security::Open { insecure: false } if !ip.is_loopback() => bail!(
                    "refusing to run an open (unauthenticated) mission on {e}: anyone who can reach \
                     this address could inject positions, mark cells as searched or claim every \
                     target. Use --secure DIR (credentials from `swarm-node keys`), or --insecure to \
                     accept the risk"
                ),
                Security::Open { .. } if e.starts_with("tls/") || e.starts_with("quic/") => {
                    bail!("endpoint {e:?} is TLS: give --secure DIR with the mission's credentials")
                }
                _ => {}
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_mode_stays_on_loopback_unless_insecure() {
        let open = Security::Open { insecure: false };
        assert!(open.check_endpoints(&["tcp/127.0.0.1:7500".into()]).is_ok());
        assert!(open.check_endpoints(&["tcp/[::1]:7500".into()]).is_ok());
        let err = open
            .check_endpoints(&["tcp/10.0.0.7:7500".into()])
            .expect_err("non-loopback");
        assert!(err.to_string().contains("--insecure"), "{err}");
        let yes = Security::Open { insecure: true };
        assert!(yes.check_endpoints(&["tcp/10.0.0.7:7500".into()]).is_ok());
        assert!(yes.check_endpoints(&["tls/10.0.0.7:7500".into()]).is_err());
    }

    #[test]
    fn secure_mode_talks_tls_only() {
        let t = tempfile::tempdir().expect("tempdir");
        let dir = t.path().join("k");
        crate::keys::keys(&crate::keys::KeysArgs {
            out: dir.clone(),
            agents: 2,
            days: 1,
            routers: 1,
        })
        .expect("keys");
        let creds = Credentials::load(&dir, Role::Drone(1)).expect("drone 1");
        assert!(Credentials::load(&dir, Role::Router(0)).is_ok());
        assert!(Credentials::load(&dir, Role::Router(1)).is_err());
        assert!(Credentials::load(&dir, Role::Drone(2)).is_err());
        assert!(Credentials::load(&dir, Role::Observer).is_ok());
        assert!(Credentials::load(&dir, Role::Operator).is_ok());
        let s = Security::Mutual {
            creds,
            acl: Some(7),
        };
        assert!(s.check_endpoints(&["tls/10.0.0.7:7500".into()]).is_ok());
        let err = s
            .check_endpoints(&["tcp/127.0.0.1:7500".into()])
            .expect_err("tcp");
        assert!(err.to_string().contains("tls/127.0.0.1:7500"), "{err}");
        let missing = Credentials::load(t.path(), Role::Observer).expect_err("no roster");
        assert!(missing.to_string().contains("swarm-node keys"), "{missing}");
    }

    #[test]
    fn each_drone_writes_only_under_its_own_id() {
        let acl = access_control(0xab, 3);
        let rules = acl["rules"].as_array().expect("rules");
        let write1 = rules
            .iter()
            .find(|r| r["id"] == "write-1")
            .expect("write-1");
        assert_eq!(
            write1["key_exprs"],
            json!([
                "swarm/v6/00000000000000ab/*/1",
                "swarm/v6/00000000000000ab/alive/1/*",
                "swarm/v6/00000000000000ab/state/*/*/1",
                "swarm/v6/00000000000000ab/claim/*/*/1",
                "swarm/v6/00000000000000ab/tick/*/*/1"
            ])
        );
        let observer = acl["policies"]
            .as_array()
            .expect("policies")
            .iter()
            .find(|p| p["id"] == OBSERVER)
            .expect("observer policy");
        assert_eq!(observer["rules"], json!(["read", "send"]));
        let operator = rules
            .iter()
            .find(|r| r["id"] == "write-operator")
            .expect("write-operator");
        assert_eq!(
            operator["key_exprs"],
            json!(["swarm/v6/00000000000000ab/update/65535"])
        );
        assert_eq!(acl["default_permission"], "deny");
        // One rule text for one mission and for a router serving any mission.
        let any = access_control_under(&any_mission_root(), 3);
        let op = |a: &Value| {
            a["rules"]
                .as_array()
                .expect("rules")
                .iter()
                .find(|r| r["id"] == "write-operator")
                .cloned()
        };
        assert_eq!(
            op(&any).expect("operator")["key_exprs"],
            json!(["swarm/v6/*/update/65535"])
        );
        assert_eq!(
            format!("{}/update/{}", topics::root(0xab), swarm_proto::OPERATOR_ID),
            topics::update(0xab)
        );
    }

    #[test]
    fn routers_may_forward_every_members_messages_and_only_routers() {
        let mut acl = access_control(0xab, 2);
        let before = acl.clone();
        allow_routers(&mut acl, &topics::root(0xab), 0);
        assert_eq!(acl, before, "no routers, no rule");
        allow_routers(&mut acl, &topics::root(0xab), 2);
        let subject = acl["subjects"]
            .as_array()
            .expect("subjects")
            .iter()
            .find(|s| s["id"] == "routers")
            .expect("routers subject");
        assert_eq!(
            subject["cert_common_names"],
            json!(["router-0", "router-1"])
        );
        let forward = acl["rules"]
            .as_array()
            .expect("rules")
            .iter()
            .find(|r| r["id"] == "forward")
            .expect("forward rule");
        assert_eq!(
            forward["key_exprs"],
            json!(["swarm/v6/00000000000000ab/**"])
        );
        assert_eq!(forward["flows"], json!(["ingress"]));
    }
}
