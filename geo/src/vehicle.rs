//! The vehicle model: how long a round of the search grid takes a drone of a given speed.

use serde::{Deserialize, Serialize};

/// A multirotor flying the grid: one move per round, at a cruise speed and a height above ground.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// Cruise ground speed, m/s.
    pub speed_mps: f64,
    /// Flight height above the take-off point, m (what the flight plans fly at).
    pub alt_m: f64,
}

impl Vehicle {
    /// Minutes one round takes on cells `cell_m` metres a side. A round is the swarm's lockstep: it
    /// lasts as long as its slowest move, and a diagonal move is `sqrt(2)` cells long, so a round is
    /// counted as one diagonal (an upper bound; a straight move is 29 % shorter).
    pub fn minutes_per_round(&self, cell_m: f64) -> f64 {
        cell_m * std::f64::consts::SQRT_2 / self.speed_mps / 60.0
    }

    /// `rounds` in minutes on cells `cell_m` metres a side.
    pub fn minutes(&self, rounds: f64, cell_m: f64) -> f64 {
        rounds * self.minutes_per_round(cell_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_round_is_one_diagonal_at_cruise_speed() {
        let v = Vehicle {
            speed_mps: 10.0,
            alt_m: 60.0,
        };
        // 30 m cells: a diagonal is 42.4 m, 4.24 s at 10 m/s; 100 rounds are 7.07 minutes.
        assert!((v.minutes(100.0, 30.0) - 7.0711).abs() < 1e-4);
    }
}
