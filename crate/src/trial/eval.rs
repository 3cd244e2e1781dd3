//! Whole episodes played by AI seats, and their summary: the evaluation of
//! the planning agents (`usar generate --eval`, the tuning tools). Episodes
//! run through [`Trial`] like every other producer's.

use super::{Seat, Trial, TrialConfig, TrialError};
use crate::agents::{AgentParams, PlanMap};
use crate::grid::{GridConfig, GridSim, N_AGENTS};
use serde::{Deserialize, Serialize};

/// Who plays an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Players {
    /// The faux-human planning agents.
    Planners,
    /// Uniformly random actions.
    Random,
}

impl Players {
    /// Every seat played this way.
    pub fn seats(self) -> [Seat; N_AGENTS] {
        let seat = match self {
            Players::Planners => Seat::Planner,
            Players::Random => Seat::Random,
        };
        [seat.clone(), seat.clone(), seat]
    }
}

/// What one episode produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub seed: u64,
    /// Team score M1.
    pub score: u32,
    pub steps: u32,
    pub state_hash: u64,
}

/// Plays one full episode of `config` from `seed`, not logged.
pub fn run_episode(
    config: &GridConfig,
    seed: u64,
    players: Players,
    params: &AgentParams,
) -> Result<EpisodeResult, TrialError> {
    let config = TrialConfig::new(config.clone(), seed, players.seats()).with_params(params);
    let mut trial = Trial::new(config)?;
    play(&mut trial)
}

/// Plays `trial` to its end; its human seats, if any, stand still. Fails
/// only when a learned seat's model does.
pub fn play(trial: &mut Trial) -> Result<EpisodeResult, TrialError> {
    while !trial.done() {
        trial.step(&[None; N_AGENTS], 0)?;
    }
    let sim = trial.sim();
    Ok(EpisodeResult {
        seed: sim.seeds().parent,
        score: sim.score(),
        steps: sim.step_count(),
        state_hash: sim.state_hash(),
    })
}

/// Agents whose start cell has no path, on the plan, to any victim (an
/// evaluation helper that reads the true state; agents never call it). Some
/// regions' start rules can seal agents outside the building, which caps M1.
pub fn sealed_starts(sim: &GridSim) -> usize {
    let plan = PlanMap::new(sim);
    let victims: Vec<crate::map::CellIdx> = sim.victims().iter().filter_map(|v| v.cell).collect();
    let mut sealed = 0;
    for a in sim.agents() {
        let mut seen = vec![false; plan.len()];
        let mut stack = vec![a.cell];
        seen[a.cell as usize] = true;
        let mut reaches = false;
        while let Some(c) = stack.pop() {
            for d in crate::grid::Dir::ALL {
                let Some(n) = plan.step(c, d) else { continue };
                reaches |= victims.contains(&n);
                if !seen[n as usize] && plan.walk[n as usize] {
                    seen[n as usize] = true;
                    stack.push(n);
                }
            }
        }
        if !reaches {
            sealed += 1;
        }
    }
    sealed
}
