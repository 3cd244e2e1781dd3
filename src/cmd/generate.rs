//! `usar generate`: synthetic sessions played by the faux-human agents
//! (`usar_core::agents`), one session log per episode, and `--eval`, the
//! quality table of `docs/agents.md`.
//!
//! Episode `k` of a run with `--seed S` is played from parent seed `S + k`,
//! and its log uses a synthetic clock (a fixed start time plus 250 ms per
//! step), so every episode regenerates byte for byte from its seed:
//! `--seed S+k --episodes 1` writes the same log as episode `k`.

use super::advisor::{AdvisorOpts, Advisors, read_params};
use super::features::{LogEntry, Sampled};
use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use usar_core::advisor::{AdvisorMode, Engine};
use usar_core::agents::AgentParams;
use usar_core::features::{FeatureTracker, MissionFeatures};
use usar_core::grid::{Collaboration, GridConfig, GridSim, N_AGENTS, Randomization};
use usar_core::log::{MS_PER_STEP, Message};
use usar_core::role::Role;
use usar_core::stats::mean_ci95;
use usar_core::trial::{LogSpec, Players, Seat, Trial, TrialConfig, play, sealed_starts};

/// Start of the synthetic clock: 2024-01-01T00:00:00Z.
pub const START_UNIX_MS: i64 = 1_704_067_200_000;
/// The `msg.source` of generated logs.
pub const SOURCE: &str = "usar-generate";

#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// Mission id (saturn-a … saturn-d, training); overrides the config file's.
    #[arg(long)]
    pub mission: Option<String>,
    /// Region id (full, top-left, left, middle, right); overrides the config file's.
    #[arg(long)]
    pub region: Option<String>,
    /// Episodes to play (per configuration with --eval).
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Directory for the session logs (`episode-00000.jsonl`, …).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Parent seed of episode 0; episode k uses seed + k (`entropy`: drawn
    /// from the system and printed).
    #[arg(long, default_value = "entropy", value_parser = super::seed_arg)]
    pub seed: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Grid config (JSON, `GridConfig`); default: full Study 3 mission.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Agent parameters (JSON, `AgentParams`); default: the built-in habits.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Instead of logs: the quality table (Saturn A–D and the top-left
    /// configurations, planning agents against a random team).
    #[arg(long)]
    pub eval: bool,
    /// With --eval: one JSON object per row instead of a Markdown table.
    #[arg(long)]
    pub json: bool,
    /// With --eval: a person who never acts holds this role's seat (medic,
    /// engineer or transporter), so the planning agents' column shows what
    /// two AI teammates achieve next to an idle human.
    #[arg(long, value_parser = parse_role)]
    pub idle: Option<Role>,
    /// Also (or, without --out, only) write the missions' forecasting
    /// features to this `.npz`, computed as they are played (the same file
    /// `usar features` makes from the logs).
    #[arg(long)]
    pub features: Option<PathBuf>,
    /// With --features: keep every K-th mission step (40: window ends).
    #[arg(long, default_value_t = 1)]
    pub every: u32,
    /// The advisor of every episode (off, rules, on); its interventions and
    /// held-back candidates are in the logs, and the AI teammates act on
    /// what it tells them.
    #[arg(long, value_parser = AdvisorMode::parse, default_value = "off")]
    pub advisor: AdvisorMode,
    #[command(flatten)]
    pub advisor_models: AdvisorOpts,
}

fn parse_role(name: &str) -> Result<Role, String> {
    Role::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Role::ALL.iter().map(|r| r.name()).collect();
        format!("unknown role `{name}` (one of: {})", names.join(", "))
    })
}

/// The seats of an evaluation episode: `players` everywhere, except that an
/// idle person holds `idle`'s seat, if given and present in the team.
fn eval_seats(players: Players, config: &GridConfig, idle: Option<Role>) -> [Seat; N_AGENTS] {
    let mut seats = players.seats();
    if let Some(role) = idle
        && let Some(i) = config.roles.iter().position(|&r| r == role)
    {
        seats[i] = Seat::human(format!("idle-{}", role.name()));
    }
    seats
}

/// The summary line of a generation run.
#[derive(Debug, Serialize)]
pub struct Summary {
    pub episodes: usize,
    pub steps_per_sec: f64,
    pub m1_mean: f64,
    pub m1_ci95: f64,
    pub mission: String,
    pub region: String,
    pub steps: u64,
    pub seconds: f64,
    pub jobs: usize,
}

/// One row of the quality table.
#[derive(Debug, Serialize)]
pub struct EvalRow {
    pub setting: String,
    pub mission: String,
    pub region: String,
    pub episodes: usize,
    pub max_m1: u32,
    pub m1_mean: f64,
    pub m1_ci95: f64,
    pub random_m1_mean: f64,
    pub random_m1_ci95: f64,
    /// Episodes in which every agent starts with a path to the victims.
    pub playable_episodes: usize,
    /// M1 of the planning agents over those episodes.
    pub playable_m1_mean: f64,
    pub playable_m1_ci95: f64,
}

pub fn run(args: &GenerateArgs) -> Result<()> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let params = read_params(args.params.as_deref())?;
    let mut config = match &args.config {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            GridConfig::from_json(&p.display().to_string(), &text)?
        }
        None => GridConfig::default(),
    };
    if let Some(m) = &args.mission {
        config.mission = m.clone();
    }
    if let Some(r) = &args.region {
        config.region = r.clone();
    }
    config.validate()?;
    // Fail early on an unknown mission or region.
    GridSim::new(config.clone(), args.seed)?;
    if args.eval {
        return eval(args, &params);
    }
    if args.every == 0 {
        bail!("--every must be at least 1");
    }
    if args.out.is_none() && args.features.is_none() {
        bail!("--out DIR or --features FILE.npz is required (or --eval for the quality table)");
    }
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    // What it takes to regenerate the run: config, agent parameters, seeds.
    let manifest = serde_json::json!({
        "generator": SOURCE,
        "version": env!("CARGO_PKG_VERSION"),
        "episodes": args.episodes,
        "seed": args.seed,
        "episode_seed": "seed + episode index",
        "start_unix_ms": START_UNIX_MS,
        "ms_per_step": MS_PER_STEP,
        "config": config,
        "params": params,
        "advisor": args.advisor.name(),
    });
    if let Some(out) = &args.out {
        let manifest_path = out.join("generate.json");
        std::fs::write(
            &manifest_path,
            serde_json::to_string_pretty(&manifest)? + "\n",
        )
        .with_context(|| format!("writing {}", manifest_path.display()))?;
    }
    let every = args.features.as_ref().map(|_| args.every);
    let advisors = match args.advisor {
        AdvisorMode::Off => None,
        mode => Some(Advisors::load(&args.advisor_models, &[mode])?),
    };
    let started = Instant::now();
    let results = parallel(args.episodes, args.jobs, |k| {
        let seed = args.seed.wrapping_add(k as u64);
        let path = args
            .out
            .as_ref()
            .map(|o| o.join(format!("episode-{k:05}.jsonl")));
        let advisor = match &advisors {
            Some(a) => a.engine(args.advisor)?,
            None => None,
        };
        record_episode(&config, &params, seed, path.as_deref(), every, advisor)
            .with_context(|| format!("episode {k} (seed {seed})"))
    })?;
    let seconds = started.elapsed().as_secs_f64();
    let steps: u64 = results.iter().map(|r| u64::from(r.steps)).sum();
    let scores: Vec<f64> = results.iter().map(|r| f64::from(r.score)).collect();
    if let Some(npz) = &args.features {
        let mut entries = Vec::with_capacity(results.len());
        let mut missions = Vec::with_capacity(results.len());
        for (k, r) in results.into_iter().enumerate() {
            let seed = args.seed.wrapping_add(k as u64);
            let sampled = r.features.expect("features were tracked");
            entries.push(LogEntry {
                path: args
                    .out
                    .as_ref()
                    .map(|o| {
                        o.join(format!("episode-{k:05}.jsonl"))
                            .display()
                            .to_string()
                    })
                    .unwrap_or_default(),
                trial_id: trial_id(&config, seed),
                mission: config.mission.clone(),
                seed,
                steps: r.mission_steps,
                m1_final: r.score,
            });
            missions.push(sampled);
        }
        super::features::write(
            npz,
            &missions,
            &entries,
            &[],
            args.every,
            SOURCE,
            Some(&manifest),
        )?;
    }
    let m1 = mean_ci95(&scores);
    let summary = Summary {
        episodes: args.episodes,
        steps_per_sec: steps as f64 / seconds.max(1e-9),
        m1_mean: m1.mean,
        m1_ci95: m1.ci95,
        mission: config.mission.clone(),
        region: config.region,
        steps,
        seconds,
        jobs: args.jobs,
    };
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}

/// What one generated episode gave.
pub struct Episode {
    pub score: u32,
    pub steps: u32,
    pub mission_steps: usize,
    /// The sampled forecasting features, when asked for.
    pub features: Option<Sampled>,
}

fn trial_id(config: &GridConfig, seed: u64) -> String {
    format!("generate-{}-{}-{seed}", config.mission, config.region)
}

/// Plays one episode, advised by `advisor` if given; writes its session log
/// to `log` and samples its forecasting features every `every` mission
/// steps, each when asked for.
pub fn record_episode(
    config: &GridConfig,
    params: &AgentParams,
    seed: u64,
    log: Option<&Path>,
    every: Option<u32>,
    advisor: Option<Engine>,
) -> Result<Episode> {
    let spec = LogSpec {
        trial_id: trial_id(config, seed),
        source: SOURCE.to_string(),
        start_unix_ms: START_UNIX_MS,
    };
    let mut config =
        TrialConfig::new(config.clone(), seed, Players::Planners.seats()).with_params(params);
    if log.is_some() {
        config = config.logged(spec);
    }
    let mut trial = Trial::new(config)?;
    if let Some(engine) = advisor {
        trial.add_advisor(Box::new(engine));
    }
    let mut w = match log {
        Some(path) => {
            let file =
                File::create(path).with_context(|| format!("creating {}", path.display()))?;
            Some((BufWriter::with_capacity(1 << 20, file), path))
        }
        None => None,
    };
    let mut write = |lines: Vec<Message>| -> Result<()> {
        if let Some((w, path)) = &mut w {
            for m in lines {
                w.write_all(m.to_line().as_bytes())
                    .and_then(|()| w.write_all(b"\n"))
                    .with_context(|| format!("writing {}", path.display()))?;
            }
        }
        Ok(())
    };
    let mut tracker = FeatureTracker::new(trial.sim());
    let mut features = MissionFeatures::default();
    write(trial.take_lines())?;
    while !trial.done() {
        let now = START_UNIX_MS + i64::from(trial.step_count() + 1) * MS_PER_STEP as i64;
        write(trial.step(&[None; N_AGENTS], now)?.lines)?;
        if every.is_some() {
            features.record(&mut tracker, trial.sim());
        }
    }
    if let Some((w, path)) = &mut w {
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(Episode {
        score: trial.score(),
        steps: trial.step_count(),
        mission_steps: features.rows.len(),
        features: every.map(|e| Sampled::new(&features, e)),
    })
}

/// Runs `f(0..n)` on `jobs` threads; results in index order.
pub fn parallel<T: Send>(
    n: usize,
    jobs: usize,
    f: impl Fn(usize) -> Result<T> + Sync,
) -> Result<Vec<T>> {
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Result<T>>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.min(n) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n {
                        break;
                    }
                    let r = f(k);
                    let failed = r.is_err();
                    slots.lock().expect("no worker panics holding the lock")[k] = Some(r);
                    if failed {
                        // Let the others finish their episode, then stop.
                        next.store(n, Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let slots = slots.into_inner().expect("workers are done");
    let mut out = Vec::with_capacity(n);
    for r in slots.into_iter().flatten() {
        out.push(r?);
    }
    Ok(out)
}

/// The settings of the quality table.
pub fn eval_settings() -> Vec<(&'static str, GridConfig)> {
    let saturn = |m: &str| GridConfig {
        mission: m.to_string(),
        ..GridConfig::default()
    };
    // The thesis's small map: 100 s episodes without a planning stage.
    let top_left = |randomization, collaboration, critical_radius| GridConfig {
        region: "top-left".to_string(),
        planning: false,
        mission_steps: Some(400),
        randomization,
        collaboration,
        critical_radius,
        ..GridConfig::default()
    };
    let (fixed, victims, all) = (
        Randomization::Fixed,
        Randomization::Victims,
        Randomization::All,
    );
    let (mission, hard, soft) = (
        Collaboration::Mission,
        Collaboration::Hard,
        Collaboration::Soft,
    );
    vec![
        ("Saturn A, full mission", saturn("saturn-a")),
        ("Saturn B, full mission", saturn("saturn-b")),
        ("Saturn C, full mission", saturn("saturn-c")),
        ("Saturn D, full mission", saturn("saturn-d")),
        (
            "top-left, fixed, mission's rubble",
            top_left(fixed, mission, 2),
        ),
        (
            "top-left, fixed, hard requirement",
            top_left(fixed, hard, 2),
        ),
        (
            "top-left, fixed, soft requirement",
            top_left(fixed, soft, 2),
        ),
        (
            "top-left, fixed, mission's rubble, critical radius 6",
            top_left(fixed, mission, WIDE_CRITICAL_RADIUS),
        ),
        (
            "top-left, victims randomized",
            top_left(victims, mission, 2),
        ),
        ("top-left, all randomized", top_left(all, mission, 2)),
    ]
}

/// A wider `critical_radius`: a second player anywhere within 6 cells
/// (about the size of the region's rooms) lets the medic triage a critical
/// victim. This table once read it as the thesis's "soft" requirement, which
/// the thesis never defines so; the soft and hard requirements are now
/// `GridConfig::collaboration`, and this row stays as a setting of its own.
pub const WIDE_CRITICAL_RADIUS: u32 = 6;

fn eval(args: &GenerateArgs, params: &AgentParams) -> Result<()> {
    let n = args.episodes;
    let settings = eval_settings();
    let started = Instant::now();
    let mut rows = Vec::new();
    for (name, config) in &settings {
        let max_m1 = GridSim::new(config.clone(), args.seed)?
            .mission()
            .max_score();
        let mut means = Vec::new();
        let mut playable = Vec::new();
        for players in [Players::Planners, Players::Random] {
            let runs = parallel(n, args.jobs, |k| {
                let seed = args.seed.wrapping_add(k as u64);
                let seats = match players {
                    Players::Planners => eval_seats(players, config, args.idle),
                    Players::Random => players.seats(),
                };
                let config = TrialConfig::new(config.clone(), seed, seats).with_params(params);
                let mut trial = Trial::new(config)?;
                let sealed = sealed_starts(trial.sim());
                Ok((f64::from(play(&mut trial)?.score), sealed))
            })?;
            let scores: Vec<f64> = runs.iter().map(|r| r.0).collect();
            means.push(mean_ci95(&scores));
            if players == Players::Planners {
                playable = runs.iter().filter(|r| r.1 == 0).map(|r| r.0).collect();
            }
        }
        let p = mean_ci95(&playable);
        let row = EvalRow {
            setting: name.to_string(),
            mission: config.mission.clone(),
            region: config.region.clone(),
            episodes: n,
            max_m1,
            m1_mean: means[0].mean,
            m1_ci95: means[0].ci95,
            random_m1_mean: means[1].mean,
            random_m1_ci95: means[1].ci95,
            playable_episodes: playable.len(),
            playable_m1_mean: p.mean,
            playable_m1_ci95: p.ci95,
        };
        if args.json {
            println!("{}", serde_json::to_string(&row)?);
        }
        rows.push(row);
    }
    if !args.json {
        println!(
            "| setting | max M1 | planning agents M1 (mean ± 95% CI) | random team M1 | playable episodes: M1 |"
        );
        println!("|---|---:|---:|---:|---:|");
        for r in &rows {
            println!(
                "| {} | {} | {:.1} ± {:.1} | {:.1} ± {:.1} | {} of {}: {:.1} ± {:.1} |",
                r.setting,
                r.max_m1,
                r.m1_mean,
                r.m1_ci95,
                r.random_m1_mean,
                r.random_m1_ci95,
                r.playable_episodes,
                r.episodes,
                r.playable_m1_mean,
                r.playable_m1_ci95
            );
        }
        let idle = match args.idle {
            Some(r) => format!(
                ", an idle person as the {} next to the planning agents",
                r.name()
            ),
            None => String::new(),
        };
        println!(
            "\n{} episodes per setting and team, seeds {}..{}{idle}, {:.0} s",
            n,
            args.seed,
            args.seed + n as u64 - 1,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::log::{parse_log, replay};

    #[test]
    fn logs_replay_and_regenerate_byte_for_byte() {
        let dir = tempfile::tempdir().unwrap();
        let config = GridConfig {
            region: "top-left".to_string(),
            planning: true,
            mission_steps: Some(120),
            ..GridConfig::default()
        };
        let params = AgentParams::default();
        let (a, b) = (dir.path().join("a.jsonl"), dir.path().join("b.jsonl"));
        let ep = record_episode(&config, &params, 42, Some(&a), Some(1), None).unwrap();
        let (score, steps) = (ep.score, ep.steps);
        record_episode(&config, &params, 42, Some(&b), None, None).unwrap();
        let text = std::fs::read_to_string(&a).unwrap();
        assert_eq!(text, std::fs::read_to_string(&b).unwrap());
        assert!(
            text.contains("\"Chat:Message\""),
            "the agents' chat is logged"
        );
        let report = replay(&parse_log(&text).unwrap()).unwrap();
        assert_eq!((report.score, report.steps), (score, steps));
        assert_eq!(steps, 480 + 120);
        // The features computed as the mission was played equal those of
        // its replayed log, sampled the same way.
        let live = ep.features.unwrap();
        let replayed = Sampled::new(
            &usar_core::features::from_log(&parse_log(&text).unwrap()).unwrap(),
            1,
        );
        assert_eq!(live.rows.len(), 120);
        assert_eq!(live.rows, replayed.rows);
        assert_eq!((live.m1, live.m1_final), (replayed.m1, replayed.m1_final));
    }

    #[test]
    fn parallel_keeps_episode_order_and_reports_errors() {
        let out = parallel(10, 3, |k| Ok(k * 2)).unwrap();
        assert_eq!(out, (0..10).map(|k| k * 2).collect::<Vec<_>>());
        let err = parallel(5, 2, |k| if k == 3 { bail!("boom") } else { Ok(k) });
        assert!(err.is_err());
    }

    #[test]
    fn an_idle_person_holds_the_named_role_and_never_moves() {
        let config = GridConfig {
            region: "top-left".to_string(),
            planning: false,
            mission_steps: Some(60),
            ..GridConfig::default()
        };
        let seats = eval_seats(Players::Planners, &config, Some(Role::Engineer));
        let i = config
            .roles
            .iter()
            .position(|&r| r == Role::Engineer)
            .unwrap();
        assert_eq!(seats[i], Seat::human("idle-engineer"));
        assert_eq!(seats.iter().filter(|s| s.is_human()).count(), 1);
        let mut trial = Trial::new(TrialConfig::new(config.clone(), 3, seats)).unwrap();
        let start = trial.sim().agents().to_vec();
        play(&mut trial).unwrap();
        let end = trial.sim().agents();
        assert_eq!((end[i].cell, end[i].dir), (start[i].cell, start[i].dir));
        let moved = (0..N_AGENTS)
            .filter(|&j| end[j].cell != start[j].cell)
            .count();
        assert!(moved >= 1, "the AI teammates play on");
        assert_eq!(
            eval_seats(Players::Planners, &config, None),
            Players::Planners.seats()
        );
        assert!(parse_role("medic").is_ok());
        assert!(
            parse_role("doctor")
                .unwrap_err()
                .contains("medic, engineer, transporter")
        );
    }

    #[test]
    fn eval_settings_are_valid() {
        for (name, config) in eval_settings() {
            assert!(GridSim::new(config, 0).is_ok(), "{name}");
        }
    }
}
