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

use super::config::{Collaboration, ConfigError, GridConfig, Randomization};
use super::event::{
    Action, AgentInput, Event, EventKind, MarkerCommand, MarkerKind, Phase, Refusal, SignalResult,
};
use super::geom::Dir;
use super::placement;
use super::visibility::Visibility;
use crate::catalog::{Catalog, Scenario};
use crate::map::{
    AreaIdx, AreaKind, Building, CellIdx, Mission, MissionEvent, NO_AREA, VictimType,
};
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
    /// The cells the agents' start cells were drawn from this episode.
    start_cells: Vec<CellIdx>,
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
            start_cells: Vec::new(),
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

        // Plates stay where the mission puts them at every level; nothing
        // else is put on a plate or on the cells a collapse fills.
        self.threat_at = vec![NONE16; n];
        let mut plate = vec![false; n];
        for (i, t) in m.threat_plates.iter().enumerate() {
            self.threat_at[t.cell as usize] = i as u16;
            plate[t.cell as usize] = true;
            for &c in &t.fill {
                plate[c as usize] = true;
            }
        }
        self.threat_rearm = vec![0; m.threat_plates.len()];
        self.signal_at = vec![NONE16; n];
        for (i, s) in m.signal_plates.iter().enumerate() {
            self.signal_at[s.cell as usize] = i as u16;
            plate[s.cell as usize] = true;
        }
        self.perturbation_done = vec![false; m.perturbations.len()];
        self.markers = vec![0; n];
        self.marker_cells.clear();

        // The part of the building that borders the mission's victims.
        let level = self.config.randomization;
        let plan_victims: Vec<CellIdx> = m.victims.iter().map(|v| v.cell).collect();
        let (comp0, sizes0) = placement::components(b, |c| b.cell(c).walkable());
        let (main0, _) = placement::bordering_most(b, &comp0, &sizes0, &plan_victims);
        let in_main = |c: CellIdx| main0.contains(&comp0[c as usize]);
        let invalid = |message: String| ConfigError::Invalid {
            field: "randomization",
            message,
        };

        // Zones: moved (shapes kept) and their types permuted under `All`.
        let mut zone_types: Vec<VictimType> = b.zones.iter().map(|z| z.victim_type).collect();
        if level == Randomization::All {
            let mut perm = VictimType::ALL;
            perm.shuffle(&mut self.rng);
            for t in &mut zone_types {
                *t = perm[t.index()];
            }
            let mut taken = vec![false; n];
            let mut shifts = Vec::with_capacity(b.zones.len());
            for (z, zone) in b.zones.iter().enumerate() {
                let shape: Vec<(i32, i32)> = (0..n as CellIdx)
                    .filter(|&c| b.zone_of(c) == Some(z))
                    .map(|c| {
                        let (r, col) = b.row_col(c);
                        (r as i32, col as i32)
                    })
                    .collect();
                let r0 = shape.iter().map(|p| p.0).min().unwrap_or(0);
                let c0 = shape.iter().map(|p| p.1).min().unwrap_or(0);
                let target = |dr: i32, dc: i32| -> Option<Vec<CellIdx>> {
                    shape
                        .iter()
                        .map(|&(r, c)| {
                            let (r, c) = (r + dr, c + dc);
                            if r < 0 || c < 0 || r as usize >= b.height || c as usize >= b.width {
                                return None;
                            }
                            let k = b.idx(r as usize, c as usize);
                            (b.cell(k) == crate::map::Cell::Floor
                                && b.area_of(k) != NO_AREA
                                && in_main(k)
                                && !plate[k as usize]
                                && !taken[k as usize])
                                .then_some(k)
                        })
                        .collect()
                };
                let options: Vec<(i32, i32)> = (0..n as CellIdx)
                    .filter_map(|a| {
                        let (ar, ac) = b.row_col(a);
                        let (dr, dc) = (ar as i32 - r0, ac as i32 - c0);
                        target(dr, dc).map(|_| (dr, dc))
                    })
                    .collect();
                if options.is_empty() {
                    return Err(invalid(format!(
                        "no room to move evacuation zone `{}`",
                        zone.id
                    )));
                }
                let (dr, dc) = options[self.rng.random_range(0..options.len())];
                for k in target(dr, dc).expect("an option fits") {
                    taken[k as usize] = true;
                }
                shifts.push((dr, dc));
            }
            self.building.shift_zones(&shifts).map_err(&invalid)?;
        }
        let building = &self.building;
        self.zone_type = (0..n as CellIdx)
            .map(|c| match building.zone_of(c) {
                Some(z) => zone_types[z].index() as u8 + 1,
                None => 0,
            })
            .collect();

        // Victims and rubble.
        let mut victim_cells = plan_victims;
        self.rubble = m.rubble.clone();
        if level != Randomization::Fixed {
            let zone_type = &self.zone_type;
            let rubble = &self.rubble;
            let mut spots: Vec<CellIdx> = (0..n as CellIdx)
                .filter(|&c| {
                    placement::room_floor(b, c)
                        && in_main(c)
                        && zone_type[c as usize] == 0
                        && !plate[c as usize]
                        && (level == Randomization::All || rubble[c as usize] == 0)
                })
                .collect();
            let nv = victim_cells.len();
            if spots.len() < nv {
                return Err(invalid(
                    "the region has too few room cells for its victims".to_string(),
                ));
            }
            let mut placed = false;
            for _ in 0..64 {
                spots.shuffle(&mut self.rng);
                let chosen = &spots[..nv];
                let (comp, sizes) =
                    placement::components(b, |c| b.cell(c).walkable() && !chosen.contains(&c));
                // Valid when one component borders every victim and holds a
                // cell of every zone.
                let (ks, most) = placement::bordering_most(b, &comp, &sizes, chosen);
                let zones_reached = |k: u32| {
                    (0..b.zones.len()).all(|z| {
                        (0..n as CellIdx)
                            .any(|c| building.zone_of(c) == Some(z) && comp[c as usize] == k)
                    })
                };
                if most as usize == nv && ks.into_iter().any(zones_reached) {
                    victim_cells = chosen.to_vec();
                    placed = true;
                    break;
                }
            }
            if !placed {
                return Err(invalid(
                    "found no layout where every victim and zone can be reached".to_string(),
                ));
            }
        }
        if level == Randomization::All {
            let heights: Vec<u8> = self.rubble.iter().copied().filter(|&h| h > 0).collect();
            self.rubble = vec![0; n];
            let zone_type = &self.zone_type;
            let mut floor: Vec<CellIdx> = (0..n as CellIdx)
                .filter(|&c| {
                    b.cell(c) == crate::map::Cell::Floor
                        && b.area_of(c) != NO_AREA
                        && in_main(c)
                        && zone_type[c as usize] == 0
                        && !plate[c as usize]
                        && !victim_cells.contains(&c)
                })
                .collect();
            floor.shuffle(&mut self.rng);
            for (h, c) in heights.into_iter().zip(floor) {
                self.rubble[c as usize] = h;
            }
        }
        self.victim_at = vec![NONE16; n];
        self.victims = m
            .victims
            .iter()
            .zip(&victim_cells)
            .enumerate()
            .map(|(i, (v, &cell))| {
                self.victim_at[cell as usize] = i as u16;
                self.rubble[cell as usize] = 0;
                VictimStatus {
                    id: v.id.clone(),
                    victim_type: v.victim_type,
                    state: VictimState::Unstabilized,
                    cell: Some(cell),
                    carried_by: None,
                    pickup_rewarded: false,
                }
            })
            .collect();

        // The collaboration requirement, then where the agents may start.
        let region = self.start_region()?;

        // Opacity.
        self.opaque = (0..n as CellIdx)
            .map(|c| self.building.cell(c).opaque() || self.rubble[c as usize] >= 2)
            .collect();
        self.visibility.invalidate();

        // Agents on random free cells of the start region: its hallways when
        // it has room for the team there.
        let free = |c: CellIdx, sim: &GridSim| {
            let i = c as usize;
            region[i]
                && sim.building.cell(c).walkable()
                && sim.rubble[i] == 0
                && sim.victim_at[i] == NONE16
                && sim.zone_type[i] == 0
                && sim.threat_at[i] == NONE16
        };
        let b = &self.building;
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
                message: "no room to place three agents where they can reach the victims"
                    .to_string(),
            });
        }
        self.start_cells.clone_from(&starts);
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

    /// Applies the collaboration requirement to the episode's rubble and
    /// returns the cells agents may start on (before the free-cell test):
    /// under `Mission`, the walkable components (rubble passable, victims
    /// blocking) that border the most victims; under `Hard`, the open part
    /// of it (no rubble) from which no victim can be reached without
    /// clearing; under `Soft`, the open part from which every victim can.
    fn start_region(&mut self) -> Result<Vec<bool>, ConfigError> {
        let b = &self.building;
        let n = b.len();
        let cells: Vec<CellIdx> = self.victims.iter().filter_map(|v| v.cell).collect();
        let victim_at = &self.victim_at;
        let (comp, sizes) = placement::components(b, |c| {
            b.cell(c).walkable() && victim_at[c as usize] == NONE16
        });
        let (main, _) = placement::bordering_most(b, &comp, &sizes, &cells);
        let in_main = |c: CellIdx| main.contains(&comp[c as usize]);
        let invalid = |message: &str| ConfigError::Invalid {
            field: "collaboration",
            message: message.to_string(),
        };
        // The open components of the main part: no rubble, no victim.
        let open =
            |rubble: &[u8]| placement::components(b, |c| in_main(c) && rubble[c as usize] == 0);
        let largest = |sizes: &[u32]| {
            (0..sizes.len() as u32)
                .max_by(|&x, &y| sizes[x as usize].cmp(&sizes[y as usize]).then(y.cmp(&x)))
        };
        match self.config.collaboration {
            Collaboration::Mission => Ok((0..n as CellIdx).map(in_main).collect()),
            Collaboration::Hard => {
                let h = seal_height(&self.base.mission.rubble);
                let (zone_type, threat_at, signal_at) =
                    (&self.zone_type, &self.threat_at, &self.signal_at);
                let blockable = |c: CellIdx| {
                    let k = c as usize;
                    in_main(c)
                        && zone_type[k] == 0
                        && threat_at[k] == NONE16
                        && signal_at[k] == NONE16
                };
                let rooms: Vec<AreaIdx> = cells
                    .iter()
                    .map(|&c| b.area_of(c))
                    .filter(|&a| {
                        a != NO_AREA
                            && matches!(
                                b.areas[a as usize].kind,
                                AreaKind::Room | AreaKind::Bathroom
                            )
                    })
                    .collect();
                let rubble = &mut self.rubble;
                for d in 0..n as CellIdx {
                    let near_room = std::iter::once(d)
                        .chain(b.neighbours4(d))
                        .any(|c| rooms.contains(&b.area_of(c)));
                    if b.cell(d) == crate::map::Cell::Door && near_room && blockable(d) {
                        rubble[d as usize] = rubble[d as usize].max(h);
                    }
                }
                // Ring the victims the largest open part still reaches.
                for _ in 0..=cells.len() {
                    let (oc, os) = open(rubble);
                    let Some(s) = largest(&os) else { break };
                    let mut changed = false;
                    for &v in &cells {
                        if !placement::borders(b, &oc, s, v) {
                            continue;
                        }
                        for m in b.neighbours4(v) {
                            if oc[m as usize] != u32::MAX && blockable(m) {
                                rubble[m as usize] = h;
                                changed = true;
                            }
                        }
                    }
                    if !changed {
                        break;
                    }
                }
                let (oc, os) = open(rubble);
                let mut room = vec![0usize; os.len()];
                for c in 0..n as CellIdx {
                    let k = oc[c as usize];
                    if k != u32::MAX
                        && zone_type[c as usize] == 0
                        && threat_at[c as usize] == NONE16
                    {
                        room[k as usize] += 1;
                    }
                }
                let sealed = |k: u32| cells.iter().all(|&v| !placement::borders(b, &oc, k, v));
                let s = (0..os.len() as u32)
                    .filter(|&k| sealed(k) && room[k as usize] >= N_AGENTS)
                    .max_by(|&x, &y| room[x as usize].cmp(&room[y as usize]).then(y.cmp(&x)))
                    .ok_or_else(|| {
                        invalid("cannot seal every victim of this layout behind rubble")
                    })?;
                Ok(oc.iter().map(|&k| k == s).collect())
            }
            Collaboration::Soft => {
                let rubble = &mut self.rubble;
                let (oc, os) = open(rubble);
                let Some(s0) = largest(&os) else {
                    return Err(invalid("no open floor to start from"));
                };
                let anchor = oc.iter().position(|&k| k == s0).expect("non-empty") as CellIdx;
                for &v in &cells {
                    let (oc, _) = open(rubble);
                    let s = oc[anchor as usize];
                    if placement::borders(b, &oc, s, v) {
                        continue;
                    }
                    let from: Vec<CellIdx> =
                        (0..n as CellIdx).filter(|&c| oc[c as usize] == s).collect();
                    let cost = |c: CellIdx| in_main(c).then(|| u32::from(rubble[c as usize] > 0));
                    if let Some(way) = placement::cheapest_way(b, &from, v, cost) {
                        for c in way {
                            rubble[c as usize] = 0;
                        }
                    }
                }
                let (oc, _) = open(rubble);
                let s = oc[anchor as usize];
                Ok(oc.iter().map(|&k| k == s).collect())
            }
        }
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
    /// Which of [`Action::ALL`] the phase and the config allow (the
    /// simulator refuses the others with `not_allowed`; every other refusal
    /// depends on what the agent faces). The same for every agent: planning
    /// allows `still` only, the mission the basic actions plus `swap` and
    /// `forced_drop` where the config enables them.
    pub fn action_mask(&self) -> [bool; Action::ALL.len()] {
        let mut m = [false; Action::ALL.len()];
        match self.phase {
            Phase::Ended => {}
            Phase::Planning => m[Action::Still as usize] = true,
            Phase::Mission => {
                for a in Action::BASIC {
                    m[a as usize] = true;
                }
                m[Action::Swap as usize] = self.config.allow_swap;
                m[Action::ForcedDrop as usize] = self.config.allow_forced_drop;
            }
        }
        m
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
    /// The cells this episode's start cells were drawn from, in index order:
    /// free cells (hallways when there is room) from which the agents can
    /// reach the victims under the collaboration requirement.
    pub fn start_cells(&self) -> &[CellIdx] {
        &self.start_cells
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

    /// `swap` (thesis 5.1.3): a carrier whose way is blocked by a movable
    /// victim (any but an unstabilized critical one, which nobody moves)
    /// trades places with it: the carrier steps into the victim's cell and
    /// the victim lies on the carrier's old cell. With `allow_hand_over`,
    /// facing a teammate, it hands the carried victim over instead.
    fn swap(&mut self, i: usize) -> f32 {
        let Some(f) = self.facing(i) else {
            return self.refuse(i, Action::Swap, Refusal::Nothing);
        };
        if let Some(j) = self.agent_at(f) {
            if !self.config.allow_hand_over {
                return self.refuse(i, Action::Swap, Refusal::Nothing);
            }
            return self.hand_over(i, j as usize);
        }
        let (Some(_), Some(w)) = (self.agents[i].carrying, self.victim_at(f)) else {
            return self.refuse(i, Action::Swap, Refusal::Nothing);
        };
        let victim = &self.victims[w as usize];
        if victim.state == VictimState::Unstabilized && victim.victim_type.is_critical() {
            return self.refuse(i, Action::Swap, Refusal::Nothing);
        }
        let from = self.agents[i].cell;
        self.agent_at[from as usize] = NONE8;
        self.victim_at[f as usize] = NONE16;
        self.agent_at[f as usize] = i as u8;
        self.agents[i].cell = f;
        self.victim_at[from as usize] = w;
        let victim = &mut self.victims[w as usize];
        victim.cell = Some(from);
        let (victim_type, stabilized) =
            (victim.victim_type, victim.state == VictimState::Stabilized);
        self.push(
            Some(i),
            from,
            EventKind::VictimSwapped {
                victim: w,
                victim_type,
                stabilized,
            },
        );
        self.entered(i, f);
        0.0
    }

    /// The hand-over reading of `swap` (config `allow_hand_over`): agent `i`
    /// and the teammate `j` in front exchange what they carry.
    fn hand_over(&mut self, i: usize, j: usize) -> f32 {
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

    /// `forced_drop` (thesis 5.1.3): put the carried victim down in the
    /// facing evacuation zone, whatever the zone's type. It scores nothing
    /// and lies there like any put-down victim (it can be picked up again).
    fn forced_drop(&mut self, i: usize) -> f32 {
        let Some(v) = self.agents[i].carrying else {
            return self.refuse(i, Action::ForcedDrop, Refusal::Nothing);
        };
        match self.facing(i) {
            Some(f) if self.zone_type[f as usize] != 0 && self.free_for_victim(f) => {
                self.put_down(i, v, f);
                0.0
            }
            _ => self.refuse(i, Action::ForcedDrop, Refusal::Nothing),
        }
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

/// Height of the rubble that seals victims under the hard requirement: the
/// mission's most common rubble height (the lower on a tie), 1 without any.
fn seal_height(rubble: &[u8]) -> u8 {
    let mut count = [0usize; 256];
    for &h in rubble {
        count[h as usize] += 1;
    }
    (1..=255u8)
        .max_by(|&x, &y| count[x as usize].cmp(&count[y as usize]).then(y.cmp(&x)))
        .filter(|&h| count[h as usize] > 0)
        .unwrap_or(1)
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
