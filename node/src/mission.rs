//! What every drone of one mission must agree on: map, policy, parameters, and the fingerprint over them.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Result, bail};
use clap::Args;
use coordinator_free::battery::{BatteryConfig, ReturnRule};
use coordinator_free::detection::Detection;
use coordinator_free::drone::mission_fingerprint;
use coordinator_free::grid::{Cell, Grid};
use coordinator_free::heatmap::GridSpec;
use coordinator_free::policy::Policy;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use swarm_assets as bundled;
use swarm_files::heatmap;

/// Mission options shared by `swarm-node run` and the lab's `launch`, `bench` and `inject`; every drone of a mission must get the same.
#[derive(Args, Clone, Debug)]
pub struct MissionArgs {
    /// Heatmap file (csv, npy or png); default: the bundled thesis map.
    #[arg(long, env = "SWARM_HEATMAP")]
    pub heatmap: Option<PathBuf>,
    /// Q-table policy file; default: the bundled policy.
    #[arg(long, env = "SWARM_POLICY")]
    pub policy: Option<PathBuf>,
    /// Mission name: drones of different missions never mix.
    #[arg(long, default_value = "default", env = "SWARM_MISSION")]
    pub mission: String,
    /// Seed of the mission: picks the common spawn cell unless --spawn is given.
    #[arg(long, default_value_t = 1, env = "SWARM_SEED")]
    pub seed: u64,
    /// Common spawn cell X,Y (x east, y north); default: drawn from --seed.
    #[arg(long, value_name = "X,Y", env = "SWARM_SPAWN")]
    pub spawn: Option<Cell>,
    /// Found share that ends the mission.
    #[arg(long, default_value_t = 0.8, env = "SWARM_TARGET")]
    pub target: f64,
    /// Round cap; default: W*H rounds.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), env = "SWARM_CAP_ROUNDS")]
    pub cap_rounds: Option<u32>,
    /// Battery capacity in moves; absent: no battery model.
    #[arg(long, value_name = "MOVES", value_parser = clap::value_parser!(u32).range(1..), env = "SWARM_BATTERY")]
    pub battery: Option<u32>,
    /// Rounds spent at home to recharge (with --battery).
    #[arg(
        long,
        value_name = "R",
        default_value_t = 10,
        requires = "battery",
        env = "SWARM_RECHARGE_ROUNDS"
    )]
    pub recharge_rounds: u32,
    /// When a drone heads home (with --battery): `threshold:PERCENT` or `safe[:MARGIN]`.
    #[arg(long, value_name = "RULE", default_value = "safe", value_parser = parse_rule, requires = "battery", env = "SWARM_RETURN_RULE")]
    pub return_rule: ReturnRule,
    /// Probability that one pass detects a survivor, in (0, 1]; below 1 searched cells keep their
    /// remaining probability and --target counts POS (docs/model.md section 13).
    #[arg(long, default_value = "1", env = "SWARM_POD")]
    pub pod: Detection,
}

fn parse_rule(s: &str) -> Result<ReturnRule, String> {
    s.parse()
}

/// A loaded mission.
#[derive(Clone, Debug)]
pub struct Mission {
    /// The map.
    pub grid: Arc<Grid>,
    /// The policy (Q-table and its observation encoding).
    pub policy: Arc<Policy>,
    /// The fingerprint every message carries.
    pub fingerprint: u64,
    /// Where every drone starts.
    pub spawn: Cell,
    /// Round cap.
    pub cap_rounds: u32,
    /// Found share that ends the mission.
    pub target: f64,
    /// Battery, if modelled.
    pub battery: Option<BatteryConfig>,
    /// The probability that one pass detects a survivor.
    pub detection: Detection,
    /// Where the map came from.
    pub heatmap_name: String,
    /// Where the policy came from.
    pub policy_name: String,
}

impl MissionArgs {
    /// Loads map and policy, checks the parameters, and computes the fingerprint.
    pub fn load(&self) -> Result<Mission> {
        let (heatmap_name, grid) = match &self.heatmap {
            Some(p) => (
                p.display().to_string(),
                heatmap::load_grid(p, &GridSpec::default())?,
            ),
            None => (
                bundled::HEATMAP_NAME.to_string(),
                bundled::heatmap(&GridSpec::default())?,
            ),
        };
        let (policy_name, bytes) = match &self.policy {
            Some(p) => (p.display().to_string(), swarm_files::read(p)?),
            None => (
                bundled::POLICY_NAME.to_string(),
                bundled::POLICY_BYTES.to_vec(),
            ),
        };
        let (policy, meta) = Policy::from_bytes(&policy_name, &bytes)?;
        // A drone observes with claim guidance; a table trained on another guidance would see nonsense.
        if meta.training.guidance != coordinator_free::guidance::Guidance::Claims.name() {
            bail!(
                "{policy_name}: trained with {:?} guidance, but drones observe with claims guidance \
                 (train with `swarm-train train`, whose default rules are claims, or use the bundled policy)",
                meta.training.guidance
            );
        }
        if !(self.target > 0.0 && self.target <= 1.0) {
            bail!("--target must be within (0, 1] (got {})", self.target);
        }
        if grid.total_weight() <= 0.0 {
            bail!("{heatmap_name}: the map has no positive weight to search");
        }
        let spawn = match self.spawn {
            Some(c) if grid.contains(c) => c,
            Some(c) => bail!(
                "--spawn {},{} is off the {}x{} grid",
                c.x,
                c.y,
                grid.width(),
                grid.height()
            ),
            None => {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
                grid.cell(rng.random_range(0..grid.len()))
            }
        };
        let cap = self.cap_rounds.unwrap_or(grid.len() as u32);
        let battery = self.battery_config();
        let mut params = format!(
            "mission={};spawn={},{};target={};cap={cap};battery={:?}",
            self.mission, spawn.x, spawn.y, self.target, battery
        );
        // Drones of different POD never mix; at P = 1 the fingerprint is what it always was.
        if !self.pod.is_certain() {
            params.push_str(&format!(";pod={}", self.pod));
        }
        let fingerprint = mission_fingerprint(&grid, &bytes, &params);
        Ok(Mission {
            grid: Arc::new(grid),
            policy: Arc::new(policy),
            fingerprint,
            spawn,
            cap_rounds: cap,
            target: self.target,
            battery,
            detection: self.pod,
            heatmap_name,
            policy_name,
        })
    }

    /// The same options as command-line arguments, to hand to child processes.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![
            "--mission".into(),
            self.mission.clone(),
            "--seed".into(),
            self.seed.to_string(),
            "--target".into(),
            self.target.to_string(),
        ];
        if let Some(h) = &self.heatmap {
            a.extend(["--heatmap".into(), h.display().to_string()]);
        }
        if let Some(p) = &self.policy {
            a.extend(["--policy".into(), p.display().to_string()]);
        }
        if let Some(c) = self.spawn {
            a.extend(["--spawn".into(), format!("{},{}", c.x, c.y)]);
        }
        if let Some(c) = self.cap_rounds {
            a.extend(["--cap-rounds".into(), c.to_string()]);
        }
        if let Some(b) = self.battery {
            a.extend([
                "--battery".into(),
                b.to_string(),
                "--recharge-rounds".into(),
                self.recharge_rounds.to_string(),
                "--return-rule".into(),
                self.return_rule.to_string(),
            ]);
        }
        if !self.pod.is_certain() {
            a.extend(["--pod".into(), self.pod.to_string()]);
        }
        a
    }

    /// The battery model the three battery options describe, if any.
    pub fn battery_config(&self) -> Option<BatteryConfig> {
        self.battery.map(|capacity| BatteryConfig {
            capacity,
            recharge_rounds: self.recharge_rounds,
            rule: self.return_rule,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        mission: MissionArgs,
    }

    fn mission(flags: &[&str]) -> MissionArgs {
        Cli::parse_from(std::iter::once("swarm-node").chain(flags.iter().copied())).mission
    }

    #[test]
    fn the_pod_keeps_missions_apart_and_p1_keeps_the_old_fingerprint() {
        let certain = mission(&[]).load().expect("bundled mission");
        let half_args = mission(&["--pod", "0.5"]);
        let half = half_args.load().expect("bundled mission");
        assert_ne!(certain.fingerprint, half.fingerprint);
        assert_eq!(half.detection.pod(), 0.5);
        // P = 1 hashes the parameters exactly as before there was a POD.
        let params = format!(
            "mission=default;spawn={},{};target=0.8;cap={};battery=None",
            certain.spawn.x, certain.spawn.y, certain.cap_rounds
        );
        let fp = mission_fingerprint(&certain.grid, bundled::POLICY_BYTES, &params);
        assert_eq!(certain.fingerprint, fp);
        // Child processes get the same POD.
        let args = half_args.to_args();
        let again: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_eq!(
            mission(&again).load().expect("again").fingerprint,
            half.fingerprint
        );
        assert!(!mission(&[]).to_args().contains(&"--pod".to_string()));
    }
}
