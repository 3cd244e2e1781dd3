//! The team driver: three agents, one message board, one observer.

use super::agent::Agent;
use super::comms::{Board, ChatLine, MsgKind};
use super::params::{AgentParams, ParamsError};
use super::path::Planner;
use super::plan_map::PlanMap;
use super::quick::{QuickChat, Sender};
use super::view::Observer;
use crate::grid::{Action, AgentInput, GridSim, N_AGENTS};
use crate::seed::{SimRng, child_seed, rng, stream};
use rand::RngExt;
use std::collections::BTreeMap;

/// A team of faux-human agents playing some or all roles of a [`GridSim`].
///
/// Call [`Team::act`] (all three agents) or [`Team::act_for`] (one agent,
/// for a mixed team where a human plays the others) once per agent per step,
/// after each `sim.step`. Chat sent during the call is in [`Team::chat`].
#[derive(Clone, Debug)]
pub struct Team {
    plan: PlanMap,
    agents: Vec<Agent>,
    observer: Observer,
    planner: Planner,
    board: Board,
    step: Option<u32>,
    seeds: crate::seed::EpisodeSeeds,
}

impl Team {
    /// A team for `sim`'s episode, every agent with `params`.
    pub fn new(sim: &GridSim, params: AgentParams) -> Team {
        Team::with_params(sim, [params.clone(), params.clone(), params])
    }

    /// A team whose agents have their own parameters.
    pub fn with_params(sim: &GridSim, params: [AgentParams; N_AGENTS]) -> Team {
        let plan = PlanMap::new(sim);
        let seeds = sim.seeds();
        let observer = Observer::new(sim);
        let agents = params
            .into_iter()
            .enumerate()
            .map(|(i, p)| Agent::new(&plan, i, p, seeds.agents[i], observer.vis.clone()))
            .collect();
        Team {
            planner: Planner::new(&plan),
            observer,
            agents,
            plan,
            board: Board::default(),
            step: None,
            seeds,
        }
    }

    /// Like [`Team::new`], checking the parameters first.
    pub fn try_new(sim: &GridSim, params: AgentParams) -> Result<Team, ParamsError> {
        params.validate()?;
        Ok(Team::new(sim, params))
    }

    /// The public plan the agents use.
    pub fn plan(&self) -> &PlanMap {
        &self.plan
    }

    /// Starts a new step if the simulator moved on: delivers messages, syncs the view memo.
    fn begin(&mut self, sim: &GridSim) {
        let step = sim.step_count();
        if self.step == Some(step) {
            return;
        }
        assert_eq!(
            sim.seeds(),
            self.seeds,
            "a Team plays the episode it was created for"
        );
        self.step = Some(step);
        self.board.deliver(step);
        self.observer.sync(sim);
    }

    /// Inputs of all three agents for the next step.
    pub fn act(&mut self, sim: &GridSim) -> [AgentInput; N_AGENTS] {
        std::array::from_fn(|i| self.act_for(sim, i))
    }

    /// The input of agent `i` for the next step (the other agents may be humans).
    pub fn act_for(&mut self, sim: &GridSim, i: usize) -> AgentInput {
        self.begin(sim);
        let step = sim.step_count();
        self.observer.observe(sim, i);
        let (messages, requests, mut out) = self.board.split(&self.plan, i as u8, step);
        let view = self.observer.view(sim, i, messages, requests);
        self.agents[i].act(&self.plan, &view, &mut self.planner, &mut out)
    }

    /// The team's message board: the messages every agent heard in this step
    /// ([`Board::delivered`]) and the open requests ([`Board::requests`]), as
    /// the agents read them (read-only; for displays and tests).
    pub fn board(&self) -> &Board {
        &self.board
    }

    /// Chat lines the team's agents (or [`Team::post`]) sent in this step.
    pub fn chat(&self) -> &[ChatLine] {
        self.board.chat()
    }

    /// A structured message from a player outside the team's control (a human
    /// using the UI's request buttons); the agents hear it next step.
    pub fn post(&mut self, sim: &GridSim, from: usize, to: Option<usize>, kind: MsgKind) {
        self.begin(sim);
        self.board.post(
            &self.plan,
            from as u8,
            to.map(|t| t as u8),
            sim.step_count(),
            kind,
        );
    }

    /// Replaces every agent's random stream with one from `seed` (stream
    /// `AGENT + i`), keeping what they know and do: for counterfactual
    /// continuations of a copied trial ([`crate::trial::Trial::fork`]).
    pub fn reseed(&mut self, seed: u64) {
        for (i, a) in self.agents.iter_mut().enumerate() {
            a.reseed(child_seed(seed, stream::AGENT + i as u64));
        }
    }

    /// A message an advisor relays for seat `from` (see
    /// [`crate::trial::Directive`]): the agents hear it next step, as if
    /// `from` had posted it, but it adds no chat line (the intervention is
    /// what people read).
    pub fn relay(
        &mut self,
        sim: &GridSim,
        from: usize,
        to: Option<usize>,
        kind: MsgKind,
    ) -> super::MsgId {
        self.begin(sim);
        self.board
            .relay(from as u8, to.map(|t| t as u8), sim.step_count(), kind)
    }

    /// A quick chat from seat `from` (a person): posts the structured
    /// messages it stands for, placed from what that person knows (its own
    /// pose, observation and markers), and returns its canonical text as
    /// resolved for the sender (`/rubble` says which room), for the log.
    /// The agents hear it next step, as any teammate's message.
    pub fn quick_chat(&mut self, sim: &GridSim, from: usize, q: &QuickChat) -> String {
        self.begin(sim);
        let a = &sim.agents()[from];
        self.observer.observe(sim, from);
        let markers = sim
            .marker_cells()
            .iter()
            .filter_map(|&c| sim.marker_at(c).map(|(k, placer)| (c, k, placer)))
            .filter(|&(_, _, placer)| placer as usize == from)
            .map(|(c, k, _)| (c, k))
            .collect();
        let sender = Sender {
            seat: from,
            role: a.role,
            cell: a.cell,
            dir: a.dir,
            obs: &self.observer.obs[from],
            markers,
            requests: self.board.requests(),
        };
        let (resolved, kinds) = sender.messages(&self.plan, q);
        let step = sim.step_count();
        for kind in kinds {
            self.board.post(&self.plan, from as u8, None, step, kind);
        }
        resolved.text()
    }

    /// The current task of agent `i`, by name (`search`, `triage`, …).
    pub fn task_name(&self, i: usize) -> &'static str {
        self.agents[i].task.name()
    }

    /// Steps each agent spent per task kind so far.
    pub fn task_steps(&self, i: usize) -> &BTreeMap<&'static str, u32> {
        &self.agents[i].task_steps
    }

    /// Planning failures of agent `i` so far (unreachable goals, blocked
    /// moves, abandoned tasks), for tuning.
    pub fn diagnostics(&self, i: usize) -> &BTreeMap<&'static str, u32> {
        &self.agents[i].stats
    }

    /// What agent `i` believes (for visualizing an AI teammate's knowledge).
    pub fn belief(&self, i: usize) -> &super::belief::Belief {
        &self.agents[i].belief
    }

    /// The current task of agent `i`.
    pub fn task(&self, i: usize) -> &super::agent::Task {
        &self.agents[i].task
    }

    /// The parameters of agent `i`.
    pub fn params(&self, i: usize) -> &AgentParams {
        self.agents[i].params()
    }
}

/// The baseline: each agent draws one of the eight basic actions uniformly.
#[derive(Clone, Debug)]
pub struct RandomTeam {
    rngs: Vec<SimRng>,
}

impl RandomTeam {
    pub fn new(sim: &GridSim) -> RandomTeam {
        RandomTeam {
            rngs: sim.seeds().agents.iter().map(|&s| rng(s)).collect(),
        }
    }

    pub fn act(&mut self) -> [AgentInput; N_AGENTS] {
        std::array::from_fn(|i| self.act_for(i))
    }

    /// See [`Team::reseed`].
    pub fn reseed(&mut self, seed: u64) {
        for (i, r) in self.rngs.iter_mut().enumerate() {
            *r = rng(child_seed(seed, stream::AGENT + i as u64));
        }
    }

    /// The input of agent `i` (each agent has its own random stream, so
    /// playing a subset of the seats draws the same actions for them).
    pub fn act_for(&mut self, i: usize) -> AgentInput {
        let k = self.rngs[i].random_range(0..Action::BASIC.len());
        Action::BASIC[k].into()
    }
}
