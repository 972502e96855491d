//! The lab around the drones: everything that starts, stresses, attacks and measures a swarm, and
//! nothing a flying drone needs (that is the `node` library).
//!
//! - [`launch`]: start N drone processes on loopback or in network namespaces, watch, summarize.
//! - [`chaos`]: the `--chaos` spec, the director that applies it, the in-drone fault filters.
//! - [`drone`]: `swarm-lab drone`, the drone library with the lab's filters in its fault seam.
//! - [`netns`] and [`delay_queue`]: real kernel faults on the drones' links; [`radio_links`]: links
//!   that follow radio range, set in the kernel over netlink by [`nft_netlink`].
//! - [`inject`]: an intruder publishing bad or forged input.
//! - [`flood`]: an attacker exhausting resources (idle connections, oversized payloads).
//! - [`bench`]: the runtime's measurements; [`summary`]: the swarm summary.

pub mod bench;
pub mod chaos;
pub mod delay_queue;
pub mod drone;
pub mod field;
pub mod flood;
pub mod inject;
pub mod launch;
pub mod netns;
pub mod nft_netlink;
pub mod radio_links;
pub mod summary;
