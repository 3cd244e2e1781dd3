//! `usar bench serve`: N bot teams (three WebSocket clients each) play on
//! a server in this process, over loopback, for a bounded time; the report
//! says how late the server's ticks were and what each client received.
//!
//! Every bot plays a person: it follows its frames and sends one input per
//! frame, tagged with the frame's step, so the server does all it does for
//! people (queues, deltas, logs flushed every tick). The run is bounded:
//! connecting, a warm-up, the measured window, then everything is closed.

use crate::client::{Client, Follower};
use crate::{Config, start};
use anyhow::{Context, Result};
use serde::Serialize;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};
use usar_core::grid::{Action, AgentInput};
use usar_core::protocol::{ClientMsg, ServerMsg, TeamOptions};
use usar_core::role::Role;

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub teams: usize,
    /// Seconds measured, after the warm-up.
    pub secs: u64,
    pub warmup_secs: u64,
    pub mission: String,
    /// Where the session logs go (a temporary directory is made if `None`).
    pub data: Option<PathBuf>,
}

/// What `usar bench serve --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub teams: usize,
    pub connections: usize,
    /// Sessions that were running when the measurement started.
    pub sessions_running: u64,
    pub ticks: u64,
    /// Ticks measured per running session per second (4 when on time).
    pub ticks_per_session_per_sec: f64,
    pub p50_tick_lateness_ms: f64,
    pub p99_tick_lateness_ms: f64,
    pub max_tick_lateness_ms: f64,
    /// WebSocket text received per client per second, as the clients count it.
    pub bytes_per_client_per_sec: f64,
    pub measured_secs: f64,
    pub worker_threads: usize,
}

/// Runs the benchmark on a runtime of its own (all cores).
pub fn run(cfg: &BenchConfig) -> Result<BenchReport> {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(threads)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let mut report = rt.block_on(drive(cfg))?;
    report.worker_threads = threads;
    rt.shutdown_timeout(Duration::from_secs(2));
    Ok(report)
}

async fn drive(cfg: &BenchConfig) -> Result<BenchReport> {
    let tmp;
    let data = match &cfg.data {
        Some(d) => d.clone(),
        None => {
            tmp = TempDir::new()?;
            tmp.0.clone()
        }
    };
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), data);
    config.max_sessions = cfg.teams + 1;
    let server = start(config).await?;
    let addr = server.addr;
    let received = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut bots = Vec::new();
    // Connect in waves so the listener's backlog never overflows.
    for t in 0..cfg.teams {
        for (k, role) in Role::ALL.iter().enumerate() {
            let team = format!("bench-{t}");
            let options = TeamOptions {
                mission: Some(cfg.mission.clone()),
                seed: Some(t as u64),
                speed: Some(1),
                planning: Some(false),
                mission_steps: Some(3600),
            };
            let received = received.clone();
            let stop = stop.clone();
            let seed = (t * 3 + k) as u64;
            let role = *role;
            bots.push(tokio::spawn(async move {
                bot(addr, team, role, options, seed, received, stop).await
            }));
        }
        if t % 50 == 49 {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    tokio::time::sleep(Duration::from_secs(cfg.warmup_secs)).await;
    let running = server
        .sessions()
        .iter()
        .filter(|s| s.state == "running")
        .count() as u64;
    server.stats().reset_ticks();
    let before = received.load(Relaxed);
    let t0 = Instant::now();
    tokio::time::sleep(Duration::from_secs(cfg.secs)).await;
    let measured = t0.elapsed().as_secs_f64();
    let snap = server.stats().snapshot();
    let bytes = received.load(Relaxed) - before;
    stop.store(true, Relaxed);
    for b in bots {
        b.abort();
    }
    server.abort();
    let connections = cfg.teams * 3;
    Ok(BenchReport {
        teams: cfg.teams,
        connections,
        sessions_running: running,
        ticks: snap.ticks,
        ticks_per_session_per_sec: snap.ticks as f64 / measured / running.max(1) as f64,
        p50_tick_lateness_ms: snap.p50_tick_lateness_ms,
        p99_tick_lateness_ms: snap.p99_tick_lateness_ms,
        max_tick_lateness_ms: snap.max_tick_lateness_ms,
        bytes_per_client_per_sec: bytes as f64 / measured / connections as f64,
        measured_secs: measured,
        worker_threads: 0,
    })
}

/// One bot: joins, then answers every frame with an input.
async fn bot(
    addr: SocketAddr,
    team: String,
    role: Role,
    options: TeamOptions,
    seed: u64,
    received: Arc<AtomicU64>,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> Result<()> {
    let mut c = Client::connect(addr).await?;
    c.hello(&team, Some(role), "bot", None, Some(options))
        .await?;
    let mut follower = Follower::default();
    let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut counted = 0;
    while !stop.load(Relaxed) {
        let Some(m) = c.recv().await? else { break };
        received.fetch_add(c.bytes_in - counted, Relaxed);
        counted = c.bytes_in;
        if matches!(m, ServerMsg::Ended { .. }) {
            break;
        }
        if follower.take(&m)? {
            let f = follower.frame.as_ref().expect("a frame was taken");
            // xorshift: forward mostly, turn sometimes.
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let action = match rng % 10 {
                0 | 1 => Action::TurnLeft,
                2 => Action::TurnRight,
                _ => Action::Forward1,
            };
            let input = AgentInput {
                action,
                marker: None,
            };
            c.send(&ClientMsg::Input {
                tick: f.step,
                input,
            })
            .await?;
        }
    }
    Ok(())
}

/// A directory removed when dropped (the benchmark's logs).
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Result<TempDir> {
        let p = std::env::temp_dir().join(format!("usar-bench-{}", crate::new_token()));
        std::fs::create_dir_all(&p).with_context(|| format!("creating {}", p.display()))?;
        Ok(TempDir(p))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
