//! SIGINT and SIGTERM to the launcher: caught, so the launch ends its drones itself, removes its scratch
//! folder and prints what finished, instead of dying and leaving the drones flying.

use std::sync::Mutex;
use std::sync::atomic::{AtomicI32, Ordering};

use anyhow::{Context, Result};

use crate::summary::Summary;

/// The signal caught (0: none yet).
static CAUGHT: AtomicI32 = AtomicI32::new(0);

/// Catches SIGINT and SIGTERM from now on (once per process; later calls do nothing).
pub fn catch() -> Result<()> {
    static INSTALLED: Mutex<bool> = Mutex::new(false);
    let mut installed = INSTALLED.lock().unwrap_or_else(|e| e.into_inner());
    if *installed {
        return Ok(());
    }
    use tokio::signal::unix::{SignalKind, signal};
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("a runtime for the signal handler")?;
    let (mut int, mut term) = {
        let _in_rt = rt.enter();
        let s = |k| signal(k).context("installing a signal handler");
        (s(SignalKind::interrupt())?, s(SignalKind::terminate())?)
    };
    std::thread::Builder::new()
        .name("launch-signals".into())
        .spawn(move || {
            rt.block_on(async {
                loop {
                    let sig = tokio::select! {
                        _ = int.recv() => libc::SIGINT,
                        _ = term.recv() => libc::SIGTERM,
                    };
                    CAUGHT.store(sig, Ordering::SeqCst);
                }
            })
        })
        .context("starting the signal handler")?;
    *installed = true;
    Ok(())
}

/// The signal caught since [`catch`], if any.
pub fn caught() -> Option<i32> {
    match CAUGHT.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// A launch ended by a signal: its drones were killed; `summary` covers the reports written before.
#[derive(Debug)]
pub struct Interrupted {
    /// The signal: `libc::SIGINT` or `libc::SIGTERM`.
    pub signal: i32,
    /// What the drones that had finished reported.
    pub summary: Box<Summary>,
}

impl Interrupted {
    /// The signal's name.
    pub fn signal_name(&self) -> &'static str {
        match self.signal {
            libc::SIGINT => "SIGINT",
            libc::SIGTERM => "SIGTERM",
            _ => "a signal",
        }
    }

    /// The shell's convention for a process ended by the signal: 128 + its number (130, 143).
    pub fn exit_code(&self) -> u8 {
        u8::try_from(128 + self.signal).unwrap_or(1)
    }
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "launch interrupted by {}: every drone was stopped; the summary above covers the {} of {} that had reported",
            self.signal_name(),
            self.summary.alive_at_end,
            self.summary.agents
        )
    }
}

impl std::error::Error for Interrupted {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_shell() {
        let s = crate::summary::summarize(2, Vec::new(), 0.8, 0.0);
        let i = |signal| Interrupted {
            signal,
            summary: Box::new(s.clone()),
        };
        assert_eq!(i(libc::SIGINT).exit_code(), 130);
        assert_eq!(i(libc::SIGTERM).exit_code(), 143);
        assert!(i(libc::SIGTERM).to_string().contains("SIGTERM"));
        assert!(i(libc::SIGINT).to_string().contains("0 of 2"));
    }
}
