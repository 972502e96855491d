//! The clocks a drone reads: the shared wall clock and its own CPU time.

use std::time::{SystemTime, UNIX_EPOCH};

/// Microseconds since the Unix epoch (all drones on one machine share this clock).
pub fn wall_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// CPU time of this process (user + system), ms, from /proc; `None` elsewhere.
pub fn cpu_ms() -> Option<u64> {
    cpu_ms_of("self")
}

/// CPU time of process `pid` (a number, or `self`), ms, from /proc; `None` elsewhere or once it is gone.
pub fn cpu_ms_of(pid: &str) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    // Linux reports clock ticks of 1/100 s on every mainstream configuration.
    Some((utime + stime) * 10)
}

/// Milliseconds since the drone started its mission clock (the core's `now`).
#[derive(Clone, Copy, Debug)]
pub struct Stopwatch(std::time::Instant);

impl Stopwatch {
    /// Starts now.
    pub fn start() -> Self {
        Stopwatch(std::time::Instant::now())
    }

    /// Milliseconds since the start.
    pub fn ms(&self) -> u64 {
        self.0.elapsed().as_millis() as u64
    }
}
