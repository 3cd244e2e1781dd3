//! `usar bench …`: throughput of the simulators on one core (`grid`,
//! `graph`), the browser client's budgets (`web`, measured in headless
//! Chromium by `scripts/bench-web.sh`), and the forecasting model's load
//! time and latency with tract and onnxruntime (`forecast`).
//!
//! `usar bench grid`: full mission map, three agents, uniformly random basic actions (drawn up
//! front so the generator's cost is not measured), no planning stage, episodes
//! reset when they end. Three figures:
//! - `steps_per_sec_no_obs`: dynamics only;
//! - `steps_per_sec`: dynamics plus every agent's visibility and compact
//!   observation (visible cells and their contents) every step;
//! - `steps_per_sec_dense_obs`: as above plus the three (ROW, COL, 6) tensors.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use rand::RngExt;
use serde::Serialize;
use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};
use usar_core::catalog::Catalog;
use usar_core::graph::{
    BuildOptions, DEFAULT_MISSION, EnvConfig, GraphEnv, GraphMap, VecEnv, policy,
};
use usar_core::grid::{Action, AgentInput, CompactObs, DenseObs, GridConfig, GridSim};

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Graph simulator: joint steps per second with observations and masks.
    Graph(BenchGraphArgs),
    /// Grid simulator: joint steps per second with and without observations.
    Grid(BenchGridArgs),
    /// Browser client in headless Chromium: gzipped first load, first frame,
    /// median CPU time per frame in each page mode (runs scripts/bench-web.sh).
    Web(BenchWebArgs),
    /// Trial server: N bot teams (three WebSocket clients each) over
    /// loopback for a bounded time; tick lateness and bytes per client.
    Serve(BenchServeArgs),
    /// Forecasting model: load + optimize time and one forecast over a full
    /// mission (90 windows) with tract, and with onnxruntime when Python has it.
    Forecast(BenchForecastArgs),
}

pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Graph(args) => graph_cli(&args),
        BenchCommand::Grid(args) => grid_cli(&args),
        BenchCommand::Web(args) => web(&args),
        BenchCommand::Serve(args) => serve(&args),
        BenchCommand::Forecast(args) => forecast_cli(&args),
    }
}

/// `usar bench serve` arguments.
#[derive(Args, Debug)]
pub struct BenchServeArgs {
    /// Bot teams (each three connections).
    #[arg(long, default_value_t = 100)]
    pub teams: usize,
    /// Seconds measured, after the warm-up.
    #[arg(long, default_value_t = 20)]
    pub secs: u64,
    /// Seconds for every team to connect and start before measuring.
    #[arg(long, default_value_t = 5)]
    pub warmup: u64,
    #[arg(long, default_value = "saturn-a")]
    pub mission: String,
    /// Ticks per 250 ms (more than 1 plays a whole mission in less time;
    /// bytes per mission second are reported either way).
    #[arg(long, default_value_t = 1)]
    pub speed: u32,
    /// Start with the two-minute planning stage.
    #[arg(long)]
    pub planning: bool,
    #[arg(long)]
    pub json: bool,
}

fn serve(args: &BenchServeArgs) -> Result<()> {
    anyhow::ensure!(args.teams > 0, "--teams must be at least 1");
    anyhow::ensure!(args.secs > 0 && args.secs <= 600, "--secs must be 1 to 600");
    let r = usar_server::bench::run(&usar_server::bench::BenchConfig {
        teams: args.teams,
        secs: args.secs,
        warmup_secs: args.warmup.min(120),
        mission: args.mission.clone(),
        speed: args.speed,
        planning: args.planning,
        data: None,
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{} teams ({} connections, {} sessions running, {} ended), {} ticks in {:.1} s ({:.2} per session per s): tick lateness p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; {:.0} B per client per s ({:.0} per mission second)",
            r.teams,
            r.connections,
            r.sessions_running,
            r.sessions_ended,
            r.ticks,
            r.measured_secs,
            r.ticks_per_session_per_sec,
            r.p50_tick_lateness_ms,
            r.p99_tick_lateness_ms,
            r.max_tick_lateness_ms,
            r.bytes_per_client_per_sec,
            r.bytes_per_client_per_mission_sec
        );
    }
    Ok(())
}

/// `usar bench grid` arguments.
#[derive(Args, Debug)]
pub struct BenchGridArgs {
    #[arg(long, default_value = "saturn-a")]
    pub mission: String,
    /// Seconds to run each of the three measurements.
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
pub struct GridBench {
    pub steps_per_sec: f64,
    pub steps_per_sec_dense_obs: f64,
    pub steps_per_sec_no_obs: f64,
    pub agents: usize,
    pub mission: String,
}

#[derive(Clone, Copy, Debug)]
enum Mode {
    NoObs,
    Compact,
    Dense,
}

fn inputs(seed: u64, n: usize) -> Vec<[AgentInput; 3]> {
    let mut rng = usar_core::seed::rng(seed);
    (0..n)
        .map(|_| {
            std::array::from_fn(|_| Action::BASIC[rng.random_range(0..Action::BASIC.len())].into())
        })
        .collect()
}

fn grid_run(mission: &str, mode: Mode, min_time: Duration) -> Result<f64> {
    let config = GridConfig {
        mission: mission.to_string(),
        planning: false,
        ..GridConfig::default()
    };
    let mut sim = GridSim::new(config, 1)?;
    let script = inputs(2, 1 << 16);
    let mut compact = CompactObs::default();
    let mut dense = DenseObs::new(&sim);
    let mut episode = 1;
    let mut steps = 0u64;
    let start = Instant::now();
    let mut sink = 0usize;
    loop {
        for chunk in script.chunks(4096) {
            for joint in chunk {
                let out = sim.step(joint);
                match mode {
                    Mode::NoObs => {}
                    Mode::Compact => {
                        for i in 0..3 {
                            sim.compact_obs(i, &mut compact);
                            sink += compact.cells.len();
                        }
                    }
                    Mode::Dense => {
                        dense.update(&mut sim);
                        sink += dense.agent(0)[0] as usize;
                    }
                }
                if out.done {
                    episode += 1;
                    sim.reset(episode)?;
                }
            }
            steps += chunk.len() as u64;
            if start.elapsed() >= min_time {
                std::hint::black_box(sink);
                return Ok(steps as f64 / start.elapsed().as_secs_f64());
            }
        }
    }
}

/// The measurements of `usar bench grid`.
pub fn grid(mission: &str, seconds: f64) -> Result<GridBench> {
    let t = Duration::from_secs_f64(seconds.max(0.1));
    Ok(GridBench {
        steps_per_sec_no_obs: grid_run(mission, Mode::NoObs, t)?,
        steps_per_sec: grid_run(mission, Mode::Compact, t)?,
        steps_per_sec_dense_obs: grid_run(mission, Mode::Dense, t)?,
        agents: 3,
        mission: mission.to_string(),
    })
}

/// `usar bench grid`: prints the figures.
fn grid_cli(args: &BenchGridArgs) -> Result<()> {
    let r = grid(&args.mission, args.seconds)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "grid {}: {:.0} steps/s (compact obs), {:.0} (dense obs), {:.0} (no obs)",
            r.mission, r.steps_per_sec, r.steps_per_sec_dense_obs, r.steps_per_sec_no_obs
        );
    }
    Ok(())
}

/// `usar bench graph` arguments.
#[derive(Args, Debug, Clone)]
pub struct BenchGraphArgs {
    #[arg(long, default_value = "full")]
    pub region: String,
    #[arg(long, default_value = DEFAULT_MISSION)]
    pub mission: String,
    /// Seconds to run each measurement.
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
pub struct GraphBench {
    /// Joint steps per second, one environment, observations + state + masks every step.
    pub steps_per_sec: f64,
    pub region: String,
    /// Dynamics and masks only.
    pub steps_per_sec_no_obs: f64,
    /// 64 environments in a `VecEnv` (one thread), total joint steps per second.
    pub steps_per_sec_vec64: f64,
    pub mission: String,
    pub nodes: usize,
    pub agents: usize,
}

fn timed(seconds: f64, mut chunk: impl FnMut() -> u64) -> f64 {
    // Warm up, then run chunks until the time is up.
    chunk();
    let limit = Duration::from_secs_f64(seconds.max(0.01));
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < limit {
        steps += chunk();
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// The measurements of `usar bench graph`.
pub fn graph(args: &BenchGraphArgs) -> Result<GraphBench> {
    let catalog = Catalog::builtin();
    let map = Arc::new(
        GraphMap::build(
            &catalog,
            &args.mission,
            &args.region,
            &BuildOptions::default(),
        )
        .with_context(|| format!("building the graph of {} on {}", args.mission, args.region))?,
    );
    let cfg = EnvConfig::default();
    const CHUNK: u64 = 1 << 16;
    let mut env = GraphEnv::new(Arc::clone(&map), cfg.clone(), 1)?;
    let mut obs = env.new_obs();
    let mut rng = usar_core::seed::rng(7);
    let mut sink = 0.0;
    let with_obs = timed(args.seconds, || {
        sink += policy::random_rollout(&mut env, Some(&mut obs), &mut rng, CHUNK);
        CHUNK
    });
    let mut env = GraphEnv::new(Arc::clone(&map), cfg.clone(), 1)?;
    let no_obs = timed(args.seconds, || {
        sink += policy::random_rollout(&mut env, None, &mut rng, CHUNK);
        CHUNK
    });
    let n_envs = 64;
    let mut v = VecEnv::new(&map, &cfg, n_envs, 3, true)?;
    let n = v.env(0).n_agents();
    let mut actions = vec![0u32; n_envs * n];
    let vec64 = timed(args.seconds, || {
        let rounds = CHUNK / n_envs as u64;
        for _ in 0..rounds {
            for (i, e) in v.envs().iter().enumerate() {
                for a in 0..n {
                    actions[i * n + a] = policy::sample_valid(e, a, &mut rng);
                }
            }
            v.step(&actions)
                .expect("actions drawn from the masks are valid");
            sink += v.rewards()[0] as f64;
        }
        rounds * n_envs as u64
    });
    std::hint::black_box(sink);
    Ok(GraphBench {
        steps_per_sec: with_obs,
        region: args.region.clone(),
        steps_per_sec_no_obs: no_obs,
        steps_per_sec_vec64: vec64,
        mission: args.mission.clone(),
        nodes: map.n_nodes(),
        agents: n,
    })
}

/// `usar bench graph`: prints the figures.
fn graph_cli(args: &BenchGraphArgs) -> Result<()> {
    let r = graph(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "graph {} ({} nodes): {:.0} joint steps/s with obs and masks, {:.0} without, {:.0} in total in a VecEnv of 64",
            r.region, r.nodes, r.steps_per_sec, r.steps_per_sec_no_obs, r.steps_per_sec_vec64
        );
    }
    Ok(())
}

/// `usar bench web` arguments (those of `scripts/bench-web.sh`).
#[derive(Args, Debug)]
pub struct BenchWebArgs {
    /// Exactly one JSON line: {"bundle_gz_bytes", "first_frame_ms", "frame_ms": {"solo", "watch",
    /// "graph"}, "forecast": {"runtime_gz_bytes", "models_gz_bytes", "total_gz_bytes", "ms"}}.
    #[arg(long)]
    pub json: bool,
    /// Measure each page mode for at least this many seconds.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// ... and for at least this many windows of 30 frames (the median is
    /// taken over the windows' mean CPU time per frame).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    pub windows: u32,
    /// Time this many of the page's forecasts (solo mission at speed 40).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    pub forecasts: u32,
    /// Use the page already built in static/pkg (skip scripts/build-web.sh).
    #[arg(long)]
    pub no_build: bool,
    /// The repository root (holds scripts/bench-web.sh and index.html).
    #[arg(long, default_value = ".")]
    pub dir: PathBuf,
}

/// `usar bench web`: runs `scripts/bench-web.sh`, which serves the page with
/// this binary (`USAR_BIN`) and prints the figures itself.
fn web(args: &BenchWebArgs) -> Result<()> {
    anyhow::ensure!(
        args.seconds > 0.0,
        "--seconds must be positive, got {}",
        args.seconds
    );
    let script = args.dir.join("scripts/bench-web.sh");
    anyhow::ensure!(
        script.is_file(),
        "{} not found: run from the repository root or pass --dir",
        script.display()
    );
    let exe = std::env::current_exe().context("locating the usar binary")?;
    let mut cmd = Command::new("bash");
    cmd.arg(&script).env("USAR_BIN", exe);
    if args.json {
        cmd.arg("--json");
    }
    if args.no_build {
        cmd.arg("--no-build");
    }
    cmd.args(["--seconds", &args.seconds.to_string()]);
    cmd.args(["--windows", &args.windows.to_string()]);
    cmd.args(["--forecasts", &args.forecasts.to_string()]);
    let status = cmd
        .status()
        .with_context(|| format!("running {}", script.display()))?;
    anyhow::ensure!(status.success(), "{} failed ({status})", script.display());
    Ok(())
}

/// `usar bench forecast` arguments.
#[derive(Args, Debug)]
pub struct BenchForecastArgs {
    /// The model; its card is the `.json` beside it, and its golden input
    /// (`.golden.json`), if there, is the input timed.
    #[arg(long, default_value = "static/models/forecast-long.onnx")]
    pub model: PathBuf,
    /// Forecasts timed (after one warm-up).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(1..))]
    pub iters: u32,
    /// Loads timed (load + optimize from the bytes in memory).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub loads: u32,
    /// Skip onnxruntime even when Python has it.
    #[arg(long)]
    pub no_ort: bool,
    /// The Python that runs onnxruntime (a venv's, say).
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// Exactly one JSON line.
    #[arg(long)]
    pub json: bool,
}

/// Median and 95th percentile of a sample, in milliseconds.
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct Latency {
    pub median: f64,
    pub p95: f64,
    pub iters: usize,
}

impl Latency {
    fn of(mut ms: Vec<f64>) -> Latency {
        ms.sort_by(f64::total_cmp);
        let n = ms.len();
        Latency {
            median: ms[n / 2],
            p95: ms[(n * 95 / 100).min(n - 1)],
            iters: n,
        }
    }
}

/// What `usar bench forecast --json` prints.
#[derive(Debug, Serialize)]
pub struct ForecastBench {
    pub model: String,
    pub kind: usar_forecast::Kind,
    pub onnx_bytes: usize,
    /// Rows of history forecast (a full 15-minute mission).
    pub rows: usize,
    /// Where the timed input came from: "golden" or "synthetic".
    pub input: &'static str,
    /// Load + optimize (tract), over `--loads` runs.
    pub load_ms: Latency,
    /// One forecast over `rows` rows (tract, one thread).
    pub forecast_ms: Latency,
    pub onnxruntime: OrtBench,
}

/// onnxruntime's figures on the same model and input, or why there are none.
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub enum OrtBench {
    Measured {
        available: bool,
        version: String,
        threads: u32,
        load_ms: f64,
        forecast_ms: Latency,
        /// Largest |tract − onnxruntime| over the outputs.
        max_abs_diff_vs_tract: f32,
    },
    Unavailable {
        available: bool,
        reason: String,
    },
}

#[derive(Debug, serde::Deserialize)]
struct OrtOut {
    version: String,
    threads: u32,
    load_ms: f64,
    forecast_ms: Latency,
    output: Vec<f32>,
}

/// Synthetic full-mission rows when the model has no golden input: the
/// shape of real rows (positions, a falling ratio, time, counts).
fn synthetic_rows() -> Vec<f32> {
    use usar_forecast::{N_FEATURES, WINDOW_STEPS, WINDOWS};
    let mut v = vec![0f32; WINDOWS * N_FEATURES];
    for w in 0..WINDOWS {
        let row = &mut v[w * N_FEATURES..(w + 1) * N_FEATURES];
        for (i, x) in row[..6].iter_mut().enumerate() {
            *x = if i % 2 == 0 { -2150.0 } else { 25.0 } + (w % 7) as f32;
        }
        row[6] = 1.0 - w as f32 / WINDOWS as f32;
        row[7] = ((w + 1) as u32 * WINDOW_STEPS) as f32 / 4.0;
        for (i, x) in row[8..].iter_mut().enumerate() {
            *x = (w * (i + 1) / 30) as f32;
        }
    }
    v
}

fn golden_input(model: &std::path::Path) -> Option<Vec<f32>> {
    let text = std::fs::read_to_string(model.with_extension("golden.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["input"]
        .as_array()?
        .iter()
        .map(|x| x.as_f64().map(|x| x as f32))
        .collect()
}

/// onnxruntime through `forecast/bench/ort_bench.py`, if `--python` can
/// import it (the `ort` crate would download its library, which fails
/// offline).
fn ort_bench(args: &BenchForecastArgs, input: &[f32], tract_out: &[f32]) -> OrtBench {
    let unavailable = |reason: String| OrtBench::Unavailable {
        available: false,
        reason,
    };
    if args.no_ort {
        return unavailable("skipped (--no-ort)".into());
    }
    let python = args.python.display();
    let probe = Command::new(&args.python)
        .args(["-c", "import onnxruntime"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        Ok(_) => return unavailable(format!("{python} cannot import onnxruntime")),
        Err(e) => return unavailable(format!("no {python}: {e}")),
    }
    let script = PathBuf::from("forecast/bench/ort_bench.py");
    if !script.is_file() {
        return unavailable(format!(
            "{} not found (run from the repository root)",
            script.display()
        ));
    }
    let run = || -> Result<OrtOut> {
        let input_path =
            std::env::temp_dir().join(format!("usar-ort-input-{}.json", std::process::id()));
        std::fs::write(&input_path, serde_json::to_string(input)?)?;
        let out = Command::new(&args.python)
            .arg(&script)
            .arg(&args.model)
            .arg(&input_path)
            .arg(args.iters.to_string())
            .output();
        let _ = std::fs::remove_file(&input_path);
        let out = out.with_context(|| format!("running {python}"))?;
        anyhow::ensure!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
        Ok(serde_json::from_slice(&out.stdout)?)
    };
    match run() {
        Ok(o) => OrtBench::Measured {
            available: true,
            max_abs_diff_vs_tract: o
                .output
                .iter()
                .zip(tract_out)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max),
            version: o.version,
            threads: o.threads,
            load_ms: o.load_ms,
            forecast_ms: o.forecast_ms,
        },
        Err(e) => unavailable(format!("{e:#}")),
    }
}

/// The measurements of `usar bench forecast`.
pub fn forecast(args: &BenchForecastArgs) -> Result<ForecastBench> {
    use usar_forecast::{Forecaster, WINDOWS};
    let onnx =
        std::fs::read(&args.model).with_context(|| format!("reading {}", args.model.display()))?;
    let card_path = args.model.with_extension("json");
    let card = std::fs::read_to_string(&card_path)
        .with_context(|| format!("reading the model card {}", card_path.display()))?;
    let mut loads = Vec::new();
    let mut model = None;
    for _ in 0..args.loads {
        let start = Instant::now();
        let f = Forecaster::from_bytes(&onnx, &card)
            .with_context(|| format!("loading {}", args.model.display()))?;
        loads.push(start.elapsed().as_secs_f64() * 1e3);
        model = Some(f);
    }
    let model = model.expect("at least one load");
    let (input, source) = match golden_input(&args.model) {
        Some(v) if v.len() == WINDOWS * usar_forecast::N_FEATURES => (v, "golden"),
        _ => (synthetic_rows(), "synthetic"),
    };
    let out = model.forecast_flat(&input)?;
    let mut times = Vec::with_capacity(args.iters as usize);
    for _ in 0..args.iters {
        let start = Instant::now();
        std::hint::black_box(model.forecast_flat(std::hint::black_box(&input))?);
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    Ok(ForecastBench {
        model: args.model.display().to_string(),
        kind: model.card().kind,
        onnx_bytes: onnx.len(),
        rows: WINDOWS,
        input: source,
        load_ms: Latency::of(loads),
        forecast_ms: Latency::of(times),
        onnxruntime: ort_bench(args, &input, &out),
    })
}

/// `usar bench forecast`: prints the figures.
fn forecast_cli(args: &BenchForecastArgs) -> Result<()> {
    let r = forecast(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    println!(
        "{} ({} bytes): load + optimize {:.1} ms (median of {}); forecast over {} windows ({} input): median {:.3} ms, p95 {:.3} ms over {} runs (tract)",
        r.model,
        r.onnx_bytes,
        r.load_ms.median,
        r.load_ms.iters,
        r.rows,
        r.input,
        r.forecast_ms.median,
        r.forecast_ms.p95,
        r.forecast_ms.iters
    );
    match &r.onnxruntime {
        OrtBench::Measured {
            version,
            load_ms,
            forecast_ms,
            max_abs_diff_vs_tract,
            ..
        } => println!(
            "onnxruntime {version} (1 thread): load {load_ms:.1} ms; forecast median {:.3} ms, p95 {:.3} ms; largest difference from tract {max_abs_diff_vs_tract:.2e}",
            forecast_ms.median, forecast_ms.p95
        ),
        OrtBench::Unavailable { reason, .. } => println!("onnxruntime: unavailable ({reason})"),
    }
    Ok(())
}
