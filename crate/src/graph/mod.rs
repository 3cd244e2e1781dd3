//! The graph simulator: the Saturn building as a room graph (the thesis's
//! macromanagement environment, chapter 4).
//!
//! Rooms and corridors are nodes, doors and openings are edges, and a team of
//! heterogeneous agents moves between neighbouring nodes and acts on what a node
//! holds (victims by type and state, rubble, evacuation zones). The model and
//! every rule are documented in `docs/graph.md`; in short:
//!
//! * [`GraphMap`] (module `build`) turns a [`Building`](crate::map::Building)
//!   and a [`Mission`](crate::map::Mission) into the static graph of one region:
//!   nodes, edges (petgraph for construction and shortest paths, then flat
//!   arrays: CSR adjacency, a distance and a next-hop table) and the initial
//!   contents of each node.
//! * [`GraphEnv`] (module `env`) steps one episode: the joint action of the
//!   team in; the team reward, each agent's own reward (equation 4.13 of the
//!   thesis, [`AgentRewards`]) and `done` out; observations, the global state and
//!   action masks are written into flat `f32`/`u8` buffers with documented
//!   shapes, incrementally (no allocation per step).
//! * [`VecEnv`] (module `vec_env`) steps many environments in one call.
//! * [`policy`]: the random and greedy baseline teams and their evaluation.

mod build;
mod env;
pub mod policy;
mod vec_env;

pub use build::{
    BuildOptions, GraphError, GraphMap, GraphStats, NO_NODE, Node, NodeIdx, NodeKind, RubbleCount,
    THESIS_RUBBLE,
};
pub use env::{
    ACT_CLEAN, ACT_EVACUATE, ACT_PICK, ACT_STABILIZE, ACT_STILL, AGENT_FEATURES, Action,
    AgentRewards, EnvConfig, EpisodeStats, Event, EventKind, F_AGENTS, F_RUBBLE, F_STABILIZED,
    F_UNSTABILIZED, F_ZONES, GraphEnv, NODE_FEATURES, Obs, ObsMut, ObsShapes, Randomize, Rewards,
    StepError, StepOutcome,
};
pub use vec_env::VecEnv;

/// Thesis regions of the graph environment, in the order `usar graph stats` prints them.
pub const GRAPH_REGIONS: [&str; 4] = ["left", "middle", "right", "full"];

/// The mission the graph environment uses unless told otherwise (the thesis's
/// region numbers match Saturn A; see `docs/graph.md`).
pub const DEFAULT_MISSION: &str = "saturn-a";
