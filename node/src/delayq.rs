//! `swarm-node delay-queue` (hidden): a real packet delay for `launch --netns` on kernels without
//! sch_netem (`tc ... netem` fails with "Specified qdisc kind is unknown").
//!
//! Inside one drone's namespace an iptables rule hands every packet leaving `eth0` to netfilter queue 0
//! (`-j NFQUEUE --queue-bypass`); this process binds that queue over netlink and accepts each packet
//! only once it has waited its delay. The packet itself stays in the kernel the whole time (only its id
//! comes up here, `NFQNL_COPY_META`), so TCP sees a link that really is MS ms longer; with jitter, packets
//! leave out of order, as through netem. `--queue-bypass` lets packets through undelayed if this process
//! is gone, so a crashed helper can never cut a drone off.
//!
//! The netlink messages are built and parsed by hand (a few fixed structs from
//! `linux/netfilter/nfnetlink_queue.h`); the byte layout is unit-tested.

use std::collections::BTreeMap;
use std::io::Write;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use clap::Args;

/// Options of `delay-queue`.
#[derive(Args, Clone, Debug)]
pub struct DelayQueueArgs {
    /// The netfilter queue to bind.
    #[arg(long, default_value_t = 0)]
    pub queue: u16,
    /// Delay of every packet, ms.
    #[arg(long)]
    pub ms: u64,
    /// Plus a seeded 0..=this many ms per packet.
    #[arg(long, default_value_t = 0)]
    pub jitter_ms: u64,
    /// Seed of the jitter.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

const NFNL_SUBSYS_QUEUE: u16 = 3;
const NFQNL_MSG_PACKET: u16 = 0;
const NFQNL_MSG_VERDICT: u16 = 1;
const NFQNL_MSG_CONFIG: u16 = 2;
const NLMSG_ERROR: u16 = 2;
const NLM_F_REQUEST: u16 = 1;
const NLM_F_ACK: u16 = 4;
const NFQA_PACKET_HDR: u16 = 1;
const NFQA_VERDICT_HDR: u16 = 2;
const NFQA_CFG_CMD: u16 = 1;
const NFQA_CFG_PARAMS: u16 = 2;
const NFQA_CFG_QUEUE_MAXLEN: u16 = 3;
const NFQNL_CFG_CMD_BIND: u8 = 1;
const NFQNL_COPY_META: u8 = 1;
const NF_ACCEPT: u32 = 1;

/// One nfnetlink message to the queue subsystem: nlmsghdr, nfgenmsg (queue number big-endian), attributes.
fn message(kind: u16, flags: u16, queue: u16, attrs: &[(u16, Vec<u8>)]) -> Vec<u8> {
    let mut b = vec![0u8; 16];
    b.extend([libc::AF_UNSPEC as u8, 0]); // family, NFNETLINK_V0
    b.extend(queue.to_be_bytes());
    for (t, p) in attrs {
        b.extend(((4 + p.len()) as u16).to_ne_bytes());
        b.extend(t.to_ne_bytes());
        b.extend(p);
        while !b.len().is_multiple_of(4) {
            b.push(0);
        }
    }
    let len = b.len() as u32;
    b[0..4].copy_from_slice(&len.to_ne_bytes());
    b[4..6].copy_from_slice(&((NFNL_SUBSYS_QUEUE << 8) | kind).to_ne_bytes());
    b[6..8].copy_from_slice(&flags.to_ne_bytes());
    b
}

/// The three configuration messages: bind the queue, ids only (no payload), room for many packets.
fn config_messages(queue: u16) -> Vec<Vec<u8>> {
    let f = NLM_F_REQUEST | NLM_F_ACK;
    let cmd = vec![NFQNL_CFG_CMD_BIND, 0, 0, libc::AF_INET as u8];
    let mut params = 0u32.to_be_bytes().to_vec();
    params.push(NFQNL_COPY_META);
    vec![
        message(NFQNL_MSG_CONFIG, f, queue, &[(NFQA_CFG_CMD, cmd)]),
        message(NFQNL_MSG_CONFIG, f, queue, &[(NFQA_CFG_PARAMS, params)]),
        message(
            NFQNL_MSG_CONFIG,
            f,
            queue,
            &[(NFQA_CFG_QUEUE_MAXLEN, 100_000u32.to_be_bytes().to_vec())],
        ),
    ]
}

/// Accept packet `id`.
fn verdict(queue: u16, id: u32) -> Vec<u8> {
    let mut v = NF_ACCEPT.to_be_bytes().to_vec();
    v.extend(id.to_be_bytes());
    message(
        NFQNL_MSG_VERDICT,
        NLM_F_REQUEST,
        queue,
        &[(NFQA_VERDICT_HDR, v)],
    )
}

/// What one received netlink datagram holds: queued packet ids and error codes (0 = an ack).
fn parse(buf: &[u8]) -> (Vec<u32>, Vec<i32>) {
    let (mut ids, mut errors) = (Vec::new(), Vec::new());
    let u16_at = |b: &[u8], o: usize| b.get(o..o + 2).map(|s| u16::from_ne_bytes([s[0], s[1]]));
    let mut off = 0;
    while let Some(h) = buf.get(off..off + 16) {
        let len = u32::from_ne_bytes([h[0], h[1], h[2], h[3]]) as usize;
        let kind = u16::from_ne_bytes([h[4], h[5]]);
        if len < 16 || off + len > buf.len() {
            break;
        }
        let msg = &buf[off..off + len];
        if kind == NLMSG_ERROR {
            if let Some(e) = msg.get(16..20) {
                errors.push(i32::from_ne_bytes([e[0], e[1], e[2], e[3]]));
            }
        } else if kind == (NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET {
            let mut a = 20;
            while let (Some(alen), Some(atype)) = (u16_at(msg, a), u16_at(msg, a + 2)) {
                let alen = alen as usize;
                if alen < 4 || a + alen > msg.len() {
                    break;
                }
                if atype & 0x3fff == NFQA_PACKET_HDR
                    && let Some(p) = msg.get(a + 4..a + 8)
                {
                    ids.push(u32::from_be_bytes([p[0], p[1], p[2], p[3]]));
                }
                a += (alen + 3) & !3;
            }
        }
        off += (len + 3) & !3;
    }
    (ids, errors)
}

fn os_err(what: &str) -> anyhow::Error {
    anyhow::anyhow!("delay-queue: {what}: {}", std::io::Error::last_os_error())
}

fn send(fd: &OwnedFd, m: &[u8]) -> Result<()> {
    // SAFETY: `m` is a valid buffer of `m.len()` bytes; the kernel's address is the default (pid 0).
    let n = unsafe { libc::send(fd.as_raw_fd(), m.as_ptr().cast(), m.len(), 0) };
    if n < 0 {
        return Err(os_err("sending to netlink"));
    }
    Ok(())
}

/// Receives one datagram; `Ok(None)` when nothing is waiting (non-blocking).
fn recv(fd: &OwnedFd, buf: &mut [u8]) -> Result<Option<usize>> {
    // SAFETY: `buf` is writable for `buf.len()` bytes.
    let n = unsafe {
        libc::recv(
            fd.as_raw_fd(),
            buf.as_mut_ptr().cast(),
            buf.len(),
            libc::MSG_DONTWAIT,
        )
    };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        return match e.raw_os_error() {
            Some(libc::EAGAIN) | Some(libc::EINTR) => Ok(None),
            // The socket buffer overflowed and the kernel dropped notifications: those packets are
            // dropped by the queue (a loss, as a full netem queue would cause); carry on.
            Some(libc::ENOBUFS) => Ok(Some(0)),
            _ => Err(anyhow::anyhow!("delay-queue: receiving from netlink: {e}")),
        };
    }
    Ok(Some(n as usize))
}

/// Binds the queue, prints `bound` on stdout (the launcher waits for it), then delays every packet.
pub fn delay_queue(a: &DelayQueueArgs) -> Result<()> {
    // SAFETY: plain socket(2) call; the descriptor is owned right below.
    let raw = unsafe {
        libc::socket(
            libc::AF_NETLINK,
            libc::SOCK_RAW | libc::SOCK_CLOEXEC,
            libc::NETLINK_NETFILTER,
        )
    };
    if raw < 0 {
        return Err(os_err("opening a netfilter netlink socket"));
    }
    // SAFETY: `raw` is a fresh descriptor nobody else owns.
    let fd = unsafe { OwnedFd::from_raw_fd(raw) };
    // SAFETY: sockaddr_nl is plain data; all-zero is a valid value before the fields are set.
    let mut addr: libc::sockaddr_nl = unsafe { std::mem::zeroed() };
    addr.nl_family = libc::AF_NETLINK as u16;
    // SAFETY: `addr` is a valid sockaddr_nl of the given size.
    let r = unsafe {
        libc::bind(
            fd.as_raw_fd(),
            (&addr as *const libc::sockaddr_nl).cast(),
            std::mem::size_of::<libc::sockaddr_nl>() as u32,
        )
    };
    if r < 0 {
        return Err(os_err("binding the netlink socket"));
    }
    let size: libc::c_int = 8 << 20;
    // SAFETY: an int option of the right size. Best effort: a smaller buffer only risks ENOBUFS.
    unsafe {
        libc::setsockopt(
            fd.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUFFORCE,
            (&size as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as u32,
        );
    }
    let mut buf = vec![0u8; 1 << 16];
    for m in config_messages(a.queue) {
        send(&fd, &m)?;
        // Wait for the ack (or the error) of each configuration message.
        let t = Instant::now();
        loop {
            if t.elapsed() > Duration::from_secs(2) {
                bail!("delay-queue: no answer from the kernel to the queue configuration");
            }
            match recv(&fd, &mut buf)? {
                Some(n) if n > 0 => {
                    let (_, errors) = parse(&buf[..n]);
                    if let Some(&e) = errors.first() {
                        if e != 0 {
                            bail!(
                                "delay-queue: binding netfilter queue {}: {}",
                                a.queue,
                                std::io::Error::from_raw_os_error(-e)
                            );
                        }
                        break;
                    }
                }
                _ => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }
    println!("bound");
    std::io::stdout().flush()?;
    let jitter = crate::chaos::Delay::new(a.ms, a.jitter_ms, a.seed, a.queue);
    // Due time and arrival number (keeps equal due times in order) -> packet id.
    let mut held: BTreeMap<(Instant, u64), u32> = BTreeMap::new();
    let mut k = 0u64;
    loop {
        let now = Instant::now();
        while let Some(e) = held.first_entry() {
            if e.key().0 > now {
                break;
            }
            send(&fd, &verdict(a.queue, e.remove()))?;
        }
        let wait_ms = held.keys().next().map_or(1000, |&(due, _)| {
            due.saturating_duration_since(now)
                .as_micros()
                .div_ceil(1000) as i32
        });
        let mut pfd = libc::pollfd {
            fd: fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        unsafe { libc::poll(&mut pfd, 1, wait_ms) };
        while let Some(n) = recv(&fd, &mut buf)? {
            let (ids, _) = parse(&buf[..n]);
            let now = Instant::now();
            for id in ids {
                held.insert((now + jitter.next_hold(), k), id);
                k += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_have_the_nfnetlink_layout() {
        let v = verdict(0, 7);
        assert_eq!(v.len(), 32);
        assert_eq!(u32::from_ne_bytes([v[0], v[1], v[2], v[3]]), 32);
        assert_eq!(u16::from_ne_bytes([v[4], v[5]]), 0x0301);
        assert_eq!(&v[16..20], &[0, 0, 0, 0]);
        assert_eq!(u16::from_ne_bytes([v[20], v[21]]), 12);
        assert_eq!(u16::from_ne_bytes([v[22], v[23]]), NFQA_VERDICT_HDR);
        assert_eq!(&v[24..], &[0, 0, 0, 1, 0, 0, 0, 7]);
        let c = config_messages(3);
        assert_eq!(&c[0][18..20], &[0, 3]);
        // The params attribute (5 bytes) is padded to 4.
        assert_eq!(c[1].len(), 20 + 12);
        assert_eq!(c[1][28], NFQNL_COPY_META);
    }

    #[test]
    fn packet_ids_and_acks_parse_and_junk_is_ignored() {
        // A packet notification: nlmsghdr, nfgenmsg, a hw-address attribute, then the packet header.
        let pkt = message(
            NFQNL_MSG_PACKET,
            0,
            0,
            &[
                (9, vec![1, 2, 3, 4, 5, 6]),
                (NFQA_PACKET_HDR, vec![0, 0, 1, 2, 8, 0, 3]),
            ],
        );
        let mut ack = vec![0u8; 36];
        ack[0..4].copy_from_slice(&36u32.to_ne_bytes());
        ack[4..6].copy_from_slice(&NLMSG_ERROR.to_ne_bytes());
        ack[16..20].copy_from_slice(&(-1i32).to_ne_bytes());
        let mut both = pkt.clone();
        both.extend(&ack);
        assert_eq!(parse(&both), (vec![258], vec![-1]));
        assert_eq!(parse(&pkt[..10]), (vec![], vec![]));
        assert_eq!(parse(&[0xff; 40]), (vec![], vec![]));
    }
}
