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
    /// Ticks per 250 ms (1: real time; more runs a whole mission sooner).
    pub speed: u32,
    /// Start with the two-minute planning stage.
    pub planning: bool,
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
    /// The same per second of mission time (250 ms per tick), whatever the speed.
    pub bytes_per_client_per_mission_sec: f64,
    /// Sessions whose mission ended during the measurement.
    pub sessions_ended: u64,
    /// Bots that stopped before the end (the first one's reason goes to
    /// stderr): a server that drops slow clients shows here.
    pub bots_dropped: u64,
    pub measured_secs: f64,
    pub worker_threads: usize,
    /// Resident memory of the process (server and bots) at the end, MB
    /// (Linux; `null` elsewhere).
    pub rss_mb: Option<f64>,
}

/// The process's resident set size, from `/proc/self/status`.
fn rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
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
    config.max_speed = cfg.speed.max(1);
    let server = start(config).await?;
    let addr = server.addr;
    let received = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut bots = Vec::new();
    let dropped = Arc::new(AtomicU64::new(0));
    // Connect in waves so the listener's backlog never overflows.
    for t in 0..cfg.teams {
        for (k, role) in Role::ALL.iter().enumerate() {
            let team = format!("bench-{t}");
            let options = TeamOptions {
                mission: Some(cfg.mission.clone()),
                seed: Some(t as u64),
                speed: Some(cfg.speed),
                planning: Some(cfg.planning),
                mission_steps: Some(3600),
                ..TeamOptions::default()
            };
            let received = received.clone();
            let stop = stop.clone();
            let dropped = dropped.clone();
            let seed = (t * 3 + k) as u64;
            let role = *role;
            bots.push(tokio::spawn(async move {
                let r = bot(addr, team, role, options, seed, received, stop).await;
                if let Err(e) = &r
                    && dropped.fetch_add(1, Relaxed) == 0
                {
                    eprintln!("a bot stopped: {e:#}");
                }
                r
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
    let rss = rss_mb();
    let bytes = received.load(Relaxed) - before;
    let ended = server
        .sessions()
        .iter()
        .filter(|s| s.state == "ended")
        .count() as u64;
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
        bytes_per_client_per_mission_sec: bytes as f64
            / (snap.ticks.max(1) as f64 / f64::from(usar_core::grid::HZ))
            / 3.0,
        sessions_ended: ended,
        bots_dropped: dropped.load(Relaxed),
        measured_secs: measured,
        worker_threads: 0,
        rss_mb: rss,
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
        match &m {
            ServerMsg::Ended { .. } => break,
            ServerMsg::Lobby { seats }
                if seats[role as usize].ai && !seats[role as usize].connected =>
            {
                anyhow::bail!("the server handed the {} seat to an AI", role.name())
            }
            _ => {}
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
