//! `usar advisor data|eval`: the advisor's training data and its measured
//! effect on AI teams, by condition.
//!
//! - `data` plays AI-team missions without an advisor while a shadow
//!   advisor (every rule, the default limits, no gate) proposes; each
//!   candidate it would deliver is measured from that very moment by
//!   [`counterfactual::gains`]: the mission continued with and without the
//!   candidate's directive, over `--continuations` seeds (the same seed for
//!   both arms). The `.npz` holds the gate's inputs and the measured gains;
//!   `train/advisor/` fits the gate to them.
//! - `eval` plays the same seeds under each condition (no advisor, rules
//!   only, rules plus the learned gate) and reports M1 with 95% intervals,
//!   the paired difference from no advisor, and the interventions delivered
//!   and held back per mission.
//!
//! [`Advisors`] is how every native producer (`generate`, `eval`, `data`)
//! builds the advisor of a condition from the shipped models.

use super::generate::parallel;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use ndarray::{Array1, Array2};
use ndarray_npy::NpzWriter;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use usar_core::advisor::{
    AdvisorMode, Engine, GATE_INPUTS, Gate, InterventionType, Limits, Projection, Projector,
    counterfactual, gate_input, gate_input_names,
};
use usar_core::agents::AgentParams;
use usar_core::features::{FEATURES_VERSION, FeatureRow};
use usar_core::grid::{GridConfig, GridSim, N_AGENTS};
use usar_core::role::Role;
use usar_core::seed::child_seed;
use usar_core::stats::{MeanCi, mean_ci95};
use usar_core::trial::{Advisor, Players, Trial, TrialConfig};
use usar_forecast::{Forecaster, GateModel};

/// The long-term forecaster the projection rule reads.
pub const FORECAST_MODEL: &str = "static/models/forecast-long.onnx";
/// The learned gate of the `on` condition.
pub const GATE_MODEL: &str = "static/models/advisor-gate.onnx";

#[derive(Subcommand, Debug)]
pub enum AdvisorCommand {
    /// Training data for the gate: candidates of AI-team missions and the
    /// measured change in final M1 of delivering each (.npz + manifest).
    Data(DataArgs),
    /// M1 of AI teams with no advisor, rules only, and rules plus the
    /// learned gate, on the same seeds (Markdown table, or --json).
    Eval(EvalArgs),
}

/// Which advisor a producer runs, and the models it reads.
#[derive(Args, Debug, Clone)]
pub struct AdvisorOpts {
    /// The forecaster the projection rule reads (ONNX, card beside it).
    #[arg(long, default_value = FORECAST_MODEL)]
    pub advisor_forecast: PathBuf,
    /// The learned gate of the `on` condition (ONNX, card beside it).
    #[arg(long, default_value = GATE_MODEL)]
    pub advisor_model: PathBuf,
}

/// The models of the advisor, loaded once and shared by every episode.
#[derive(Clone, Debug)]
pub struct Advisors {
    forecaster: Arc<Forecaster>,
    gate: Option<Arc<GateModel>>,
}

impl Advisors {
    /// Loads the forecaster, and the gate when one of `modes` needs it.
    pub fn load(opts: &AdvisorOpts, modes: &[AdvisorMode]) -> Result<Advisors> {
        let forecaster = Forecaster::from_path(&opts.advisor_forecast)
            .with_context(|| format!("loading {}", opts.advisor_forecast.display()))?;
        let gate = if modes.contains(&AdvisorMode::On) {
            let g = GateModel::from_path(&opts.advisor_model)
                .with_context(|| format!("loading {}", opts.advisor_model.display()))?;
            Some(Arc::new(g))
        } else {
            None
        };
        Ok(Advisors {
            forecaster: Arc::new(forecaster),
            gate,
        })
    }

    /// The advisor of `mode` (`None` for off).
    pub fn engine(&self, mode: AdvisorMode) -> Result<Option<Engine>> {
        let projector = Box::new(SharedForecaster(self.forecaster.clone()));
        let rules = Engine::with_all_rules(Some(projector));
        Ok(match mode {
            AdvisorMode::Off => None,
            AdvisorMode::Rules => Some(rules),
            AdvisorMode::On => {
                let gate = self
                    .gate
                    .clone()
                    .context("the `on` condition needs the gate model (not loaded)")?;
                Some(rules.gated(Box::new(SharedGate(gate))))
            }
        })
    }
}

/// The shipped gate, shared by every episode's engine.
#[derive(Debug)]
struct SharedGate(Arc<GateModel>);

impl Gate for SharedGate {
    fn expected_gain(&mut self, input: &[f32; GATE_INPUTS]) -> Result<f32, String> {
        self.0.expected_gain(input).map_err(|e| e.to_string())
    }
}

/// The shipped forecaster as the projection rule's [`Projector`].
#[derive(Debug)]
struct SharedForecaster(Arc<Forecaster>);

impl Projector for SharedForecaster {
    fn project(&mut self, windows: &[FeatureRow]) -> Result<Projection, String> {
        let values = self.0.forecast(windows).map_err(|e| e.to_string())?;
        let (Some(&score), Some(w)) = (values.last(), values.len().checked_sub(1)) else {
            return Err("no windows yet".to_string());
        };
        let band = self.0.band(w);
        Ok(Projection {
            score,
            low: score - band,
            high: score + band,
        })
    }
}

/// Agent parameters from a JSON file, or the built-in habits.
pub fn read_params(path: Option<&Path>) -> Result<AgentParams> {
    Ok(match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            AgentParams::from_json(&text).with_context(|| format!("in {}", p.display()))?
        }
        None => AgentParams::default(),
    })
}

/// Mission `id` with its planning stage, `steps` mission steps if given
/// (else the whole 15 minutes), checked.
fn mission_config(id: &str, steps: Option<u32>) -> Result<GridConfig> {
    let config = GridConfig {
        mission: id.to_string(),
        mission_steps: steps,
        ..GridConfig::default()
    };
    config.validate()?;
    GridSim::new(config.clone(), 0).with_context(|| format!("mission {id}"))?;
    Ok(config)
}

/// The AI-team missions a command plays, and how.
#[derive(Args, Debug)]
pub struct PlayArgs {
    /// Missions, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "saturn-a,saturn-b,saturn-c,saturn-d"
    )]
    pub missions: Vec<String>,
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Agent parameters (JSON); default: the built-in habits.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Mission steps after planning (default: the whole 15 minutes).
    #[arg(long)]
    pub mission_steps: Option<u32>,
}

#[derive(Args, Debug)]
pub struct DataArgs {
    #[command(flatten)]
    pub play: PlayArgs,
    /// Episodes per mission; episode k of mission m uses seed + 1000 m + k.
    #[arg(long, default_value_t = 8)]
    pub episodes: usize,
    /// Parent seed (`entropy`: drawn from the system and printed).
    #[arg(long, default_value = "entropy", value_parser = super::seed_arg)]
    pub seed: u64,
    /// Continuations per candidate (each a pair: with and without).
    #[arg(long, default_value_t = 4)]
    pub continuations: usize,
    /// The `.npz` to write (its manifest goes beside it, `.manifest.json`).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub advisor: AdvisorOpts,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub play: PlayArgs,
    /// Episodes per mission and condition; episode k uses seed + k under
    /// every condition (paired).
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Parent seed (`entropy`: drawn from the system and printed).
    #[arg(long, default_value = "entropy", value_parser = super::seed_arg)]
    pub seed: u64,
    /// Conditions, comma-separated (off, rules, on; `on` reads the gate
    /// model, --advisor-model).
    #[arg(long, value_delimiter = ',', value_parser = AdvisorMode::parse, default_value = "off,rules,on")]
    pub conditions: Vec<AdvisorMode>,
    /// One JSON object per row instead of a Markdown table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub advisor: AdvisorOpts,
}

pub fn run(command: AdvisorCommand) -> Result<()> {
    match command {
        AdvisorCommand::Data(args) => data(&args),
        AdvisorCommand::Eval(args) => eval(&args),
    }
}

/// One measured candidate.
#[derive(Clone, Debug)]
struct Sample {
    x: [f32; GATE_INPUTS],
    gains: Vec<f32>,
    kind: InterventionType,
    role: Role,
    step: u32,
}

/// Plays one AI-team mission with a shadow advisor and measures each
/// candidate it would deliver.
fn measure_episode(
    config: &GridConfig,
    params: &AgentParams,
    seed: u64,
    continuations: usize,
    advisors: &Advisors,
) -> Result<Vec<Sample>> {
    let tc = TrialConfig::new(config.clone(), seed, Players::Planners.seats()).with_params(params);
    let mut trial = Trial::new(tc)?;
    let mut shadow = advisors
        .engine(AdvisorMode::Rules)?
        .expect("the rules condition has an engine");
    let seeds: Vec<u64> = (0..continuations as u64)
        .map(|k| child_seed(seed, 7_000 + k))
        .collect();
    let mut out = Vec::new();
    while !trial.done() {
        let report = trial.step(&[None; N_AGENTS], 0)?;
        let ctx = trial.context(&report.chat);
        for advice in shadow.advise(&ctx) {
            let (Some(row), None) = (ctx.features, &advice.withheld) else {
                continue;
            };
            let kind = InterventionType::from_name(&advice.kind)
                .with_context(|| format!("unknown intervention kind {}", advice.kind))?;
            let role = ctx.sim.agents()[advice.receivers[0]].role;
            let gains = counterfactual::gains(&trial, advice.directive.as_ref(), &seeds)?;
            out.push(Sample {
                x: gate_input(row, kind, role),
                gains,
                kind,
                role,
                step: trial.step_count(),
            });
        }
    }
    Ok(out)
}

/// Per-kind summary in the manifest.
#[derive(Debug, Serialize)]
struct KindSummary {
    kind: &'static str,
    candidates: usize,
    mean_gain: f64,
    ci95: f64,
    with_directive_to_ai: usize,
}

fn data(args: &DataArgs) -> Result<()> {
    if args.episodes == 0 || args.continuations == 0 || args.play.jobs == 0 {
        bail!("--episodes, --continuations and --jobs must be at least 1");
    }
    let params = read_params(args.play.params.as_deref())?;
    let configs: Vec<GridConfig> = args
        .play
        .missions
        .iter()
        .map(|m| mission_config(m, args.play.mission_steps))
        .collect::<Result<_>>()?;
    let advisors = Advisors::load(&args.advisor, &[AdvisorMode::Rules])?;
    let started = Instant::now();
    let n = configs.len() * args.episodes;
    let episode_seed = |m: usize, k: usize| args.seed + 1000 * m as u64 + k as u64;
    let per_episode = parallel(n, args.play.jobs, |i| {
        let (m, k) = (i / args.episodes, i % args.episodes);
        let seed = episode_seed(m, k);
        measure_episode(&configs[m], &params, seed, args.continuations, &advisors)
            .with_context(|| format!("{} seed {seed}", args.play.missions[m]))
    })?;
    let seconds = started.elapsed().as_secs_f64();
    let rows: Vec<(usize, &Sample)> = per_episode
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.iter().map(move |x| (i, x)))
        .collect();
    if rows.is_empty() {
        bail!("the advisor proposed nothing in {n} missions");
    }
    let k = args.continuations;
    let x = Array2::from_shape_vec(
        (rows.len(), GATE_INPUTS),
        rows.iter().flat_map(|(_, s)| s.x).collect(),
    )?;
    let gain_seeds = Array2::from_shape_vec(
        (rows.len(), k),
        rows.iter().flat_map(|(_, s)| s.gains.clone()).collect(),
    )?;
    let mean = |s: &Sample| s.gains.iter().sum::<f32>() / s.gains.len() as f32;
    let gain: Array1<f32> = rows.iter().map(|(_, s)| mean(s)).collect();
    let ints = |f: &dyn Fn(usize, &Sample) -> i32| -> Array1<i32> {
        rows.iter().map(|&(i, s)| f(i, s)).collect()
    };
    let out = &args.out;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let file = std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut npz = NpzWriter::new_compressed(std::io::BufWriter::new(file));
    let w = |r: Result<(), ndarray_npy::WriteNpzError>| {
        r.with_context(|| format!("writing {}", out.display()))
    };
    w(npz.add_array("x", &x))?;
    w(npz.add_array("gain", &gain))?;
    w(npz.add_array("gain_seeds", &gain_seeds))?;
    w(npz.add_array("mission", &ints(&|i, _| (i / args.episodes) as i32)))?;
    w(npz.add_array("episode", &ints(&|i, _| i as i32)))?;
    w(npz.add_array("step", &ints(&|_, s| s.step as i32)))?;
    w(npz.add_array("kind", &ints(&|_, s| s.kind.index() as i32)))?;
    w(npz.add_array("role", &ints(&|_, s| s.role.index() as i32)))?;
    npz.finish()
        .with_context(|| format!("finishing {}", out.display()))?;

    let kinds: Vec<KindSummary> = InterventionType::ALL
        .into_iter()
        .map(|t| {
            let of: Vec<&Sample> = rows.iter().map(|r| r.1).filter(|s| s.kind == t).collect();
            let g: Vec<f64> = of.iter().map(|s| f64::from(mean(s))).collect();
            let ci = mean_ci95(&g);
            KindSummary {
                kind: t.name(),
                candidates: of.len(),
                mean_gain: ci.mean,
                ci95: ci.ci95,
                with_directive_to_ai: of
                    .iter()
                    .filter(|s| s.gains.iter().any(|&g| g != 0.0))
                    .count(),
            }
        })
        .collect();
    let input_names = gate_input_names();
    let manifest = serde_json::json!({
        "command": "usar advisor data",
        "version": env!("CARGO_PKG_VERSION"),
        "features_version": FEATURES_VERSION,
        "gate_inputs": GATE_INPUTS,
        "input_names": input_names,
        "kinds": InterventionType::ALL.map(|t| t.name()),
        "roles": Role::ALL.map(|r| r.name()),
        "missions": args.play.missions,
        "episodes_per_mission": args.episodes,
        "episode_seed": "seed + 1000 × mission index + episode index",
        "seed": args.seed,
        "continuations": k,
        "continuation_seed": "child_seed(episode seed, 7000 + j)",
        "gain": "mean over continuations of final M1 with the directive minus without (same seed)",
        "shadow_advisor": {
            "rules": InterventionType::ALL.map(|t| t.name()),
            "limits": limits_json(&Limits::default()),
            "base_missions": "not advised: candidates are measured, never delivered",
        },
        "params": params,
        "mission_steps": args.play.mission_steps,
        "samples": rows.len(),
        "per_kind": kinds,
        "seconds": seconds,
        "jobs": args.play.jobs,
    });
    let mpath = manifest_path(out);
    std::fs::write(&mpath, serde_json::to_string_pretty(&manifest)? + "\n")
        .with_context(|| format!("writing {}", mpath.display()))?;
    println!(
        "{}",
        serde_json::json!({"samples": rows.len(), "missions": n, "seconds": seconds, "out": out})
    );
    Ok(())
}

fn limits_json(l: &Limits) -> serde_json::Value {
    serde_json::json!({
        "receiver_gap_steps": l.receiver_gap_steps,
        "repeat_steps": l.repeat_steps,
        "min_gain": l.min_gain,
    })
}

/// `gate.npz` → `gate.manifest.json`.
pub fn manifest_path(npz: &Path) -> PathBuf {
    npz.with_extension("manifest.json")
}

/// One episode of the evaluation.
#[derive(Clone, Copy, Debug)]
struct Played {
    score: u32,
    delivered: u32,
    withheld: u32,
}

/// One row of the evaluation: a mission under a condition.
#[derive(Debug, Serialize)]
pub struct EvalRow {
    pub mission: String,
    pub condition: &'static str,
    pub episodes: usize,
    /// Parent seed of episode 0 (episode k plays seed + k).
    pub seed: u64,
    pub m1: MeanCi,
    /// This condition's M1 minus no advisor's on the same seeds.
    pub m1_vs_off: Option<MeanCi>,
    /// The gated condition's M1 minus the rules-only one on the same seeds
    /// (what the gate adds; `on` rows, when rules ran too).
    pub m1_vs_rules: Option<MeanCi>,
    pub delivered_per_mission: MeanCi,
    pub withheld_per_mission: MeanCi,
}

fn eval(args: &EvalArgs) -> Result<()> {
    if args.episodes == 0 || args.play.jobs == 0 {
        bail!("--episodes and --jobs must be at least 1");
    }
    let params = read_params(args.play.params.as_deref())?;
    let advisors = Advisors::load(&args.advisor, &args.conditions)?;
    let mut rows = Vec::new();
    for mission in &args.play.missions {
        let config = mission_config(mission, args.play.mission_steps)?;
        let mut off: Option<Vec<f64>> = None;
        let mut rules: Option<Vec<f64>> = None;
        for &condition in &args.conditions {
            let played = parallel(args.episodes, args.play.jobs, |k| {
                let seed = args.seed + k as u64;
                play_advised(&config, &params, seed, &advisors, condition)
                    .with_context(|| format!("{mission} seed {seed} ({})", condition.name()))
            })?;
            let m1: Vec<f64> = played.iter().map(|p| f64::from(p.score)).collect();
            let paired = |base: &Option<Vec<f64>>| {
                base.as_ref().map(|b| {
                    let d: Vec<f64> = m1.iter().zip(b).map(|(a, b)| a - b).collect();
                    mean_ci95(&d)
                })
            };
            let (vs_off, vs_rules) = match condition {
                AdvisorMode::Off => (None, None),
                AdvisorMode::Rules => (paired(&off), None),
                AdvisorMode::On => (paired(&off), paired(&rules)),
            };
            match condition {
                AdvisorMode::Off => off = Some(m1.clone()),
                AdvisorMode::Rules => rules = Some(m1.clone()),
                AdvisorMode::On => {}
            }
            let per = |f: fn(&Played) -> u32| {
                mean_ci95(&played.iter().map(|p| f64::from(f(p))).collect::<Vec<_>>())
            };
            let row = EvalRow {
                mission: mission.clone(),
                condition: condition.name(),
                episodes: args.episodes,
                seed: args.seed,
                m1: mean_ci95(&m1),
                m1_vs_off: vs_off,
                m1_vs_rules: vs_rules,
                delivered_per_mission: per(|p| p.delivered),
                withheld_per_mission: per(|p| p.withheld),
            };
            if args.json {
                println!("{}", serde_json::to_string(&row)?);
            }
            rows.push(row);
        }
    }
    if !args.json {
        println!(
            "| mission | condition | M1 (mean ± 95% CI) | vs no advisor (paired) | vs rules only (paired) | delivered / mission | held back / mission |"
        );
        println!("|---|---|---|---|---|---|---|");
        let diff = |d: Option<MeanCi>| {
            d.map_or("—".to_string(), |d| {
                format!("{:+.1} ± {:.1}", d.mean, d.ci95)
            })
        };
        for r in &rows {
            let (vs, vs_rules) = (diff(r.m1_vs_off), diff(r.m1_vs_rules));
            println!(
                "| {} | {} | {:.1} ± {:.1} | {vs} | {vs_rules} | {:.1} | {:.1} |",
                r.mission,
                r.condition,
                r.m1.mean,
                r.m1.ci95,
                r.delivered_per_mission.mean,
                r.withheld_per_mission.mean
            );
        }
        println!(
            "\n{} episodes per mission and condition, seeds {}..{} (the same under every condition).",
            args.episodes,
            args.seed,
            args.seed + args.episodes as u64 - 1
        );
    }
    Ok(())
}

fn play_advised(
    config: &GridConfig,
    params: &AgentParams,
    seed: u64,
    advisors: &Advisors,
    mode: AdvisorMode,
) -> Result<Played> {
    let tc = TrialConfig::new(config.clone(), seed, Players::Planners.seats()).with_params(params);
    let mut trial = Trial::new(tc)?;
    let (mut delivered, mut withheld) = (0, 0);
    if let Some(engine) = advisors.engine(mode)? {
        trial.add_advisor(Box::new(engine));
    }
    while !trial.done() {
        let report = trial.step(&[None; N_AGENTS], 0)?;
        delivered += report.interventions.len() as u32;
        withheld += report.withheld.len() as u32;
    }
    Ok(Played {
        score: trial.score(),
        delivered,
        withheld,
    })
}
