//! `launch --operator-at ROUND:ARGS`: fires an operator's map update into the mission while it flies
//! (for tests and demos). The launcher starts `swarm-node operator ... --at-round ROUND ARGS` beside the
//! drones; the operator waits for that round itself (it hears the drones' rounds), publishes, and
//! prints what it did, which the summary keeps.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use node::mission::MissionArgs;

use super::LaunchArgs;
use super::drones::tie_to_launcher;

/// One `--operator-at`: the round, and the operator's own options (`--clue-cell 3,4 --radius-cells 2
/// --weight 10`, or `--heatmap FILE`), split at whitespace.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OperatorAt {
    /// The mission round to publish at.
    pub round: u32,
    /// The operator's options.
    pub args: Vec<String>,
}

impl std::str::FromStr for OperatorAt {
    type Err = String;

    /// Parses `ROUND:ARGS`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (round, rest) = s.split_once(':').ok_or_else(|| {
            format!(
                "{s:?}: expected ROUND:ARGS, e.g. 10:--clue-cell 3,4 --radius-cells 2 --weight 20"
            )
        })?;
        let round = round
            .trim()
            .parse()
            .map_err(|_| format!("{s:?}: the round {round:?} is not a whole number"))?;
        let args: Vec<String> = rest.split_whitespace().map(str::to_string).collect();
        if args.is_empty() {
            return Err(format!("{s:?}: no operator options after the round"));
        }
        Ok(OperatorAt { round, args })
    }
}

impl std::fmt::Display for OperatorAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.round, self.args.join(" "))
    }
}

/// The mission's options as the operator takes them: its map is `--mission-heatmap` there.
fn mission_args(mission: &MissionArgs) -> Vec<String> {
    mission
        .to_args()
        .into_iter()
        .map(|a| match a.as_str() {
            "--heatmap" => "--mission-heatmap".to_string(),
            _ => a,
        })
        .collect()
}

/// A started operator and where its output goes.
pub struct Operator {
    child: Child,
    out: PathBuf,
}

/// Starts the operator of `at` against the drone at `endpoint`, for the mission (and credentials and
/// timeout) of `launch`; its stdout goes to `dir/operator-K.json`.
pub fn start(
    node: &Path,
    at: &OperatorAt,
    k: usize,
    endpoint: &str,
    launch: &LaunchArgs,
    dir: &Path,
) -> Result<Operator> {
    let out = dir.join(format!("operator-{k}.json"));
    let file =
        std::fs::File::create(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut cmd = Command::new(node);
    cmd.args(["operator", "--connect", endpoint])
        .args(mission_args(&launch.mission))
        .args(["--at-round".into(), at.round.to_string()])
        .args(["--timeout-s".into(), launch.timeout_s.to_string()])
        .args(&at.args);
    if let Some(d) = &launch.secure {
        cmd.arg("--secure").arg(d);
    }
    if std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", "warn,zenoh=off");
    }
    cmd.stdin(Stdio::null()).stdout(file);
    tie_to_launcher(&mut cmd);
    let child = cmd
        .spawn()
        .with_context(|| format!("starting the operator ({})", node.display()))?;
    Ok(Operator { child, out })
}

impl Operator {
    /// Waits up to `grace` for it to exit (killing it after), and returns what it printed, or why not.
    pub fn finish(mut self, grace: Duration) -> String {
        let end = Instant::now() + grace;
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break Some(s),
                Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(20)),
                _ => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    break None;
                }
            }
        };
        let printed = std::fs::read_to_string(&self.out).unwrap_or_default();
        match status {
            Some(s) if s.success() => printed.trim().to_string(),
            Some(s) => format!("operator failed ({s}): {}", printed.trim()),
            None => "operator still running when the drones stopped: killed".to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operator_at_parses_and_prints_back() {
        let a: OperatorAt = "12:--clue-cell 3,4  --radius-cells 2 --weight 20"
            .parse()
            .expect("parses");
        assert_eq!(a.round, 12);
        assert_eq!(
            a.args,
            [
                "--clue-cell",
                "3,4",
                "--radius-cells",
                "2",
                "--weight",
                "20"
            ]
        );
        assert_eq!(a.to_string().parse::<OperatorAt>(), Ok(a));
        for bad in ["--clue-cell 3,4", "x:--weight 2", "5:", "5:   "] {
            assert!(bad.parse::<OperatorAt>().is_err(), "{bad:?}");
        }
    }
}
