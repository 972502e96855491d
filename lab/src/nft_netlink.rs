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

use std::net::Ipv4Addr;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::Duration;

use anyhow::{Context, Result, bail};

/// One set element change: `true` adds `addr` to the set (cuts the link), `false` deletes it.
pub type Change = (bool, Ipv4Addr);

const NFNL_SUBSYS_NFTABLES: u16 = 10;
const NFT_MSG_NEWSETELEM: u16 = 12;
const NFT_MSG_DELSETELEM: u16 = 14;
const NFNL_MSG_BATCH_BEGIN: u16 = 16;
const NFNL_MSG_BATCH_END: u16 = 17;
const NLMSG_ERROR: u16 = 2;
const NLM_F_REQUEST: u16 = 0x1;
const NLM_F_ACK: u16 = 0x4;
const NLM_F_CREATE: u16 = 0x400;
const NLA_F_NESTED: u16 = 0x8000;
const NFPROTO_INET: u8 = 1;
const NFTA_SET_ELEM_LIST_TABLE: u16 = 1;
const NFTA_SET_ELEM_LIST_SET: u16 = 2;
const NFTA_SET_ELEM_LIST_ELEMENTS: u16 = 3;
const NFTA_LIST_ELEM: u16 = 1;
const NFTA_SET_ELEM_KEY: u16 = 1;
const NFTA_DATA_VALUE: u16 = 1;
/// How long a batch may wait for its acks before it is an error (the kernel answers in microseconds;
/// this only turns a lost answer into an error instead of a hang).
const ACK_TIMEOUT: Duration = Duration::from_secs(5);

/// A netlink socket to nftables inside one network namespace, and the set it edits there.
pub struct NsSet {
    ns: String,
    table: String,
    set: String,
    fd: OwnedFd,
    seq: u32,
}

impl NsSet {
    /// Opens a socket in namespace `ns` (`/run/netns/<ns>`, as `ip netns add` makes it) for the set
    /// `set` of the `inet` table `table`. The socket keeps that namespace after the thread that opened
    /// it ends, so the caller's own namespace never changes.
    pub fn open(ns: &str, table: &str, set: &str) -> Result<Self> {
        let path = format!("/run/netns/{ns}");
        let fd = std::thread::scope(|s| s.spawn(|| socket_in(&path)).join())
            .map_err(|_| anyhow::anyhow!("the thread opening a netlink socket in {ns} panicked"))?
            .with_context(|| format!("a netlink socket to nftables in namespace {ns}"))?;
        Ok(NsSet {
            ns: ns.into(),
            table: table.into(),
            set: set.into(),
            fd,
            seq: 1,
        })
    }

    /// Sends `changes` as one batch, in order, without waiting for the kernel's answer (see
    /// [`NsSet::acks`]): the sequence numbers of its messages, first and count.
    pub fn send(&mut self, changes: &[Change]) -> Result<Sent> {
        let first = self.seq;
        let msg = batch(first, &self.table, &self.set, changes);
        self.seq = self.seq.wrapping_add(changes.len() as u32 + 2);
        // SAFETY: `msg` is a live buffer of `msg.len()` bytes; the socket is ours and open.
        let n = unsafe { libc::send(self.fd.as_raw_fd(), msg.as_ptr().cast(), msg.len(), 0) };
        if n < 0 || n as usize != msg.len() {
            let e = std::io::Error::last_os_error();
            bail!("sending nftables changes to namespace {}: {e}", self.ns);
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
        let mut buf = vec![0u8; 65536];
        while pending.iter().any(|&p| p) {
            // SAFETY: `buf` is a live buffer of `buf.len()` bytes; the socket is ours and open.
            let n =
                unsafe { libc::recv(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len(), 0) };
            if n < 0 {
                let e = std::io::Error::last_os_error();
                bail!(
                    "waiting for nftables in namespace {} to apply {} change(s): {e}",
                    self.ns,
                    pending.len()
                );
            }
            for (seq, err) in errors(&buf[..n as usize]) {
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
fn socket_in(path: &str) -> std::io::Result<OwnedFd> {
    let ns = std::fs::File::open(path)?;
    // SAFETY: plain syscalls on a descriptor we own; setns changes only this (short-lived) thread.
    unsafe {
        if libc::setns(ns.as_raw_fd(), libc::CLONE_NEWNET) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let fd = libc::socket(
            libc::AF_NETLINK,
            libc::SOCK_RAW | libc::SOCK_CLOEXEC,
            libc::NETLINK_NETFILTER,
        );
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let fd = OwnedFd::from_raw_fd(fd);
        let tv = libc::timeval {
            tv_sec: ACK_TIMEOUT.as_secs() as libc::time_t,
            tv_usec: 0,
        };
        let r = libc::setsockopt(
            fd.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVTIMEO,
            (&tv as *const libc::timeval).cast(),
            std::mem::size_of::<libc::timeval>() as libc::socklen_t,
        );
        if r != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(fd)
    }
}

/// The bytes of one nf_tables batch: `BATCH_BEGIN` (sequence `seq`), one set element message per
/// change (`seq + 1`...), each asking for an ack, and `BATCH_END`.
pub fn batch(seq: u32, table: &str, set: &str, changes: &[Change]) -> Vec<u8> {
    let mut out = Vec::new();
    // The batch messages carry the subsystem in the nfgenmsg's res_id, big-endian.
    message(
        &mut out,
        NFNL_MSG_BATCH_BEGIN,
        NLM_F_REQUEST,
        seq,
        0,
        NFNL_SUBSYS_NFTABLES,
        &[],
    );
    for (k, &(add, addr)) in changes.iter().enumerate() {
        let (kind, flags) = if add {
            (NFT_MSG_NEWSETELEM, NLM_F_REQUEST | NLM_F_CREATE | NLM_F_ACK)
        } else {
            (NFT_MSG_DELSETELEM, NLM_F_REQUEST | NLM_F_ACK)
        };
        let mut attrs = Vec::new();
        attr(&mut attrs, NFTA_SET_ELEM_LIST_TABLE, &c_string(table));
        attr(&mut attrs, NFTA_SET_ELEM_LIST_SET, &c_string(set));
        let mut value = Vec::new();
        attr(&mut value, NFTA_DATA_VALUE, &addr.octets());
        let mut key = Vec::new();
        attr(&mut key, NFTA_SET_ELEM_KEY | NLA_F_NESTED, &value);
        let mut elem = Vec::new();
        attr(&mut elem, NFTA_LIST_ELEM | NLA_F_NESTED, &key);
        attr(
            &mut attrs,
            NFTA_SET_ELEM_LIST_ELEMENTS | NLA_F_NESTED,
            &elem,
        );
        let kind = (NFNL_SUBSYS_NFTABLES << 8) | kind;
        let s = seq.wrapping_add(k as u32 + 1);
        message(&mut out, kind, flags, s, NFPROTO_INET, 0, &attrs);
    }
    let end = seq.wrapping_add(changes.len() as u32 + 1);
    message(
        &mut out,
        NFNL_MSG_BATCH_END,
        NLM_F_REQUEST,
        end,
        0,
        NFNL_SUBSYS_NFTABLES,
        &[],
    );
    out
}

fn c_string(s: &str) -> Vec<u8> {
    let mut b = s.as_bytes().to_vec();
    b.push(0);
    b
}

/// One netlink message: `nlmsghdr` (length, type, flags, sequence, port 0), `nfgenmsg` (family,
/// version 0, res_id), then the attributes.
fn message(
    out: &mut Vec<u8>,
    kind: u16,
    flags: u16,
    seq: u32,
    family: u8,
    res_id: u16,
    attrs: &[u8],
) {
    let len = 16 + 4 + attrs.len();
    out.extend_from_slice(&(len as u32).to_ne_bytes());
    out.extend_from_slice(&kind.to_ne_bytes());
    out.extend_from_slice(&flags.to_ne_bytes());
    out.extend_from_slice(&seq.to_ne_bytes());
    out.extend_from_slice(&0u32.to_ne_bytes());
    out.push(family);
    out.push(0);
    out.extend_from_slice(&res_id.to_be_bytes());
    out.extend_from_slice(attrs);
}

/// One attribute (length, type, payload), padded to 4 bytes.
fn attr(out: &mut Vec<u8>, kind: u16, payload: &[u8]) {
    out.extend_from_slice(&((4 + payload.len()) as u16).to_ne_bytes());
    out.extend_from_slice(&kind.to_ne_bytes());
    out.extend_from_slice(payload);
    out.resize(out.len().next_multiple_of(4), 0);
}

/// The (sequence, error) of every `NLMSG_ERROR` message in `buf` (error 0 is an ack, else -errno).
/// A truncated message ends the parse.
fn errors(buf: &[u8]) -> Vec<(u32, i32)> {
    let u32_at = |i: usize| {
        buf.get(i..i + 4)
            .map(|b| u32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
    };
    let mut out = Vec::new();
    let mut at = 0;
    while let (Some(len), Some(kind), Some(seq)) =
        (u32_at(at), buf.get(at + 4..at + 6), u32_at(at + 8))
    {
        let len = len as usize;
        if len < 16 || at + len > buf.len() {
            break;
        }
        if u16::from_ne_bytes([kind[0], kind[1]]) == NLMSG_ERROR
            && let Some(err) = u32_at(at + 16)
        {
            out.push((seq, err as i32));
        }
        at += len.next_multiple_of(4);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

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
