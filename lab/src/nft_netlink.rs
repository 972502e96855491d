//! The radio's set elements sent to nftables over netlink, one socket kept open per drone namespace.
//!
//! Spawning `ip netns exec NS nft ...` per change cost a fork, an exec and nft's own cache reads
//! (it lists the generation, tables, chains and sets before every command): 41 ms at the median and
//! 150 ms at the 99th percentile from a state's arrival to its rules (docs/reliability.md, "Radio
//! links within one tick"). Here each namespace's changes go out as one nf_tables batch
//! (`NEWSETELEM` / `DELSETELEM` between `BATCH_BEGIN` and `BATCH_END`, the messages nft itself
//! sends) on a socket opened once inside that namespace, and every message asks for an ack, so a change
//! the kernel refuses is an error naming the namespace and the rule, never a silent loss. The batch is a
//! kernel transaction: all of a namespace's changes apply, or none.
//!
//! The messages are built and the answers parsed by the rust-netlink crates
//! (`netlink-packet-netfilter` for nf_tables' set element and batch messages, `netlink-packet-core`
//! for the netlink header and `NLMSG_ERROR`, `netlink-sys` for the socket); what is ours is entering
//! the namespace, the receive timeout, and matching acks to changes by sequence number.

use std::net::Ipv4Addr;
use std::os::fd::AsRawFd;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use netlink_packet_core::{
    NLM_F_ACK, NLM_F_CREATE, NLM_F_REQUEST, NetlinkBuffer, NetlinkHeader, NetlinkMessage,
    NetlinkPayload,
};
use netlink_packet_netfilter::nftables::{
    DataAttribute, ListAttribute, NfTablesMessage, SetElementAttribute, SetElementList,
    SetElementMessage,
};
use netlink_packet_netfilter::none::ControlMessage;
use netlink_packet_netfilter::{
    NetfilterHeader, NetfilterMessage, NetfilterMessageInner, NetfilterProtoFamily,
    NetfilterSubsystem,
};
use netlink_sys::{Socket, protocols::NETLINK_NETFILTER};

/// One set element change: `true` adds `addr` to the set (cuts the link), `false` deletes it.
pub type Change = (bool, Ipv4Addr);

/// How long a batch may wait for its acks before it is an error (the kernel answers in microseconds;
/// this only turns a lost answer into an error instead of a hang).
const ACK_TIMEOUT: Duration = Duration::from_secs(5);

/// A netlink socket to nftables inside one network namespace, and the set it edits there.
pub struct NsSet {
    ns: String,
    table: String,
    set: String,
    socket: Socket,
    seq: u32,
}

impl NsSet {
    /// Opens a socket in namespace `ns` (`/run/netns/<ns>`, as `ip netns add` makes it) for the set
    /// `set` of the `inet` table `table`. The socket keeps that namespace after the thread that opened
    /// it ends, so the caller's own namespace never changes.
    pub fn open(ns: &str, table: &str, set: &str) -> Result<Self> {
        let path = format!("/run/netns/{ns}");
        let socket = std::thread::scope(|s| s.spawn(|| socket_in(&path)).join())
            .map_err(|_| anyhow::anyhow!("the thread opening a netlink socket in {ns} panicked"))?
            .with_context(|| format!("a netlink socket to nftables in namespace {ns}"))?;
        Ok(NsSet {
            ns: ns.into(),
            table: table.into(),
            set: set.into(),
            socket,
            seq: 1,
        })
    }

    /// Sends `changes` as one batch, in order, without waiting for the kernel's answer (see
    /// [`NsSet::acks`]): the sequence numbers of its messages, first and count.
    pub fn send(&mut self, changes: &[Change]) -> Result<Sent> {
        let first = self.seq;
        let msg = batch(first, &self.table, &self.set, changes);
        self.seq = self.seq.wrapping_add(changes.len() as u32 + 2);
        match self.socket.send(&msg, 0) {
            Ok(n) if n == msg.len() => {}
            Ok(n) => bail!(
                "sending nftables changes to namespace {}: {n} of {} bytes sent",
                self.ns,
                msg.len()
            ),
            Err(e) => bail!("sending nftables changes to namespace {}: {e}", self.ns),
        }
        Ok(Sent {
            first: first.wrapping_add(1),
            changes: changes.to_vec(),
        })
    }

    /// Waits for the ack of every change of `sent`; the first one the kernel refused is an error that
    /// names the namespace and the rule (`add element inet swarm_radio cut { 10.201.0.12 }`).
    pub fn acks(&mut self, sent: &Sent) -> Result<()> {
        let mut pending = vec![true; sent.changes.len()];
        let mut buf = Vec::with_capacity(65536);
        while pending.iter().any(|&p| p) {
            buf.clear();
            if let Err(e) = self.socket.recv(&mut buf, 0) {
                bail!(
                    "waiting for nftables in namespace {} to apply {} change(s): {e}",
                    self.ns,
                    pending.len()
                );
            }
            for (seq, err) in errors(&buf) {
                let Some(k) = seq.checked_sub(sent.first).map(|k| k as usize) else {
                    continue;
                };
                if k >= pending.len() {
                    continue;
                }
                pending[k] = false;
                if err != 0 {
                    let (add, addr) = sent.changes[k];
                    let verb = if add { "add" } else { "delete" };
                    bail!(
                        "nftables in namespace {} refused `{verb} element inet {} {} {{ {addr} }}`: {}",
                        self.ns,
                        self.table,
                        self.set,
                        std::io::Error::from_raw_os_error(-err)
                    );
                }
            }
        }
        Ok(())
    }
}

/// A batch sent and not yet acknowledged: its first change's sequence number and its changes.
pub struct Sent {
    first: u32,
    changes: Vec<Change>,
}

/// Enters the namespace at `path` (this thread only) and opens a netfilter netlink socket there.
fn socket_in(path: &str) -> std::io::Result<Socket> {
    let ns = std::fs::File::open(path)?;
    // SAFETY: a plain syscall on a descriptor we own; setns changes only this (short-lived) thread.
    if unsafe { libc::setns(ns.as_raw_fd(), libc::CLONE_NEWNET) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    let socket = Socket::new(NETLINK_NETFILTER)?;
    let tv = libc::timeval {
        tv_sec: ACK_TIMEOUT.as_secs() as libc::time_t,
        tv_usec: 0,
    };
    // SAFETY: `tv` is a live timeval of the size given; the socket is ours and open. (netlink-sys has
    // no receive timeout of its own.)
    let r = unsafe {
        libc::setsockopt(
            socket.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVTIMEO,
            (&tv as *const libc::timeval).cast(),
            std::mem::size_of::<libc::timeval>() as libc::socklen_t,
        )
    };
    if r != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(socket)
}

/// The bytes of one nf_tables batch: `BATCH_BEGIN` (sequence `seq`), one set element message per
/// change (`seq + 1`...), each asking for an ack, and `BATCH_END`.
pub fn batch(seq: u32, table: &str, set: &str, changes: &[Change]) -> Vec<u8> {
    // The batch messages carry the subsystem they are for in the nfgenmsg's res_id.
    let nftables = u8::from(NetfilterSubsystem::NfTables).into();
    let control = |m| {
        let header = NetfilterHeader::new(NetfilterProtoFamily::Unspec, 0, nftables);
        NetfilterMessage::new(header, NetfilterMessageInner::None(m))
    };
    let mut out = Vec::new();
    push(
        &mut out,
        seq,
        NLM_F_REQUEST,
        control(ControlMessage::BatchBegin),
    );
    for (k, &(add, addr)) in changes.iter().enumerate() {
        let element = SetElementMessage {
            attributes: vec![
                SetElementList::Table(table.into()),
                SetElementList::Set(set.into()),
                SetElementList::Elements(vec![ListAttribute::Element(vec![
                    SetElementAttribute::Key(DataAttribute::Value(addr.octets().to_vec())),
                ])]),
            ],
        };
        let (m, flags) = if add {
            (
                NfTablesMessage::NewSetElement(element),
                NLM_F_REQUEST | NLM_F_CREATE | NLM_F_ACK,
            )
        } else {
            (
                NfTablesMessage::DeleteSetElement(element),
                NLM_F_REQUEST | NLM_F_ACK,
            )
        };
        let header = NetfilterHeader::new(NetfilterProtoFamily::Inet, 0, 0);
        let s = seq.wrapping_add(k as u32 + 1);
        push(&mut out, s, flags, NetfilterMessage::new(header, m));
    }
    let end = seq.wrapping_add(changes.len() as u32 + 1);
    push(
        &mut out,
        end,
        NLM_F_REQUEST,
        control(ControlMessage::BatchEnd),
    );
    out
}

/// Appends `m` as one netlink message (port 0: the kernel) with `seq` and `flags`, padded to 4 bytes.
fn push(out: &mut Vec<u8>, seq: u32, flags: u16, m: NetfilterMessage) {
    let mut header = NetlinkHeader::default();
    header.flags = flags;
    header.sequence_number = seq;
    let mut m = NetlinkMessage::new(header, NetlinkPayload::InnerMessage(m));
    // Sets the header's length and type (subsystem << 8 | message) from the payload.
    m.finalize();
    let at = out.len();
    out.resize(at + m.buffer_len(), 0);
    m.serialize(&mut out[at..]);
    out.resize(out.len().next_multiple_of(4), 0);
}

/// The (sequence, error) of every `NLMSG_ERROR` message in `buf` (error 0 is an ack, else -errno).
/// A truncated message ends the parse; a message that does not parse is skipped.
fn errors(buf: &[u8]) -> Vec<(u32, i32)> {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(rest) = buf.get(at..) {
        let Ok(len) = NetlinkBuffer::new_checked(rest).map(|b| b.length() as usize) else {
            break;
        };
        if let Ok(m) = NetlinkMessage::<NetfilterMessage>::deserialize(&rest[..len])
            && let NetlinkPayload::Error(e) = m.payload
        {
            out.push((m.header.sequence_number, e.raw_code()));
        }
        at += len.next_multiple_of(4);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use netlink_packet_core::NLMSG_ERROR;

    /// The element message as `nft --debug=mnl 'add element inet swarm_radio cut { 10.201.0.13 }'`
    /// (nftables 1.0.6) prints it, less its `SET_ID` attribute (nft adds it for sets made in the same
    /// batch; ours exists).
    #[test]
    fn a_batch_is_the_messages_nft_sends() {
        let b = batch(
            7,
            "swarm_radio",
            "cut",
            &[(true, Ipv4Addr::new(10, 201, 0, 13))],
        );
        assert_eq!(b.len(), 20 + 64 + 20);
        let begin = &b[..20];
        assert_eq!(u32::from_ne_bytes(begin[..4].try_into().expect("4")), 20);
        assert_eq!(u16::from_ne_bytes([begin[4], begin[5]]), 16);
        assert_eq!(&begin[16..], &[0, 0, 0, 10]);
        let m = &b[20..84];
        assert_eq!(u32::from_ne_bytes(m[..4].try_into().expect("4")), 64);
        assert_eq!(u16::from_ne_bytes([m[4], m[5]]), 2572);
        assert_eq!(u16::from_ne_bytes([m[6], m[7]]), 0x405);
        assert_eq!(u32::from_ne_bytes(m[8..12].try_into().expect("4")), 8);
        assert_eq!(&m[16..20], &[1, 0, 0, 0]);
        let attrs = &m[20..];
        let word = |i: usize| u16::from_ne_bytes([attrs[i], attrs[i + 1]]);
        assert_eq!((word(0), word(2)), (16, 1));
        assert_eq!(&attrs[4..16], b"swarm_radio\0");
        assert_eq!((word(16), word(18)), (8, 2));
        assert_eq!(&attrs[20..24], b"cut\0");
        assert_eq!((word(24), word(26)), (20, 0x8003));
        assert_eq!((word(28), word(30)), (16, 0x8001));
        assert_eq!((word(32), word(34)), (12, 0x8001));
        assert_eq!((word(36), word(38)), (8, 1));
        assert_eq!(&attrs[40..44], &[10, 201, 0, 13]);
        let end = &b[84..];
        assert_eq!(u16::from_ne_bytes([end[4], end[5]]), 17);
        assert_eq!(u32::from_ne_bytes(end[8..12].try_into().expect("4")), 9);
    }

    #[test]
    fn a_delete_asks_for_an_ack_and_no_create() {
        let b = batch(1, "t", "s", &[(false, Ipv4Addr::new(10, 201, 0, 10))]);
        assert_eq!(u16::from_ne_bytes([b[24], b[25]]), 2574);
        assert_eq!(
            u16::from_ne_bytes([b[26], b[27]]),
            NLM_F_REQUEST | NLM_F_ACK
        );
    }

    #[test]
    fn acks_and_errors_are_read_by_sequence() {
        let mut buf = Vec::new();
        for (seq, err) in [(5u32, 0i32), (6, -2)] {
            buf.extend_from_slice(&36u32.to_ne_bytes());
            buf.extend_from_slice(&NLMSG_ERROR.to_ne_bytes());
            buf.extend_from_slice(&0u16.to_ne_bytes());
            buf.extend_from_slice(&seq.to_ne_bytes());
            buf.extend_from_slice(&0u32.to_ne_bytes());
            buf.extend_from_slice(&err.to_ne_bytes());
            buf.extend_from_slice(&[0; 16]);
        }
        assert_eq!(errors(&buf), vec![(5, 0), (6, -2)]);
        assert_eq!(
            errors(&buf[..50]),
            vec![(5, 0)],
            "a truncated message ends the parse"
        );
    }
}
