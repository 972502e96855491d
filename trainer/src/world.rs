//! The simulated search world of docs/model.md: cell values, visits, POIs, drones and the round loop.

use coordinator_free::action::{Action, step, valid_mask};
use coordinator_free::battery::{Battery, BatteryConfig};
use coordinator_free::detection::Detection;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::guidance::{Guidance, TargetScorer, claim_exponent};
use coordinator_free::map_layer::MapLayer;
use coordinator_free::observation::{Observation, observe};
use coordinator_free::poi;
use coordinator_free::round::{self, Claimant};
use rand::Rng;

/// Where the drones start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spawn {
    /// All drones on one uniformly random cell (the thesis).
    Together,
    /// Each drone on its own uniformly random cell.
    Random,
    /// All drones on this cell.
    At(Cell),
}

impl std::str::FromStr for Spawn {
    type Err = String;

    /// Parses `together`, `random` or `X,Y`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "together" | "uniform" => Ok(Spawn::Together),
            "random" => Ok(Spawn::Random),
            _ => s
                .parse()
                .map(Spawn::At)
                .map_err(|e| format!("spawn must be together, random or X,Y: {e}")),
        }
    }
}

impl std::fmt::Display for Spawn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Spawn::Together => write!(f, "together"),
            Spawn::Random => write!(f, "random"),
            Spawn::At(c) => write!(f, "{},{}", c.x, c.y),
        }
    }
}

impl Spawn {
    /// Draws the spawn cells of `n` drones.
    pub fn cells(&self, grid: &Grid, n: usize, rng: &mut impl Rng) -> Vec<Cell> {
        let mut random_cell = || grid.cell(rng.random_range(0..grid.len()));
        match *self {
            Spawn::Together => vec![random_cell(); n],
            Spawn::Random => (0..n).map(|_| random_cell()).collect(),
            Spawn::At(c) => vec![c; n],
        }
    }
}

/// Whether drones observe together at the round's start or each just before its own move.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TurnOrder {
    /// docs/model.md: every drone observes, then every drone moves in id order.
    #[default]
    Simultaneous,
    /// The thesis code: each drone observes and moves in turn, seeing the moves of those before it.
    Sequential,
}

/// Whether a POI stays active once a drone reaches it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PoiRule {
    /// The thesis's intent: a reached POI stops guiding.
    #[default]
    Reached,
    /// The thesis code: POIs are never removed.
    Persist,
}

/// The rules an episode is played by: where the thesis text and its code differ, and the guidance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Rules {
    /// Observation timing.
    pub turns: TurnOrder,
    /// POI removal.
    pub pois: PoiRule,
    /// What the POI-direction observation points to.
    pub guidance: Guidance,
}

impl Rules {
    /// The rules of the thesis code, which reproduce its measured results ("seed mode").
    pub const THESIS_CODE: Rules = Rules {
        turns: TurnOrder::Sequential,
        pois: PoiRule::Persist,
        guidance: Guidance::SeedPois,
    };
    /// The project's rules: docs/model.md's round, guided by claimed targets.
    pub const CLAIMS: Rules = Rules {
        turns: TurnOrder::Simultaneous,
        pois: PoiRule::Reached,
        guidance: Guidance::Claims,
    };
}

impl std::str::FromStr for Rules {
    type Err = String;

    /// Parses `model` (docs/model.md), `thesis-code` (seed mode) or `claims` (docs/model.md's round,
    /// claim guidance).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "model" => Ok(Rules::default()),
            "thesis-code" | "seed" => Ok(Rules::THESIS_CODE),
            "claims" => Ok(Rules::CLAIMS),
            _ => Err(format!(
                "rules must be model, thesis-code or claims (got {s:?})"
            )),
        }
    }
}

impl std::fmt::Display for Rules {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            r if r == Rules::THESIS_CODE => write!(f, "thesis-code"),
            r if r == Rules::default() => write!(f, "model"),
            r if r == Rules::CLAIMS => write!(f, "claims"),
            r => write!(f, "{:?}/{:?}/{}", r.turns, r.pois, r.guidance),
        }
    }
}

/// One simulated drone.
#[derive(Clone, Debug)]
pub struct Drone {
    /// Current cell.
    pub pos: Cell,
    /// Spawn cell, where it recharges.
    pub home: Cell,
    /// Battery, when the mission models one.
    pub battery: Option<Battery>,
}

/// The state of one episode.
#[derive(Clone, Debug)]
pub struct World<'g> {
    /// The map.
    pub grid: &'g Grid,
    /// Current value of each cell: its weight until first searched, then -2, -4, ... (the reward rule).
    pub values: Vec<f32>,
    /// Times each cell was landed on (the spawn counts once).
    pub visits: Vec<u32>,
    /// Each cell's remaining probability, weight * (1 - P)^visits (docs/model.md section 13).
    remaining: Vec<f32>,
    /// First drone to visit each cell plus one (0 = never), for the overlap metric.
    first_visitor: Vec<u16>,
    /// Whether a second, different drone visited the cell.
    shared: Vec<bool>,
    /// Weight found so far.
    found_weight: f64,
    /// POIs and whether each is still active.
    pub pois: Vec<(Cell, bool)>,
    /// The drones, in id order.
    pub drones: Vec<Drone>,
    /// Battery parameters, if modelled.
    pub battery: Option<BatteryConfig>,
    /// Where the text and code of the thesis differ, which to follow.
    pub rules: Rules,
    /// The probability that one pass detects a survivor (1: the original model).
    pub detection: Detection,
    /// Drones that ran out of charge away from home.
    pub battery_deaths: u32,
    /// Rounds played.
    pub round: u32,
    /// Claim guidance: unsearched positive cells (compacted each round), the scorer, each drone's target.
    candidates: Vec<u32>,
    scorer: Option<TargetScorer>,
    targets: Vec<Option<Cell>>,
    /// With a battery and simultaneous turns: the values at the round's start, which is all a drone
    /// knows when its battery picks the way home (the others' moves of the round reach it later).
    round_values: Vec<f32>,
    /// Moves proposed this round (simultaneous turns), kept to reuse the allocation.
    proposed: Vec<Option<Action>>,
}

/// What one drone's turn did, for a [`RoundDriver`] that learns from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turn {
    /// The move its driver proposed (the battery may have overridden it).
    pub proposed: Option<Action>,
    /// The reward it received (0 when it did not move).
    pub reward: f32,
    /// Where it stood before the turn.
    pub from: Cell,
    /// Its guidance point just before the move.
    pub guide: Option<Cell>,
}

/// Who plays the drones of a round: proposes each move and hears what each turn did.
pub trait RoundDriver {
    /// Called once the round's targets are claimed, before the first proposal.
    fn begin(&mut self, _world: &World) {}

    /// Proposes drone `id`'s move (`None`: stay); the battery may override it.
    fn propose(&mut self, world: &World, id: usize) -> Option<Action>;

    /// Drone `id` played its turn.
    fn moved(&mut self, _world: &World, _id: usize, _turn: Turn) {}
}

impl<'g> World<'g> {
    /// A fresh episode with drones at `spawns` and the given POIs, under certain detection.
    pub fn new(
        grid: &'g Grid,
        spawns: &[Cell],
        pois: &[Cell],
        battery: Option<BatteryConfig>,
        rules: Rules,
    ) -> Self {
        Self::with_detection(grid, spawns, pois, battery, rules, Detection::CERTAIN)
    }

    /// A fresh episode under the detection model `detection`.
    pub fn with_detection(
        grid: &'g Grid,
        spawns: &[Cell],
        pois: &[Cell],
        battery: Option<BatteryConfig>,
        rules: Rules,
        detection: Detection,
    ) -> Self {
        let mut w = World {
            grid,
            values: grid.weights().to_vec(),
            visits: vec![0; grid.len()],
            remaining: grid.weights().to_vec(),
            first_visitor: vec![0; grid.len()],
            shared: vec![false; grid.len()],
            found_weight: 0.0,
            pois: pois.iter().map(|&p| (p, true)).collect(),
            drones: Vec::with_capacity(spawns.len()),
            battery,
            rules,
            detection,
            battery_deaths: 0,
            round: 0,
            candidates: Vec::new(),
            scorer: None,
            targets: vec![None; spawns.len()],
            round_values: Vec::new(),
            proposed: Vec::with_capacity(spawns.len()),
        };
        if rules.guidance == Guidance::Claims {
            w.scorer = Some(TargetScorer::with_exponent(grid, claim_exponent(detection)));
            w.candidates = round::claim_candidates_with(detection, grid, |_| false);
        }
        for (id, &s) in spawns.iter().enumerate() {
            assert!(grid.contains(s), "spawn {s} is off the grid");
            w.drones.push(Drone {
                pos: s,
                home: s,
                battery: battery.as_ref().map(Battery::full),
            });
            // The spawn cell counts as searched, once, whoever else spawned there.
            if w.visits[grid.index(s)] == 0 {
                w.land(id, s);
            }
        }
        if battery.is_some() {
            w.round_values.clone_from(&w.values);
        }
        w
    }

    /// Share of the total weight found so far (docs/model.md eq. 1); under imperfect detection the
    /// probability of success, POS (docs/model.md "Detection"), which at P = 1 is the same number.
    pub fn found(&self) -> f64 {
        self.found_weight / self.grid.total_weight()
    }

    /// Every cell's remaining probability (its weight until searched; 0 once searched at P = 1).
    pub fn remaining(&self) -> &[f32] {
        &self.remaining
    }

    /// Whether a cell has been searched.
    pub fn is_visited(&self, c: Cell) -> bool {
        self.visits[self.grid.index(c)] > 0
    }

    /// Active POI cells.
    pub fn active_pois(&self) -> impl Iterator<Item = Cell> + '_ {
        self.pois.iter().filter(|p| p.1).map(|p| p.0)
    }

    /// Positions of every drone but `id`.
    pub fn others(&self, id: usize) -> impl Iterator<Item = Cell> + '_ {
        self.drones
            .iter()
            .enumerate()
            .filter(move |&(j, _)| j != id)
            .map(|(_, d)| d.pos)
    }

    /// Starts a round: under claim guidance, every drone in id order claims its target.
    pub fn begin_round(&mut self) {
        if self.battery.is_some() && self.rules.turns == TurnOrder::Simultaneous {
            self.round_values.clone_from(&self.values);
        }
        let Some(scorer) = &self.scorer else {
            return;
        };
        let visits = &self.visits;
        if self.detection.is_certain() {
            self.candidates.retain(|&i| visits[i as usize] == 0);
        }
        // Each drone's target from its own bounded replay, as `DroneCore` computes it.
        let order: Vec<Claimant> = self.drones.iter().map(|d| Claimant::At(d.pos)).collect();
        let view = round::ClaimView {
            detection: self.detection,
            scorer,
            grid: self.grid,
            remaining: &self.remaining,
            candidates: &self.candidates,
        };
        view.targets_near(&order, &mut self.targets);
    }

    /// Drone `id`'s claimed target this round (claim guidance only).
    pub fn target(&self, id: usize) -> Option<Cell> {
        self.targets.get(id).copied().flatten()
    }

    /// The point drone `id`'s POI-direction observation points to.
    pub fn guide(&self, id: usize) -> Option<Cell> {
        match self.rules.guidance {
            Guidance::SeedPois => poi::nearest(self.drones[id].pos, self.active_pois()),
            Guidance::Claims => self.targets[id],
        }
    }

    /// What drone `id` observes now.
    pub fn observe(&self, id: usize) -> Observation {
        observe(
            self.grid,
            &self.values,
            self.drones[id].pos,
            self.guide(id),
            self.others(id),
        )
    }

    /// Valid-move mask of drone `id`.
    pub fn mask(&self, id: usize) -> u8 {
        valid_mask(self.grid, self.drones[id].pos)
    }

    /// Lands drone `id` on `c`: returns the reward and applies the reward rule.
    fn land(&mut self, id: usize, c: Cell) -> f32 {
        let i = self.grid.index(c);
        let r = self.values[i];
        self.visits[i] += 1;
        let w = self.grid.weights()[i];
        self.remaining[i] = self.detection.remaining(w, self.visits[i]);
        let tag = id as u16 + 1;
        self.values[i] = self.value_of(w, self.visits[i]);
        if !self.detection.is_certain() {
            self.found_weight += self.detection.pass_gain(w as f64, self.visits[i]);
        }
        if self.first_visitor[i] == 0 {
            self.first_visitor[i] = tag;
            if self.detection.is_certain() {
                self.found_weight += w as f64;
            }
        } else if self.first_visitor[i] != tag {
            self.shared[i] = true;
        }
        if self.rules.pois == PoiRule::Reached {
            for p in self.pois.iter_mut() {
                if p.1 && p.0 == c {
                    p.1 = false;
                }
            }
        }
        r
    }

    /// The value of a cell of weight `w` after `visits` landings (the reward rule; under imperfect
    /// detection its remaining probability, or the revisit penalty).
    fn value_of(&self, w: f32, visits: u32) -> f32 {
        match visits {
            0 => w,
            v if self.detection.is_certain() => round::cell_value(w, v),
            v => self.detection.cell_value(w, v),
        }
    }

    /// Plans from now on on `layer`'s prior (an operator's map update, docs/model.md "Operator
    /// updates"): every cell keeps its visits, and its value, remaining probability, share of the found
    /// mass and candidacy are read again from the new weights, as a drone's merged map reads them.
    pub fn apply_layer(&mut self, layer: &'g MapLayer) {
        let grid = layer.prior();
        assert_eq!(grid.len(), self.grid.len(), "a layer of another grid");
        self.grid = grid;
        let det = self.detection;
        self.found_weight = 0.0;
        for (i, &w) in grid.weights().iter().enumerate() {
            let v = self.visits[i];
            self.values[i] = self.value_of(w, v);
            self.remaining[i] = det.remaining(w, v);
            if v > 0 {
                self.found_weight += w as f64 * det.detected_share(v);
            }
        }
        if self.scorer.is_some() {
            let visits = &self.visits;
            self.candidates = round::claim_candidates_with(det, grid, |i| visits[i] > 0);
        }
        if self.battery.is_some() {
            self.round_values.clone_from(&self.values);
        }
    }

    /// Moves drone `id` by `action` (must be valid) and returns the reward it receives.
    pub fn move_drone(&mut self, id: usize, action: Action) -> f32 {
        let to = step(self.drones[id].pos, action);
        debug_assert!(self.grid.contains(to), "masked moves never leave the grid");
        self.drones[id].pos = to;
        self.land(id, to)
    }

    /// Plays drone `id`'s turn: its proposed move, overridden by its battery. Returns its reward
    /// (0 when it did not move).
    pub fn play_turn(&mut self, id: usize, proposed: Option<Action>) -> f32 {
        // Simultaneous turns: the battery sees the map as the drone observed it, at the round's start.
        let values = match self.rules.turns {
            TurnOrder::Simultaneous => &self.round_values,
            TurnOrder::Sequential => &self.values,
        };
        let d = &mut self.drones[id];
        let battery = self.battery.as_ref().zip(d.battery.as_mut());
        let decision = round::battery_decision(battery, self.grid, values, d.pos, d.home, proposed);
        let Some(a) = round::decided_move(self.grid, d.pos, decision) else {
            return 0.0;
        };
        let reward = self.move_drone(id, a);
        let d = &mut self.drones[id];
        if let (Some(cfg), Some(b)) = (self.battery, d.battery.as_mut())
            && b.after_move(&cfg, d.pos, d.home)
        {
            self.battery_deaths += 1;
        }
        reward
    }

    /// Plays one round: targets are claimed, then every drone proposes and moves in id order, either
    /// all proposing first from the round's start (simultaneous) or each just before its own move
    /// (sequential, the thesis code).
    pub fn play_round(&mut self, driver: &mut impl RoundDriver) {
        self.begin_round();
        driver.begin(self);
        match self.rules.turns {
            TurnOrder::Simultaneous => {
                let mut proposed = std::mem::take(&mut self.proposed);
                proposed.clear();
                for id in 0..self.drones.len() {
                    proposed.push(driver.propose(self, id));
                }
                for (id, &p) in proposed.iter().enumerate() {
                    let turn = self.turn(id, p);
                    driver.moved(self, id, turn);
                }
                self.proposed = proposed;
            }
            TurnOrder::Sequential => {
                for id in 0..self.drones.len() {
                    let p = driver.propose(self, id);
                    let turn = self.turn(id, p);
                    driver.moved(self, id, turn);
                }
            }
        }
        self.round += 1;
    }

    /// Plays drone `id`'s turn and records what it did.
    fn turn(&mut self, id: usize, proposed: Option<Action>) -> Turn {
        let (from, guide) = (self.drones[id].pos, self.guide(id));
        let reward = self.play_turn(id, proposed);
        Turn {
            proposed,
            reward,
            from,
            guide,
        }
    }

    /// Sum over cells of (visits - 1): moves spent on already searched cells.
    pub fn revisits(&self) -> u64 {
        self.visits
            .iter()
            .map(|&v| v.saturating_sub(1) as u64)
            .sum()
    }

    /// Cells searched by more than one drone.
    pub fn overlap(&self) -> u64 {
        self.shared.iter().filter(|&&s| s).count() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop_assert, prop_assume, proptest};
    use rand::SeedableRng;

    /// Proposes a uniformly random valid move for every drone.
    struct Walk<'r>(&'r mut rand_xoshiro::Xoshiro256PlusPlus);

    impl RoundDriver for Walk<'_> {
        fn propose(&mut self, world: &World, id: usize) -> Option<Action> {
            let mask = world.mask(id);
            let valid: Vec<u8> = (0..8).filter(|a| mask & (1 << a) != 0).collect();
            (!valid.is_empty()).then(|| valid[self.0.random_range(0..valid.len())])
        }
    }

    fn grid() -> Grid {
        // 3x2, south row [10, 0, 4], north row [1, 2, 3].
        Grid::new(3, 2, vec![10.0, 0.0, 4.0, 1.0, 2.0, 3.0]).unwrap()
    }

    #[test]
    fn reward_rule_and_found_fraction() {
        let g = grid();
        let mut w = World::new(&g, &[Cell::new(1, 0)], &[], None, Rules::default());
        // The zero-weight spawn cell is searched: value 0 -> -2.
        assert_eq!(w.values[1], -2.0);
        assert_eq!(w.found(), 0.0);
        assert_eq!(w.move_drone(0, 2), 10.0); // left onto the 10
        assert_eq!(w.values[0], -2.0);
        assert!((w.found() - 0.5).abs() < 1e-9);
        assert_eq!(w.move_drone(0, 0), -2.0); // back right onto the spawn
        assert_eq!(w.values[1], -4.0);
        assert_eq!(w.move_drone(0, 2), -2.0);
        assert_eq!(
            w.values[0], -4.0,
            "a searched cell drops by 2 more on each landing"
        );
        assert_eq!(w.revisits(), 2);
    }

    #[test]
    fn pos_adds_each_pass_share_under_imperfect_detection() {
        let g = grid();
        let half = Detection::new(0.5).unwrap();
        let spawn = [Cell::new(1, 0)];
        let mut w = World::with_detection(&g, &spawn, &[], None, Rules::default(), half);
        assert_eq!(
            w.move_drone(0, 2),
            10.0,
            "the first pass is worth the prior"
        );
        assert!((w.found() - 0.25).abs() < 1e-9, "half of the 10 of 20");
        assert_eq!(w.values[0], 5.0, "what is left of the cell");
        w.move_drone(0, 0);
        assert_eq!(
            w.move_drone(0, 2),
            5.0,
            "a second pass is worth what is left"
        );
        assert!((w.found() - 0.375).abs() < 1e-9);
        assert_eq!(w.remaining()[0], 2.5);
        assert_eq!(
            w.values[0], 2.5,
            "a searched cell is worth what is left of it"
        );
        // A cell of no prior keeps the revisit penalty.
        assert_eq!(w.values[1], -4.0);
    }

    #[test]
    fn spawn_cell_counts_as_found_once() {
        let g = grid();
        let w = World::new(&g, &[Cell::new(0, 0); 4], &[], None, Rules::default());
        assert!((w.found() - 0.5).abs() < 1e-9);
        assert_eq!(w.visits[0], 1);
        assert_eq!(w.overlap(), 0);
    }

    #[test]
    fn overlap_counts_cells_shared_by_drones() {
        let g = grid();
        let mut w = World::new(
            &g,
            &[Cell::new(0, 0), Cell::new(2, 0)],
            &[],
            None,
            Rules::default(),
        );
        w.move_drone(0, 0); // drone 0 to (1,0)
        w.move_drone(1, 2); // drone 1 to (1,0)
        assert_eq!(w.overlap(), 1);
        assert_eq!(w.revisits(), 1);
    }

    #[test]
    fn pois_deactivate_when_reached() {
        let g = grid();
        let mut w = World::new(
            &g,
            &[Cell::new(0, 0)],
            &[Cell::new(1, 1), Cell::new(2, 1)],
            None,
            Rules::default(),
        );
        assert_eq!(w.active_pois().count(), 2);
        w.move_drone(0, 4);
        assert_eq!(w.active_pois().collect::<Vec<_>>(), vec![Cell::new(2, 1)]);
    }

    /// Proposes the same fixed move for each drone every round.
    struct Fixed(Vec<Option<Action>>);

    impl RoundDriver for Fixed {
        fn propose(&mut self, _world: &World, id: usize) -> Option<Action> {
            self.0[id]
        }
    }

    /// Drone 1 must fly home from (2,1) to (0,0); (1,0) and (1,1) both bring it closer and both hold 5,
    /// so it takes the lower move, left onto (1,1), unless it sees drone 0 search (1,1) first.
    fn homeward_choice(turns: TurnOrder) -> Cell {
        let g = Grid::new(3, 3, vec![5.0; 9]).unwrap();
        let cfg = BatteryConfig {
            capacity: 10,
            recharge_rounds: 1,
            rule: coordinator_free::battery::ReturnRule::Safe { margin: 0 },
        };
        let rules = Rules {
            turns,
            ..Rules::CLAIMS
        };
        let spawns = [Cell::new(1, 2), Cell::new(0, 0)];
        let mut w = World::new(&g, &spawns, &[], Some(cfg), rules);
        w.drones[1].pos = Cell::new(2, 1);
        if let Some(b) = w.drones[1].battery.as_mut() {
            b.level = 1;
        }
        w.play_round(&mut Fixed(vec![Some(3), Some(0)]));
        assert_eq!(w.drones[0].pos, Cell::new(1, 1));
        w.drones[1].pos
    }

    #[test]
    fn battery_reads_the_map_the_drone_observed() {
        // Simultaneous turns: drone 1 knows only the round's start, as a real drone does.
        assert_eq!(homeward_choice(TurnOrder::Simultaneous), Cell::new(1, 1));
        // Sequential turns (the thesis code): it observes after drone 0 moved.
        assert_eq!(homeward_choice(TurnOrder::Sequential), Cell::new(1, 0));
    }

    #[test]
    fn spawn_parsing() {
        assert_eq!("together".parse(), Ok(Spawn::Together));
        assert_eq!("random".parse(), Ok(Spawn::Random));
        assert_eq!("3, 4".parse(), Ok(Spawn::At(Cell::new(3, 4))));
        assert!("3".parse::<Spawn>().is_err());
        assert!("a,b".parse::<Spawn>().is_err());
    }

    proptest! {
        /// Found never decreases, never exceeds 1, and masked random moves never leave the grid.
        #[test]
        fn found_is_monotone_and_moves_stay_on_grid(seed: u64, w in 1usize..9, h in 1usize..9, n in 1usize..5) {
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            let weights: Vec<f32> = (0..w * h).map(|_| rng.random_range(0..4) as f32).collect();
            prop_assume!(weights.iter().any(|&v| v > 0.0));
            let g = Grid::new(w, h, weights).unwrap();
            let spawns = Spawn::Random.cells(&g, n, &mut rng);
            let mut world = World::new(&g, &spawns, &[], None, Rules::default());
            let mut last = world.found();
            let mut walk = Walk(&mut rng);
            for _ in 0..60 {
                world.play_round(&mut walk);
                for d in &world.drones {
                    prop_assert!(g.contains(d.pos));
                }
                let f = world.found();
                prop_assert!(f >= last && f <= 1.0 + 1e-12);
                last = f;
            }
        }
    }
}
