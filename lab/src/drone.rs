//! `swarm-lab drone`: one drone exactly as `swarm-node run` flies it, with the lab's in-drone faults
//! and recorder ([`crate::chaos::filters`]) plugged into its fault seam. The launcher starts drones this
//! way when `--chaos` asks for them.

use anyhow::Result;
use clap::Args;
use node::drone::{DroneReport, RunArgs};

use crate::chaos::filters::{FaultArgs, LabFaults};

/// Options of `drone`: those of `swarm-node run`, plus the fault spec.
#[derive(Args, Clone, Debug)]
pub struct DroneArgs {
    /// The drone.
    #[command(flatten)]
    pub run: RunArgs,
    /// Its in-drone faults and recorder.
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Flies the drone with the lab's faults in its seam.
pub fn drone(a: DroneArgs) -> Result<DroneReport> {
    let faults = LabFaults::new(&a.faults, a.run.id)?;
    node::fly(a.run, Box::new(faults))
}
