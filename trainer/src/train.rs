//! Tabular Q-learning of the shared policy (docs/model.md "Policy and training").

use coordinator_free::action::{Action, NUM_ACTIONS};
use coordinator_free::detection::Detection;
use coordinator_free::grid::{Cell, Grid};
#[cfg(test)]
use coordinator_free::observation::observe;
use coordinator_free::observation::{Encoding, ObsKey};
use coordinator_free::poi;
use coordinator_free::qtable::{QRow, QTable};
use coordinator_free::symmetry::Symmetry;
use rand::{Rng, SeedableRng};

use crate::SimRng;
use crate::world::{RoundDriver, Rules, Spawn, Turn, World};

/// Training parameters; the defaults are the thesis code's.
#[derive(Clone, Debug)]
pub struct TrainConfig {
    /// Episodes to run.
    pub episodes: u64,
    /// Drones per episode.
    pub agents: usize,
    /// Learning rate.
    pub alpha: f32,
    /// Discount factor.
    pub gamma: f32,
    /// Boltzmann inverse temperature.
    pub beta: f32,
    /// POIs placed per map.
    pub pois: usize,
    /// Where drones start.
    pub spawn: Spawn,
    /// Base seed.
    pub seed: u64,
    /// Moves per episode summed over the swarm; `None` = W*H (the thesis code's 900 on 30x30).
    pub cap_moves: Option<u64>,
    /// docs/model.md's rules or the thesis code's.
    pub rules: Rules,
    /// How observations become keys.
    pub encoding: Encoding,
    /// Reward shaping: this much per step that brings a drone closer to its guidance point (0 = the
    /// thesis's reward). Potential-based, so it speeds learning without changing what is optimal.
    pub shaping: f32,
    /// The probability that one pass detects a survivor (1: the original model).
    pub detection: Detection,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            episodes: 5000,
            agents: 4,
            alpha: 0.1,
            gamma: 0.9,
            beta: 0.6,
            pois: poi::DEFAULT_COUNT,
            spawn: Spawn::Together,
            seed: 1,
            cap_moves: None,
            rules: Rules::default(),
            encoding: Encoding::Seed,
            shaping: 0.0,
            detection: Detection::CERTAIN,
        }
    }
}

/// A map to train on, with its POIs placed once.
pub struct TrainingMap {
    /// Name for reports.
    pub name: String,
    /// The weights.
    pub grid: Grid,
    /// POIs placed on it.
    pub pois: Vec<Cell>,
    /// Drones on this map, when it differs from the config's (larger maps, larger swarms).
    pub agents: Option<usize>,
}

impl TrainingMap {
    /// Wraps a grid, placing `pois` POIs.
    pub fn new(name: String, grid: Grid, pois: usize) -> Self {
        let placed = poi::place(&grid, grid.weights(), pois);
        TrainingMap {
            name,
            grid,
            pois: placed,
            agents: None,
        }
    }
}

/// What one training episode achieved.
#[derive(Clone, Copy, Debug, Default)]
pub struct EpisodeStats {
    /// Found share at the episode's end.
    pub found: f64,
    /// Rewards summed over the swarm.
    pub reward: f64,
    /// Drone-moves made.
    pub moves: u64,
}

/// Samples a move with probability proportional to exp(beta * Q) over the valid moves.
pub fn boltzmann(q: &QRow, mask: u8, beta: f32, rng: &mut impl Rng) -> Option<Action> {
    if mask == 0 {
        return None;
    }
    let max = max_valid(q, mask);
    let mut weights = [0f32; NUM_ACTIONS];
    let mut total = 0f32;
    for (a, (w, &qa)) in weights.iter_mut().zip(q).enumerate() {
        if mask & (1 << a) != 0 {
            // Subtracting the max keeps exp() finite however large the Q-values grow.
            *w = (beta * (qa - max)).exp();
            total += *w;
        }
    }
    let mut u = rng.random::<f32>() * total;
    let mut last = None;
    for (a, &w) in weights.iter().enumerate() {
        if w > 0.0 {
            last = Some(a as Action);
            if u < w {
                return last;
            }
            u -= w;
        }
    }
    last
}

/// Highest Q-value among the moves `mask` allows (0 when none is).
fn max_valid(q: &QRow, mask: u8) -> f32 {
    let m = (0..NUM_ACTIONS)
        .filter(|a| mask & (1 << a) != 0)
        .map(|a| q[a])
        .fold(f32::NEG_INFINITY, f32::max);
    if m.is_finite() { m } else { 0.0 }
}

/// A turn's reward plus the shaping bonus for the steps it took toward its guide.
fn shaped_reward(cfg: &TrainConfig, world: &World, id: usize, turn: &Turn) -> f32 {
    match turn.guide.filter(|_| cfg.shaping != 0.0) {
        Some(g) => {
            let closer = turn.from.chebyshev(g) - world.drones[id].pos.chebyshev(g);
            turn.reward + cfg.shaping * closer as f32
        }
        None => turn.reward,
    }
}

/// One training turn of drone `id`: observe, learn from its previous move, pick the next by Boltzmann.
fn act(
    cfg: &TrainConfig,
    world: &World,
    id: usize,
    pending: &mut Option<(ObsKey, Action, f32)>,
    table: &mut QTable,
    rng: &mut SimRng,
) -> (ObsKey, Option<Action>, Symmetry) {
    let (key, sym) = cfg.encoding.encode(&world.observe(id));
    // Learning happens in the key's frame: moves and the mask are turned with the observation.
    let mask = sym.apply_bits(world.mask(id));
    if let Some((s, a, r)) = pending.take() {
        let target = r + cfg.gamma * max_valid(&table.get(key), mask);
        let q = &mut table.row_mut(s)[a as usize];
        *q += cfg.alpha * (target - *q);
    }
    (key, boltzmann(&table.get(key), mask, cfg.beta, rng), sym)
}

/// Q-learning played through the world's round: each drone observes and learns from its previous move
/// just before it proposes the next, and keeps the move and its reward until its next observation.
struct Learner<'a> {
    cfg: &'a TrainConfig,
    table: &'a mut QTable,
    rng: SimRng,
    /// Per drone: the observation and move of its last turn, and the reward it got, awaiting s'.
    pending: Vec<Option<(ObsKey, Action, f32)>>,
    /// Per drone: this round's key and its move in the key's frame.
    chosen: Vec<(ObsKey, Option<Action>)>,
    stats: EpisodeStats,
}

impl RoundDriver for Learner<'_> {
    fn propose(&mut self, world: &World, id: usize) -> Option<Action> {
        let (key, a, sym) = act(
            self.cfg,
            world,
            id,
            &mut self.pending[id],
            self.table,
            &mut self.rng,
        );
        self.chosen[id] = (key, a);
        a.map(|a| sym.invert(a))
    }

    fn moved(&mut self, world: &World, id: usize, turn: Turn) {
        let r = shaped_reward(self.cfg, world, id, &turn);
        if let (key, Some(a)) = self.chosen[id] {
            self.pending[id] = Some((key, a, r));
            self.stats.moves += 1;
            self.stats.reward += r as f64;
        }
    }
}

/// Runs Q-learning; `progress` is called after every episode with its index and stats.
pub fn train(
    maps: &[TrainingMap],
    cfg: &TrainConfig,
    table: &mut QTable,
    mut progress: impl FnMut(u64, &EpisodeStats),
) -> Vec<EpisodeStats> {
    let mut history = Vec::with_capacity(cfg.episodes as usize);
    let mut learner = Learner {
        cfg,
        table,
        rng: SimRng::seed_from_u64(cfg.seed),
        pending: Vec::new(),
        chosen: Vec::new(),
        stats: EpisodeStats::default(),
    };
    for episode in 0..cfg.episodes {
        let map = &maps[(episode as usize) % maps.len()];
        let n = map.agents.unwrap_or(cfg.agents);
        learner.pending.clear();
        learner.pending.resize(n, None);
        learner.chosen.clear();
        learner.chosen.resize(n, (0, None));
        learner.stats = EpisodeStats::default();
        let grid = &map.grid;
        let spawns = cfg.spawn.cells(grid, n, &mut learner.rng);
        let mut world =
            World::with_detection(grid, &spawns, &map.pois, None, cfg.rules, cfg.detection);
        let cap_rounds = cfg
            .cap_moves
            .unwrap_or(grid.len() as u64)
            .div_ceil(n as u64);
        for _ in 0..cap_rounds {
            world.play_round(&mut learner);
        }
        // The cap is a time limit, not a terminal state: bootstrap the last moves from where they led.
        world.begin_round();
        let l = &mut learner;
        for (id, p) in l.pending.iter_mut().enumerate() {
            act(cfg, &world, id, p, l.table, &mut l.rng);
        }
        learner.stats.found = world.found();
        progress(episode, &learner.stats);
        history.push(learner.stats);
    }
    history
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boltzmann_follows_the_softmax() {
        let mut rng = SimRng::seed_from_u64(5);
        let q = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mask = 0b11;
        let mut ones = 0;
        let trials = 20000;
        for _ in 0..trials {
            if boltzmann(&q, mask, 2.0, &mut rng) == Some(1) {
                ones += 1;
            }
        }
        let expected = 2f64.exp() / (1.0 + 2f64.exp());
        let got = ones as f64 / trials as f64;
        assert!(
            (got - expected).abs() < 0.02,
            "got {got}, expected {expected}"
        );
        assert_eq!(boltzmann(&q, 0, 1.0, &mut rng), None);
        // Huge Q-values stay finite.
        let big = [1e30, -1e30, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(boltzmann(&big, 0b11, 0.6, &mut rng), Some(0));
    }

    fn tiny_map() -> TrainingMap {
        let mut w = vec![0.0f32; 100];
        for (i, v) in w.iter_mut().enumerate() {
            if i % 10 > 5 {
                *v = (i % 7) as f32;
            }
        }
        TrainingMap::new("tiny".into(), Grid::new(10, 10, w).unwrap(), 2)
    }

    #[test]
    fn training_is_deterministic_for_a_seed() {
        let maps = [tiny_map()];
        let cfg = TrainConfig {
            episodes: 30,
            ..TrainConfig::default()
        };
        let mut a = QTable::new();
        let mut b = QTable::new();
        let ha = train(&maps, &cfg, &mut a, |_, _| {});
        let hb = train(&maps, &cfg, &mut b, |_, _| {});
        assert_eq!(a, b);
        assert_eq!(ha.len(), 30);
        assert!(
            ha.iter()
                .zip(&hb)
                .all(|(x, y)| x.found == y.found && x.reward == y.reward)
        );
        // 100 cells, 4 agents: the cap is 100 moves summed over the swarm.
        assert!(ha.iter().all(|s| s.moves == 100));
        assert!(!a.is_empty());
    }

    #[test]
    fn q_update_moves_toward_the_td_target() {
        // One drone on a 2x1 map: from the west cell the only move is right, onto weight 10.
        let grid = Grid::new(2, 1, vec![0.0, 10.0]).unwrap();
        let maps = [TrainingMap {
            name: "two".into(),
            grid,
            pois: vec![],
            agents: None,
        }];
        let cfg = TrainConfig {
            episodes: 1,
            agents: 1,
            spawn: Spawn::At(Cell::new(0, 0)),
            cap_moves: Some(1),
            ..TrainConfig::default()
        };
        let mut t = QTable::new();
        train(&maps, &cfg, &mut t, |_, _| {});
        // Start: west neighbour off-grid (0), east positive (2) for right/…; the key of that observation.
        let start = observe(
            &maps[0].grid,
            maps[0].grid.weights(),
            Cell::new(0, 0),
            None,
            [],
        )
        .key();
        // Q = 0 + 0.1 * (10 + 0.9 * max Q(s') - 0) with Q(s') = 0.
        assert!((t.get(start)[0] - 1.0).abs() < 1e-6, "{:?}", t.get(start));
    }
}
