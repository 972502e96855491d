//! Simulator, Q-learning trainer, evaluator and baseline planners for the drone swarm.

pub mod bench;
pub mod bounds;
pub mod commands;
pub mod eval;
pub mod field;
pub mod generate;
pub mod planner;
pub mod plot;
pub mod radio;
pub mod survivor;
pub mod train;
pub mod twin;
pub mod world;

/// The seeded generator every simulation uses: portable and fast, so a seed replays on any machine.
pub type SimRng = rand_xoshiro::Xoshiro256PlusPlus;
