//! Battery and the return-home rule (docs/model.md, "Battery").
//!
//! Every move costs one unit. A drone returns to its home cell (its spawn) when the rule says so, recharges
//! there for a fixed number of rounds and resumes. The `safe` rule keeps "moves left >= moves home" true
//! after every move, so a drone under it can never run out away from home.

use std::str::FromStr;

use crate::action::{Action, moves_toward, step};
use crate::grid::Cell;

/// When a drone heads home.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReturnRule {
    /// The thesis: return once the charge is below this share of capacity (percent).
    Threshold(f64),
    /// Return when the charge left after the proposed move would not cover the way home plus `margin`.
    Safe {
        /// Spare moves kept in reserve.
        margin: u32,
    },
}

impl FromStr for ReturnRule {
    type Err = String;

    /// Parses `threshold:15`, `safe` or `safe:3`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, arg) = s.split_once(':').unwrap_or((s, ""));
        match name {
            "threshold" => {
                let p: f64 = arg
                    .parse()
                    .map_err(|_| format!("threshold needs a percentage, as in threshold:15 (got {s:?})"))?;
                if !(0.0..=100.0).contains(&p) {
                    return Err(format!("threshold percentage must be within 0..=100 (got {p})"));
                }
                Ok(ReturnRule::Threshold(p))
            }
            "safe" if arg.is_empty() => Ok(ReturnRule::Safe { margin: DEFAULT_SAFE_MARGIN }),
            "safe" => arg
                .parse()
                .map(|margin| ReturnRule::Safe { margin })
                .map_err(|_| format!("safe takes an optional whole number of spare moves, as in safe:2 (got {s:?})")),
            _ => Err(format!("unknown return rule {s:?}: use threshold:PERCENT or safe[:MARGIN]")),
        }
    }
}

impl std::fmt::Display for ReturnRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReturnRule::Threshold(p) => write!(f, "threshold:{p}"),
            ReturnRule::Safe { margin } => write!(f, "safe:{margin}"),
        }
    }
}

/// Spare moves the `safe` rule keeps by default.
pub const DEFAULT_SAFE_MARGIN: u32 = 2;

/// Battery parameters shared by the swarm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatteryConfig {
    /// Moves on a full charge.
    pub capacity: u32,
    /// Rounds spent at home to recharge.
    pub recharge_rounds: u32,
    /// When to head home.
    pub rule: ReturnRule,
}

/// What the drone is doing with respect to its battery.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Following its policy.
    Searching,
    /// Flying home to recharge.
    Returning,
    /// At home, recharging; resumes after this many more rounds.
    Charging(u32),
    /// Ran out of charge away from home: it will not move again.
    Dead,
}

/// The battery of one drone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Battery {
    /// Moves left on the current charge.
    pub level: u32,
    /// Current mode.
    pub mode: Mode,
}

/// What the battery lets the drone do this round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Take this move.
    Move(Action),
    /// Stay (charging, dead, or no move possible).
    Stay,
}

impl Battery {
    /// A fully charged battery.
    pub fn full(cfg: &BatteryConfig) -> Self {
        Battery {
            level: cfg.capacity,
            mode: Mode::Searching,
        }
    }

    /// Whether the drone still follows its policy this round (not returning, charging or dead).
    pub fn is_searching(&self) -> bool {
        self.mode == Mode::Searching
    }

    /// Decides this round's move given the policy's `proposed` move.
    ///
    /// `value` scores a cell; on the way home the drone takes the best-scoring step among those that bring
    /// it closer, so the return flight still searches what it can.
    pub fn decide(
        &mut self,
        cfg: &BatteryConfig,
        pos: Cell,
        home: Cell,
        proposed: Option<Action>,
        value: impl Fn(Cell) -> f32,
    ) -> Decision {
        if let Mode::Charging(left) = self.mode {
            if left > 0 {
                self.mode = Mode::Charging(left - 1);
                return Decision::Stay;
            }
            self.level = cfg.capacity;
            self.mode = Mode::Searching;
        }
        match self.mode {
            Mode::Dead | Mode::Charging(_) => return Decision::Stay,
            Mode::Searching => {
                if self.should_return(cfg, pos, home, proposed) {
                    self.mode = Mode::Returning;
                } else {
                    return proposed.map_or(Decision::Stay, Decision::Move);
                }
            }
            Mode::Returning => {}
        }
        if pos == home {
            // Already home: recharge here rather than fly.
            self.start_charging(cfg);
            return Decision::Stay;
        }
        let homeward = moves_toward(pos, home).max_by(|&a, &b| {
            value(step(pos, a))
                .total_cmp(&value(step(pos, b)))
                .then(b.cmp(&a))
        });
        homeward.map_or(Decision::Stay, Decision::Move)
    }

    /// Accounts for a move just made to `pos`; returns true when it emptied the battery away from home.
    pub fn after_move(&mut self, cfg: &BatteryConfig, pos: Cell, home: Cell) -> bool {
        self.level = self.level.saturating_sub(1);
        if pos == home && self.mode == Mode::Returning {
            self.start_charging(cfg);
        }
        if self.level == 0 && pos != home {
            self.mode = Mode::Dead;
            return true;
        }
        false
    }

    fn start_charging(&mut self, cfg: &BatteryConfig) {
        self.mode = Mode::Charging(cfg.recharge_rounds);
    }

    fn should_return(
        &self,
        cfg: &BatteryConfig,
        pos: Cell,
        home: Cell,
        proposed: Option<Action>,
    ) -> bool {
        match cfg.rule {
            ReturnRule::Threshold(p) => (self.level as f64) < p / 100.0 * cfg.capacity as f64,
            ReturnRule::Safe { margin } => {
                let next = proposed.map_or(pos, |a| step(pos, a));
                let needed = next.chebyshev(home) as u64 + margin as u64 + 1;
                (self.level as u64) < needed
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cfg(capacity: u32, rule: ReturnRule) -> BatteryConfig {
        BatteryConfig {
            capacity,
            recharge_rounds: 2,
            rule,
        }
    }

    #[test]
    fn parses_rules() {
        assert_eq!("threshold:15".parse(), Ok(ReturnRule::Threshold(15.0)));
        assert_eq!(
            "safe".parse(),
            Ok(ReturnRule::Safe {
                margin: DEFAULT_SAFE_MARGIN
            })
        );
        assert_eq!("safe:0".parse(), Ok(ReturnRule::Safe { margin: 0 }));
        assert!("threshold".parse::<ReturnRule>().is_err());
        assert!("threshold:150".parse::<ReturnRule>().is_err());
        assert!("never".parse::<ReturnRule>().is_err());
    }

    #[test]
    fn threshold_returns_below_the_share_and_recharges() {
        let c = cfg(20, ReturnRule::Threshold(15.0));
        let home = Cell::new(0, 0);
        let mut b = Battery {
            level: 2,
            mode: Mode::Searching,
        };
        let pos = Cell::new(2, 0);
        // 2 < 15% of 20: heads home (left) instead of the proposed move right.
        assert_eq!(b.decide(&c, pos, home, Some(0), |_| 0.0), Decision::Move(2));
        assert_eq!(b.mode, Mode::Returning);
        assert!(!b.after_move(&c, Cell::new(1, 0), home));
        assert_eq!(
            b.decide(&c, Cell::new(1, 0), home, Some(0), |_| 0.0),
            Decision::Move(2)
        );
        assert!(!b.after_move(&c, home, home));
        assert_eq!(b.mode, Mode::Charging(2));
        assert_eq!(b.decide(&c, home, home, Some(0), |_| 0.0), Decision::Stay);
        assert_eq!(b.decide(&c, home, home, Some(0), |_| 0.0), Decision::Stay);
        // Charged: full battery and back to the policy's move.
        assert_eq!(
            b.decide(&c, home, home, Some(0), |_| 0.0),
            Decision::Move(0)
        );
        assert_eq!(b.level, 20);
    }

    #[test]
    fn threshold_can_die_far_from_home() {
        let c = cfg(10, ReturnRule::Threshold(15.0));
        let home = Cell::new(0, 0);
        let mut b = Battery {
            level: 1,
            mode: Mode::Searching,
        };
        let pos = Cell::new(5, 5);
        let d = b.decide(&c, pos, home, Some(0), |_| 0.0);
        assert_eq!(d, Decision::Move(6));
        assert!(b.after_move(&c, Cell::new(4, 4), home));
        assert_eq!(b.mode, Mode::Dead);
        assert_eq!(
            b.decide(&c, Cell::new(4, 4), home, Some(0), |_| 0.0),
            Decision::Stay
        );
    }

    #[test]
    fn homeward_step_prefers_valuable_cells() {
        let c = cfg(10, ReturnRule::Safe { margin: 0 });
        let mut b = Battery {
            level: 3,
            mode: Mode::Returning,
        };
        // From (3,3) to (0,1): steps to (2,2) or (2,3)... pick the one scored highest.
        let d = b.decide(&c, Cell::new(3, 3), Cell::new(0, 1), None, |cell| {
            if cell == Cell::new(2, 3) { 5.0 } else { 0.0 }
        });
        assert_eq!(d, Decision::Move(2));
    }

    proptest! {
        /// Under `safe`, a drone whatever its policy proposes never runs out away from home.
        #[test]
        fn safe_never_dies(capacity in 1u32..40, margin in 0u32..3, seed_moves in proptest::collection::vec(0u8..8, 1..300), hx in 0i32..8, hy in 0i32..8) {
            let c = BatteryConfig { capacity, recharge_rounds: 1, rule: ReturnRule::Safe { margin } };
            let home = Cell::new(hx, hy);
            let mut pos = home;
            let mut b = Battery::full(&c);
            for &m in &seed_moves {
                let proposed = Some(m);
                if let Decision::Move(a) = b.decide(&c, pos, home, proposed, |_| 0.0) {
                    pos = step(pos, a);
                    prop_assert!(!b.after_move(&c, pos, home), "died at {pos} with home {home}");
                }
                prop_assert!(b.level as i32 >= pos.chebyshev(home));
            }
        }
    }
}
