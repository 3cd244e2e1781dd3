//! Running whole episodes with a team and summarizing scores (no I/O).

use super::params::AgentParams;
use super::team::{RandomTeam, Team};
use crate::grid::config::{ConfigError, GridConfig};
use crate::grid::sim::GridSim;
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

/// What one episode produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub seed: u64,
    /// Team score M1.
    pub score: u32,
    pub steps: u32,
    pub state_hash: u64,
}

/// Plays one full episode of `config` from `seed`.
pub fn run_episode(
    config: &GridConfig,
    seed: u64,
    players: Players,
    params: &AgentParams,
) -> Result<EpisodeResult, ConfigError> {
    let mut sim = GridSim::new(config.clone(), seed)?;
    Ok(play(&mut sim, players, params))
}

/// Plays `sim` to its end.
pub fn play(sim: &mut GridSim, players: Players, params: &AgentParams) -> EpisodeResult {
    match players {
        Players::Planners => {
            let mut team = Team::new(sim, params.clone());
            while !sim.done() {
                let inputs = team.act(sim);
                sim.step(&inputs);
            }
        }
        Players::Random => {
            let mut team = RandomTeam::new(sim);
            while !sim.done() {
                let inputs = team.act();
                sim.step(&inputs);
            }
        }
    }
    EpisodeResult {
        seed: sim.seeds().parent,
        score: sim.score(),
        steps: sim.step_count(),
        state_hash: sim.state_hash(),
    }
}

/// Agents whose start cell has no path, on the plan, to any victim (an
/// evaluation helper that reads the true state; agents never call it). Some
/// regions' start rules can seal agents outside the building, which caps M1.
pub fn sealed_starts(sim: &GridSim) -> usize {
    let plan = super::PlanMap::new(sim);
    let victims: Vec<crate::map::CellIdx> = sim.victims().iter().filter_map(|v| v.cell).collect();
    let mut sealed = 0;
    for a in sim.agents() {
        let mut seen = vec![false; plan.len()];
        let mut stack = vec![a.cell];
        seen[a.cell as usize] = true;
        let mut reaches = false;
        while let Some(c) = stack.pop() {
            for d in crate::grid::geom::Dir::ALL {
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
