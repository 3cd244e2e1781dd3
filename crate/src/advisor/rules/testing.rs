//! A small harness for rule tests: a text map, scripted poses and inputs,
//! and the context a rule sees after each step.

use crate::advisor::{Candidate, Rule};
use crate::agents::Board;
use crate::features::FeatureWindows;
use crate::grid::{Action, AgentInput, Dir, Features, GridConfig, GridSim, N_AGENTS, ascii};
use crate::log::{ChatData, PlayerSpec};
use crate::map::{Area, AreaIdx, AreaKind, Building, CellIdx, NO_AREA};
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

    /// With areas of their own instead of one room: `areas` has a row per
    /// map row, where a digit `k` puts the cell in area `ids[k]` and any
    /// other character in no area. The signal plates (`S`) report on area 0.
    pub fn with_areas(
        rows: &[&str],
        areas: &[&str],
        ids: &[(&str, AreaKind)],
        config: GridConfig,
    ) -> Harness {
        let mut scenario = ascii::scenario(rows).unwrap();
        let b = &scenario.building;
        let area_of: Vec<AreaIdx> = areas
            .iter()
            .flat_map(|row| row.chars())
            .map(|ch| match ch.to_digit(10) {
                Some(k) if (k as usize) < ids.len() => k as AreaIdx,
                _ => NO_AREA,
            })
            .collect();
        assert_eq!(area_of.len(), b.len(), "one area character per cell");
        let areas = ids
            .iter()
            .map(|&(id, kind)| Area {
                id: id.to_string(),
                name: id.to_string(),
                kind,
            })
            .collect();
        scenario.building = Building::from_parts(
            b.name.clone(),
            b.origin_x,
            b.origin_z,
            b.width,
            b.height,
            b.cells().to_vec(),
            area_of,
            areas,
            Vec::new(),
            b.zones.clone(),
        )
        .unwrap();
        Harness::from_scenario(scenario, config)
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
