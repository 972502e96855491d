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
                    bail!("unknown chaos fault {k:?} (kill, stop, restart, partition, loss, delay)")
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
