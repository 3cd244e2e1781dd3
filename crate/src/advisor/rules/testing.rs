//! A small harness for rule tests: a text map, scripted poses and inputs,
//! and the context a rule sees after each step.

use crate::advisor::{Candidate, Rule};
use crate::agents::Board;
use crate::features::FeatureWindows;
use crate::grid::{Action, AgentInput, Dir, Features, GridConfig, GridSim, N_AGENTS, ascii};
use crate::log::{ChatData, PlayerSpec};
use crate::map::CellIdx;
use crate::trial::AdvisorContext;

/// Agent 0 medic, 1 engineer, 2 transporter (the default roles), no
/// planning stage, no optional features unless a test turns them on.
pub struct Harness {
    pub sim: GridSim,
    pub players: [PlayerSpec; N_AGENTS],
    pub features: FeatureWindows,
    pub chat: Vec<ChatData>,
}

impl Harness {
    pub fn new(rows: &[&str]) -> Harness {
        Harness::with_features(rows, Features::none())
    }

    pub fn with_features(rows: &[&str], features: Features) -> Harness {
        let config = GridConfig {
            planning: false,
            features,
            ..GridConfig::default()
        };
        let sim = GridSim::with_scenario(ascii::scenario(rows).unwrap(), config, 1).unwrap();
        Harness {
            players: PlayerSpec::ai_team(sim.config()),
            features: FeatureWindows::new(&sim),
            sim,
            chat: Vec::new(),
        }
    }

    /// With `config` as given (planning, mission length, features).
    pub fn with_config(rows: &[&str], config: GridConfig) -> Harness {
        Harness::from_scenario(ascii::scenario(rows).unwrap(), config)
    }

    fn from_scenario(scenario: crate::catalog::Scenario, config: GridConfig) -> Harness {
        let sim = GridSim::with_scenario(scenario, config, 1).unwrap();
        Harness {
            players: PlayerSpec::ai_team(sim.config()),
            features: FeatureWindows::new(&sim),
            sim,
            chat: Vec::new(),
        }
    }

    pub fn at(&self, row: usize, col: usize) -> CellIdx {
        self.sim.building().idx(row, col)
    }

    /// Places all three agents: (row, col, dir) for medic, engineer, transporter.
    pub fn poses(&mut self, p: [(usize, usize, Dir); 3]) {
        let p = p.map(|(r, c, d)| (self.at(r, c), d));
        self.sim.set_poses(p).unwrap();
    }

    /// One step with these actions.
    pub fn step(&mut self, actions: [Action; N_AGENTS]) {
        let inputs = actions.map(AgentInput::from);
        self.sim.step(&inputs);
        self.features.observe(&self.sim);
    }

    /// `n` steps of standing still, asking `rule` after each; returns every
    /// candidate it proposed.
    pub fn idle(&mut self, n: u32, rule: &mut dyn Rule) -> Vec<Candidate> {
        let mut out = Vec::new();
        for _ in 0..n {
            self.step([Action::Still; N_AGENTS]);
            out.extend(self.check(rule));
        }
        out
    }

    /// What `rule` proposes after the last step.
    pub fn check(&mut self, rule: &mut dyn Rule) -> Vec<Candidate> {
        let ctx = AdvisorContext {
            sim: &self.sim,
            windows: self.features.windows(),
            features: self.features.latest(),
            players: &self.players,
            board: None,
            events: self.sim.events(),
            chat: &self.chat,
        };
        let out = rule.check(&ctx);
        self.chat.clear();
        out
    }

    /// `n` steps of standing still with `board` as the AI teammates'
    /// board, asking `rule` after each; returns every candidate it proposed.
    pub fn idle_with_board(
        &mut self,
        n: u32,
        rule: &mut dyn Rule,
        board: &Board,
    ) -> Vec<Candidate> {
        let mut out = Vec::new();
        for _ in 0..n {
            self.step([Action::Still; N_AGENTS]);
            out.extend(self.check_with_board(rule, board));
        }
        out
    }

    /// What `rule` proposes after the last step, with `board` as the AI
    /// teammates' board.
    pub fn check_with_board(&mut self, rule: &mut dyn Rule, board: &Board) -> Vec<Candidate> {
        let ctx = AdvisorContext {
            sim: &self.sim,
            windows: self.features.windows(),
            features: self.features.latest(),
            players: &self.players,
            board: Some(board),
            events: self.sim.events(),
            chat: &self.chat,
        };
        let out = rule.check(&ctx);
        self.chat.clear();
        out
    }
}
