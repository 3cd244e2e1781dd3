//! A test bench for the task files: a simulator on a text map
//! ([`ascii`]), with the team's plumbing (observer, message board, planner)
//! around three agents as [`Team`](crate::agents::Team) drives them, every
//! part open to the tests.
//!
//! Agents 0, 1, 2 are the medic, the engineer and the transporter (the
//! default roles).

use super::{Agent, Task};
use crate::agents::comms::{Board, MsgKind, Outbox, Request};
use crate::agents::params::AgentParams;
use crate::agents::path::Planner;
use crate::agents::plan_map::PlanMap;
use crate::agents::view::{AgentView, Observer};
use crate::grid::{AgentInput, Dir, GridConfig, GridSim, N_AGENTS, ascii};
use crate::map::CellIdx;
use crate::role::Role;

pub(super) const MEDIC: usize = 0;
pub(super) const ENGINEER: usize = 1;
pub(super) const TRANSPORTER: usize = 2;

pub(super) struct Bench {
    pub(super) sim: GridSim,
    pub(super) plan: PlanMap,
    pub(super) agents: Vec<Agent>,
    observer: Observer,
    planner: Planner,
    board: Board,
    step: Option<u32>,
    /// Every chat line so far: (step, sender, text).
    pub(super) chat: Vec<(u32, u8, String)>,
}

impl Bench {
    /// The map `rows` with the agents at (row, col) facing a direction, default parameters.
    pub(super) fn new(rows: &[&str], poses: [(usize, usize, Dir); N_AGENTS]) -> Bench {
        Bench::with_params(rows, poses, &AgentParams::default())
    }

    pub(super) fn with_params(
        rows: &[&str],
        poses: [(usize, usize, Dir); N_AGENTS],
        params: &AgentParams,
    ) -> Bench {
        let config = GridConfig {
            planning: false,
            mission_steps: Some(2000),
            ..GridConfig::default()
        };
        let mut sim = GridSim::with_scenario(ascii::scenario(rows).unwrap(), config, 1).unwrap();
        let poses = poses.map(|(r, c, d)| (sim.building().idx(r, c), d));
        sim.set_poses(poses).unwrap();
        let plan = PlanMap::new(&sim);
        let observer = Observer::new(&sim);
        let seeds = sim.seeds();
        let agents = (0..N_AGENTS)
            .map(|i| {
                let vis = observer.vis.clone();
                Agent::new(&plan, i, params.clone(), seeds.agents[i], vis)
            })
            .collect();
        Bench {
            planner: Planner::new(&plan),
            observer,
            agents,
            plan,
            sim,
            board: Board::default(),
            step: None,
            chat: Vec::new(),
        }
    }

    pub(super) fn at(&self, row: usize, col: usize) -> CellIdx {
        self.plan.idx(row, col)
    }

    /// Starts the simulator's current step once: delivers messages, syncs the view memo.
    fn begin(&mut self) {
        let step = self.sim.step_count();
        if self.step == Some(step) {
            return;
        }
        self.step = Some(step);
        self.board.deliver(step);
        self.observer.sync(&self.sim);
    }

    fn record_chat(&mut self, from: usize) {
        let lines = self.board.chat();
        let known = self
            .chat
            .iter()
            .filter(|l| l.0 == self.sim.step_count())
            .count();
        for l in lines.iter().skip(known) {
            assert_eq!(l.from as usize, from);
            self.chat.push((l.step, l.from, l.text.clone()));
        }
    }

    /// Agent `i`'s input for the next step, as [`Team::act_for`](crate::agents::Team::act_for).
    pub(super) fn act(&mut self, i: usize) -> AgentInput {
        self.begin();
        let step = self.sim.step_count();
        self.observer.observe(&self.sim, i);
        let (messages, requests, mut out) = self.board.split(&self.plan, i as u8, step);
        let view = self.observer.view(&self.sim, i, messages, requests);
        let input = self.agents[i].act(&self.plan, &view, &mut self.planner, &mut out);
        self.record_chat(i);
        input
    }

    /// One step of the whole team.
    pub(super) fn step(&mut self) {
        let inputs: [AgentInput; N_AGENTS] = std::array::from_fn(|i| self.act(i));
        self.sim.step(&inputs);
    }

    /// Steps the team until `done` holds (checked before every step) or
    /// `max` steps have passed; whether `done` came true.
    pub(super) fn run(&mut self, max: u32, mut done: impl FnMut(&Bench) -> bool) -> bool {
        for _ in 0..max {
            if done(self) {
                return true;
            }
            self.step();
        }
        done(self)
    }

    /// Like [`Bench::run`], stepping with `step` instead of the whole team.
    pub(super) fn run_with(
        &mut self,
        max: u32,
        mut step: impl FnMut(&mut Bench),
        mut done: impl FnMut(&Bench) -> bool,
    ) -> bool {
        for _ in 0..max {
            if done(self) {
                return true;
            }
            step(self);
        }
        done(self)
    }

    /// A message from agent `from`, heard by everyone next step.
    pub(super) fn post(&mut self, from: usize, kind: MsgKind) {
        self.begin();
        let step = self.sim.step_count();
        self.board.post(&self.plan, from as u8, None, step, kind);
        self.record_chat(from);
    }

    /// The open requests as of the current step.
    pub(super) fn requests(&mut self) -> Vec<Request> {
        self.begin();
        self.board.requests().to_vec()
    }

    /// Chat texts agent `from` sent so far.
    pub(super) fn said(&self, from: usize) -> Vec<&str> {
        self.chat
            .iter()
            .filter(|l| l.1 as usize == from)
            .map(|l| l.2.as_str())
            .collect()
    }

    /// Updates agent `i`'s belief from its view of the current step, without
    /// letting it decide anything.
    pub(super) fn look(&mut self, i: usize) {
        self.with(i, |a, plan, view, _, _| {
            a.belief.observe(plan, view);
        });
    }

    /// Calls `f` on agent `i` with its view of the current step (its belief
    /// is not updated: see [`Bench::look`]).
    pub(super) fn with<R>(
        &mut self,
        i: usize,
        f: impl FnOnce(&mut Agent, &PlanMap, &AgentView<'_>, &mut Planner, &mut Outbox<'_>) -> R,
    ) -> R {
        self.begin();
        let step = self.sim.step_count();
        self.observer.observe(&self.sim, i);
        let (messages, requests, mut out) = self.board.split(&self.plan, i as u8, step);
        let view = self.observer.view(&self.sim, i, messages, requests);
        let r = f(
            &mut self.agents[i],
            &self.plan,
            &view,
            &mut self.planner,
            &mut out,
        );
        self.record_chat(i);
        r
    }

    /// The tasks agent `i` could take now with their utilities, and the
    /// victims it cannot reach (see [`Agent::candidates`]).
    pub(super) fn candidates(&mut self, i: usize) -> (Vec<(Task, f64)>, Vec<CellIdx>) {
        self.with(i, |a, plan, view, planner, _| {
            let fwd = a.forward_cost(plan, false);
            a.distances_from_here(plan, view, planner, fwd, a.role == Role::Engineer);
            a.candidates(plan, view, planner.dist())
        })
    }

    /// The utility of the first candidate of agent `i` that `pick` accepts.
    pub(super) fn utility(&mut self, i: usize, pick: impl Fn(&Task) -> bool) -> Option<f64> {
        self.candidates(i)
            .0
            .into_iter()
            .find(|(t, _)| pick(t))
            .map(|(_, u)| u)
    }
}
