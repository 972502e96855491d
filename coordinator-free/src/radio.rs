//! Radio range: which drones hear each other. One rule for the simulator (`swarm-train eval
//! --radio-range`), the deterministic simulation and the launcher's kernel link rules (`swarm-lab
//! launch --netns --radio-range`).

use crate::grid::Cell;

/// Whether drones at `a` and `b` are within `range` cells of each other (Euclidean), so their link is up.
pub fn in_range(a: Cell, b: Cell, range: f64) -> bool {
    let (dx, dy) = (f64::from(a.x - b.x), f64::from(a.y - b.y));
    dx * dx + dy * dy <= range * range
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_is_euclidean_and_inclusive() {
        let o = Cell::new(0, 0);
        assert!(in_range(o, Cell::new(3, 0), 3.0));
        assert!(!in_range(o, Cell::new(3, 1), 3.0), "sqrt(10) > 3");
        assert!(in_range(o, Cell::new(-2, 2), 3.0), "sqrt(8) <= 3");
        assert!(in_range(o, o, 0.0));
        assert!(!in_range(o, Cell::new(1, 1), 1.0));
    }
}
