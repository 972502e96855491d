//! The detection model (docs/model.md "Detection"): one pass over a cell finds a survivor there with
//! probability P, the probability of detection (POD).
//!
//! After `k` passes that missed, Bayes' rule leaves the cell `prior * (1 - P)^k` of its prior probability
//! (unnormalised: the renormalising constant is the same for every cell, so no choice depends on it).
//! The `k`-th pass detects with probability `prior * P * (1 - P)^(k - 1)`, so the probability of success
//! after `k` passes is `prior * (1 - (1 - P)^k)`. P = 1 is the original model: one pass clears a cell,
//! and every function here then follows today's rule ([`crate::round::cell_value`]) exactly.

use std::str::FromStr;

use thiserror::Error;

use crate::round;

/// A probability of detection outside (0, 1].
#[derive(Debug, Error, PartialEq)]
#[error("the probability of detection must lie in (0, 1] (got {0})")]
pub struct PodError(pub f32);

/// The probability that one pass over the survivor's cell detects them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    pod: f32,
}

impl Default for Detection {
    /// Certain detection, the original model.
    fn default() -> Self {
        Detection::CERTAIN
    }
}

impl Detection {
    /// P = 1: one pass clears a cell.
    pub const CERTAIN: Detection = Detection { pod: 1.0 };

    /// A detection model with probability `pod` in (0, 1].
    pub fn new(pod: f32) -> Result<Self, PodError> {
        if pod.is_finite() && pod > 0.0 && pod <= 1.0 {
            Ok(Detection { pod })
        } else {
            Err(PodError(pod))
        }
    }

    /// The probability of detection P.
    pub fn pod(self) -> f32 {
        self.pod
    }

    /// Whether one pass clears a cell (P = 1, the original model).
    pub fn is_certain(self) -> bool {
        self.pod == 1.0
    }

    /// What is left of a cell's `prior` after `passes` passes that missed: `prior * (1 - P)^passes`.
    pub fn remaining(self, prior: f32, passes: u32) -> f32 {
        if passes == 0 {
            return prior;
        }
        if self.is_certain() {
            return 0.0;
        }
        prior * (1.0 - self.pod).powi(passes.min(i32::MAX as u32) as i32)
    }

    /// The probability the `pass`-th pass (1-based) over a cell of `prior` detects: `prior * P *
    /// (1 - P)^(pass - 1)`. Summed over passes 1..=k it is `prior * (1 - (1 - P)^k)`.
    pub fn pass_gain(self, prior: f64, pass: u32) -> f64 {
        if pass == 0 {
            return 0.0;
        }
        if self.is_certain() {
            return if pass == 1 { prior } else { 0.0 };
        }
        let p = self.pod as f64;
        prior * p * (1.0 - p).powi((pass - 1).min(i32::MAX as u32) as i32)
    }

    /// The share of a cell's prior its first `passes` passes detect: `1 - (1 - P)^passes`.
    pub fn detected_share(self, passes: u32) -> f64 {
        if passes == 0 {
            return 0.0;
        }
        if self.is_certain() {
            return 1.0;
        }
        1.0 - (1.0 - self.pod as f64).powi(passes.min(i32::MAX as u32) as i32)
    }

    /// A cell's value as the policy and the battery read it. At P = 1 (and on cells of no prior) it is
    /// the reward rule [`round::cell_value`]; otherwise it is the cell's remaining probability, which
    /// stays positive, so a cell searched before is still worth a later pass. (Showing a searched cell
    /// as positive only while half, or a fifth, of its prior is left measured slower: docs/benchmarks.md,
    /// "Imperfect detection".)
    pub fn cell_value(self, weight: f32, visits: u32) -> f32 {
        if self.is_certain() || weight <= 0.0 {
            round::cell_value(weight, visits)
        } else {
            self.remaining(weight, visits)
        }
    }

    /// Whether a cell of `weight` may be claimed after `passes` passes: at P = 1 only an unsearched cell
    /// of positive weight; otherwise any cell of positive weight (the claim score, remaining probability
    /// over distance, decides whether another pass is the best use of a drone's moves).
    pub fn claimable(self, weight: f32, passes: u32) -> bool {
        weight > 0.0 && (passes == 0 || !self.is_certain())
    }
}

impl FromStr for Detection {
    type Err = String;

    /// Parses a number in (0, 1].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let p: f32 = s
            .trim()
            .parse()
            .map_err(|e| format!("POD must be a number in (0, 1]: {e}"))?;
        Detection::new(p).map_err(|e| e.to_string())
    }
}

impl std::fmt::Display for Detection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.pod)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn certain_detection_is_the_reward_rule() {
        let d = Detection::CERTAIN;
        for (w, v) in [(3.0, 0), (3.0, 1), (3.0, 4), (0.0, 0), (0.0, 2)] {
            assert_eq!(d.cell_value(w, v), round::cell_value(w, v));
        }
        assert_eq!(d.remaining(3.0, 1), 0.0);
        assert_eq!(d.pass_gain(3.0, 1), 3.0);
        assert_eq!(d.pass_gain(3.0, 2), 0.0);
        assert!(d.claimable(1.0, 0) && !d.claimable(1.0, 1) && !d.claimable(0.0, 0));
    }

    #[test]
    fn bayes_update_leaves_prior_times_miss_power() {
        let d = Detection::new(0.5).unwrap();
        assert_eq!(d.remaining(8.0, 0), 8.0);
        assert_eq!(d.remaining(8.0, 1), 4.0);
        assert_eq!(d.remaining(8.0, 3), 1.0);
        assert_eq!(
            d.cell_value(8.0, 2),
            2.0,
            "a searched cell is worth what is left of it"
        );
        // A cell of no prior keeps the reward rule's revisit penalty.
        assert_eq!(d.cell_value(0.0, 2), -4.0);
        assert!(d.claimable(1.0, 5) && !d.claimable(0.0, 0));
    }

    #[test]
    fn pass_gains_sum_to_the_probability_of_success() {
        let d = Detection::new(0.7).unwrap();
        let total: f64 = (1..=5).map(|k| d.pass_gain(2.0, k)).sum();
        let pos = 2.0 * (1.0 - 0.3f64.powi(5));
        assert!((total - pos).abs() < 1e-6, "{total} vs {pos}");
        // Each pass finds P of what the passes before left.
        let left = d.remaining(2.0, 2) as f64;
        assert!((d.pass_gain(2.0, 3) - 0.7 * left).abs() < 1e-6);
    }

    #[test]
    fn pod_must_lie_in_the_unit_interval() {
        assert!(Detection::new(0.0).is_err());
        assert!(Detection::new(1.5).is_err());
        assert!(Detection::new(f32::NAN).is_err());
        assert_eq!("0.5".parse::<Detection>().map(Detection::pod), Ok(0.5));
        assert!("x".parse::<Detection>().is_err());
        assert_eq!(Detection::default(), Detection::CERTAIN);
    }
}
