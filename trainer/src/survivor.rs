//! The simulated survivor of an eval episode (docs/model.md "Detection"): the draw and the per-pass
//! detection are `coordinator_free::survivor`'s, shared with `swarm-lab launch`; here it watches a
//! [`World`]'s passes.

pub use coordinator_free::survivor::Survivor;

use crate::world::World;

/// Rolling detection for the passes a simulated episode flew.
pub trait ObserveWorld {
    /// Rolls detection for every pass over the survivor's cell since the last call.
    fn observe(&mut self, world: &World);
}

impl ObserveWorld for Survivor {
    fn observe(&mut self, world: &World) {
        self.observe_passes(world.visits[self.cell], world.round);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Rules;
    use coordinator_free::detection::Detection;
    use coordinator_free::grid::{Cell, Grid};

    #[test]
    fn each_pass_detects_with_the_pod() {
        let g = Grid::new(2, 1, vec![1.0, 0.0]).unwrap();
        let spawn = [Cell::new(1, 0)];
        // Certain detection: the first pass finds them.
        let mut w = World::new(&g, &spawn, &[], None, Rules::default());
        let mut s = Survivor::draw(&g, Detection::CERTAIN, 3, 0);
        assert_eq!(s.cell, 0);
        s.observe(&w);
        assert!(!s.is_found());
        w.move_drone(0, 2);
        w.round = 1;
        s.observe(&w);
        assert_eq!(s.found_at, Some(1));
        // POD 0.3: about 30% of first passes find them.
        let pod = Detection::new(0.3).unwrap();
        let found = (0..1000)
            .filter(|&e| {
                let mut w = World::with_detection(&g, &spawn, &[], None, Rules::default(), pod);
                let mut s = Survivor::draw(&g, pod, 3, e);
                w.move_drone(0, 2);
                s.observe(&w);
                s.is_found()
            })
            .count();
        assert!((240..360).contains(&found), "{found}");
    }
}
