//! Procedural heatmaps of any size, for training and for tests on maps the thesis never saw.
//!
//! Each kind mimics a shape lost-person models produce: a ring around a last-known point (people are
//! often found at a typical distance from it), trails and rivers (people follow linear features),
//! isolated peaks (shelters, viewpoints) with nothing in between, and a mix of all of them.

use std::f32::consts::TAU;

use coordinator_free::grid::{Grid, GridError};
use rand::{Rng, SeedableRng};

use crate::SimRng;

/// The kinds of map the generator makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapKind {
    /// A ring around an off-centre last-known point.
    Ring,
    /// A few winding trails from a trailhead, likelier near it.
    Trail,
    /// One long meandering river crossing the map.
    River,
    /// A handful of isolated peaks and no gradient between them.
    Peaks,
    /// Ring, trail and peaks together.
    Mixed,
}

/// Every kind, in the order the suite uses.
pub const KINDS: [MapKind; 5] = [
    MapKind::Ring,
    MapKind::Trail,
    MapKind::River,
    MapKind::Peaks,
    MapKind::Mixed,
];

impl MapKind {
    /// Command-line name.
    pub fn name(self) -> &'static str {
        match self {
            MapKind::Ring => "ring",
            MapKind::Trail => "trail",
            MapKind::River => "river",
            MapKind::Peaks => "peaks",
            MapKind::Mixed => "mixed",
        }
    }
}

impl std::str::FromStr for MapKind {
    type Err = String;

    /// Parses a kind name.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        KINDS.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            format!("map kind must be one of ring, trail, river, peaks, mixed (got {s:?})")
        })
    }
}

/// A raw field of non-negative values, row-major, south row first like [`Grid`].
struct Field {
    n: usize,
    v: Vec<f32>,
}

impl Field {
    fn new(n: usize) -> Self {
        Field {
            n,
            v: vec![0.0; n * n],
        }
    }

    /// Adds a Gaussian blob of height `h` and spread `sigma` (cells) at `(x, y)`, cut at 3 sigma.
    fn blob(&mut self, x: f32, y: f32, sigma: f32, h: f32) {
        let r = (3.0 * sigma).ceil() as i32;
        let (cx, cy) = (x.round() as i32, y.round() as i32);
        for yy in (cy - r).max(0)..=(cy + r).min(self.n as i32 - 1) {
            for xx in (cx - r).max(0)..=(cx + r).min(self.n as i32 - 1) {
                let d2 = (xx as f32 - x).powi(2) + (yy as f32 - y).powi(2);
                let i = yy as usize * self.n + xx as usize;
                self.v[i] = self.v[i].max(h * (-d2 / (2.0 * sigma * sigma)).exp());
            }
        }
    }

    /// Lays a polyline of blobs from `from` heading `angle`, turning randomly, its height falling off.
    fn path(
        &mut self,
        rng: &mut SimRng,
        from: (f32, f32),
        mut angle: f32,
        len: usize,
        width: f32,
        turn: f32,
    ) {
        let n = self.n as f32;
        let (mut x, mut y) = from;
        for k in 0..len {
            let h = 1.0 - 0.6 * k as f32 / len as f32;
            self.blob(x, y, width, h);
            angle += rng.random_range(-turn..=turn);
            x += angle.cos();
            y += angle.sin();
            if x < 0.0 || y < 0.0 || x >= n || y >= n {
                break;
            }
        }
    }

    fn add(&mut self, other: &Field, scale: f32) {
        for (a, b) in self.v.iter_mut().zip(&other.v) {
            *a = a.max(b * scale);
        }
    }
}

fn ring(rng: &mut SimRng, n: usize) -> Field {
    let nf = n as f32;
    let mut f = Field::new(n);
    // Off-centre last-known point, ring radius and width scaled to the map.
    let (lx, ly) = (
        rng.random_range(0.3..0.7) * nf,
        rng.random_range(0.3..0.7) * nf,
    );
    let radius = rng.random_range(0.15..0.3) * nf;
    let width = (0.04 * nf).max(1.0);
    let phase = rng.random_range(0.0..TAU);
    for y in 0..n {
        for x in 0..n {
            let (dx, dy) = (x as f32 - lx, y as f32 - ly);
            let r = (dx * dx + dy * dy).sqrt();
            // The ring is heavier on one side (terrain), never uniform.
            let bias = 0.6 + 0.4 * (dy.atan2(dx) + phase).cos();
            f.v[y * n + x] = bias * (-(r - radius).powi(2) / (2.0 * width * width)).exp();
        }
    }
    f
}

fn trail(rng: &mut SimRng, n: usize) -> Field {
    let nf = n as f32;
    let mut f = Field::new(n);
    let (hx, hy) = (
        rng.random_range(0.2..0.8) * nf,
        rng.random_range(0.2..0.8) * nf,
    );
    let trails = rng.random_range(2..=4);
    for _ in 0..trails {
        let angle = rng.random_range(0.0..TAU);
        f.path(rng, (hx, hy), angle, (0.8 * nf) as usize, 0.8, 0.35);
    }
    f
}

fn river(rng: &mut SimRng, n: usize) -> Field {
    let nf = n as f32;
    let mut f = Field::new(n);
    // Enter on the west edge, meander east.
    let y0 = rng.random_range(0.2..0.8) * nf;
    let heading = rng.random_range(-0.4..0.4);
    f.path(rng, (0.0, y0), heading, 3 * n, (0.02 * nf).max(0.9), 0.25);
    f
}

fn peaks(rng: &mut SimRng, n: usize) -> Field {
    let nf = n as f32;
    let mut f = Field::new(n);
    let count = rng.random_range(4..=8);
    for _ in 0..count {
        let (x, y) = (
            rng.random_range(0.05..0.95) * nf,
            rng.random_range(0.05..0.95) * nf,
        );
        f.blob(
            x,
            y,
            rng.random_range(0.6..(0.03 * nf).max(1.2)),
            rng.random_range(0.4..1.0),
        );
    }
    f
}

/// Generates an `n` x `n` map of `kind` from `seed`, with weights in [0, 10].
///
/// Values below 5% of the maximum are cut to exactly zero: real models leave most of an area empty, and
/// isolated peaks must have no gradient between them.
pub fn generate(kind: MapKind, n: usize, seed: u64) -> Result<Grid, GridError> {
    let mut rng = SimRng::seed_from_u64(seed ^ 0x005E_ED0F_4A75);
    let n = n.max(4);
    let mut f = match kind {
        MapKind::Ring => ring(&mut rng, n),
        MapKind::Trail => trail(&mut rng, n),
        MapKind::River => river(&mut rng, n),
        MapKind::Peaks => peaks(&mut rng, n),
        MapKind::Mixed => {
            let mut f = ring(&mut rng, n);
            f.add(&trail(&mut rng, n), 0.8);
            f.add(&peaks(&mut rng, n), 1.0);
            f
        }
    };
    let max = f.v.iter().copied().fold(0.0f32, f32::max);
    if max > 0.0 {
        for v in f.v.iter_mut() {
            let scaled = *v / max * 10.0;
            // Three significant decimals keep the CSV small without changing any ordering that matters.
            *v = if scaled < 0.5 {
                0.0
            } else {
                (scaled * 1000.0).round() / 1000.0
            };
        }
    }
    Grid::new(n, n, f.v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_is_valid_deterministic_and_sparse() {
        for kind in KINDS {
            for n in [8, 30, 64] {
                let a = generate(kind, n, 3).unwrap();
                let b = generate(kind, n, 3).unwrap();
                assert_eq!(a, b, "{kind:?} {n} is deterministic");
                assert_eq!((a.width(), a.height()), (n, n));
                let max = a.weights().iter().copied().fold(0.0, f32::max);
                assert!((max - 10.0).abs() < 1e-3, "{kind:?} {n}: max {max}");
                let zero = a.weights().iter().filter(|&&w| w == 0.0).count();
                assert!(zero > 0, "{kind:?} {n} has empty cells");
            }
            assert_ne!(
                generate(kind, 30, 1).unwrap(),
                generate(kind, 30, 2).unwrap()
            );
        }
    }

    #[test]
    fn peaks_have_no_gradient_between_them() {
        let g = generate(MapKind::Peaks, 64, 11).unwrap();
        let zero = g.weights().iter().filter(|&&w| w == 0.0).count();
        assert!(
            zero as f64 > 0.8 * g.len() as f64,
            "peaks map is mostly empty ({zero} zeros)"
        );
    }

    #[test]
    fn kinds_parse() {
        assert_eq!("river".parse(), Ok(MapKind::River));
        assert!("lake".parse::<MapKind>().is_err());
    }
}
