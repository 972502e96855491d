//! Chaos: faults the launcher injects into a swarm on purpose, to show that nothing is lost.
//!
//! `swarm-lab launch --agents 8 --chaos 'kill:2@10,stop:1@8-20,restart:1@18,partition:0-3|4-7@12-24,loss:10%'`
//!
//! - `kill:N@R`: at round R, `kill -9` N live drones (chosen with the seeded generator).
//! - `stop:N@A-B`: at round A, SIGSTOP N live drones; SIGCONT them at round B.
//! - `restart:N@R`: at round R, start N killed drones again under the same id (a new incarnation, which
//!   joins the mission under way from its peers' snapshots).
//! - `partition:G|G@A-B`: from round A to round B, drones of one group (ids, `0-3` or `0,2,5`) ignore every
//!   message from the other group. Simulated at the receiver: each node drops those samples itself.
//! - `loss:P%`: each node drops P% of the data samples it receives (seeded, at the receiver).
//! - `delay:MS` or `delay:MS~JITTER`: each received sample is held MS ms (plus a seeded 0..=JITTER ms)
//!   before the core sees it, so samples also reorder.
//!
//! The process faults (kill, stop, restart) are real signals to real processes, sent by the launcher
//! ([`director`]). Without `--netns`, partition, loss and delay are applied inside the receiving drone,
//! not in the kernel's network stack: the launcher then starts `swarm-lab drone`, the drone library
//! with the lab's [`filters`] in its fault seam. The links stay up, so zenoh's liveliness tokens stay
//! too and peers are presumed gone by the lease alone. With `launch --netns` (`crate::netns`) the
//! kernel applies them to the drones' own links.
//!
//! A spec is checked against the swarm before any drone starts ([`Chaos::check`]); faults still due when
//! the mission has ended are not applied, and the summary lists them.
//!
//! - [`spec`]: the `--chaos` spec.
//! - [`director`]: applies the process faults (and the kernel's partitions) at their rounds; sums up.
//! - [`filters`]: the in-drone faults and the lab's instrumentation, behind the drone's fault seam.

pub mod director;
pub mod filters;
pub mod spec;

pub use spec::{Chaos, Fault};
