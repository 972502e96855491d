//! The flight log (`run --journal FILE`): every cell this drone publishes as searched, one per line,
//! appended once the message is handed to zenoh. It is the ground truth for "no searched cell lost"
//! after a drone dies (the container test and the lab's chaos summary read it).
//!
//! The writes go to a thread of their own through a bounded channel, so the drone's async worker never
//! waits on a disk; lines that find the channel full are dropped and counted.

use std::io::Write;
use std::path::Path;
use std::sync::mpsc::SyncSender;

use anyhow::{Context, Result};
use coordinator_free::drone::Tick;
use swarm_proto::Body;

/// Ticks' worth of lines that may wait for the disk at once.
const QUEUED: usize = 4096;

/// An open flight log.
pub struct Journal {
    tx: Option<SyncSender<String>>,
    writer: Option<std::thread::JoinHandle<()>>,
    /// Ticks whose lines were dropped because the writer was behind.
    pub dropped: u64,
}

impl Journal {
    /// Opens (appends to) `path` and starts its writer.
    pub fn open(path: &Path) -> Result<Journal> {
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("opening the journal {}", path.display()))?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<String>(QUEUED);
        let writer = std::thread::Builder::new()
            .name("journal".into())
            .spawn(move || {
                for lines in rx {
                    if let Err(e) = file.write_all(lines.as_bytes()) {
                        tracing::warn!("journal write failed: {e}");
                    }
                }
            })?;
        Ok(Journal {
            tx: Some(tx),
            writer: Some(writer),
            dropped: 0,
        })
    }

    /// Appends the searched cells of a tick's published messages.
    pub fn record(&mut self, t: &Tick) {
        let lines = cells(t);
        if lines.is_empty() {
            return;
        }
        if self
            .tx
            .as_ref()
            .is_none_or(|tx| tx.try_send(lines).is_err())
        {
            self.dropped += 1;
        }
    }

    /// Stops the writer once everything queued is written.
    pub async fn close(mut self) {
        drop(self.tx.take());
        if let Some(w) = self.writer.take() {
            let _ = tokio::task::spawn_blocking(move || w.join()).await;
        }
    }
}

/// The searched cells of a tick's messages, one line each.
fn cells(t: &Tick) -> String {
    let mut lines = String::new();
    for m in &t.out {
        if let Body::Searched(s) = &m.body {
            for v in &s.visits {
                lines.push_str(&format!("{}\n", v.cell));
            }
        }
    }
    lines
}
