//! `swarm-lab delay-queue` (hidden): a real packet delay for `launch --netns` on kernels without
//! sch_netem (`tc ... netem` fails with "Specified qdisc kind is unknown").
//!
//! Inside one drone's namespace an iptables rule hands every packet leaving `eth0` to netfilter queue 0
//! (`-j NFQUEUE --queue-bypass`); this process binds that queue over netlink (the `nfq` crate) and
//! accepts each packet only once it has waited its delay. The packet itself stays in the kernel the whole
//! time (only its metadata comes up here: copy range 0), so TCP sees a link that really is MS ms longer;
//! with jitter, packets leave out of order, as through netem. `--queue-bypass` lets packets through
//! undelayed if this process is gone, so a crashed helper can never cut a drone off.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use nfq::{Queue, Verdict};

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
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// How often the queue is polled: `nfq::Queue` offers no descriptor to wait on, so a non-blocking
/// receive runs every millisecond; a packet's arrival is timed to within that, against delays of tens of ms.
const POLL: Duration = Duration::from_millis(1);

/// Binds the queue, prints `bound` on stdout (the launcher waits for it), then delays every packet.
pub fn delay_queue(a: &DelayQueueArgs) -> Result<()> {
    let q = a.queue;
    let mut queue = Queue::open().context("delay-queue: opening a netfilter netlink socket")?;
    queue
        .bind(q)
        .with_context(|| format!("delay-queue: binding netfilter queue {q}"))?;
    queue
        .set_copy_range(q, 0)
        .and_then(|()| queue.set_queue_max_len(q, 100_000))
        .with_context(|| format!("delay-queue: configuring netfilter queue {q}"))?;
    queue.set_nonblocking(true);
    println!("bound");
    std::io::stdout().flush()?;
    let mut jitter = crate::chaos::filters::Delay::new(a.ms, a.jitter_ms, a.seed, q);
    // Due time and arrival number (keeps equal due times in order) -> the held packet.
    let mut held: BTreeMap<(Instant, u64), nfq::Message> = BTreeMap::new();
    let mut k = 0u64;
    loop {
        let now = Instant::now();
        while let Some(e) = held.first_entry() {
            if e.key().0 > now {
                break;
            }
            let mut msg = e.remove();
            msg.set_verdict(Verdict::Accept);
            queue
                .verdict(msg)
                .context("delay-queue: releasing a packet")?;
        }
        loop {
            match queue.recv() {
                Ok(msg) => {
                    held.insert((Instant::now() + jitter.next_hold(), k), msg);
                    k += 1;
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // The socket buffer overflowed and the kernel dropped notifications: those packets are
                // dropped by the queue (a loss, as a full netem queue would cause); carry on.
                Err(e) if e.raw_os_error() == Some(libc::ENOBUFS) => break,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e).context("delay-queue: receiving from netlink"),
            }
        }
        std::thread::sleep(POLL);
    }
}
