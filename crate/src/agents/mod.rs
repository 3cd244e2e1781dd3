//! Faux-human planning agents: AI teammates for any role, experts for
//! imitation learning, and the players of the synthetic dataset.
//!
//! An agent sees only its own observation, the shared marker map, its own
//! refusals and signal readings, its role's knowledge and the team's messages
//! (see `view`); it keeps a `belief` per cell and per room, talks through a
//! shared priority queue of structured requests (`comms`), and plans
//! hierarchically: a room-level task chosen by value with softmax exploration,
//! a mask of target cells, A* on the grid with turning costs (`path`), and
//! the simulator's low-level actions (`agent`). Behaviour parameters are in
//! [`AgentParams`]. `docs/agents.md` describes the design and its results.
//!
//! ```
//! use usar_core::agents::{AgentParams, Team};
//! use usar_core::grid::{GridConfig, GridSim};
//! let config = GridConfig { region: "top-left".into(), planning: false,
//!                           mission_steps: Some(40), ..GridConfig::default() };
//! let mut sim = GridSim::new(config, 7).unwrap();
//! let mut team = Team::new(&sim, AgentParams::default());
//! while !sim.done() {
//!     let inputs = team.act(&sim);
//!     sim.step(&inputs);
//! }
//! ```

mod agent;
mod belief;
mod comms;
pub mod learned;
mod params;
mod path;
mod plan_map;
mod quick;
mod team;
mod view;

pub use agent::Task;
pub use comms::{
    Board, BusyReason, ChatLine, Message, MsgId, MsgKind, Request, RoomStatus, priority,
};
pub use params::{AgentParams, ChatHabits, MarkerHabits, Mistakes, ParamsError};
pub use plan_map::PlanMap;
pub use quick::{QUICK_CHAT, QuickChat, QuickChatButton};
pub use team::{RandomTeam, Team};
pub use view::{AgentView, Observer};
