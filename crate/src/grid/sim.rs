//! The grid simulator's dynamics.
//!
//! # Movement rule
//! A role's speed limit `v` (cells per step) is its speed in m/s divided by
//! the 4 Hz step rate: medic 1.079, engineer 0.917, transporter 1.295, and
//! 0.5935 for medic and engineer while carrying. `forward_k` asks for `k`
//! cells; the agent is granted `d = min(k, v)` in expectation by moving
//! `floor(d)` cells plus one more with probability `frac(d)` (one draw from
//! the environment's generator, made only when `frac(d) > 0`). Movement stops
//! before the first cell it cannot enter (wall, furniture, rubble, victim, or
//! another agent when `agents_block`).
//!
//! # Step order
//! Within a step agents act in index order (0, 1, 2) on the state left by the
//! previous agent; then triggered plates, scheduled perturbations and the
//! clock advance. The order is fixed, so a step is a pure function of the
//! state, the inputs and the generator.

use super::config::{ConfigError, GridConfig, Randomization};
use super::event::{
    Action, AgentInput, Event, EventKind, MarkerCommand, MarkerKind, Phase, Refusal, SignalResult,
};
use super::geom::Dir;
use super::visibility::Visibility;
use crate::catalog::{Catalog, Scenario};
use crate::map::{AreaKind, Building, CellIdx, Mission, MissionEvent, NO_AREA, VictimType};
use crate::role::Role;
use crate::seed::{EpisodeSeeds, SimRng, child_seed, rng, stream};
use rand::RngExt;
use rand::seq::SliceRandom;

/// Steps per second.
pub const HZ: u32 = 4;
/// Number of agents in a team.
pub const N_AGENTS: usize = 3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VictimState {
    Unstabilized,
    Stabilized,
    Evacuated,
}

#[derive(Clone, Debug, PartialEq)]
pub struct VictimStatus {
    pub id: String,
    pub victim_type: VictimType,
    pub state: VictimState,
    /// Where it lies; `None` while carried or once evacuated.
    pub cell: Option<CellIdx>,
    pub carried_by: Option<u8>,
    /// The pick-up reward is paid once per victim.
    pub(crate) pickup_rewarded: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AgentStatus {
    pub role: Role,
    pub cell: CellIdx,
    pub dir: Dir,
    pub carrying: Option<u16>,
    /// Consecutive triage toggles on `triage_target`.
    pub(crate) triage_toggles: u32,
    pub(crate) triage_target: Option<u16>,
}

/// Rewards and outcome of one step.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct StepOutcome {
    /// Reward earned by each agent's own events this step.
    pub rewards: [f32; N_AGENTS],
    /// Team score (M1) after the step.
    pub score: u32,
    pub done: bool,
}

impl StepOutcome {
    pub fn team_reward(&self) -> f32 {
        self.rewards.iter().sum()
    }
}

/// Per-event rewards (the thesis's shaping).
pub mod reward {
    pub const RUBBLE_CLEARED: f32 = 1.0;
    pub const REGULAR_STABILIZED: f32 = 1.0;
    pub const CRITICAL_STABILIZED: f32 = 1.0;
    pub const REGULAR_PICKED_UP: f32 = 1.0;
    pub const CRITICAL_PICKED_UP: f32 = 5.0;
    pub const REGULAR_EVACUATED: f32 = 10.0;
    pub const CRITICAL_EVACUATED: f32 = 50.0;
}

/// The grid simulator. See the module docs for the rules.
#[derive(Clone, Debug)]
pub struct GridSim {
    config: GridConfig,
    seeds: EpisodeSeeds,
    rng: SimRng,
    base: Scenario,
    // Per-episode layout (after randomization).
    pub(crate) building: Building,
    zone_type: Vec<u8>,
    planning_steps: u32,
    total_steps: u32,
    step: u32,
    phase: Phase,
    score: u32,
    blackout: bool,
    rubble: Vec<u8>,
    opaque: Vec<bool>,
    victims: Vec<VictimStatus>,
    victim_at: Vec<u16>,
    agent_at: Vec<u8>,
    agents: Vec<AgentStatus>,
    markers: Vec<u8>,
    marker_cells: Vec<CellIdx>,
    threat_at: Vec<u16>,
    threat_rearm: Vec<u32>,
    signal_at: Vec<u16>,
    perturbation_done: Vec<bool>,
    visibility: Visibility,
    events: Vec<Event>,
    /// The step number events of the current `step` call carry.
    event_step: u32,
}

const NONE16: u16 = u16::MAX;
const NONE8: u8 = u8::MAX;

impl GridSim {
    /// A simulator for `config` on the built-in maps, reset with `seed`.
    pub fn new(config: GridConfig, seed: u64) -> Result<GridSim, ConfigError> {
        let scenario = Catalog::shared().scenario(&config.mission, &config.region)?;
        GridSim::with_scenario(scenario, config, seed)
    }

    /// A simulator on a given scenario (any building and mission), reset with `seed`.
    pub fn with_scenario(
        scenario: Scenario,
        config: GridConfig,
        seed: u64,
    ) -> Result<GridSim, ConfigError> {
        config.validate()?;
        let b = &scenario.building;
        if b.len() >= u32::MAX as usize || scenario.mission.victims.len() >= NONE16 as usize {
            return Err(ConfigError::Invalid {
                field: "region",
                message: "map too large".to_string(),
            });
        }
        let n = b.len();
        let mut sim = GridSim {
            visibility: Visibility::new(b.width, b.height, config.fov),
            building: b.clone(),
            zone_type: vec![0; n],
            planning_steps: 0,
            total_steps: 0,
            step: 0,
            phase: Phase::Planning,
            score: 0,
            blackout: false,
            rubble: vec![0; n],
            opaque: vec![false; n],
            victims: Vec::new(),
            victim_at: vec![NONE16; n],
            agent_at: vec![NONE8; n],
            agents: Vec::new(),
            markers: vec![0; n],
            marker_cells: Vec::new(),
            threat_at: vec![NONE16; n],
            threat_rearm: Vec::new(),
            signal_at: vec![NONE16; n],
            perturbation_done: Vec::new(),
            events: Vec::new(),
            event_step: 0,
            seeds: EpisodeSeeds::from_parent(seed),
            rng: rng(0),
            base: scenario,
            config,
        };
        sim.reset(seed)?;
        Ok(sim)
    }

    /// Replaces the environment's random stream (stochastic movement) with
    /// one from `seed`, keeping the state: for counterfactual continuations
    /// of a copied simulator ([`crate::trial::Trial::fork`]). A reseeded
    /// simulator no longer matches its episode's log.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = rng(child_seed(seed, stream::ENV));
    }

    /// Starts a new episode from `seed` (layout randomization and start cells follow the seed).
    pub fn reset(&mut self, seed: u64) -> Result<(), ConfigError> {
        self.seeds = EpisodeSeeds::from_parent(seed);
        self.rng = rng(self.seeds.env);
        let b = &self.base.building;
        let m: &Mission = &self.base.mission;
        let n = b.len();
        self.building = b.clone();
        self.planning_steps = if self.config.planning {
            m.timing.planning_s * HZ
        } else {
            0
        };
        let play = self.config.mission_steps.unwrap_or(m.timing.mission_s * HZ);
        self.total_steps = self.planning_steps + play;
        self.step = 0;
        self.phase = if self.planning_steps > 0 {
            Phase::Planning
        } else {
            Phase::Mission
        };
        self.score = 0;
        self.blackout = false;
        self.events.clear();

        // Zones, possibly with permuted types.
        let mut zone_types: Vec<VictimType> = b.zones.iter().map(|z| z.victim_type).collect();
        if self.config.randomization == Randomization::All {
            let mut perm = VictimType::ALL;
            perm.shuffle(&mut self.rng);
            for t in &mut zone_types {
                *t = perm[t.index()];
            }
        }
        self.zone_type = (0..n as CellIdx)
            .map(|c| match b.zone_of(c) {
                Some(z) => zone_types[z].index() as u8 + 1,
                None => 0,
            })
            .collect();

        // Victims and rubble.
        let mut victim_cells: Vec<CellIdx> = m.victims.iter().map(|v| v.cell).collect();
        let mut victim_types: Vec<VictimType> = m.victims.iter().map(|v| v.victim_type).collect();
        self.rubble = m.rubble.clone();
        match self.config.randomization {
            Randomization::Fixed => {}
            Randomization::Victims => victim_types.shuffle(&mut self.rng),
            Randomization::All => {
                let heights: Vec<u8> = self.rubble.iter().copied().filter(|&h| h > 0).collect();
                self.rubble = vec![0; n];
                let mut floor: Vec<CellIdx> = (0..n as CellIdx)
                    .filter(|&c| {
                        b.cell(c) == crate::map::Cell::Floor
                            && self.zone_type[c as usize] == 0
                            && b.area_of(c) != NO_AREA
                    })
                    .collect();
                floor.shuffle(&mut self.rng);
                let rooms: Vec<CellIdx> = floor
                    .iter()
                    .copied()
                    .filter(|&c| b.areas[b.area_of(c) as usize].kind == AreaKind::Room)
                    .take(victim_cells.len())
                    .collect();
                if rooms.len() < victim_cells.len() {
                    return Err(ConfigError::Invalid {
                        field: "randomization",
                        message: "the region has too few room cells for its victims".to_string(),
                    });
                }
                victim_cells = rooms;
                let mut rest = floor.into_iter().filter(|c| !victim_cells.contains(c));
                for h in heights {
                    if let Some(c) = rest.next() {
                        self.rubble[c as usize] = h;
                    }
                }
            }
        }
        self.victim_at = vec![NONE16; n];
        self.victims = m
            .victims
            .iter()
            .zip(victim_cells.iter().zip(&victim_types))
            .enumerate()
            .map(|(i, (v, (&cell, &t)))| {
                self.victim_at[cell as usize] = i as u16;
                self.rubble[cell as usize] = 0;
                VictimStatus {
                    id: v.id.clone(),
                    victim_type: t,
                    state: VictimState::Unstabilized,
                    cell: Some(cell),
                    carried_by: None,
                    pickup_rewarded: false,
                }
            })
            .collect();

        // Plates.
        self.threat_at = vec![NONE16; n];
        for (i, t) in m.threat_plates.iter().enumerate() {
            self.threat_at[t.cell as usize] = i as u16;
        }
        self.threat_rearm = vec![0; m.threat_plates.len()];
        self.signal_at = vec![NONE16; n];
        for (i, s) in m.signal_plates.iter().enumerate() {
            self.signal_at[s.cell as usize] = i as u16;
        }
        self.perturbation_done = vec![false; m.perturbations.len()];
        self.markers = vec![0; n];
        self.marker_cells.clear();

        // Opacity.
        self.opaque = (0..n as CellIdx)
            .map(|c| b.cell(c).opaque() || self.rubble[c as usize] >= 2)
            .collect();
        self.visibility.invalidate();

        // Agents on random free cells: hallways when the region has any.
        let free = |c: CellIdx, sim: &GridSim| {
            let i = c as usize;
            sim.building.cell(c).walkable()
                && sim.rubble[i] == 0
                && sim.victim_at[i] == NONE16
                && sim.zone_type[i] == 0
                && sim.threat_at[i] == NONE16
        };
        let mut starts: Vec<CellIdx> = (0..n as CellIdx)
            .filter(|&c| {
                free(c, self)
                    && b.area_of(c) != NO_AREA
                    && b.areas[b.area_of(c) as usize].kind == AreaKind::Hallway
            })
            .collect();
        if starts.len() < N_AGENTS {
            starts = (0..n as CellIdx).filter(|&c| free(c, self)).collect();
        }
        if starts.len() < N_AGENTS {
            return Err(ConfigError::Invalid {
                field: "region",
                message: "no room to place three agents".to_string(),
            });
        }
        self.agent_at = vec![NONE8; n];
        self.agents.clear();
        for i in 0..N_AGENTS {
            let k = self.rng.random_range(0..starts.len());
            let cell = starts.swap_remove(k);
            let dir = Dir::ALL[self.rng.random_range(0..4usize)];
            self.agent_at[cell as usize] = i as u8;
            self.agents.push(AgentStatus {
                role: self.config.roles[i],
                cell,
                dir,
                carrying: None,
                triage_toggles: 0,
                triage_target: None,
            });
        }
        Ok(())
    }

    // ----- accessors -----

    pub fn config(&self) -> &GridConfig {
        &self.config
    }
    pub fn seeds(&self) -> EpisodeSeeds {
        self.seeds
    }
    pub fn building(&self) -> &Building {
        &self.building
    }
    pub fn mission(&self) -> &Mission {
        &self.base.mission
    }
    pub fn scenario(&self) -> &Scenario {
        &self.base
    }
    /// Steps taken so far (planning included).
    pub fn step_count(&self) -> u32 {
        self.step
    }
    pub fn planning_steps(&self) -> u32 {
        self.planning_steps
    }
    pub fn total_steps(&self) -> u32 {
        self.total_steps
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn done(&self) -> bool {
        self.phase == Phase::Ended
    }
    /// Team score M1.
    pub fn score(&self) -> u32 {
        self.score
    }
    pub fn blackout(&self) -> bool {
        self.blackout
    }
    pub fn agents(&self) -> &[AgentStatus] {
        &self.agents
    }
    pub fn victims(&self) -> &[VictimStatus] {
        &self.victims
    }
    pub fn rubble(&self) -> &[u8] {
        &self.rubble
    }
    pub fn opaque(&self) -> &[bool] {
        &self.opaque
    }
    /// Victim type of the evacuation zone at a cell.
    pub fn zone_type(&self, cell: CellIdx) -> Option<VictimType> {
        match self.zone_type[cell as usize] {
            0 => None,
            t => Some(VictimType::ALL[t as usize - 1]),
        }
    }
    pub fn victim_at(&self, cell: CellIdx) -> Option<u16> {
        let v = self.victim_at[cell as usize];
        (v != NONE16).then_some(v)
    }
    pub fn agent_at(&self, cell: CellIdx) -> Option<u8> {
        let a = self.agent_at[cell as usize];
        (a != NONE8).then_some(a)
    }
    /// Marker at a cell: kind and placing agent.
    pub fn marker_at(&self, cell: CellIdx) -> Option<(MarkerKind, u8)> {
        let m = self.markers[cell as usize];
        MarkerKind::from_code(m & 0x0f).map(|k| (k, (m >> 4) - 1))
    }
    /// Marker at a cell in the observation's encoding (channel `MARKER` of
    /// `grid::obs`): kind in the low 4 bits, placer + 1 in the high 4; 0 none.
    pub fn marker_code(&self, cell: CellIdx) -> u8 {
        self.markers[cell as usize]
    }
    /// Cells holding a marker, in placement order.
    pub fn marker_cells(&self) -> &[CellIdx] {
        &self.marker_cells
    }
    pub fn threat_plate_at(&self, cell: CellIdx) -> Option<u16> {
        let t = self.threat_at[cell as usize];
        (t != NONE16).then_some(t)
    }
    pub fn signal_plate_at(&self, cell: CellIdx) -> Option<u16> {
        let s = self.signal_at[cell as usize];
        (s != NONE16).then_some(s)
    }
    /// Rooms that hold a threat plate: what the engineer knows under task-based visibility.
    pub fn threat_rooms(&self) -> Vec<u16> {
        let mut rooms: Vec<u16> = self
            .base
            .mission
            .threat_plates
            .iter()
            .map(|t| t.area)
            .collect();
        rooms.sort_unstable();
        rooms.dedup();
        rooms
    }
    /// Events of the last step.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The cell in front of agent `i`, if inside the grid.
    pub fn facing(&self, i: usize) -> Option<CellIdx> {
        let a = &self.agents[i];
        self.neighbour(a.cell, a.dir)
    }

    #[inline]
    fn neighbour(&self, cell: CellIdx, dir: Dir) -> Option<CellIdx> {
        let (r, c) = self.building.row_col(cell);
        let (dr, dc) = dir.delta();
        let (nr, nc) = (r as i32 + dr, c as i32 + dc);
        if nr < 0
            || nc < 0
            || nr as usize >= self.building.height
            || nc as usize >= self.building.width
        {
            None
        } else {
            Some(self.building.idx(nr as usize, nc as usize))
        }
    }

    /// Can an agent enter this cell now?
    #[inline]
    pub fn enterable(&self, cell: CellIdx) -> bool {
        let i = cell as usize;
        self.building.cell(cell).walkable()
            && self.rubble[i] == 0
            && self.victim_at[i] == NONE16
            && (!self.config.agents_block || self.agent_at[i] == NONE8)
    }

    /// Cells agent `i` sees now (cached; own cell first).
    pub fn visible(&mut self, i: usize) -> &[CellIdx] {
        let (cell, dir) = (self.agents[i].cell, self.agents[i].dir);
        self.visible_from(cell, dir)
    }

    /// Cells seen from a pose now (cached).
    pub fn visible_from(&mut self, cell: CellIdx, dir: Dir) -> &[CellIdx] {
        self.visibility.visible(&self.opaque, cell, dir)
    }

    /// Puts agent `i` on `cell` facing `dir` (scenario setup, tests, tools).
    pub fn set_agent_pose(&mut self, i: usize, cell: CellIdx, dir: Dir) -> Result<(), String> {
        if i >= N_AGENTS || cell as usize >= self.building.len() {
            return Err(format!("no agent {i} or no cell {cell}"));
        }
        let from = self.agents[i].cell;
        if from != cell && !self.enterable(cell) {
            return Err(format!("cell {cell} cannot be entered"));
        }
        if self.agent_at[from as usize] == i as u8 {
            self.agent_at[from as usize] = NONE8;
        }
        self.agent_at[cell as usize] = i as u8;
        self.agents[i].cell = cell;
        self.agents[i].dir = dir;
        Ok(())
    }

    /// Puts all three agents at once (cells must be distinct and enterable but for agents).
    pub fn set_poses(&mut self, poses: [(CellIdx, Dir); N_AGENTS]) -> Result<(), String> {
        for a in &self.agents {
            self.agent_at[a.cell as usize] = NONE8;
        }
        let saved: Vec<(CellIdx, Dir)> = self.agents.iter().map(|a| (a.cell, a.dir)).collect();
        for (i, &(cell, dir)) in poses.iter().enumerate() {
            if let Err(e) = self.set_agent_pose(i, cell, dir) {
                for a in &self.agents {
                    if self.agent_at[a.cell as usize] != NONE8 {
                        self.agent_at[a.cell as usize] = NONE8;
                    }
                }
                for (j, &(c, d)) in saved.iter().enumerate() {
                    self.agents[j].cell = c;
                    self.agents[j].dir = d;
                    self.agent_at[c as usize] = j as u8;
                }
                return Err(e);
            }
        }
        Ok(())
    }

    // ----- stepping -----

    /// Advances one step. After the episode ended this only reports `done`.
    pub fn step(&mut self, inputs: &[AgentInput; N_AGENTS]) -> StepOutcome {
        self.events.clear();
        self.event_step = self.step + 1;
        let mut out = StepOutcome::default();
        if self.phase == Phase::Ended {
            out.done = true;
            out.score = self.score;
            return out;
        }
        for (i, input) in inputs.iter().enumerate() {
            if let Some(m) = input.marker {
                self.marker(i, m);
            }
            out.rewards[i] += self.act(i, input.action);
        }
        self.step += 1;
        self.scheduled();
        if self.step == self.planning_steps && self.phase == Phase::Planning {
            self.phase = Phase::Mission;
            self.push(
                None,
                0,
                EventKind::PhaseChanged {
                    phase: Phase::Mission,
                },
            );
        }
        if self.step >= self.total_steps {
            self.phase = Phase::Ended;
            self.push(
                None,
                0,
                EventKind::PhaseChanged {
                    phase: Phase::Ended,
                },
            );
        }
        out.score = self.score;
        out.done = self.phase == Phase::Ended;
        out
    }

    fn push(&mut self, agent: Option<usize>, cell: CellIdx, kind: EventKind) {
        self.events.push(Event {
            step: self.event_step,
            agent: agent.map(|a| a as u8),
            cell,
            kind,
        });
    }

    fn refuse(&mut self, i: usize, action: Action, reason: Refusal) -> f32 {
        let cell = self.facing(i).unwrap_or(self.agents[i].cell);
        self.push(Some(i), cell, EventKind::Refused { action, reason });
        if matches!(reason, Refusal::WrongRole | Refusal::NotAllowed) {
            self.config.invalid_action_penalty
        } else {
            0.0
        }
    }

    fn act(&mut self, i: usize, action: Action) -> f32 {
        if action != Action::Toggle {
            self.agents[i].triage_toggles = 0;
            self.agents[i].triage_target = None;
        }
        if action == Action::Still {
            return 0.0;
        }
        if self.phase == Phase::Planning {
            return self.refuse(i, action, Refusal::NotAllowed);
        }
        match action {
            Action::Still => 0.0,
            Action::Forward1 | Action::Forward2 | Action::Forward3 => {
                self.forward(i, action as u8 as u32);
                0.0
            }
            Action::TurnLeft => {
                self.agents[i].dir = self.agents[i].dir.left();
                0.0
            }
            Action::TurnRight => {
                self.agents[i].dir = self.agents[i].dir.right();
                0.0
            }
            Action::Toggle => self.toggle(i),
            Action::PickUp => self.pick_up(i),
            Action::Swap if self.config.allow_swap => self.swap(i),
            Action::ForcedDrop if self.config.allow_forced_drop => self.forced_drop(i),
            Action::Swap | Action::ForcedDrop => self.refuse(i, action, Refusal::NotAllowed),
        }
    }

    /// Speed limit of agent `i` in cells per step.
    pub fn speed_limit(&self, i: usize) -> f64 {
        let a = &self.agents[i];
        let (free, carrying) = a.role.speeds();
        (if a.carrying.is_some() { carrying } else { free }) / HZ as f64
    }

    fn forward(&mut self, i: usize, k: u32) {
        let d = (k as f64).min(self.speed_limit(i));
        let whole = d.floor();
        let frac = d - whole;
        let mut cells = whole as u32;
        if frac > 0.0 && self.rng.random_bool(frac) {
            cells += 1;
        }
        for _ in 0..cells {
            let a = &self.agents[i];
            let Some(next) = self.neighbour(a.cell, a.dir) else {
                break;
            };
            if !self.enterable(next) {
                break;
            }
            let from = a.cell;
            if self.agent_at[from as usize] == i as u8 {
                self.agent_at[from as usize] = NONE8;
            }
            self.agent_at[next as usize] = i as u8;
            self.agents[i].cell = next;
            self.entered(i, next);
        }
    }

    /// Plates under a cell an agent just entered.
    fn entered(&mut self, i: usize, cell: CellIdx) {
        let f = self.config.features.clone();
        if f.secondary_collapse
            && let Some(t) = self.threat_plate_at(cell)
            && self.step >= self.threat_rearm[t as usize]
        {
            self.collapse(i, t);
        }
        if f.signals
            && self.agents[i].role == Role::Transporter
            && let Some(s) = self.signal_plate_at(cell)
        {
            let rooms = &self.base.mission.signal_plates[s as usize].rooms;
            let mut result = SignalResult::NoVictim;
            for v in &self.victims {
                if v.state != VictimState::Unstabilized {
                    continue;
                }
                let Some(c) = v.cell else { continue };
                if rooms.contains(&self.building.area_of(c)) {
                    if v.victim_type.is_critical() {
                        result = SignalResult::CriticalVictim;
                    } else if result == SignalResult::NoVictim {
                        result = SignalResult::RegularVictim;
                    }
                }
            }
            self.push(Some(i), cell, EventKind::Signal { plate: s, result });
        }
    }

    fn collapse(&mut self, i: usize, t: u16) {
        let plate = &self.base.mission.threat_plates[t as usize];
        let (fill, height, cell) = (plate.fill.clone(), plate.fill_height, plate.cell);
        let filled = self.drop_rubble(fill.iter().map(|&c| (c, height)));
        self.threat_rearm[t as usize] = self.step + self.base.mission.collapse_rearm_s * HZ;
        self.push(
            Some(i),
            cell,
            EventKind::Collapse {
                plate: t,
                cells: filled,
            },
        );
    }

    /// Raises rubble on cells (never on agents or victims); returns the cells changed.
    fn drop_rubble(&mut self, cells: impl Iterator<Item = (CellIdx, u8)>) -> u16 {
        let mut n = 0;
        for (c, h) in cells {
            let k = c as usize;
            if self.agent_at[k] != NONE8
                || self.victim_at[k] != NONE16
                || !self.building.cell(c).walkable()
            {
                continue;
            }
            if self.rubble[k] < h {
                self.rubble[k] = h;
                n += 1;
                self.update_opacity(c);
            }
        }
        n
    }

    fn update_opacity(&mut self, c: CellIdx) {
        let k = c as usize;
        let o = self.building.cell(c).opaque() || self.rubble[k] >= 2;
        if o != self.opaque[k] {
            self.opaque[k] = o;
            self.visibility.invalidate_near(c);
        }
    }

    fn scheduled(&mut self) {
        if !self.config.features.perturbations
            || self.phase == Phase::Planning && self.step < self.planning_steps
        {
            return;
        }
        let elapsed = self.step - self.planning_steps;
        for p in 0..self.base.mission.perturbations.len() {
            match &self.base.mission.perturbations[p] {
                MissionEvent::Rubble { at_s, cells } => {
                    if !self.perturbation_done[p] && elapsed >= at_s * HZ {
                        self.perturbation_done[p] = true;
                        let cells = cells.clone();
                        let n = self.drop_rubble(cells.iter().copied());
                        let at = cells.first().map(|c| c.0).unwrap_or(0);
                        self.push(None, at, EventKind::RubbleFell { cells: n });
                    }
                }
                MissionEvent::Blackout { from_s, to_s } => {
                    let on = elapsed >= from_s * HZ && elapsed < to_s * HZ;
                    if on != self.blackout {
                        self.blackout = on;
                        self.push(
                            None,
                            0,
                            if on {
                                EventKind::BlackoutStarted
                            } else {
                                EventKind::BlackoutEnded
                            },
                        );
                    }
                }
            }
        }
    }

    fn marker(&mut self, i: usize, m: MarkerCommand) {
        if !self.config.features.markers {
            self.refuse(i, Action::Still, Refusal::NotAllowed);
            return;
        }
        let Some(cell) = self.facing(i) else { return };
        let k = cell as usize;
        match m {
            MarkerCommand::Place(kind) => {
                if self.building.cell(cell).opaque() {
                    self.refuse(i, Action::Still, Refusal::Nothing);
                    return;
                }
                if self.markers[k] == 0 {
                    self.marker_cells.push(cell);
                }
                self.markers[k] = kind as u8 | ((i as u8 + 1) << 4);
                self.push(Some(i), cell, EventKind::MarkerPlaced { marker: kind });
            }
            MarkerCommand::Remove => {
                if let Some((kind, placer)) = self.marker_at(cell) {
                    self.markers[k] = 0;
                    self.marker_cells.retain(|&c| c != cell);
                    self.push(
                        Some(i),
                        cell,
                        EventKind::MarkerRemoved {
                            marker: kind,
                            placer,
                        },
                    );
                } else {
                    self.refuse(i, Action::Still, Refusal::Nothing);
                }
            }
        }
    }

    fn points(&self, t: VictimType) -> u32 {
        let p = &self.base.mission.points;
        if t.is_critical() {
            p.critical
        } else {
            p.regular
        }
    }

    fn toggle(&mut self, i: usize) -> f32 {
        let Some(f) = self.facing(i) else {
            return self.refuse(i, Action::Toggle, Refusal::Nothing);
        };
        let fk = f as usize;
        // Evacuation: carrying and facing a zone.
        if let Some(v) = self.agents[i].carrying
            && self.zone_type[fk] != 0
        {
            let vt = self.victims[v as usize].victim_type;
            let zone = self.zone_type[fk] - 1;
            let refusal = if zone as usize != vt.index() {
                Some(Refusal::WrongZone)
            } else if self.victims[v as usize].state != VictimState::Stabilized {
                // A relocated, unstabilized regular victim cannot be scored.
                Some(Refusal::Nothing)
            } else {
                None
            };
            if let Some(reason) = refusal {
                self.push(
                    Some(i),
                    f,
                    EventKind::VictimEvacuated {
                        victim: v,
                        victim_type: vt,
                        zone,
                        success: false,
                        points: 0,
                    },
                );
                return self.refuse(i, Action::Toggle, reason);
            }
            let points = self.points(vt);
            self.score += points;
            let victim = &mut self.victims[v as usize];
            victim.state = VictimState::Evacuated;
            victim.carried_by = None;
            self.agents[i].carrying = None;
            self.push(
                Some(i),
                f,
                EventKind::VictimEvacuated {
                    victim: v,
                    victim_type: vt,
                    zone,
                    success: true,
                    points,
                },
            );
            return if vt.is_critical() {
                reward::CRITICAL_EVACUATED
            } else {
                reward::REGULAR_EVACUATED
            };
        }
        let role = self.agents[i].role;
        if self.rubble[fk] > 0 {
            if role != Role::Engineer {
                return self.refuse(i, Action::Toggle, Refusal::WrongRole);
            }
            self.rubble[fk] -= 1;
            self.update_opacity(f);
            self.push(
                Some(i),
                f,
                EventKind::RubbleCleared {
                    remaining: self.rubble[fk],
                },
            );
            return reward::RUBBLE_CLEARED;
        }
        if let Some(v) = self.victim_at(f) {
            if self.victims[v as usize].state != VictimState::Unstabilized {
                return self.refuse(i, Action::Toggle, Refusal::Nothing);
            }
            if role != Role::Medic {
                return self.refuse(i, Action::Toggle, Refusal::WrongRole);
            }
            let vt = self.victims[v as usize].victim_type;
            if vt.is_critical() && !self.enough_players_near(i, f) {
                self.agents[i].triage_toggles = 0;
                return self.refuse(i, Action::Toggle, Refusal::NeedsTeammate);
            }
            let a = &mut self.agents[i];
            if a.triage_target != Some(v) {
                a.triage_target = Some(v);
                a.triage_toggles = 0;
            }
            a.triage_toggles += 1;
            if a.triage_toggles < self.config.triage_toggles {
                let toggles = a.triage_toggles;
                self.push(Some(i), f, EventKind::TriageProgress { victim: v, toggles });
                return 0.0;
            }
            a.triage_toggles = 0;
            a.triage_target = None;
            self.victims[v as usize].state = VictimState::Stabilized;
            self.push(
                Some(i),
                f,
                EventKind::VictimStabilized {
                    victim: v,
                    victim_type: vt,
                },
            );
            return if vt.is_critical() {
                reward::CRITICAL_STABILIZED
            } else {
                reward::REGULAR_STABILIZED
            };
        }
        self.refuse(i, Action::Toggle, Refusal::Nothing)
    }

    /// Does the medic `i` have the mission's `critical_players` with it at
    /// the critical victim in `victim_cell`: itself and, within the
    /// critical radius of the victim, the other players it needs?
    fn enough_players_near(&self, i: usize, victim_cell: CellIdx) -> bool {
        let (vr, vc) = self.building.row_col(victim_cell);
        let r2 = (self.config.critical_radius * self.config.critical_radius) as i64;
        let others = self
            .agents
            .iter()
            .enumerate()
            .filter(|&(j, a)| {
                let (ar, ac) = self.building.row_col(a.cell);
                let (dr, dc) = (ar as i64 - vr as i64, ac as i64 - vc as i64);
                j != i && dr * dr + dc * dc <= r2
            })
            .count();
        1 + others >= self.base.mission.critical_players as usize
    }

    /// Can agent `i` carry victim `v`?
    fn carryable(&self, i: usize, v: u16) -> bool {
        let victim = &self.victims[v as usize];
        match victim.state {
            VictimState::Stabilized => true,
            VictimState::Unstabilized => {
                !victim.victim_type.is_critical() && self.agents[i].role == Role::Medic
            }
            VictimState::Evacuated => false,
        }
    }

    /// Can a victim be put down on this cell?
    fn free_for_victim(&self, c: CellIdx) -> bool {
        let k = c as usize;
        self.building.cell(c).walkable()
            && self.rubble[k] == 0
            && self.victim_at[k] == NONE16
            && self.agent_at[k] == NONE8
    }

    fn pick_up(&mut self, i: usize) -> f32 {
        let Some(f) = self.facing(i) else {
            return self.refuse(i, Action::PickUp, Refusal::Nothing);
        };
        if let Some(v) = self.agents[i].carrying {
            if !self.free_for_victim(f) {
                return self.refuse(i, Action::PickUp, Refusal::Nothing);
            }
            self.put_down(i, v, f);
            return 0.0;
        }
        let Some(v) = self.victim_at(f) else {
            return self.refuse(i, Action::PickUp, Refusal::Nothing);
        };
        if !self.carryable(i, v) {
            return self.refuse(i, Action::PickUp, Refusal::WrongRole);
        }
        self.victim_at[f as usize] = NONE16;
        self.agents[i].carrying = Some(v);
        let victim = &mut self.victims[v as usize];
        victim.cell = None;
        victim.carried_by = Some(i as u8);
        let stabilized = victim.state == VictimState::Stabilized;
        let vt = victim.victim_type;
        let reward = if stabilized && !victim.pickup_rewarded {
            victim.pickup_rewarded = true;
            if vt.is_critical() {
                reward::CRITICAL_PICKED_UP
            } else {
                reward::REGULAR_PICKED_UP
            }
        } else {
            0.0
        };
        self.push(
            Some(i),
            f,
            EventKind::VictimPickedUp {
                victim: v,
                victim_type: vt,
                stabilized,
            },
        );
        reward
    }

    fn put_down(&mut self, i: usize, v: u16, cell: CellIdx) {
        self.victim_at[cell as usize] = v;
        self.agents[i].carrying = None;
        let victim = &mut self.victims[v as usize];
        victim.cell = Some(cell);
        victim.carried_by = None;
        let vt = victim.victim_type;
        let stabilized = victim.state == VictimState::Stabilized;
        self.push(
            Some(i),
            cell,
            EventKind::VictimDropped {
                victim: v,
                victim_type: vt,
                stabilized,
            },
        );
    }

    fn swap(&mut self, i: usize) -> f32 {
        let Some(j) = self.facing(i).and_then(|f| self.agent_at(f)) else {
            return self.refuse(i, Action::Swap, Refusal::Nothing);
        };
        let j = j as usize;
        let (a, b) = (self.agents[i].carrying, self.agents[j].carrying);
        if a.is_none() && b.is_none() {
            return self.refuse(i, Action::Swap, Refusal::Nothing);
        }
        self.agents[i].carrying = b;
        self.agents[j].carrying = a;
        let cell = self.agents[j].cell;
        if let Some(v) = a {
            self.victims[v as usize].carried_by = Some(j as u8);
            self.push(
                Some(i),
                cell,
                EventKind::VictimHandedOver {
                    victim: v,
                    to: j as u8,
                },
            );
        }
        if let Some(v) = b {
            self.victims[v as usize].carried_by = Some(i as u8);
            let from = self.agents[i].cell;
            self.push(
                Some(j),
                from,
                EventKind::VictimHandedOver {
                    victim: v,
                    to: i as u8,
                },
            );
        }
        0.0
    }

    fn forced_drop(&mut self, i: usize) -> f32 {
        let Some(v) = self.agents[i].carrying else {
            return self.refuse(i, Action::ForcedDrop, Refusal::Nothing);
        };
        let a = &self.agents[i];
        let order = [a.dir, a.dir.left(), a.dir.right(), a.dir.left().left()];
        let cell = a.cell;
        for d in order {
            if let Some(c) = self.neighbour(cell, d)
                && self.free_for_victim(c)
            {
                self.put_down(i, v, c);
                return 0.0;
            }
        }
        self.refuse(i, Action::ForcedDrop, Refusal::Nothing)
    }

    /// A 64-bit digest of the whole dynamic state (FNV-1a) including the
    /// generator's position, equal on every target for equal states; used to
    /// check determinism and replays.
    pub fn state_hash(&self) -> u64 {
        let mut h = Fnv::new();
        h.u32(self.step);
        h.u32(self.score);
        h.bytes(&self.rubble);
        h.bytes(&self.markers);
        for v in &self.victims {
            h.u32(v.state as u32);
            h.u32(v.victim_type as u32);
            h.u32(v.cell.unwrap_or(u32::MAX));
            h.u32(v.carried_by.map_or(255, u32::from));
        }
        for a in &self.agents {
            h.u32(a.cell);
            h.u32(a.dir as u32);
            h.u32(a.carrying.map_or(u32::MAX, u32::from));
        }
        for &t in &self.threat_rearm {
            h.u32(t);
        }
        h.u32(self.blackout as u32);
        h.u32(self.phase as u32);
        h.bytes(&self.zone_type);
        for v in &self.victims {
            h.u32(v.pickup_rewarded as u32);
        }
        for a in &self.agents {
            h.u32(a.triage_toggles);
            h.u32(a.triage_target.map_or(u32::MAX, u32::from));
        }
        for &p in &self.perturbation_done {
            h.u32(p as u32);
        }
        // The generator's position, without advancing it.
        h.bytes(&rand::Rng::next_u64(&mut self.rng.clone()).to_le_bytes());
        h.finish()
    }
}

/// FNV-1a, 64 bit.
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn u32(&mut self, x: u32) {
        self.bytes(&x.to_le_bytes());
    }
    fn finish(&self) -> u64 {
        self.0
    }
}
