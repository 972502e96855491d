//! The simulator's twin of a distributed mission: the swarm's spawn, policy, rules and per-drone
//! tie-break generators (seeded, as every `DroneCore` is, by the mission fingerprint).
//!
//! Over a perfect network the twin *is* the mission (`tests/lockstep.rs` checks it round by round), so
//! comparing a launched swarm with its twin compares like with like: same start, same draws; what is
//! left is what the network and the clock did.

use coordinator_free::action::Action;
use coordinator_free::battery::BatteryConfig;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::policy::Policy;
use coordinator_free::round;

use crate::SimRng;
use crate::planner::{Learned, Planner};
use crate::world::{RoundDriver, Rules, World};

/// What a mission is, as the simulator needs it.
#[derive(Clone, Copy, Debug)]
pub struct MissionSpec {
    /// Drones, all starting on `spawn`.
    pub agents: usize,
    /// The common spawn cell.
    pub spawn: Cell,
    /// The seed of every drone's tie-break generator (the mission fingerprint on a swarm).
    pub seed: u64,
    /// Found share that ends the mission.
    pub target: f64,
    /// Round cap.
    pub cap_rounds: u32,
    /// Battery, if modelled.
    pub battery: Option<BatteryConfig>,
}

/// The learned planner with one generator per drone, as each drone of a swarm holds its own.
pub struct OwnGenerators<'p> {
    planner: Learned<'p>,
    rngs: Vec<SimRng>,
}

impl<'p> OwnGenerators<'p> {
    /// The drones of a mission seeded `seed`, flying `policy`.
    pub fn new(policy: &'p Policy, agents: usize, seed: u64) -> Self {
        OwnGenerators {
            planner: Learned::new(policy),
            rngs: (0..agents as u16)
                .map(|id| round::drone_rng(seed, id))
                .collect(),
        }
    }
}

impl RoundDriver for OwnGenerators<'_> {
    fn propose(&mut self, world: &World, id: usize) -> Option<Action> {
        self.planner.choose(world, id, &mut self.rngs[id])
    }
}

/// Flies the mission in the simulator; returns the round after which the target was reached.
pub fn rounds_to_target(grid: &Grid, policy: &Policy, m: &MissionSpec) -> Option<u32> {
    let spawns = vec![m.spawn; m.agents];
    let mut world = World::new(grid, &spawns, &[], m.battery, Rules::CLAIMS);
    let mut drones = OwnGenerators::new(policy, m.agents, m.seed);
    if world.found() >= m.target {
        return Some(0);
    }
    while world.round < m.cap_rounds {
        world.play_round(&mut drones);
        if world.found() >= m.target {
            return Some(world.round);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use coordinator_free::heatmap::GridSpec;

    #[test]
    fn the_twin_reaches_the_target_like_an_evaluated_episode() {
        let grid = swarm_assets::heatmap(&GridSpec::default()).expect("bundled map");
        let (policy, _) = swarm_assets::policy().expect("bundled policy");
        let spec = |seed| MissionSpec {
            agents: 4,
            spawn: Cell::new(15, 15),
            seed,
            target: 0.8,
            cap_rounds: grid.len() as u32,
            battery: None,
        };
        let a = rounds_to_target(&grid, &policy, &spec(1)).expect("the bundled mission succeeds");
        // The default policy needs 50-75 rounds on this map (docs/benchmarks.md); the same seed replays.
        assert!((45..=80).contains(&a), "{a} rounds");
        assert_eq!(rounds_to_target(&grid, &policy, &spec(1)), Some(a));
        let unreachable = MissionSpec {
            cap_rounds: 5,
            ..spec(1)
        };
        assert_eq!(rounds_to_target(&grid, &policy, &unreachable), None);
    }
}
