//! `usar calibrate --target LOGS --out params.json`: fits the planning
//! agents' parameters (`AgentParams`) so that the features of the missions
//! they play match those of a target set of sessions (the thesis's D_h: a
//! few human trials the faux humans are tuned to).
//!
//! What is matched, per mission (each a distribution over the target's
//! missions and over the candidate's):
//! - the score curve: M1 at 2.5, 5, 7.5, 10, 12.5 and 15 minutes;
//! - exploration: the ratio of rooms not yet visited at the same times;
//! - the time to the first evacuation (the mission's length when none);
//! - the ten task-progress counts at the end.
//!
//! The distance of a candidate is the mean over those statistics of the
//! Wasserstein-1 distance between its and the target's distribution, each
//! divided by the target's spread (its standard deviation, at least 1), so
//! statistics in points, seconds and counts weigh alike.
//!
//! The search is a coordinate search: for each parameter of [`KNOBS`] in
//! turn, try one step down and one step up, keep whichever lowers the
//! distance; after a pass without a gain, halve the steps; stop after
//! `--budget` evaluations. Every candidate plays the same seeds (common
//! random numbers), so a change of distance comes from the parameters, not
//! from luck. We chose it over CMA-ES because the knobs are few, some are
//! integers, and each evaluation is a batch of whole missions: a pass that
//! says which knob moved which way is also easier to read.

use super::features::{Sampled, read_one};
use super::generate::{parallel, record_episode};
use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use serde_json::Value;
use std::path::PathBuf;
use usar_core::agents::AgentParams;
use usar_core::features::{FEATURE_NAMES, N_FEATURES};
use usar_core::grid::{GridConfig, HZ};
use usar_core::log::{Data, Message};
use usar_core::stats::{ks_statistic, mean_ci95, wasserstein1};

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The target sessions: logs or directories of logs (`*.jsonl`).
    #[arg(long, required = true, num_args = 1..)]
    pub target: Vec<PathBuf>,
    /// Where the fitted parameters go (JSON, `AgentParams`).
    #[arg(long)]
    pub out: PathBuf,
    /// The report (distances before and after, every evaluation, the
    /// per-mission statistics for histograms); default: OUT with `.report.json`.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Parameters to start from (default: the built-in habits).
    #[arg(long)]
    pub start: Option<PathBuf>,
    /// Missions each candidate plays.
    #[arg(long, default_value_t = 24)]
    pub episodes: usize,
    /// Candidate evaluations in all (the start included).
    #[arg(long, default_value_t = 40)]
    pub budget: usize,
    /// Parent seed of the candidates' missions (seed, seed + 1, …; `entropy`:
    /// drawn from the system and printed).
    #[arg(long, default_value = "entropy", value_parser = super::seed_arg)]
    pub seed: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
}

/// A parameter the search moves: its JSON path in `AgentParams`, its bounds,
/// the first step, and whether it moves by factors (scale-free knobs) or by
/// amounts.
#[derive(Debug)]
pub struct Knob {
    pub path: &'static str,
    pub min: f64,
    pub max: f64,
    pub step: f64,
    pub multiplicative: bool,
    pub integer: bool,
}

const fn knob(path: &'static str, min: f64, max: f64, step: f64, mul: bool, int: bool) -> Knob {
    Knob {
        path,
        min,
        max,
        step,
        multiplicative: mul,
        integer: int,
    }
}

/// The knobs, chosen for what they change in the matched statistics: pace
/// (latency, temperature, stickiness), exploration (coverage, revisits,
/// scouting), coordination (patience at critical victims) and mistakes.
pub const KNOBS: [Knob; 9] = [
    knob("decision_latency", 0.0, 40.0, 4.0, false, true),
    knob("temperature", 0.001, 2.0, 4.0, true, false),
    knob("search_coverage", 0.3, 1.0, 0.15, false, false),
    knob("stickiness", 1.0, 4.0, 0.5, false, false),
    knob("revisit_rate", 0.0, 2.0, 0.2, false, false),
    knob("gather_patience", 20.0, 600.0, 2.0, true, true),
    knob("scout_priority", 0.25, 8.0, 2.0, true, false),
    knob("mistakes.slip", 0.0, 0.3, 0.04, false, false),
    knob("mistakes.wrong_zone", 0.0, 0.6, 0.1, false, false),
];

/// Times (minutes into the mission) of the score and exploration samples.
const CURVE_MINUTES: [f64; 6] = [2.5, 5.0, 7.5, 10.0, 12.5, 15.0];

/// Names of the matched statistics, in the order of [`summarize`]'s output.
pub fn stat_names() -> Vec<String> {
    let mut names = Vec::new();
    for m in CURVE_MINUTES {
        names.push(format!("m1_at_{m}min"));
    }
    for m in CURVE_MINUTES {
        names.push(format!("ratio_unvisited_at_{m}min"));
    }
    names.push("first_evacuation_s".to_string());
    for name in &FEATURE_NAMES[8..N_FEATURES] {
        names.push(format!("final_{name}"));
    }
    names
}

/// The matched statistics of one mission (4 Hz rows: `Sampled` with every 1).
pub fn summarize(m: &Sampled) -> Vec<f64> {
    let n = m.rows.len();
    let at = |minutes: f64| ((minutes * 60.0 * HZ as f64) as usize).clamp(1, n.max(1)) - 1;
    let mut out = Vec::new();
    for t in CURVE_MINUTES {
        out.push(m.m1.get(at(t)).copied().unwrap_or(0.0) as f64);
    }
    for t in CURVE_MINUTES {
        out.push(m.rows.get(at(t)).map_or(1.0, |r| r[6]) as f64);
    }
    let first = m.m1.iter().position(|&s| s > 0.0).unwrap_or(n);
    out.push(first as f64 / HZ as f64);
    let last = m.rows.last().copied().unwrap_or([0.0; N_FEATURES]);
    out.extend(last[8..].iter().map(|&v| v as f64));
    out
}

/// Per-statistic distances of a candidate's missions to the target's.
#[derive(Clone, Debug, Serialize)]
pub struct Distances {
    /// The search's objective: mean of `w1 / spread`.
    pub distance: f64,
    pub m1_mean: f64,
    pub m1_ci95: f64,
    pub per_stat: Vec<StatDistance>,
}

#[derive(Clone, Debug, Serialize)]
pub struct StatDistance {
    pub name: String,
    pub w1: f64,
    pub ks: f64,
    pub target_mean: f64,
    pub mean: f64,
}

/// The target's statistics, column by column.
pub struct Target {
    columns: Vec<Vec<f64>>,
    spread: Vec<f64>,
}

impl Target {
    pub fn new(missions: &[Vec<f64>]) -> Target {
        let columns = columns(missions);
        let spread = columns.iter().map(|c| mean_ci95(c).sd.max(1.0)).collect();
        Target { columns, spread }
    }

    pub fn distances(&self, missions: &[Vec<f64>]) -> Distances {
        let cols = columns(missions);
        let names = stat_names();
        let mut per_stat = Vec::new();
        let mut total = 0.0;
        for (k, (t, c)) in self.columns.iter().zip(&cols).enumerate() {
            let w1 = wasserstein1(t, c);
            total += w1 / self.spread[k];
            per_stat.push(StatDistance {
                name: names[k].clone(),
                w1,
                ks: ks_statistic(t, c),
                target_mean: mean_ci95(t).mean,
                mean: mean_ci95(c).mean,
            });
        }
        let m1 = mean_ci95(&cols[CURVE_MINUTES.len() - 1]);
        Distances {
            distance: total / self.columns.len().max(1) as f64,
            m1_mean: m1.mean,
            m1_ci95: m1.ci95,
            per_stat,
        }
    }
}

fn columns(missions: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let k = stat_names().len();
    (0..k)
        .map(|j| missions.iter().map(|m| m[j]).collect())
        .collect()
}

/// One evaluated candidate.
#[derive(Clone, Debug, Serialize)]
struct Evaluation {
    index: usize,
    /// The knob moved and its new value (none for the start).
    knob: Option<&'static str>,
    value: Option<f64>,
    distance: f64,
    accepted: bool,
}

#[derive(Debug, Serialize)]
struct Report<'a> {
    target: Vec<String>,
    target_missions: usize,
    mission: String,
    episodes: usize,
    seed: u64,
    budget: usize,
    knobs: Vec<&'static str>,
    before: &'a Distances,
    after: &'a Distances,
    params: &'a AgentParams,
    evaluations: &'a [Evaluation],
    /// Per statistic: the target's values and the start's and the fit's
    /// (one per mission), for overlaid histograms.
    stats: Vec<Value>,
    seconds: f64,
}

pub fn run(args: &CalibrateArgs) -> Result<()> {
    if args.episodes == 0 || args.budget == 0 || args.jobs == 0 {
        bail!("--episodes, --budget and --jobs must be at least 1");
    }
    let started = std::time::Instant::now();
    let paths = super::features::log_paths(&args.target)?;
    let target_runs = parallel(paths.len(), args.jobs, |k| {
        read_one(&paths[k], 1).with_context(|| paths[k].display().to_string())
    })?;
    let mission = target_runs[0].0.mission.clone();
    if let Some((e, _)) = target_runs.iter().find(|(e, _)| e.mission != mission) {
        bail!(
            "{}: mission {} differs from the first target log's {mission}; calibrate one mission at a time",
            e.path,
            e.mission
        );
    }
    let target_stats: Vec<Vec<f64>> = target_runs.iter().map(|(_, s)| summarize(s)).collect();
    let target = Target::new(&target_stats);
    // Candidates play under the target's own config (mission, length, features).
    let config = first_config(&paths[0])?;
    let start = match &args.start {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            AgentParams::from_json(&text).with_context(|| format!("in {}", p.display()))?
        }
        None => AgentParams::default(),
    };
    let play = |params: &AgentParams| -> Result<Vec<Vec<f64>>> {
        parallel(args.episodes, args.jobs, |k| {
            let seed = args.seed.wrapping_add(k as u64);
            let ep = record_episode(&config, params, seed, None, Some(1), None)?;
            Ok(summarize(&ep.features.expect("tracked")))
        })
    };
    let start_stats = play(&start)?;
    let before = target.distances(&start_stats);
    eprintln!(
        "start: distance {:.4}, M1 {:.1}",
        before.distance, before.m1_mean
    );
    let mut evaluations = vec![Evaluation {
        index: 0,
        knob: None,
        value: None,
        distance: before.distance,
        accepted: true,
    }];
    let (mut best, mut best_stats, mut best_d) = (start, start_stats.clone(), before.distance);
    let mut steps: Vec<f64> = KNOBS.iter().map(|k| k.step).collect();
    'search: while evaluations.len() < args.budget {
        let mut improved = false;
        for (i, k) in KNOBS.iter().enumerate() {
            let current = get(&best, k.path)?;
            for up in [false, true] {
                if evaluations.len() >= args.budget {
                    break 'search;
                }
                let Some(value) = moved(k, current, steps[i], up) else {
                    continue;
                };
                let candidate = set(&best, k.path, value)?;
                let stats = play(&candidate)?;
                let d = target.distances(&stats).distance;
                let accepted = d < best_d;
                evaluations.push(Evaluation {
                    index: evaluations.len(),
                    knob: Some(k.path),
                    value: Some(value),
                    distance: d,
                    accepted,
                });
                eprintln!(
                    "[{}/{}] {} = {value:.4}: distance {d:.4}{}",
                    evaluations.len(),
                    args.budget,
                    k.path,
                    if accepted { " (kept)" } else { "" }
                );
                if accepted {
                    (best, best_stats, best_d) = (candidate, stats, d);
                    improved = true;
                    break;
                }
            }
        }
        if !improved {
            for (s, k) in steps.iter_mut().zip(&KNOBS) {
                *s = if k.multiplicative { s.sqrt() } else { *s / 2.0 };
            }
            if KNOBS.iter().zip(&steps).all(|(k, &s)| {
                if k.multiplicative {
                    s < 1.05
                } else {
                    s < k.step / 16.0
                }
            }) {
                break;
            }
        }
    }
    let after = target.distances(&best_stats);
    std::fs::write(&args.out, serde_json::to_string_pretty(&best)? + "\n")
        .with_context(|| format!("writing {}", args.out.display()))?;
    let names = stat_names();
    let stats = names
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let col = |m: &[Vec<f64>]| m.iter().map(|r| r[j]).collect::<Vec<_>>();
            serde_json::json!({
                "name": name,
                "target": col(&target_stats),
                "before": col(&start_stats),
                "after": col(&best_stats),
            })
        })
        .collect();
    let report = Report {
        target: args
            .target
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        target_missions: target_stats.len(),
        mission,
        episodes: args.episodes,
        seed: args.seed,
        budget: args.budget,
        knobs: KNOBS.iter().map(|k| k.path).collect(),
        before: &before,
        after: &after,
        params: &best,
        evaluations: &evaluations,
        stats,
        seconds: started.elapsed().as_secs_f64(),
    };
    let report_path = args
        .report
        .clone()
        .unwrap_or_else(|| args.out.with_extension("report.json"));
    std::fs::write(&report_path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", report_path.display()))?;
    println!(
        "{}",
        serde_json::json!({
            "out": args.out.display().to_string(),
            "report": report_path.display().to_string(),
            "distance_before": before.distance,
            "distance_after": after.distance,
            "m1_target": target.distances(&target_stats).m1_mean,
            "m1_before": before.m1_mean,
            "m1_after": after.m1_mean,
            "evaluations": evaluations.len(),
        })
    );
    Ok(())
}

/// The knob's next value one step down or up, within bounds; `None` when it
/// would not move.
fn moved(k: &Knob, current: f64, step: f64, up: bool) -> Option<f64> {
    let raw = match (k.multiplicative, up) {
        (true, true) => current * step,
        (true, false) => current / step,
        (false, true) => current + step,
        (false, false) => current - step,
    };
    let mut v = raw.clamp(k.min, k.max);
    if k.integer {
        v = v.round();
    }
    ((v - current).abs() > 1e-9).then_some(v)
}

fn get(p: &AgentParams, path: &str) -> Result<f64> {
    let v = serde_json::to_value(p)?;
    path.split('.')
        .try_fold(&v, |v, key| v.get(key))
        .and_then(Value::as_f64)
        .with_context(|| format!("AgentParams has no number at {path}"))
}

fn set(p: &AgentParams, path: &str, value: f64) -> Result<AgentParams> {
    let mut v = serde_json::to_value(p)?;
    let mut slot = &mut v;
    for key in path.split('.') {
        slot = slot
            .get_mut(key)
            .with_context(|| format!("AgentParams has no field {path}"))?;
    }
    *slot = if slot.is_u64() {
        Value::from(value.round() as u64)
    } else {
        Value::from(value)
    };
    let params: AgentParams = serde_json::from_value(v)?;
    params
        .validate()
        .with_context(|| format!("{path} = {value}"))?;
    Ok(params)
}

/// The grid config the log at `path` was played with.
fn first_config(path: &std::path::Path) -> Result<GridConfig> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let first = text.lines().next().unwrap_or_default();
    match Message::from_line(first).map(|m| m.data) {
        Ok(Data::TrialStart(start)) => Ok(start.config),
        _ => bail!("{}: line 1 is not a trial start", path.display()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::features::MissionFeatures;

    #[test]
    fn every_knob_is_a_number_of_agent_params_and_moves_within_bounds() {
        let p = AgentParams::default();
        for k in &KNOBS {
            let v = get(&p, k.path).unwrap();
            assert!((k.min..=k.max).contains(&v), "{} default {v}", k.path);
            for up in [false, true] {
                if let Some(n) = moved(k, v, k.step, up) {
                    assert!((k.min..=k.max).contains(&n));
                    assert_eq!(n > v, up, "{}", k.path);
                    assert_eq!(get(&set(&p, k.path, n).unwrap(), k.path).unwrap(), n);
                }
            }
        }
        assert!(set(&p, "mistakes.slip", 2.0).is_err(), "validated");
        assert!(get(&p, "nope").is_err());
    }

    #[test]
    fn summaries_read_the_curve_the_first_evacuation_and_the_counts() {
        let mut f = MissionFeatures::default();
        for k in 0..3600u32 {
            let mut row = [0.0; N_FEATURES];
            row[6] = 1.0 - k as f32 / 3600.0;
            row[12] = (k / 1000) as f32;
            f.rows.push(row);
            f.m1.push(10 * (k / 1000));
        }
        let s = summarize(&Sampled::new(&f, 1));
        assert_eq!(s.len(), stat_names().len());
        assert_eq!(s[0], 0.0); // 2.5 min = step 600
        assert_eq!(s[5], 30.0); // 15 min
        assert!((s[6] - (1.0 - 599.0 / 3600.0)).abs() < 1e-6);
        assert_eq!(s[12], 250.0, "first points at step 1000 = 250 s");
        assert_eq!(s[13 + 4], 3.0, "final regular evacuated");
    }

    #[test]
    fn calibration_moves_toward_a_target_and_reports_both_ends() {
        let dir = tempfile::tempdir().unwrap();
        let config = GridConfig {
            planning: false,
            mission_steps: Some(1200),
            ..GridConfig::default()
        };
        // The target: slow, sloppy searchers.
        let slow = AgentParams {
            decision_latency: 16,
            search_coverage: 0.4,
            ..AgentParams::default()
        };
        let logs = dir.path().join("target");
        std::fs::create_dir_all(&logs).unwrap();
        for seed in 0..4 {
            let log = logs.join(format!("{seed}.jsonl"));
            record_episode(&config, &slow, seed, Some(&log), None, None).unwrap();
        }
        let out = dir.path().join("params.json");
        let args = CalibrateArgs {
            target: vec![logs],
            out: out.clone(),
            report: None,
            start: None,
            episodes: 4,
            budget: 4,
            seed: 50,
            jobs: 2,
        };
        run(&args).unwrap();
        let fitted = AgentParams::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let report: Value = serde_json::from_str(
            &std::fs::read_to_string(out.with_extension("report.json")).unwrap(),
        )
        .unwrap();
        let (before, after) = (
            report["before"]["distance"].as_f64().unwrap(),
            report["after"]["distance"].as_f64().unwrap(),
        );
        assert!(after <= before);
        assert_eq!(report["evaluations"].as_array().unwrap().len(), 4);
        assert_eq!(report["stats"][0]["target"].as_array().unwrap().len(), 4);
        assert!(after < before, "some step helps: {before} -> {after}");
        assert_ne!(
            fitted,
            AgentParams::default(),
            "the kept step is in the output"
        );
        let kept = report["evaluations"].as_array().unwrap().iter().skip(1);
        assert!(kept.filter(|e| e["accepted"] == true).count() >= 1);
    }
}
