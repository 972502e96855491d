//! Guidance: the one point a drone's POI-direction observation points to.
//!
//! Seed mode points to the nearest active POI placed once from the heatmap. Claim guidance points to the
//! drone's claimed target: the unsearched cell with the best weight / (distance + 1)^e that no other
//! drone has reserved in its bundle (`crate::plan`). A drone computes it from its own merged map and the claims it has heard, so the
//! swarm's shared state steers it without any central planner, and the observation stays local: eight
//! neighbours plus one direction.

use std::str::FromStr;

use crate::grid::{Cell, Grid};

/// Which point the POI-direction part of the observation points to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Guidance {
    /// The nearest active POI (the thesis).
    #[default]
    SeedPois,
    /// The drone's claimed target (see the module docs).
    Claims,
}

impl Guidance {
    /// The name recorded in Q-table files.
    pub fn name(self) -> &'static str {
        match self {
            Guidance::SeedPois => "seed-pois",
            Guidance::Claims => "claims",
        }
    }
}

impl FromStr for Guidance {
    type Err = String;

    /// Parses `seed-pois` or `claims`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "seed-pois" => Ok(Guidance::SeedPois),
            "claims" => Ok(Guidance::Claims),
            _ => Err(format!("guidance must be seed-pois or claims (got {s:?})")),
        }
    }
}

impl std::fmt::Display for Guidance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Exponent of the distance falloff in the claim-greedy reference planner's score.
pub const FALLOFF_EXPONENT: f32 = 1.5;

/// Exponent of the distance falloff in claim guidance. 2 measured best with the id-ordered claims
/// (docs/benchmarks.md, "Choices, measured"); with best-first claims of two-cell bundles, 1.5 measured
/// best of 1.25-2 on the held-out maps (docs/benchmarks.md, "The decentralised planner").
pub const CLAIM_EXPONENT: f32 = 1.5;

/// The claim-guidance exponent under `detection`: [`CLAIM_EXPONENT`] at P = 1; below it claim-greedy's
/// 1.5, which measured faster to the POS target on the held-out maps (docs/benchmarks.md, "Imperfect
/// detection"): when a target is a cell's remaining probability, far heavy cells stay worth the trip.
pub fn claim_exponent(detection: crate::detection::Detection) -> f32 {
    if detection.is_certain() {
        CLAIM_EXPONENT
    } else {
        FALLOFF_EXPONENT
    }
}

/// Scores candidate targets: weight / (Chebyshev distance + 1)^1.5, with the falloff tabulated.
#[derive(Clone, Debug)]
pub struct TargetScorer {
    falloff: Vec<f32>,
    /// The falloff's exponent, for arrival times past the table ([`TargetScorer::score_on_arrival`]).
    exponent: f32,
}

impl TargetScorer {
    /// A scorer for distances up to the grid's span, with the claim-greedy exponent 1.5.
    pub fn new(grid: &Grid) -> Self {
        Self::with_exponent(grid, FALLOFF_EXPONENT)
    }

    /// A scorer with score = mass / (distance + 1)^exponent.
    pub fn with_exponent(grid: &Grid, exponent: f32) -> Self {
        let span = grid.width().max(grid.height());
        TargetScorer {
            falloff: (0..=span)
                .map(|d| (d as f32 + 1.0).powf(-exponent))
                .collect(),
            exponent,
        }
    }

    /// Score of a cell of weight `w` reached after `t` moves: `w / (t + 1)^exponent`, computed past the
    /// table's span (a sequence of targets can arrive later than any one distance).
    pub fn score_on_arrival(&self, w: f32, t: usize) -> f32 {
        match self.falloff.get(t) {
            Some(&f) => w * f,
            None => w * (t as f32 + 1.0).powf(-self.exponent),
        }
    }

    /// Score of a cell of weight `w` at distance `d` (a distance past the span scores as the span).
    pub fn score(&self, w: f32, d: usize) -> f32 {
        w * self.falloff[d.min(self.falloff.len() - 1)]
    }

    /// The best-scoring cell among `candidates` (cell indices of unsearched cells with positive weight)
    /// that is not in `taken`; the lowest index wins ties, so every drone computes the same answer.
    pub fn best(&self, grid: &Grid, candidates: &[u32], pos: Cell, taken: &[Cell]) -> Option<Cell> {
        let mut best: Option<(f32, u32)> = None;
        for &i in candidates {
            let c = grid.cell(i as usize);
            let s = self.score(grid.weights()[i as usize], c.chebyshev(pos) as usize);
            if best.is_none_or(|(bs, _)| s > bs) && !taken.contains(&c) {
                best = Some((s, i));
            }
        }
        best.map(|(_, i)| grid.cell(i as usize))
    }
}

impl TargetScorer {
    /// Like [`TargetScorer::best`], but scoring each candidate by `mass[i]` (a cell's remaining
    /// probability under imperfect detection) and skipping the cell at `pos` itself.
    pub fn best_remaining(
        &self,
        grid: &Grid,
        mass: &[f32],
        candidates: &[u32],
        pos: Cell,
        taken: &[Cell],
    ) -> Option<Cell> {
        let mut best: Option<(f32, u32)> = None;
        for &i in candidates {
            let c = grid.cell(i as usize);
            let d = c.chebyshev(pos) as usize;
            let m = mass.get(i as usize).copied().unwrap_or(0.0);
            if d == 0 || m <= 0.0 {
                continue;
            }
            let s = self.score(m, d);
            if best.is_none_or(|(bs, _)| s > bs) && !taken.contains(&c) {
                best = Some((s, i));
            }
        }
        best.map(|(_, i)| grid.cell(i as usize))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn score_trades_weight_against_distance() {
        let mut w = vec![0.0; 20];
        w[2] = 1.0; // near, light
        w[19] = 10.0; // far, heavy
        let g = Grid::new(20, 1, w).unwrap();
        let s = TargetScorer::new(&g);
        let candidates = [2u32, 19];
        // From x=0: 1/3^1.5 = 0.19 vs 10/20^1.5 = 0.11: the near one.
        assert_eq!(
            s.best(&g, &candidates, Cell::new(0, 0), &[]),
            Some(Cell::new(2, 0))
        );
        // From x=10: 1/9^1.5 = 0.04 vs 10/10^1.5 = 0.32: the heavy one.
        assert_eq!(
            s.best(&g, &candidates, Cell::new(10, 0), &[]),
            Some(Cell::new(19, 0))
        );
        // Claimed by another drone: skipped.
        assert_eq!(
            s.best(&g, &candidates, Cell::new(10, 0), &[Cell::new(19, 0)]),
            Some(Cell::new(2, 0))
        );
        assert_eq!(s.best(&g, &[], Cell::new(10, 0), &[]), None);
    }

    #[test]
    fn parses_names() {
        assert_eq!("claims".parse(), Ok(Guidance::Claims));
        assert_eq!("seed-pois".parse(), Ok(Guidance::SeedPois));
        assert!("x".parse::<Guidance>().is_err());
        assert_eq!(Guidance::Claims.to_string(), "claims");
    }
}
