//! The `--chaos` spec: a comma-separated list of faults and the rounds they happen at.

use anyhow::{Context, Result, bail};

/// One fault of a chaos spec.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// Kill -9 `n` drones at round `at`.
    Kill { n: usize, at: u32 },
    /// SIGSTOP `n` drones from round `from`, SIGCONT at round `to`.
    Stop { n: usize, from: u32, to: u32 },
    /// Restart `n` killed drones at round `at`.
    Restart { n: usize, at: u32 },
    /// Two groups cut off from each other from round `from` to `to`.
    Partition {
        a: Vec<u16>,
        b: Vec<u16>,
        from: u32,
        to: u32,
    },
    /// Drop this share (percent) of received samples.
    Loss { percent: f64 },
    /// Hold every received sample `ms` ms plus a seeded share of `jitter_ms`.
    Delay { ms: u64, jitter_ms: u64 },
    /// Kill -9 zenoh router `router` (`launch --routers K`) at round `at`.
    KillRouter { router: usize, at: u32 },
}

/// A parsed `--chaos` spec.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Chaos {
    /// The faults, in spec order.
    pub faults: Vec<Fault>,
    /// The spec as given.
    pub spec: String,
}

fn num<T: std::str::FromStr>(s: &str, what: &str) -> Result<T> {
    s.trim()
        .parse()
        .ok()
        .with_context(|| format!("{what}: {s:?} is not a number"))
}

fn range(s: &str, what: &str) -> Result<(u32, u32)> {
    let (a, b) = s
        .split_once('-')
        .with_context(|| format!("{what}: expected FROM-TO rounds, got {s:?}"))?;
    let (a, b) = (num(a, what)?, num(b, what)?);
    if b <= a {
        bail!("{what}: the end round {b} must come after {a}");
    }
    Ok((a, b))
}

fn group(s: &str) -> Result<Vec<u16>> {
    let mut ids = Vec::new();
    for part in s.split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u16, u16) = (num(a, "partition")?, num(b, "partition")?);
                ids.extend(a..=b);
            }
            None => ids.push(num(part, "partition")?),
        }
    }
    if ids.is_empty() {
        bail!("partition: an empty group");
    }
    Ok(ids)
}

impl std::str::FromStr for Chaos {
    type Err = anyhow::Error;

    fn from_str(spec: &str) -> Result<Chaos> {
        let mut faults = Vec::new();
        // Commas separate faults, except inside a partition's groups: split on `,` followed by a letter.
        let mut items: Vec<String> = Vec::new();
        for part in spec.split(',') {
            match items.last_mut() {
                Some(last)
                    if !part.starts_with(|c: char| c.is_ascii_alphabetic())
                        && last.starts_with("partition:") =>
                {
                    last.push(',');
                    last.push_str(part);
                }
                _ => items.push(part.to_string()),
            }
        }
        for item in items.iter().map(|s| s.trim()).filter(|s| !s.is_empty()) {
            let (kind, rest) = item
                .split_once(':')
                .with_context(|| format!("chaos fault {item:?} needs KIND:ARGS"))?;
            let at = |rest: &str| -> Result<(usize, String)> {
                let (n, r) = rest
                    .split_once('@')
                    .with_context(|| format!("{kind}: expected N@ROUND, got {rest:?}"))?;
                Ok((num(n, kind)?, r.to_string()))
            };
            faults.push(match kind {
                "kill" => {
                    let (n, r) = at(rest)?;
                    Fault::Kill {
                        n,
                        at: num(&r, kind)?,
                    }
                }
                "kill-router" => {
                    let (router, r) = at(rest)?;
                    Fault::KillRouter {
                        router,
                        at: num(&r, kind)?,
                    }
                }
                "restart" => {
                    let (n, r) = at(rest)?;
                    Fault::Restart {
                        n,
                        at: num(&r, kind)?,
                    }
                }
                "stop" => {
                    let (n, r) = at(rest)?;
                    let (from, to) = range(&r, kind)?;
                    Fault::Stop { n, from, to }
                }
                "partition" => {
                    let (groups, r) = rest.split_once('@').with_context(|| {
                        format!("partition: expected A|B@FROM-TO, got {rest:?}")
                    })?;
                    let (a, b) = groups.split_once('|').with_context(|| {
                        format!("partition: expected two groups A|B, got {groups:?}")
                    })?;
                    let (from, to) = range(r, kind)?;
                    Fault::Partition {
                        a: group(a)?,
                        b: group(b)?,
                        from,
                        to,
                    }
                }
                "loss" => {
                    let p: f64 = num(rest.trim_end_matches('%'), kind)?;
                    if !(0.0..=100.0).contains(&p) {
                        bail!("loss: {p}% is not a share between 0 and 100");
                    }
                    Fault::Loss { percent: p }
                }
                "delay" => {
                    // `~` is the documented separator (shell-safe); `±` is accepted too.
                    let r = rest.replace('±', "~");
                    let (ms, jitter) = r.split_once('~').unwrap_or((&r, "0"));
                    let ms: u64 = num(ms.trim_end_matches("ms"), kind)?;
                    let jitter_ms: u64 = num(jitter.trim_end_matches("ms"), kind)?;
                    if ms + jitter_ms > 10_000 {
                        bail!("delay: {ms}~{jitter_ms} ms is longer than 10 s");
                    }
                    Fault::Delay { ms, jitter_ms }
                }
                k => {
                    bail!(
                        "unknown chaos fault {k:?} (kill, stop, restart, partition, loss, delay, kill-router)"
                    )
                }
            });
        }
        Ok(Chaos {
            faults,
            spec: spec.to_string(),
        })
    }
}

impl Chaos {
    /// The loss percentage, if any.
    pub fn loss(&self) -> Option<f64> {
        self.faults.iter().find_map(|f| match f {
            Fault::Loss { percent } => Some(*percent),
            _ => None,
        })
    }

    /// The delay and its jitter, ms, if any.
    pub fn delay(&self) -> Option<(u64, u64)> {
        self.faults.iter().find_map(|f| match f {
            Fault::Delay { ms, jitter_ms } => Some((*ms, *jitter_ms)),
            _ => None,
        })
    }

    /// The partition, in the node flag's form `A|B@FROM-TO`, if any.
    pub fn partition_arg(&self) -> Option<String> {
        self.faults.iter().find_map(|f| match f {
            Fault::Partition { a, b, from, to } => {
                let g = |v: &[u16]| {
                    v.iter()
                        .map(|i| i.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                };
                Some(format!("{}|{}@{from}-{to}", g(a), g(b)))
            }
            _ => None,
        })
    }
}

/// `0-3` for a run of ids, `0,2,5` otherwise (mixed: `0-3,5`): the spec's own group syntax.
fn group_text(ids: &[u16]) -> String {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        parts.push(match j - i {
            0 => sorted[i].to_string(),
            1 => format!("{},{}", sorted[i], sorted[j]),
            _ => format!("{}-{}", sorted[i], sorted[j]),
        });
        i = j + 1;
    }
    parts.join(",")
}

/// A fault in the spec's own syntax (`kill:2@40`, `partition:0-3|4-7@50-90`), for summaries and errors.
impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Kill { n, at } => write!(f, "kill:{n}@{at}"),
            Fault::Stop { n, from, to } => write!(f, "stop:{n}@{from}-{to}"),
            Fault::Restart { n, at } => write!(f, "restart:{n}@{at}"),
            Fault::Partition { a, b, from, to } => {
                write!(
                    f,
                    "partition:{}|{}@{from}-{to}",
                    group_text(a),
                    group_text(b)
                )
            }
            Fault::Loss { percent } => write!(f, "loss:{percent}%"),
            Fault::Delay { ms, jitter_ms: 0 } => write!(f, "delay:{ms}"),
            Fault::Delay { ms, jitter_ms } => write!(f, "delay:{ms}~{jitter_ms}"),
            Fault::KillRouter { router, at } => write!(f, "kill-router:{router}@{at}"),
        }
    }
}

impl Fault {
    /// The round a process or partition fault first acts at (none for loss and delay: from the start).
    pub fn round(&self) -> Option<u32> {
        match self {
            Fault::Kill { at, .. } | Fault::Restart { at, .. } | Fault::KillRouter { at, .. } => {
                Some(*at)
            }
            Fault::Stop { from, .. } | Fault::Partition { from, .. } => Some(*from),
            Fault::Loss { .. } | Fault::Delay { .. } => None,
        }
    }
}

impl Chaos {
    /// Refuses, naming the fault, what cannot happen in a mission of `agents` drones that ends by round
    /// `cap_rounds`: drones that do not exist, rounds past the cap, restarts of drones never killed,
    /// kills that leave nobody flying, and a second partition, loss or delay (drones take one of each).
    pub fn check(&self, agents: usize, cap_rounds: u32) -> Result<()> {
        let mut kinds = std::collections::HashSet::new();
        for f in &self.faults {
            if let Some(r) = f.round().filter(|&r| r >= cap_rounds) {
                bail!(
                    "chaos fault {f}: round {r} is never reached, the mission ends by round \
                     {cap_rounds} (--cap-rounds)"
                );
            }
            match f {
                Fault::Kill { n, .. } | Fault::Stop { n, .. } | Fault::Restart { n, .. }
                    if *n == 0 || *n > agents =>
                {
                    bail!(
                        "chaos fault {f}: {n} drones, but the swarm has 1 to {agents} (--agents {agents})"
                    )
                }
                Fault::Partition { a, b, .. } => {
                    let absent: Vec<u16> = a
                        .iter()
                        .chain(b)
                        .copied()
                        .filter(|&id| usize::from(id) >= agents)
                        .collect();
                    if !absent.is_empty() {
                        bail!(
                            "chaos fault {f}: no drone {} (--agents {agents}: drones 0-{})",
                            group_text(&absent),
                            agents - 1
                        );
                    }
                    if let Some(both) = a.iter().find(|id| b.contains(id)) {
                        bail!("chaos fault {f}: drone {both} is on both sides");
                    }
                }
                _ => {}
            }
            let kind = std::mem::discriminant(f);
            let single = matches!(
                f,
                Fault::Partition { .. } | Fault::Loss { .. } | Fault::Delay { .. }
            );
            if single && !kinds.insert(kind) {
                bail!("chaos fault {f}: only one of its kind per spec");
            }
        }
        self.check_lives(agents)
    }

    /// Refuses router faults a launch of `routers` routers (0: a flat mesh) cannot apply, and killing
    /// every router (the drones would have none to fail over to).
    pub fn check_routers(&self, routers: usize) -> Result<()> {
        let mut killed = std::collections::BTreeSet::new();
        for f in &self.faults {
            if let Fault::KillRouter { router, .. } = f {
                if *router >= routers {
                    bail!(
                        "chaos fault {f}: no router {router} (--routers {routers}: {})",
                        match routers {
                            0 => "a flat mesh has none".to_string(),
                            k => format!("routers 0-{}", k - 1),
                        }
                    );
                }
                killed.insert(*router);
                if killed.len() == routers {
                    bail!(
                        "chaos fault {f}: kills the last router, the drones would have none left"
                    );
                }
            }
        }
        Ok(())
    }

    /// Walks kills and restarts in round order (spec order within a round): a restart needs a drone
    /// killed before it, and a kill must leave a drone flying.
    fn check_lives(&self, agents: usize) -> Result<()> {
        let mut events: Vec<(u32, usize, &Fault)> = self
            .faults
            .iter()
            .enumerate()
            .filter_map(|(i, f)| match f {
                Fault::Kill { at, .. } | Fault::Restart { at, .. } => Some((*at, i, f)),
                _ => None,
            })
            .collect();
        events.sort_by_key(|&(at, i, _)| (at, i));
        let (mut alive, mut dead) = (agents, 0);
        for (_, _, f) in events {
            match f {
                Fault::Kill { n, .. } if *n >= alive => bail!(
                    "chaos fault {f}: {alive} drones fly then, killing {n} leaves none to finish the mission"
                ),
                Fault::Kill { n, .. } => (alive, dead) = (alive - n, dead + n),
                Fault::Restart { n, .. } if *n > dead => bail!(
                    "chaos fault {f}: only {dead} drones are killed before it (restart starts killed drones again)"
                ),
                Fault::Restart { n, .. } => (alive, dead) = (alive + n, dead - n),
                _ => {}
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_issue_spec_parses() {
        let c: Chaos = "kill:2@40,stop:1@30-60,restart:1@80,partition:0-3|4-7@50-90,loss:10%"
            .parse()
            .expect("spec");
        assert_eq!(
            c.faults,
            vec![
                Fault::Kill { n: 2, at: 40 },
                Fault::Stop {
                    n: 1,
                    from: 30,
                    to: 60
                },
                Fault::Restart { n: 1, at: 80 },
                Fault::Partition {
                    a: vec![0, 1, 2, 3],
                    b: vec![4, 5, 6, 7],
                    from: 50,
                    to: 90
                },
                Fault::Loss { percent: 10.0 },
            ]
        );
        assert_eq!(c.loss(), Some(10.0));
        assert_eq!(c.partition_arg().as_deref(), Some("0,1,2,3|4,5,6,7@50-90"));
        let p: Chaos = "partition:0,2|1,3@5-9,kill:1@3".parse().expect("spec");
        assert_eq!(p.faults.len(), 2);
        assert!("kill:2".parse::<Chaos>().is_err());
        assert!("stop:1@9-3".parse::<Chaos>().is_err());
        assert!("loss:120%".parse::<Chaos>().is_err());
        assert!("smash:1@2".parse::<Chaos>().is_err());
    }

    #[test]
    fn faults_print_in_the_spec_syntax() {
        let spec =
            "kill:2@40,stop:1@30-60,restart:1@80,partition:0-3|4-7@50-90,loss:10%,delay:30~10";
        let c: Chaos = spec.parse().expect("spec");
        let back: Vec<String> = c.faults.iter().map(ToString::to_string).collect();
        assert_eq!(back.join(","), spec);
        let c: Chaos = "kill-router:1@12,kill:1@3".parse().expect("spec");
        assert_eq!(c.faults[0], Fault::KillRouter { router: 1, at: 12 });
        assert_eq!(c.faults[0].to_string(), "kill-router:1@12");
        let c: Chaos = "partition:5,0,1|2,4,6-8@3-9,delay:5".parse().expect("spec");
        assert_eq!(c.faults[0].to_string(), "partition:0,1,5|2,4,6-8@3-9");
        assert_eq!(c.faults[1].to_string(), "delay:5");
    }

    fn refusal(spec: &str, agents: usize) -> String {
        let c: Chaos = spec.parse().expect("spec");
        match c.check(agents, 900) {
            Ok(()) => panic!("{spec} with {agents} drones accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn faults_that_cannot_happen_are_refused_naming_the_fault() {
        let ok: Chaos = "kill:2@10,stop:1@8-20,restart:1@18,partition:0-3|4-7@12-24,loss:10%"
            .parse()
            .expect("spec");
        ok.check(8, 900).expect("fits 8 drones");
        let e = refusal("partition:0-3|4-7@50-90", 4);
        assert!(
            e.contains("partition:0-3|4-7@50-90") && e.contains("no drone 4-7"),
            "{e}"
        );
        let e = refusal("kill:1@900", 8);
        assert!(
            e.contains("kill:1@900") && e.contains("never reached"),
            "{e}"
        );
        let e = refusal("kill:1@5,restart:2@9", 8);
        assert!(e.contains("restart:2@9") && e.contains("only 1"), "{e}");
        let e = refusal("restart:1@9,kill:1@20", 8);
        assert!(e.contains("restart:1@9"), "{e}");
        let e = refusal("kill:2@5,kill:2@9", 4);
        assert!(e.contains("kill:2@9") && e.contains("leaves none"), "{e}");
        assert!(refusal("stop:5@1-3", 4).contains("stop:5@1-3"));
        assert!(refusal("kill:0@3", 4).contains("kill:0@3"));
        assert!(refusal("partition:0-2|2-3@1-3", 4).contains("both sides"));
        assert!(refusal("loss:5%,loss:10%", 4).contains("loss:10%"));
        let c: Chaos = "kill-router:1@10".parse().expect("spec");
        c.check(8, 900).expect("drones are not routers");
        c.check_routers(2).expect("router 1 of 2");
        let e = c.check_routers(0).expect_err("flat mesh").to_string();
        assert!(
            e.contains("kill-router:1@10") && e.contains("flat mesh"),
            "{e}"
        );
        assert!(c.check_routers(1).is_err());
        let both: Chaos = "kill-router:0@5,kill-router:1@10".parse().expect("spec");
        let e = both.check_routers(2).expect_err("both").to_string();
        assert!(
            e.contains("kill-router:1@10") && e.contains("last router"),
            "{e}"
        );
        assert!(
            "kill-router:1@900"
                .parse::<Chaos>()
                .expect("spec")
                .check(8, 900)
                .is_err()
        );
        // A restart at the kill's round, after it in the spec, starts the drone just killed.
        let c: Chaos = "kill:1@5,restart:1@5".parse().expect("spec");
        c.check(4, 900).expect("kill then restart");
    }

    #[test]
    fn delay_parses_with_and_without_jitter() {
        let c: Chaos = "delay:30,loss:10%".parse().expect("spec");
        assert_eq!(c.delay(), Some((30, 0)));
        let c: Chaos = "delay:30ms~10ms".parse().expect("spec");
        assert_eq!(
            c.faults,
            vec![Fault::Delay {
                ms: 30,
                jitter_ms: 10
            }]
        );
        let c: Chaos = "partition:0,1|2@3-9,delay:5±2".parse().expect("spec");
        assert_eq!(c.delay(), Some((5, 2)));
        assert_eq!(c.partition_arg().as_deref(), Some("0,1|2@3-9"));
        assert!("delay:-3".parse::<Chaos>().is_err());
        assert!("delay:abc".parse::<Chaos>().is_err());
        assert!("delay:30~x".parse::<Chaos>().is_err());
        assert!("delay:20000".parse::<Chaos>().is_err());
    }
}
