//! The decentralised logic of one search drone, deterministic and free of I/O.
//!
//! Everything here takes inputs (weights, positions, messages, time) and returns decisions; nothing reads a
//! socket, a file or a clock. The trainer's simulator and the `swarm-node` process both build on it; reading
//! and writing files lives in `swarm-files`, the bundled map and policy in `swarm-assets`.

pub mod action;
pub mod battery;
pub mod claims;
pub mod detection;
pub mod drone;
pub mod grid;
pub mod guidance;
pub mod heatmap;
pub mod interest;
pub mod map_layer;
pub mod membership;
pub mod merged_map;
pub mod observation;
pub mod operator_key;
pub mod plan;
pub mod poi;
pub mod policy;
pub mod qtable;
pub mod radio;
pub mod round;
pub mod survivor;
pub mod symmetry;
