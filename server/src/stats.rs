//! What the server measures about itself: tick lateness, bytes sent,
//! connections. Lock-free counters, read by `usar bench serve` and tests.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// Lateness buckets of 0.1 ms up to 1 s; later ticks land in the last one.
const BUCKETS: usize = 10_001;
const BUCKET_US: u64 = 100;

/// Counters shared by every session and connection of one server.
#[derive(Debug)]
pub struct Stats {
    lateness: Box<[AtomicU64]>,
    ticks: AtomicU64,
    /// Bytes of WebSocket text sent to participants and spectators.
    bytes_sent: AtomicU64,
    frames_sent: AtomicU64,
    connections: AtomicU64,
    open_connections: AtomicU64,
    sessions_started: AtomicU64,
    refused: AtomicU64,
}

impl Default for Stats {
    fn default() -> Stats {
        Stats {
            lateness: (0..BUCKETS).map(|_| AtomicU64::new(0)).collect(),
            ticks: AtomicU64::new(0),
            bytes_sent: AtomicU64::new(0),
            frames_sent: AtomicU64::new(0),
            connections: AtomicU64::new(0),
            open_connections: AtomicU64::new(0),
            sessions_started: AtomicU64::new(0),
            refused: AtomicU64::new(0),
        }
    }
}

/// A copy of the counters at one moment.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Snapshot {
    pub ticks: u64,
    pub p50_tick_lateness_ms: f64,
    pub p99_tick_lateness_ms: f64,
    pub max_tick_lateness_ms: f64,
    pub bytes_sent: u64,
    pub frames_sent: u64,
    pub connections: u64,
    pub open_connections: u64,
    pub sessions_started: u64,
    /// Messages answered with an error (malformed, out of turn, flooding).
    pub refused: u64,
}

impl Stats {
    /// A tick ran `late` after the time it was due.
    pub fn tick(&self, late: Duration) {
        let b = (late.as_micros() as u64 / BUCKET_US).min(BUCKETS as u64 - 1);
        self.lateness[b as usize].fetch_add(1, Relaxed);
        self.ticks.fetch_add(1, Relaxed);
    }

    pub fn sent(&self, bytes: usize, frame: bool) {
        self.bytes_sent.fetch_add(bytes as u64, Relaxed);
        if frame {
            self.frames_sent.fetch_add(1, Relaxed);
        }
    }

    pub fn opened(&self) {
        self.connections.fetch_add(1, Relaxed);
        self.open_connections.fetch_add(1, Relaxed);
    }

    pub fn closed(&self) {
        self.open_connections.fetch_sub(1, Relaxed);
    }

    pub fn session_started(&self) {
        self.sessions_started.fetch_add(1, Relaxed);
    }

    pub fn refused(&self) {
        self.refused.fetch_add(1, Relaxed);
    }

    /// Clears the tick and byte counters (a benchmark's warm-up is over).
    pub fn reset_ticks(&self) {
        for b in self.lateness.iter() {
            b.store(0, Relaxed);
        }
        self.ticks.store(0, Relaxed);
        self.bytes_sent.store(0, Relaxed);
        self.frames_sent.store(0, Relaxed);
    }

    pub fn snapshot(&self) -> Snapshot {
        let counts: Vec<u64> = self.lateness.iter().map(|b| b.load(Relaxed)).collect();
        let total: u64 = counts.iter().sum();
        let quantile = |q: f64| {
            if total == 0 {
                return 0.0;
            }
            let rank = ((q * total as f64).ceil() as u64).max(1);
            let mut seen = 0;
            for (i, &c) in counts.iter().enumerate() {
                seen += c;
                if seen >= rank {
                    // The bucket's upper edge: lateness is at most this.
                    return ((i as u64 + 1) * BUCKET_US) as f64 / 1000.0;
                }
            }
            unreachable!("the ranks add up to the total")
        };
        let max = counts
            .iter()
            .rposition(|&c| c > 0)
            .map_or(0.0, |i| ((i as u64 + 1) * BUCKET_US) as f64 / 1000.0);
        Snapshot {
            ticks: self.ticks.load(Relaxed),
            p50_tick_lateness_ms: quantile(0.50),
            p99_tick_lateness_ms: quantile(0.99),
            max_tick_lateness_ms: max,
            bytes_sent: self.bytes_sent.load(Relaxed),
            frames_sent: self.frames_sent.load(Relaxed),
            connections: self.connections.load(Relaxed),
            open_connections: self.open_connections.load(Relaxed),
            sessions_started: self.sessions_started.load(Relaxed),
            refused: self.refused.load(Relaxed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_upper_bucket_edges() {
        let s = Stats::default();
        for _ in 0..98 {
            s.tick(Duration::from_micros(50));
        }
        s.tick(Duration::from_millis(7));
        s.tick(Duration::from_secs(5));
        let snap = s.snapshot();
        assert_eq!(snap.ticks, 100);
        assert_eq!(snap.p50_tick_lateness_ms, 0.1);
        assert_eq!(snap.p99_tick_lateness_ms, 7.1);
        assert_eq!(snap.max_tick_lateness_ms, 1000.1);
        s.reset_ticks();
        assert_eq!(s.snapshot().p99_tick_lateness_ms, 0.0);
    }
}
