//! SIGINT and SIGTERM to the launcher: caught, so the launch ends its drones itself, removes its scratch
//! folder and prints what finished, instead of dying and leaving the drones flying. An error while the
//! drones fly ends the launch the same way.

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

/// Why a launch ended before its drones did.
#[derive(Debug)]
pub enum Cause {
    /// A signal: `libc::SIGINT` or `libc::SIGTERM`.
    Signal(i32),
    /// An error of the launcher's own while the drones flew (e.g. a chaos restart that failed).
    Error(anyhow::Error),
}

/// A launch ended early: its drones were killed; `summary` covers the reports written before.
#[derive(Debug)]
pub struct Interrupted {
    /// Why.
    pub cause: Cause,
    /// What the drones that had finished reported.
    pub summary: Box<Summary>,
}

impl Interrupted {
    /// The shell's convention: 128 + the signal's number (130, 143); 1 after an error.
    pub fn exit_code(&self) -> u8 {
        match self.cause {
            Cause::Signal(s) => u8::try_from(128 + s).unwrap_or(1),
            Cause::Error(_) => 1,
        }
    }
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.cause {
            Cause::Signal(libc::SIGINT) => write!(f, "launch interrupted by SIGINT")?,
            Cause::Signal(libc::SIGTERM) => write!(f, "launch interrupted by SIGTERM")?,
            Cause::Signal(s) => write!(f, "launch interrupted by signal {s}")?,
            Cause::Error(e) => write!(f, "launch stopped by an error: {e:#}")?,
        }
        write!(
            f,
            "; every drone was stopped; the summary above covers the {} of {} that had reported",
            self.summary.alive_at_end, self.summary.agents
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
        let i = |cause| Interrupted {
            cause,
            summary: Box::new(s.clone()),
        };
        assert_eq!(i(Cause::Signal(libc::SIGINT)).exit_code(), 130);
        assert_eq!(i(Cause::Signal(libc::SIGTERM)).exit_code(), 143);
        let e = i(Cause::Error(anyhow::anyhow!("restarting drone 1")));
        assert_eq!(e.exit_code(), 1);
        assert!(e.to_string().contains("error: restarting drone 1"), "{e}");
        assert!(
            i(Cause::Signal(libc::SIGTERM))
                .to_string()
                .contains("SIGTERM")
        );
        assert!(
            i(Cause::Signal(libc::SIGINT))
                .to_string()
                .contains("0 of 2")
        );
    }
}
