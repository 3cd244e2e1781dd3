//! One episode on a [`GraphMap`]: state, rules, rewards, observations and masks.
//!
//! Shapes (G nodes, N agents, F = [`NODE_FEATURES`] = 13, A = G + 5 actions),
//! all row-major `f32` unless noted:
//!
//! | buffer        | shape           | content                                            |
//! |---------------|-----------------|----------------------------------------------------|
//! | `graph`       | N × G × (F + 1) | per agent: only its node's row, plus "I am here"   |
//! | `agent`       | N × 6           | per agent: carried type one-hot (A, B, C), role one-hot (engineer, medic, transporter) |
//! | `agent_id`    | N × N           | one-hot agent index                                 |
//! | `mask`        | N × A (`u8`)    | 1 = the action is valid now                         |
//! | `state_graph` | G × (F + N)     | every node's features, then agent positions one-hot |
//! | `state_agent` | N × 6           | every agent's row of `agent`                        |
//!
//! Node features (columns of `graph` and `state_graph`): stabilized victims A,
//! B, C ([`F_STABILIZED`]..), unstabilized victims A, B, C ([`F_UNSTABILIZED`]..),
//! rubble ([`F_RUBBLE`]), evacuation zone of type A, B, C present ([`F_ZONES`]..),
//! medics, engineers, transporters present ([`F_AGENTS`]..). Counts of victims and
//! rubble are capped at 4 and divided by 4; zones are 0/1; agents per role are
//! divided by the team's number of agents of that role.
//!
//! Actions: `0..G` move to node `j` (only a neighbour of the current node),
//! then `G + ACT_CLEAN`, `G + ACT_STABILIZE`, `G + ACT_PICK`, `G + ACT_EVACUATE`,
//! `G + ACT_STILL` (the thesis's order).

use super::build::{GraphError, GraphMap, NodeIdx};
use crate::map::VictimType;
use crate::seed::{self, EpisodeSeeds};
use rand::RngExt;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

pub const NODE_FEATURES: usize = 13;
pub const F_STABILIZED: usize = 0;
pub const F_UNSTABILIZED: usize = 3;
pub const F_RUBBLE: usize = 6;
pub const F_ZONES: usize = 7;
pub const F_AGENTS: usize = 10;
pub const AGENT_FEATURES: usize = 6;

/// Offsets of the interaction actions after the G navigation actions.
pub const ACT_CLEAN: usize = 0;
pub const ACT_STABILIZE: usize = 1;
pub const ACT_PICK: usize = 2;
pub const ACT_EVACUATE: usize = 3;
pub const ACT_STILL: usize = 4;
const N_SPECIAL: usize = 5;
const COUNT_CAP: u8 = 4;
/// Most agents a team may have.
pub const MAX_AGENTS: usize = 16;

use crate::role::Role;

/// What changes between episodes (start nodes are always random).
///
/// The thesis (section 4.1.3) randomizes the rubble, the victims and the
/// evacuation zones every episode, and its experiments (section 4.3.2)
/// permute the rooms' contents; its node features count zones among a
/// node's contents. [`All`](Randomize::All) is that reading;
/// [`Contents`](Randomize::Contents), the default, keeps the zones where the
/// map has them (the zones are then part of the known building, which makes
/// the baselines' and earlier results comparable).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Randomize {
    /// The mission's contents as they are.
    Fixed,
    /// Victim types shuffled over the mission's victim places.
    Victims,
    /// The contents of the nodes (victims and rubble together) moved by one
    /// random permutation of the nodes; zones stay.
    Contents,
    /// Everything a node holds (victims, rubble and evacuation zones) moved
    /// together by one random permutation of the nodes: a room keeps its
    /// contents, zones included, and lands somewhere else.
    All,
    /// Victims, rubble and zones each moved by a permutation of their own
    /// (drawn in that order): a node's victims stay together, but nothing ties
    /// them to the node's rubble or zones any more.
    Independent,
}

impl Randomize {
    /// The evacuation zones move between episodes (so they are hidden state,
    /// not part of the known building).
    pub fn moves_zones(self) -> bool {
        matches!(self, Randomize::All | Randomize::Independent)
    }
}

/// Who earns a step's rewards: the per-agent rewards r^(t,i) of the
/// thesis's TD error (equation 4.13). The team reward
/// ([`StepOutcome::reward`]) is the same under both.
///
/// The default is [`Own`](AgentRewards::Own) because the thesis says so: the
/// TD error is computed per agent from its own reward, and evacuation points
/// reach "only" the reward of the participant who transported the victim,
/// the other rows of its reward table going to whoever did the task
/// (section 3.2, table 3.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentRewards {
    /// Each event's reward goes to the agent that acted: `rubble_cleared` to
    /// the engineer that cleaned, `*_stabilized` to the medic that stabilized
    /// (for a critical victim, the teammates whose presence it needed earn
    /// nothing: the thesis's table rewards the medic only), `*_picked_up` to
    /// the agent that picked the victim up and `*_evacuated` to the carrier
    /// that evacuated it. The agents' rewards sum to the team reward.
    #[default]
    Own,
    /// Every agent receives the whole team reward of the step.
    Shared,
}

/// Reward per event. The team reward of a step is the sum over its events;
/// [`AgentRewards`] says which agent earns each.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rewards {
    pub rubble_cleared: f32,
    pub regular_stabilized: f32,
    pub regular_picked_up: f32,
    pub critical_stabilized: f32,
    pub critical_picked_up: f32,
    pub regular_evacuated: f32,
    pub critical_evacuated: f32,
}

impl Default for Rewards {
    fn default() -> Self {
        Rewards {
            rubble_cleared: 1.0,
            regular_stabilized: 1.0,
            regular_picked_up: 1.0,
            critical_stabilized: 1.0,
            critical_picked_up: 5.0,
            regular_evacuated: 10.0,
            critical_evacuated: 50.0,
        }
    }
}

/// Episode configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// One role per agent; the default team is engineer, medic, transporter.
    pub roles: Vec<Role>,
    /// Episode length in steps.
    pub max_steps: u32,
    /// Every role may pick up and evacuate (the thesis's `ALL_ROLE_CAN_TRANSPORT`).
    pub all_roles_carry: bool,
    pub randomize: Randomize,
    pub rewards: Rewards,
    /// Who earns the rewards in the per-agent rewards
    /// ([`StepOutcome::agent_rewards`], [`VecEnv::agent_rewards`](super::VecEnv::agent_rewards)).
    pub agent_rewards: AgentRewards,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            roles: vec![Role::Engineer, Role::Medic, Role::Transporter],
            max_steps: 400,
            all_roles_carry: false,
            randomize: Randomize::Contents,
            rewards: Rewards::default(),
            agent_rewards: AgentRewards::Own,
        }
    }
}

impl EnvConfig {
    pub fn validate(&self) -> Result<(), GraphError> {
        let bad = |field: &str, message: String| {
            Err(GraphError::Config {
                field: field.to_string(),
                message,
            })
        };
        if self.roles.is_empty() || self.roles.len() > MAX_AGENTS {
            return bad(
                "roles",
                format!("needs 1..={MAX_AGENTS} agents, got {}", self.roles.len()),
            );
        }
        if self.max_steps == 0 {
            return bad("max_steps", "must be positive".to_string());
        }
        Ok(())
    }
}

/// A decoded action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Action {
    Move(NodeIdx),
    Clean,
    Stabilize,
    Pick,
    Evacuate,
    Still,
}

impl Action {
    /// The flat index for a graph of `g` nodes.
    pub fn index(self, g: usize) -> u32 {
        (match self {
            Action::Move(n) => n as usize,
            Action::Clean => g + ACT_CLEAN,
            Action::Stabilize => g + ACT_STABILIZE,
            Action::Pick => g + ACT_PICK,
            Action::Evacuate => g + ACT_EVACUATE,
            Action::Still => g + ACT_STILL,
        }) as u32
    }

    pub fn from_index(i: u32, g: usize) -> Option<Action> {
        let i = i as usize;
        if i < g {
            return Some(Action::Move(i as NodeIdx));
        }
        Some(match i - g {
            ACT_CLEAN => Action::Clean,
            ACT_STABILIZE => Action::Stabilize,
            ACT_PICK => Action::Pick,
            ACT_EVACUATE => Action::Evacuate,
            ACT_STILL => Action::Still,
            _ => return None,
        })
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Action::Move(n) => write!(f, "move to node {n}"),
            Action::Clean => f.write_str("clean"),
            Action::Stabilize => f.write_str("stabilize"),
            Action::Pick => f.write_str("pick"),
            Action::Evacuate => f.write_str("evacuate"),
            Action::Still => f.write_str("still"),
        }
    }
}

/// A rejected step. The environment is unchanged.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StepError {
    #[error("expected {expected} actions (one per agent), got {got}")]
    WrongLength { expected: usize, got: usize },
    #[error("agent {agent} ({role}): action {action} is out of range (0..{n_actions})")]
    OutOfRange {
        agent: usize,
        role: Role,
        action: u32,
        n_actions: usize,
    },
    #[error(
        "agent {agent} ({role}) at node {node} `{node_id}`: `{action}` (action {index}) is not available: {reason}"
    )]
    Invalid {
        agent: usize,
        role: Role,
        node: NodeIdx,
        node_id: String,
        action: String,
        index: u32,
        reason: &'static str,
    },
    #[error("the episode is over after {steps} steps; reset it")]
    EpisodeOver { steps: u32 },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "victim_type", rename_all = "snake_case")]
pub enum EventKind {
    RubbleCleared,
    Stabilized(VictimType),
    PickedUp(VictimType),
    Evacuated(VictimType),
}

/// Something that happened in a step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub step: u32,
    pub agent: u8,
    pub node: NodeIdx,
    #[serde(flatten)]
    pub kind: EventKind,
    pub reward: f32,
    /// M1 points this event scored (evacuations only).
    pub points: u32,
}

/// Counters of one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    pub steps: u32,
    /// Team score: points of the victims evacuated to a zone of their type.
    pub m1: u32,
    /// Sum of the team rewards.
    pub total_reward: f32,
    pub rubble_cleared: u32,
    /// By victim type A, B, C.
    pub stabilized: [u32; 3],
    pub picked_up: [u32; 3],
    pub evacuated: [u32; 3],
}

/// The result of a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The team reward: the sum of the rewards of the step's events.
    pub reward: f32,
    /// `terminated || truncated`.
    pub done: bool,
    /// Every victim is evacuated.
    pub terminated: bool,
    /// The step limit was reached.
    pub truncated: bool,
    agent_rewards: [f32; MAX_AGENTS],
    n_agents: u8,
}

impl StepOutcome {
    /// Each agent's reward of the step, in agent order (per
    /// [`EnvConfig::agent_rewards`]).
    #[inline]
    pub fn agent_rewards(&self) -> &[f32] {
        &self.agent_rewards[..self.n_agents as usize]
    }
}

/// Buffer shapes of one environment (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObsShapes {
    pub graph: [usize; 3],
    pub agent: [usize; 2],
    pub agent_id: [usize; 2],
    pub mask: [usize; 2],
    pub state_graph: [usize; 2],
    pub state_agent: [usize; 2],
}

impl ObsShapes {
    pub fn new(g: usize, n: usize) -> ObsShapes {
        ObsShapes {
            graph: [n, g, NODE_FEATURES + 1],
            agent: [n, AGENT_FEATURES],
            agent_id: [n, n],
            mask: [n, g + N_SPECIAL],
            state_graph: [g, NODE_FEATURES + n],
            state_agent: [n, AGENT_FEATURES],
        }
    }

    /// Element counts of graph, agent, agent_id, mask, state_graph, state_agent.
    pub fn lens(&self) -> [usize; 6] {
        [
            self.graph.iter().product(),
            self.agent.iter().product(),
            self.agent_id.iter().product(),
            self.mask.iter().product(),
            self.state_graph.iter().product(),
            self.state_agent.iter().product(),
        ]
    }
}

/// Owned observation buffers of one environment.
#[derive(Clone, Debug, PartialEq)]
pub struct Obs {
    pub shapes: ObsShapes,
    pub graph: Vec<f32>,
    pub agent: Vec<f32>,
    pub agent_id: Vec<f32>,
    pub mask: Vec<u8>,
    pub state_graph: Vec<f32>,
    pub state_agent: Vec<f32>,
}

impl Obs {
    pub fn new(shapes: ObsShapes) -> Obs {
        let l = shapes.lens();
        Obs {
            shapes,
            graph: vec![0.0; l[0]],
            agent: vec![0.0; l[1]],
            agent_id: vec![0.0; l[2]],
            mask: vec![0; l[3]],
            state_graph: vec![0.0; l[4]],
            state_agent: vec![0.0; l[5]],
        }
    }

    pub fn view(&mut self) -> ObsMut<'_> {
        ObsMut {
            graph: &mut self.graph,
            agent: &mut self.agent,
            agent_id: &mut self.agent_id,
            mask: &mut self.mask,
            state_graph: &mut self.state_graph,
            state_agent: &mut self.state_agent,
        }
    }

    /// Agent `a`'s `obs.graph`, G × (F + 1).
    pub fn agent_graph(&self, a: usize) -> &[f32] {
        let l = self.shapes.graph[1] * self.shapes.graph[2];
        &self.graph[a * l..(a + 1) * l]
    }

    pub fn agent_mask(&self, a: usize) -> &[u8] {
        let l = self.shapes.mask[1];
        &self.mask[a * l..(a + 1) * l]
    }
}

/// Borrowed observation buffers of one environment (a chunk of a [`VecEnv`](super::VecEnv)'s).
#[derive(Debug)]
pub struct ObsMut<'a> {
    pub graph: &'a mut [f32],
    pub agent: &'a mut [f32],
    pub agent_id: &'a mut [f32],
    pub mask: &'a mut [u8],
    pub state_graph: &'a mut [f32],
    pub state_agent: &'a mut [f32],
}

#[inline]
fn capped(c: u8) -> f32 {
    c.min(COUNT_CAP) as f32 * (1.0 / COUNT_CAP as f32)
}

/// The graph environment.
#[derive(Clone, Debug)]
pub struct GraphEnv {
    map: Arc<GraphMap>,
    cfg: EnvConfig,
    g: usize,
    n: usize,
    n_actions: usize,
    roles: Vec<Role>,
    role_inv: [f32; 3],
    can_carry: Vec<bool>,
    // Dynamic state.
    unstab: Vec<[u8; 3]>,
    stab: Vec<[u8; 3]>,
    rubble: Vec<u8>,
    zones: Vec<[u8; 3]>,
    node_roles: Vec<[u8; 3]>,
    node_agents: Vec<u8>,
    agent_node: Vec<NodeIdx>,
    /// 0 = nothing, else victim type index + 1.
    carrying: Vec<u8>,
    step: u32,
    done: bool,
    remaining: u32,
    initial: [u32; 3],
    stats: EpisodeStats,
    events: Vec<Event>,
    /// Per-agent rewards of the last step and summed over the episode.
    agent_rw: [f32; MAX_AGENTS],
    episode_agent_rw: [f32; MAX_AGENTS],
    seeds: EpisodeSeeds,
    // Masks (always current) and the node each agent's navigation bits are for.
    mask: Vec<u8>,
    mask_node: Vec<NodeIdx>,
    // Nodes changed since the last observation write (also what the masks
    // recompute after a step).
    dirty: Vec<NodeIdx>,
    is_dirty: Vec<bool>,
    obs_node: Vec<NodeIdx>,
    synced: bool,
    // Scratch for resets.
    scratch_types: Vec<VictimType>,
    scratch_perm: Vec<NodeIdx>,
}

impl GraphEnv {
    /// A new environment, reset with `seed` as the episode's parent seed.
    pub fn new(map: Arc<GraphMap>, cfg: EnvConfig, seed: u64) -> Result<GraphEnv, GraphError> {
        cfg.validate()?;
        let g = map.n_nodes();
        let n = cfg.roles.len();
        let mut role_count = [0u32; 3];
        for r in &cfg.roles {
            role_count[r.index()] += 1;
        }
        let role_inv = role_count.map(|c| if c == 0 { 0.0 } else { 1.0 / c as f32 });
        let can_carry = cfg
            .roles
            .iter()
            .map(|&r| cfg.all_roles_carry || r == Role::Transporter)
            .collect();
        let mut env = GraphEnv {
            g,
            n,
            n_actions: g + N_SPECIAL,
            roles: cfg.roles.clone(),
            role_inv,
            can_carry,
            unstab: vec![[0; 3]; g],
            stab: vec![[0; 3]; g],
            rubble: vec![0; g],
            zones: vec![[0; 3]; g],
            node_roles: vec![[0; 3]; g],
            node_agents: vec![0; g],
            agent_node: vec![0; n],
            carrying: vec![0; n],
            step: 0,
            done: false,
            remaining: 0,
            initial: [0; 3],
            stats: EpisodeStats::default(),
            events: Vec::with_capacity(4 * n),
            agent_rw: [0.0; MAX_AGENTS],
            episode_agent_rw: [0.0; MAX_AGENTS],
            seeds: EpisodeSeeds::from_parent(seed),
            mask: vec![0; n * (g + N_SPECIAL)],
            mask_node: vec![0; n],
            dirty: Vec::with_capacity(g),
            is_dirty: vec![false; g],
            obs_node: vec![0; n],
            synced: false,
            scratch_types: Vec::new(),
            scratch_perm: (0..g as NodeIdx).collect(),
            map,
            cfg,
        };
        env.reset(seed);
        Ok(env)
    }

    /// Starts a new episode whose parent seed is `seed`. Contents are placed per
    /// [`Randomize`] and start nodes drawn uniformly, from `seed::rng(seeds.env)`
    /// in that order (shuffle first, then one start node per agent).
    pub fn reset(&mut self, seed: u64) {
        self.seeds = EpisodeSeeds::from_parent(seed);
        let mut rng = seed::rng(self.seeds.env);
        let map = Arc::clone(&self.map);
        let g = self.g;
        self.unstab.fill([0; 3]);
        self.stab.fill([0; 3]);
        self.node_roles.fill([0; 3]);
        self.node_agents.fill(0);
        for p in self.scratch_perm.iter_mut().enumerate() {
            *p.1 = p.0 as NodeIdx;
        }
        self.scratch_types.clear();
        self.scratch_types
            .extend(map.victims().iter().map(|&(_, t)| t));
        let randomize = self.cfg.randomize;
        match randomize {
            Randomize::Fixed => {}
            Randomize::Victims => self.scratch_types.shuffle(&mut rng),
            Randomize::Contents | Randomize::All | Randomize::Independent => {
                self.scratch_perm.shuffle(&mut rng)
            }
        }
        // Node `i`'s victims go to `perm[i]`; with `Independent` the rubble
        // and then the zones get permutations of their own.
        for (i, &(node, _)) in map.victims().iter().enumerate() {
            let t = self.scratch_types[i];
            self.unstab[self.scratch_perm[node as usize] as usize][t.index()] += 1;
        }
        if randomize == Randomize::Independent {
            self.scratch_perm.shuffle(&mut rng);
        }
        for (i, &r) in map.rubble().iter().enumerate() {
            self.rubble[self.scratch_perm[i] as usize] = r;
        }
        match randomize {
            Randomize::All | Randomize::Independent => {
                if randomize == Randomize::Independent {
                    self.scratch_perm.shuffle(&mut rng);
                }
                for (i, &z) in map.zones().iter().enumerate() {
                    self.zones[self.scratch_perm[i] as usize] = z;
                }
            }
            Randomize::Fixed | Randomize::Victims | Randomize::Contents => {
                self.zones.copy_from_slice(map.zones())
            }
        }
        for a in 0..self.n {
            let node = rng.random_range(0..g as u32) as NodeIdx;
            self.agent_node[a] = node;
            self.node_roles[node as usize][self.roles[a].index()] += 1;
            self.node_agents[node as usize] += 1;
        }
        self.carrying.fill(0);
        self.initial = [0; 3];
        for &t in &self.scratch_types {
            self.initial[t.index()] += 1;
        }
        self.remaining = self.scratch_types.len() as u32;
        self.step = 0;
        self.done = false;
        self.stats = EpisodeStats::default();
        self.events.clear();
        self.agent_rw = [0.0; MAX_AGENTS];
        self.episode_agent_rw = [0.0; MAX_AGENTS];
        self.synced = false;
        self.full_masks();
    }

    // ----- accessors -------------------------------------------------------

    pub fn map(&self) -> &Arc<GraphMap> {
        &self.map
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    #[inline]
    pub fn n_agents(&self) -> usize {
        self.n
    }

    #[inline]
    pub fn n_nodes(&self) -> usize {
        self.g
    }

    #[inline]
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    pub fn shapes(&self) -> ObsShapes {
        ObsShapes::new(self.g, self.n)
    }

    #[inline]
    pub fn role(&self, a: usize) -> Role {
        self.roles[a]
    }

    #[inline]
    pub fn agent_node(&self, a: usize) -> NodeIdx {
        self.agent_node[a]
    }

    #[inline]
    pub fn carrying(&self, a: usize) -> Option<VictimType> {
        match self.carrying[a] {
            0 => None,
            t => Some(VictimType::ALL[t as usize - 1]),
        }
    }

    /// Unstabilized victims in node `n` by type A, B, C.
    #[inline]
    pub fn unstabilized(&self, n: NodeIdx) -> [u8; 3] {
        self.unstab[n as usize]
    }

    /// Stabilized victims lying in node `n` (not carried) by type.
    #[inline]
    pub fn stabilized(&self, n: NodeIdx) -> [u8; 3] {
        self.stab[n as usize]
    }

    #[inline]
    pub fn rubble(&self, n: NodeIdx) -> u8 {
        self.rubble[n as usize]
    }

    /// Evacuation zones in node `n` by type (fixed for the episode; where they
    /// are depends on [`Randomize`]).
    #[inline]
    pub fn zones(&self, n: NodeIdx) -> [u8; 3] {
        self.zones[n as usize]
    }

    #[inline]
    pub fn agents_at(&self, n: NodeIdx) -> u8 {
        self.node_agents[n as usize]
    }

    /// Enough of the team is in node `n` to stabilize a critical victim:
    /// the mission's `critical_players`, the medic included.
    #[inline]
    fn critical_team_at(&self, n: usize) -> bool {
        u32::from(self.node_agents[n]) >= self.map.critical_players()
    }

    #[inline]
    pub fn step_count(&self) -> u32 {
        self.step
    }

    #[inline]
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Victims not yet evacuated.
    pub fn remaining(&self) -> u32 {
        self.remaining
    }

    /// Victims at the start of the episode by type.
    pub fn initial_victims(&self) -> [u32; 3] {
        self.initial
    }

    pub fn stats(&self) -> &EpisodeStats {
        &self.stats
    }

    /// Events of the last step.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Each agent's reward of the last step (zeros after a reset), as in
    /// [`StepOutcome::agent_rewards`].
    pub fn agent_rewards(&self) -> &[f32] {
        &self.agent_rw[..self.n]
    }

    /// Each agent's rewards summed over the episode so far.
    pub fn episode_agent_rewards(&self) -> &[f32] {
        &self.episode_agent_rw[..self.n]
    }

    pub fn seeds(&self) -> EpisodeSeeds {
        self.seeds
    }

    /// Current action masks, N × A.
    pub fn masks(&self) -> &[u8] {
        &self.mask
    }

    pub fn mask(&self, a: usize) -> &[u8] {
        &self.mask[a * self.n_actions..(a + 1) * self.n_actions]
    }

    /// A digest of the dynamic state (equal states give equal digests on every target).
    pub fn state_hash(&self) -> u64 {
        let mut h = seed::mix64(self.step as u64 ^ ((self.done as u64) << 40));
        let mut eat = |v: u64| h = seed::mix64(h ^ v);
        for n in 0..self.g {
            let u = self.unstab[n];
            let s = self.stab[n];
            eat(u64::from_le_bytes([
                u[0],
                u[1],
                u[2],
                s[0],
                s[1],
                s[2],
                self.rubble[n],
                self.node_agents[n],
            ]));
            let z = self.zones[n];
            eat(u64::from_le_bytes([z[0], z[1], z[2], 0, 0, 0, 0, 1]));
        }
        for a in 0..self.n {
            eat(((self.agent_node[a] as u64) << 8) | self.carrying[a] as u64);
        }
        eat(self.stats.m1 as u64);
        h
    }

    // ----- rules -------------------------------------------------------------

    /// Why `action` is not available to agent `a` now (`Ok` if it is).
    pub fn check(&self, a: usize, action: u32) -> Result<(), &'static str> {
        let node = self.agent_node[a];
        let n = node as usize;
        let role = self.roles[a];
        let carrying = self.carrying[a];
        let g = self.g as u32;
        if action < g {
            let to = action as NodeIdx;
            if to == node {
                return Err("the agent is already in that node (use still)");
            }
            if !self.map.is_edge(node, to) {
                return Err("that node is not a neighbour of the agent's node");
            }
            return Ok(());
        }
        let rubble = self.rubble[n] > 0;
        match (action - g) as usize {
            ACT_STILL => Ok(()),
            ACT_CLEAN => {
                if role != Role::Engineer {
                    Err("only the engineer can clean rubble")
                } else if carrying != 0 {
                    Err("the agent is carrying a victim")
                } else if !rubble {
                    Err("there is no rubble in this node")
                } else {
                    Ok(())
                }
            }
            ACT_STABILIZE => {
                let u = self.unstab[n];
                if role != Role::Medic {
                    Err("only the medic can stabilize victims")
                } else if carrying != 0 {
                    Err("the agent is carrying a victim")
                } else if rubble {
                    Err("rubble in this node must be cleaned first")
                } else if u[0] + u[1] > 0 || (u[2] > 0 && self.critical_team_at(n)) {
                    Ok(())
                } else if u[2] > 0 {
                    Err(
                        "a critical victim needs more of the team in the node (the mission's critical_players, the medic included)",
                    )
                } else {
                    Err("there is no unstabilized victim in this node")
                }
            }
            ACT_PICK => {
                let s = self.stab[n];
                if !self.can_carry[a] {
                    Err("only the transporter can carry victims (all_roles_carry is off)")
                } else if carrying != 0 {
                    Err("the agent is already carrying a victim")
                } else if rubble {
                    Err("rubble in this node must be cleaned first")
                } else if s[0] + s[1] + s[2] == 0 {
                    Err("there is no stabilized victim in this node")
                } else {
                    Ok(())
                }
            }
            ACT_EVACUATE => {
                if carrying == 0 {
                    Err("the agent is not carrying a victim")
                } else if rubble {
                    Err("rubble in this node must be cleaned first")
                } else if self.zones[n][carrying as usize - 1] == 0 {
                    Err("there is no evacuation zone for the carried victim's type in this node")
                } else {
                    Ok(())
                }
            }
            _ => Err("no such action"),
        }
    }

    /// Checks a joint action without applying it.
    pub fn validate(&self, actions: &[u32]) -> Result<(), StepError> {
        if self.done {
            return Err(StepError::EpisodeOver { steps: self.step });
        }
        if actions.len() != self.n {
            return Err(StepError::WrongLength {
                expected: self.n,
                got: actions.len(),
            });
        }
        for (a, &act) in actions.iter().enumerate() {
            if act as usize >= self.n_actions {
                return Err(StepError::OutOfRange {
                    agent: a,
                    role: self.roles[a],
                    action: act,
                    n_actions: self.n_actions,
                });
            }
            if let Err(reason) = self.check(a, act) {
                let node = self.agent_node[a];
                return Err(StepError::Invalid {
                    agent: a,
                    role: self.roles[a],
                    node,
                    node_id: self.map.nodes()[node as usize].id.clone(),
                    action: Action::from_index(act, self.g)
                        .map_or_else(|| "?".to_string(), |x| x.to_string()),
                    index: act,
                    reason,
                });
            }
        }
        Ok(())
    }

    /// Steps the team's joint action (one action index per agent). An invalid
    /// action is rejected with an error and nothing changes.
    pub fn step(&mut self, actions: &[u32]) -> Result<StepOutcome, StepError> {
        self.validate(actions)?;
        Ok(self.apply(actions))
    }

    #[inline]
    fn mark(&mut self, n: usize) {
        if !self.is_dirty[n] {
            self.is_dirty[n] = true;
            self.dirty.push(n as NodeIdx);
        }
    }

    #[inline]
    fn event(&mut self, a: usize, n: usize, kind: EventKind, reward: f32, points: u32) {
        self.agent_rw[a] += reward;
        self.events.push(Event {
            step: self.step,
            agent: a as u8,
            node: n as NodeIdx,
            kind,
            reward,
            points,
        });
    }

    /// Applies a validated joint action. Interactions first, in agent order and
    /// on the positions at the start of the step; then moves. An interaction
    /// whose object an earlier agent used up in the same step does nothing.
    pub(super) fn apply(&mut self, actions: &[u32]) -> StepOutcome {
        self.events.clear();
        self.agent_rw = [0.0; MAX_AGENTS];
        let g = self.g as u32;
        let r = &self.cfg.rewards;
        let (rw_rubble, rw_stab_r, rw_stab_c, rw_pick_r, rw_pick_c, rw_evac_r, rw_evac_c) = (
            r.rubble_cleared,
            r.regular_stabilized,
            r.critical_stabilized,
            r.regular_picked_up,
            r.critical_picked_up,
            r.regular_evacuated,
            r.critical_evacuated,
        );
        let mut reward = 0.0f32;
        for (a, &act) in actions.iter().enumerate() {
            if act < g {
                continue;
            }
            let n = self.agent_node[a] as usize;
            match (act - g) as usize {
                ACT_CLEAN if self.rubble[n] > 0 => {
                    self.rubble[n] -= 1;
                    self.stats.rubble_cleared += 1;
                    reward += rw_rubble;
                    self.event(a, n, EventKind::RubbleCleared, rw_rubble, 0);
                    self.mark(n);
                }
                ACT_STABILIZE => {
                    let u = self.unstab[n];
                    let t = if u[2] > 0 && self.critical_team_at(n) {
                        2
                    } else if u[0] > 0 {
                        0
                    } else if u[1] > 0 {
                        1
                    } else {
                        continue;
                    };
                    self.unstab[n][t] -= 1;
                    self.stab[n][t] += 1;
                    self.stats.stabilized[t] += 1;
                    let rw = if t == 2 { rw_stab_c } else { rw_stab_r };
                    reward += rw;
                    self.event(a, n, EventKind::Stabilized(VictimType::ALL[t]), rw, 0);
                    self.mark(n);
                }
                ACT_PICK => {
                    let s = self.stab[n];
                    let Some(t) = [2usize, 0, 1].into_iter().find(|&t| s[t] > 0) else {
                        continue;
                    };
                    self.stab[n][t] -= 1;
                    self.carrying[a] = t as u8 + 1;
                    self.stats.picked_up[t] += 1;
                    let rw = if t == 2 { rw_pick_c } else { rw_pick_r };
                    reward += rw;
                    self.event(a, n, EventKind::PickedUp(VictimType::ALL[t]), rw, 0);
                    self.mark(n);
                }
                ACT_EVACUATE => {
                    let t = self.carrying[a] as usize - 1;
                    self.carrying[a] = 0;
                    self.stats.evacuated[t] += 1;
                    self.remaining -= 1;
                    let vt = VictimType::ALL[t];
                    let pts = self.map.points(vt);
                    self.stats.m1 += pts;
                    let rw = if t == 2 { rw_evac_c } else { rw_evac_r };
                    reward += rw;
                    self.event(a, n, EventKind::Evacuated(vt), rw, pts);
                    self.mark(n);
                }
                _ => {}
            }
        }
        for (a, &act) in actions.iter().enumerate() {
            if act >= g {
                continue;
            }
            let from = self.agent_node[a] as usize;
            let to = act as usize;
            let role = self.roles[a].index();
            self.node_roles[from][role] -= 1;
            self.node_agents[from] -= 1;
            self.node_roles[to][role] += 1;
            self.node_agents[to] += 1;
            self.agent_node[a] = to as NodeIdx;
            self.mark(from);
            self.mark(to);
        }
        self.step += 1;
        self.stats.steps = self.step;
        self.stats.total_reward += reward;
        if self.cfg.agent_rewards == AgentRewards::Shared {
            self.agent_rw[..self.n].fill(reward);
        }
        for a in 0..self.n {
            self.episode_agent_rw[a] += self.agent_rw[a];
        }
        let terminated = self.remaining == 0;
        let truncated = !terminated && self.step >= self.cfg.max_steps;
        self.done = terminated || truncated;
        if self.done {
            self.mask.fill(0);
        } else {
            self.update_masks();
        }
        StepOutcome {
            reward,
            done: self.done,
            terminated,
            truncated,
            agent_rewards: self.agent_rw,
            n_agents: self.n as u8,
        }
    }

    // ----- masks -------------------------------------------------------------

    fn full_masks(&mut self) {
        self.mask.fill(0);
        for a in 0..self.n {
            let base = a * self.n_actions;
            let node = self.agent_node[a];
            for &v in self.map.neighbours(node) {
                self.mask[base + v as usize] = 1;
            }
            self.mask_node[a] = node;
            self.interaction_mask(a);
        }
    }

    fn update_masks(&mut self) {
        for a in 0..self.n {
            let base = a * self.n_actions;
            let node = self.agent_node[a];
            let old = self.mask_node[a];
            if old != node {
                for &v in self.map.neighbours(old) {
                    self.mask[base + v as usize] = 0;
                }
                for &v in self.map.neighbours(node) {
                    self.mask[base + v as usize] = 1;
                }
                self.mask_node[a] = node;
            }
            // Only a changed node (contents, agents, or a carrier's victim) can
            // change what an agent may do there.
            if self.is_dirty[node as usize] {
                self.interaction_mask(a);
            }
        }
    }

    #[inline]
    fn interaction_mask(&mut self, a: usize) {
        let n = self.agent_node[a] as usize;
        let role = self.roles[a];
        let carrying = self.carrying[a];
        let free = self.rubble[n] == 0;
        let hands = carrying == 0;
        let u = self.unstab[n];
        let s = self.stab[n];
        let clean = role == Role::Engineer && hands && !free;
        let stabilize = role == Role::Medic
            && hands
            && free
            && (u[0] + u[1] > 0 || (u[2] > 0 && self.critical_team_at(n)));
        let pick = self.can_carry[a] && hands && free && s[0] + s[1] + s[2] > 0;
        let evacuate = !hands && free && self.zones[n][carrying as usize - 1] > 0;
        let base = a * self.n_actions + self.g;
        let m = &mut self.mask[base..base + N_SPECIAL];
        m[ACT_CLEAN] = clean as u8;
        m[ACT_STABILIZE] = stabilize as u8;
        m[ACT_PICK] = pick as u8;
        m[ACT_EVACUATE] = evacuate as u8;
        m[ACT_STILL] = 1;
    }

    // ----- observations ------------------------------------------------------

    #[inline]
    fn node_features(&self, n: usize, out: &mut [f32]) {
        let s = self.stab[n];
        let u = self.unstab[n];
        let z = self.zones[n];
        let r = self.node_roles[n];
        for t in 0..3 {
            out[F_STABILIZED + t] = capped(s[t]);
            out[F_UNSTABILIZED + t] = capped(u[t]);
            out[F_ZONES + t] = if z[t] > 0 { 1.0 } else { 0.0 };
            out[F_AGENTS + t] = r[t] as f32 * self.role_inv[t];
        }
        out[F_RUBBLE] = capped(self.rubble[n]);
    }

    #[inline]
    fn agent_row(&self, a: usize, out: &mut [f32]) {
        out[..AGENT_FEATURES].fill(0.0);
        if self.carrying[a] != 0 {
            out[self.carrying[a] as usize - 1] = 1.0;
        }
        out[3 + self.roles[a].index()] = 1.0;
    }

    fn state_row(&self, n: usize, state_graph: &mut [f32]) {
        let w = NODE_FEATURES + self.n;
        let row = &mut state_graph[n * w..(n + 1) * w];
        self.node_features(n, &mut row[..NODE_FEATURES]);
        for a in 0..self.n {
            row[NODE_FEATURES + a] = if self.agent_node[a] as usize == n {
                1.0
            } else {
                0.0
            };
        }
    }

    fn check_lens(&self, out: &ObsMut<'_>) {
        let l = self.shapes().lens();
        assert!(
            out.graph.len() == l[0]
                && out.agent.len() == l[1]
                && out.agent_id.len() == l[2]
                && out.mask.len() == l[3]
                && out.state_graph.len() == l[4]
                && out.state_agent.len() == l[5],
            "observation buffers do not match the environment's shapes"
        );
    }

    /// Rewrites every buffer from scratch.
    pub fn write_obs_full(&mut self, out: &mut ObsMut<'_>) {
        self.check_lens(out);
        let (g, w) = (self.g, NODE_FEATURES + 1);
        out.graph.fill(0.0);
        for a in 0..self.n {
            let n = self.agent_node[a] as usize;
            let row = &mut out.graph[(a * g + n) * w..(a * g + n + 1) * w];
            self.node_features(n, &mut row[..NODE_FEATURES]);
            row[NODE_FEATURES] = 1.0;
            self.obs_node[a] = n as NodeIdx;
        }
        for n in 0..g {
            self.state_row(n, out.state_graph);
        }
        out.agent_id.fill(0.0);
        for a in 0..self.n {
            out.agent_id[a * self.n + a] = 1.0;
            self.agent_row(
                a,
                &mut out.agent[a * AGENT_FEATURES..(a + 1) * AGENT_FEATURES],
            );
            self.agent_row(
                a,
                &mut out.state_agent[a * AGENT_FEATURES..(a + 1) * AGENT_FEATURES],
            );
        }
        out.mask.copy_from_slice(&self.mask);
        for &n in &self.dirty {
            self.is_dirty[n as usize] = false;
        }
        self.dirty.clear();
        self.synced = true;
    }

    /// Brings buffers that hold this environment's previous observation up to
    /// date, rewriting only what changed (a full rewrite after a reset). The
    /// buffers must be the ones passed last time, unmodified; otherwise call
    /// [`write_obs_full`](Self::write_obs_full).
    pub fn write_obs(&mut self, out: &mut ObsMut<'_>) {
        if !self.synced {
            self.write_obs_full(out);
            return;
        }
        self.check_lens(out);
        let (g, w) = (self.g, NODE_FEATURES + 1);
        for i in 0..self.dirty.len() {
            let n = self.dirty[i] as usize;
            self.state_row(n, out.state_graph);
        }
        for a in 0..self.n {
            let n = self.agent_node[a] as usize;
            let old = self.obs_node[a] as usize;
            if old != n {
                out.graph[(a * g + old) * w..(a * g + old + 1) * w].fill(0.0);
            }
            if old != n || self.is_dirty[n] {
                let row = &mut out.graph[(a * g + n) * w..(a * g + n + 1) * w];
                if self.is_dirty[n] {
                    // The state row was rewritten above.
                    let sw = NODE_FEATURES + self.n;
                    row[..NODE_FEATURES]
                        .copy_from_slice(&out.state_graph[n * sw..n * sw + NODE_FEATURES]);
                } else {
                    self.node_features(n, &mut row[..NODE_FEATURES]);
                }
                row[NODE_FEATURES] = 1.0;
                self.obs_node[a] = n as NodeIdx;
            }
            self.agent_row(
                a,
                &mut out.agent[a * AGENT_FEATURES..(a + 1) * AGENT_FEATURES],
            );
            self.agent_row(
                a,
                &mut out.state_agent[a * AGENT_FEATURES..(a + 1) * AGENT_FEATURES],
            );
        }
        out.mask.copy_from_slice(&self.mask);
        for &n in &self.dirty {
            self.is_dirty[n as usize] = false;
        }
        self.dirty.clear();
    }

    /// [`write_obs`](Self::write_obs) into owned buffers.
    pub fn observe(&mut self, obs: &mut Obs) {
        self.write_obs(&mut obs.view());
    }

    /// Fresh buffers holding the current observation.
    pub fn new_obs(&mut self) -> Obs {
        let mut obs = Obs::new(self.shapes());
        self.write_obs_full(&mut obs.view());
        obs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::Catalog;
    use crate::graph::{BuildOptions, GraphMap};
    use rand::Rng;

    fn env(region: &str, cfg: EnvConfig, seed: u64) -> GraphEnv {
        let map = GraphMap::build(
            &Catalog::builtin(),
            "saturn-a",
            region,
            &BuildOptions::default(),
        )
        .unwrap();
        GraphEnv::new(Arc::new(map), cfg, seed).unwrap()
    }

    fn valid_actions(e: &GraphEnv, a: usize) -> Vec<u32> {
        e.mask(a)
            .iter()
            .enumerate()
            .filter(|&(_, &m)| m == 1)
            .map(|(i, _)| i as u32)
            .collect()
    }

    fn random_joint(e: &GraphEnv, rng: &mut impl Rng) -> Vec<u32> {
        (0..e.n_agents())
            .map(|a| {
                let v = valid_actions(e, a);
                v[rng.random_range(0..v.len() as u32) as usize]
            })
            .collect()
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn action_indices_round_trip() {
        for i in 0..30 {
            let a = Action::from_index(i, 25).unwrap();
            assert_eq!(a.index(25), i);
        }
        assert_eq!(Action::from_index(30, 25), None);
        assert_eq!(Action::Still.index(25), 25 + ACT_STILL as u32);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn mask_agrees_with_check() {
        let mut e = env("right", EnvConfig::default(), 3);
        let mut rng = seed::rng(11);
        for _ in 0..300 {
            for a in 0..e.n_agents() {
                for act in 0..e.n_actions() as u32 {
                    assert_eq!(
                        e.mask(a)[act as usize] == 1,
                        e.check(a, act).is_ok(),
                        "agent {a} action {act}"
                    );
                }
            }
            let j = random_joint(&e, &mut rng);
            if e.step(&j).unwrap().done {
                e.reset(rng.next_u64());
            }
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn invalid_actions_are_rejected_and_change_nothing() {
        let mut e = env("left", EnvConfig::default(), 5);
        let before = e.state_hash();
        let still = Action::Still.index(e.n_nodes());
        assert!(matches!(
            e.step(&[still, still]),
            Err(StepError::WrongLength { .. })
        ));
        assert!(matches!(
            e.step(&[still, still, e.n_actions() as u32]),
            Err(StepError::OutOfRange { .. })
        ));
        // The medic cannot clean; the engineer cannot pick.
        let err = e
            .step(&[still, Action::Clean.index(e.n_nodes()), still])
            .unwrap_err();
        assert!(err.to_string().contains("only the engineer"), "{err}");
        let err = e
            .step(&[Action::Pick.index(e.n_nodes()), still, still])
            .unwrap_err();
        assert!(err.to_string().contains("only the transporter"), "{err}");
        // Moving to a non-neighbour.
        let here = e.agent_node(0);
        let far = (0..e.n_nodes() as NodeIdx)
            .find(|&v| v != here && !e.map().is_edge(here, v))
            .unwrap();
        let err = e.step(&[far as u32, still, still]).unwrap_err();
        assert!(err.to_string().contains("not a neighbour"), "{err}");
        assert_eq!(e.state_hash(), before);
        assert_eq!(e.step_count(), 0);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn rubble_blocks_and_critical_needs_two() {
        let cfg = EnvConfig {
            randomize: Randomize::Fixed,
            ..EnvConfig::default()
        };
        let mut e = env("right", cfg, 1);
        let g = e.n_nodes();
        // Put the whole team somewhere, then hand-place contents in node 0.
        let n0: NodeIdx = 0;
        e.unstab[0] = [0, 0, 1];
        e.stab[0] = [1, 0, 0];
        e.rubble[0] = 1;
        for a in 0..3 {
            let old = e.agent_node[a] as usize;
            e.node_roles[old][e.roles[a].index()] -= 1;
            e.node_agents[old] -= 1;
        }
        e.agent_node[1] = n0; // medic alone
        e.node_roles[0][Role::Medic.index()] += 1;
        e.node_agents[0] += 1;
        for a in [0usize, 2] {
            let far = e.map().neighbours(n0)[0];
            e.agent_node[a] = far;
            e.node_roles[far as usize][e.roles[a].index()] += 1;
            e.node_agents[far as usize] += 1;
        }
        e.full_masks();
        let still = Action::Still.index(g);
        let stab = Action::Stabilize.index(g);
        let err = e.step(&[still, stab, still]).unwrap_err();
        assert!(err.to_string().contains("rubble"), "{err}");
        e.rubble[0] = 0;
        e.full_masks();
        let err = e.step(&[still, stab, still]).unwrap_err();
        assert!(err.to_string().contains("critical"), "{err}");
        // The engineer joins: now the critical victim can be stabilized.
        e.step(&[n0 as u32, still, still]).unwrap();
        let out = e.step(&[still, stab, still]).unwrap();
        assert_eq!(e.unstabilized(n0), [0, 0, 0]);
        assert_eq!(e.stabilized(n0), [1, 0, 1]);
        assert_eq!(out.reward, 1.0);
        // The transporter picks the critical one first (5 points of reward).
        e.step(&[still, still, n0 as u32]).unwrap();
        let out = e.step(&[still, still, Action::Pick.index(g)]).unwrap();
        assert_eq!(out.reward, 5.0);
        assert_eq!(e.carrying(2), Some(VictimType::C));
    }

    /// The mission's `critical_players` (the medic included) is the number
    /// of agents a critical victim's node needs: with 3, the medic and the
    /// engineer are not enough, the whole team is.
    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn critical_victims_need_the_missions_critical_players() {
        let catalog = Catalog::builtin();
        let mut mission = catalog.mission("saturn-a").unwrap().clone();
        mission.critical_players = 3;
        let region = catalog.region("right").unwrap();
        let map = GraphMap::from_parts(
            &catalog.building,
            &mission,
            region,
            &BuildOptions::default(),
        )
        .unwrap();
        assert_eq!(map.critical_players(), 3);
        let cfg = EnvConfig {
            randomize: Randomize::Fixed,
            ..EnvConfig::default()
        };
        let mut e = GraphEnv::new(Arc::new(map), cfg, 1).unwrap();
        let n0: NodeIdx = 0;
        e.unstab[0] = [0, 0, 1];
        e.rubble[0] = 0;
        // The medic (1) and the engineer (0) in node 0, the transporter next door.
        let next = e.map().neighbours(n0)[0];
        for (a, node) in [(0usize, n0), (1, n0), (2, next)] {
            let old = e.agent_node[a] as usize;
            e.node_roles[old][e.roles[a].index()] -= 1;
            e.node_agents[old] -= 1;
            e.agent_node[a] = node;
            e.node_roles[node as usize][e.roles[a].index()] += 1;
            e.node_agents[node as usize] += 1;
        }
        e.full_masks();
        let still = Action::Still.index(e.n_nodes());
        let stab = Action::Stabilize.index(e.n_nodes());
        let err = e.step(&[still, stab, still]).unwrap_err();
        assert!(err.to_string().contains("critical_players"), "{err}");
        e.step(&[still, still, n0 as u32]).unwrap();
        e.step(&[still, stab, still]).unwrap();
        assert_eq!(e.unstabilized(n0), [0, 0, 0]);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn incremental_obs_equal_full_rewrite() {
        let mut e = env("middle", EnvConfig::default(), 9);
        let mut obs = e.new_obs();
        let mut rng = seed::rng(2);
        for i in 0..500 {
            let j = random_joint(&e, &mut rng);
            if e.step(&j).unwrap().done {
                e.reset(i);
            }
            e.observe(&mut obs);
            let mut fresh = Obs::new(e.shapes());
            e.clone().write_obs_full(&mut fresh.view());
            assert_eq!(obs, fresh, "step {i}");
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn observation_layout() {
        let mut e = env("left", EnvConfig::default(), 4);
        let obs = e.new_obs();
        let g = e.n_nodes();
        let w = NODE_FEATURES + 1;
        for a in 0..3 {
            let og = obs.agent_graph(a);
            let here = e.agent_node(a) as usize;
            for n in 0..g {
                let row = &og[n * w..(n + 1) * w];
                if n == here {
                    assert_eq!(row[NODE_FEATURES], 1.0);
                    assert!(row[F_AGENTS + e.role(a).index()] > 0.0);
                } else {
                    assert!(row.iter().all(|&v| v == 0.0));
                }
            }
            assert_eq!(obs.agent[a * AGENT_FEATURES + 3 + e.role(a).index()], 1.0);
            assert_eq!(obs.agent_id[a * 3 + a], 1.0);
        }
        assert!(
            obs.graph
                .iter()
                .chain(&obs.state_graph)
                .all(|&v| (0.0..=1.0).contains(&v))
        );
        // Positions one-hot in the state.
        let sw = NODE_FEATURES + 3;
        for a in 0..3 {
            let col: f32 = (0..g)
                .map(|n| obs.state_graph[n * sw + NODE_FEATURES + a])
                .sum();
            assert_eq!(col, 1.0);
        }
    }
}
