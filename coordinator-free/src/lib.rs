//! The decentralised logic of one search drone, deterministic and free of I/O.
//!
//! Everything here takes inputs (weights, positions, messages, time) and returns decisions; nothing reads a
//! socket or a clock. The trainer's simulator and the `swarm-node` process both build on it.

pub mod action;
pub mod atomic_file;
pub mod battery;
pub mod bundled;
pub mod claims;
pub mod drone;
pub mod grid;
pub mod guidance;
pub mod heatmap;
pub mod membership;
pub mod merged_map;
pub mod observation;
pub mod poi;
pub mod policy;
pub mod qtable;
pub mod round;
pub mod symmetry;
