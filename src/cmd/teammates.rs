//! `usar teammates eval`: the shipped learned teammate measured as a team
//! of three, next to the planning agents, against the planning agents alone
//! (and the random baseline), over the same missions.
//!
//! Every team plays the environment the model was trained in (its card's
//! `training.config`), mission k from `child_seed(seed, k)`, so the teams
//! differ only in who plays. "One learned seat" puts the model in each role
//! in turn (mission k: role k mod 3), the planning agents in the other two.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;
use usar_core::grid::{GridConfig, N_AGENTS};
use usar_core::seed::child_seed;
use usar_core::stats::{MeanCi, mean_ci95};
use usar_core::trial::{Seat, Trial, TrialConfig, play};
use usar_forecast::PolicyModel;

use super::generate::parallel;

/// The learned teammate shipped with the page.
pub const TEAMMATE_MODEL: &str = "static/models/teammate-grid-top-left.onnx";

#[derive(Subcommand, Debug)]
pub enum TeammatesCommand {
    /// Plays the teams over the same missions and prints their M1.
    Eval(EvalArgs),
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The teammate's ONNX model (its card NAME.json beside it).
    #[arg(long, default_value = TEAMMATE_MODEL)]
    pub model: PathBuf,
    /// Missions per team.
    #[arg(long, default_value_t = 100)]
    pub missions: u32,
    /// Parent seed: mission k uses child_seed(seed, k) (`entropy`: drawn
    /// from the system and printed).
    #[arg(long, default_value = "entropy", value_parser = super::seed_arg)]
    pub seed: u64,
    /// Missions played at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Who plays, per team.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TeamKind {
    Learned,
    OneLearned,
    Planners,
    Random,
}

impl TeamKind {
    pub const ALL: [TeamKind; 4] = [
        TeamKind::Learned,
        TeamKind::OneLearned,
        TeamKind::Planners,
        TeamKind::Random,
    ];

    fn label(self) -> &'static str {
        match self {
            TeamKind::Learned => "three learned teammates",
            TeamKind::OneLearned => "one learned seat, two planning agents",
            TeamKind::Planners => "three planning agents",
            TeamKind::Random => "three random players",
        }
    }

    /// The seats of mission `k`.
    fn seats(self, k: u32) -> [Seat; N_AGENTS] {
        match self {
            TeamKind::Learned => [Seat::Learned, Seat::Learned, Seat::Learned],
            TeamKind::OneLearned => {
                let mut s = [Seat::Planner, Seat::Planner, Seat::Planner];
                s[k as usize % N_AGENTS] = Seat::Learned;
                s
            }
            TeamKind::Planners => [Seat::Planner, Seat::Planner, Seat::Planner],
            TeamKind::Random => [Seat::Random, Seat::Random, Seat::Random],
        }
    }
}

/// One team's results.
#[derive(Clone, Debug, Serialize)]
pub struct TeamResult {
    pub team: TeamKind,
    pub m1: MeanCi,
    pub scores: Vec<u32>,
}

/// What `usar teammates eval` prints with `--json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub model: String,
    pub seed: u64,
    pub missions: u32,
    pub config: GridConfig,
    pub teams: Vec<TeamResult>,
    /// Seconds of wall time, all teams.
    pub wall_s: f64,
}

pub fn run(command: TeammatesCommand) -> Result<()> {
    match command {
        TeammatesCommand::Eval(args) => {
            let model = PolicyModel::from_path(&args.model)
                .with_context(|| format!("loading {}", args.model.display()))?;
            anyhow::ensure!(args.jobs > 0, "--jobs must be at least 1");
            let summary = evaluate(model, args.missions, args.seed, args.jobs)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                println!(
                    "{} on {} (region {}), {} missions, seed {} ({:.0} s)",
                    summary.model,
                    summary.config.mission,
                    summary.config.region,
                    summary.missions,
                    summary.seed,
                    summary.wall_s
                );
                println!("| team | M1 mean | 95% CI | sd |");
                println!("|---|---:|---:|---:|");
                for t in &summary.teams {
                    println!(
                        "| {} | {:.1} | [{:.1}, {:.1}] | {:.1} |",
                        t.team.label(),
                        t.m1.mean,
                        t.m1.mean - t.m1.ci95,
                        t.m1.mean + t.m1.ci95,
                        t.m1.sd
                    );
                }
            }
            Ok(())
        }
    }
}

/// Plays every [`TeamKind`] over `missions` missions of the model's
/// environment.
pub fn evaluate(model: PolicyModel, missions: u32, seed: u64, jobs: usize) -> Result<Summary> {
    let start = std::time::Instant::now();
    let name = model.card().name.clone();
    let config = model.grid_config().clone();
    let policy: Arc<PolicyModel> = Arc::new(model);
    let mut teams = Vec::new();
    for team in TeamKind::ALL {
        let scores = parallel(missions as usize, jobs, |k| {
            let k = k as u32;
            let tc = TrialConfig::new(
                config.clone(),
                child_seed(seed, u64::from(k)),
                team.seats(k),
            )
            .with_policy(policy.clone());
            let mut trial = Trial::new(tc)?;
            Ok(play(&mut trial)?.score)
        })?;
        let xs: Vec<f64> = scores.iter().map(|&s| f64::from(s)).collect();
        teams.push(TeamResult {
            team,
            m1: mean_ci95(&xs),
            scores,
        });
    }
    Ok(Summary {
        model: name,
        seed,
        missions,
        config,
        teams,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_learned_seat_takes_each_role_in_turn() {
        for k in 0..6 {
            let seats = TeamKind::OneLearned.seats(k);
            let learned: Vec<usize> = (0..N_AGENTS)
                .filter(|&i| seats[i] == Seat::Learned)
                .collect();
            assert_eq!(learned, [k as usize % 3]);
        }
    }
}
