//! The wall-clock durations a drone derives from its tick: the claim lease (also zenoh's link lease)
//! and the start barrier's wait. One rule, used by `swarm-node run`'s defaults, by the routers and by
//! every launcher (`swarm-lab launch`, the bench, the multi-process tests), so both ends of a link and
//! every drone of a mission agree.
//!
//! The 1000 ms lease and the 10 s wait were tuned for 50-500 ms ticks: at 50 ms a peer lapses after 20
//! missed states, at 500 ms after 2, and past 1000 ms a drone would lapse between two of its own states
//! (its next state is due after the lease ran out), so every claim lapsed and was re-made each tick.
//! A lease of [`LEASE_TICKS`] ticks keeps the margin at slow ticks; the floor keeps fast ticks as they
//! were measured (docs/reliability.md).

/// The shortest claim lease, ms: what every tick up to `MIN_LEASE_MS / LEASE_TICKS` ms gets.
pub const MIN_LEASE_MS: u64 = 1000;

/// A peer lapses only once this many of its ticks passed without a word from it: two states missed in
/// a row, and most of a third tick of lateness (a loaded machine runs ticks late).
pub const LEASE_TICKS: u64 = 3;

/// The shortest start-barrier wait, ms (`swarm-node run --wait-ms`'s old default).
pub const MIN_WAIT_MS: u64 = 10_000;

/// The barrier's two phases (every peer's state heard, every peer ready) each take a tick or two of
/// states; this many ticks leaves room for a few rounds of both.
pub const WAIT_TICKS: u64 = 10;

/// The claim lease for `tick_ms`-ms ticks, ms: [`LEASE_TICKS`] ticks, at least [`MIN_LEASE_MS`].
pub fn lease_ms(tick_ms: u64) -> u64 {
    tick_ms.saturating_mul(LEASE_TICKS).max(MIN_LEASE_MS)
}

/// The start barrier's longest wait for `tick_ms`-ms ticks, ms: [`WAIT_TICKS`] ticks, at least
/// [`MIN_WAIT_MS`].
pub fn wait_ms(tick_ms: u64) -> u64 {
    tick_ms.saturating_mul(WAIT_TICKS).max(MIN_WAIT_MS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_ticks_keep_the_measured_lease_and_slow_ones_get_three_ticks() {
        for tick in [1, 50, 100, 300, 333] {
            assert_eq!(lease_ms(tick), 1000, "tick {tick}");
            assert_eq!(wait_ms(tick), 10_000, "tick {tick}");
        }
        assert_eq!(lease_ms(500), 1500);
        assert_eq!(lease_ms(1000), 3000);
        assert_eq!(lease_ms(3000), 9000);
        assert_eq!(wait_ms(3000), 30_000);
        for tick in [
            1,
            50,
            334,
            500,
            999,
            1000,
            2000,
            3000,
            super::super::args::MAX_MS,
        ] {
            // A peer is never presumed gone for missing one state, whatever the tick; the barrier
            // outwaits a lease.
            assert!(lease_ms(tick) > 2 * tick, "tick {tick}");
            assert!(wait_ms(tick) > 3 * lease_ms(tick), "tick {tick}");
        }
        assert_eq!(lease_ms(u64::MAX), u64::MAX);
    }
}
