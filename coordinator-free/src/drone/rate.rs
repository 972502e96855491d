//! Per-sender rate limits: a token bucket per drone id, refilled by the receiver's clock (`now`).
//!
//! An honest drone sends a handful of messages per tick (state, delta, claim or release, reached, every
//! few ticks a digest; a done drone a snapshot and a state), so a few tens per tick at most once the
//! network duplicates some and a delay queues a few ticks' worth. A hung receiver reads everything its
//! peers sent meanwhile at once, but its buckets refilled while it was hung. The numbers below leave an
//! order of magnitude over honest traffic at a 10 ms tick and allow a burst of a thousand, so honest
//! drones never meet them, while one id (a stolen credential, or in open mode anyone naming it) cannot
//! make a receiver handle more than about a thousand of its messages a second.

/// Messages one sender may have in store: the largest burst it can send at once.
pub const RATE_BURST: u64 = 1024;

/// Messages a sender's budget regains per millisecond of the receiver's clock (1000 a second).
pub const RATE_PER_MS: u64 = 1;

/// One sender's bucket.
#[derive(Clone, Copy, Debug)]
struct Bucket {
    tokens: u64,
    at: u64,
}

/// The buckets of the mission's drones (ids `0..agents`; other ids are refused before they get here).
#[derive(Clone, Debug)]
pub(super) struct RateLimits {
    buckets: Vec<Option<Bucket>>,
}

impl RateLimits {
    /// Buckets for `agents` drone ids, each full on first use.
    pub(super) fn new(agents: usize) -> Self {
        RateLimits {
            buckets: vec![None; agents],
        }
    }

    /// Spends one token of `id`'s bucket at `now`; `false` when it is empty (or the id unknown).
    pub(super) fn spend(&mut self, id: usize, now: u64) -> bool {
        let Some(slot) = self.buckets.get_mut(id) else {
            return false;
        };
        let b = slot.get_or_insert(Bucket {
            tokens: RATE_BURST,
            at: now,
        });
        // A clock that goes back (a test replaying times) refills nothing and takes nothing.
        let regained = now.saturating_sub(b.at).saturating_mul(RATE_PER_MS);
        b.tokens = b.tokens.saturating_add(regained).min(RATE_BURST);
        b.at = b.at.max(now);
        if b.tokens == 0 {
            return false;
        }
        b.tokens -= 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bucket_holds_a_burst_and_refills_with_time() {
        let mut r = RateLimits::new(2);
        let spent = (0..RATE_BURST + 10).filter(|_| r.spend(1, 50)).count() as u64;
        assert_eq!(spent, RATE_BURST);
        assert!(r.spend(0, 50), "another sender has its own bucket");
        assert!(!r.spend(1, 50));
        assert!(r.spend(1, 51), "one millisecond later, one more");
        assert!(!r.spend(1, 51));
        assert!(!r.spend(7, 51), "an id outside the mission has no bucket");
        let refilled = (0..RATE_BURST + 10).filter(|_| r.spend(1, 10_000)).count() as u64;
        assert_eq!(
            refilled, RATE_BURST,
            "the bucket never holds more than the burst"
        );
    }
}
