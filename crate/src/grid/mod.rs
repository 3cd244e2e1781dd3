//! The grid simulator: the team's fine-grained world on 1 m cells (the thesis's
//! micromanagement environment, chapter 5).

//!
//! Every public item is re-exported here, so `usar_core::grid::X` is its one
//! path: [`GridSim`] (module `sim`: the dynamics and rules), [`GridConfig`]
//! (`config`), the actions and typed events (`event`), headings (`geom`), the
//! 51° field of view with occlusion (`visibility`), and the compact and dense
//! observations (`obs`), whose channel layout is the namespace [`layout`].
//! [`ascii`] builds small text maps for tests.

pub mod ascii;
mod config;
mod event;
mod geom;
mod obs;
mod placement;
mod sim;
mod visibility;

pub use config::{Collaboration, ConfigError, Features, GridConfig, Randomization};
pub use event::{
    Action, AgentInput, Event, EventKind, MarkerCommand, MarkerKind, Phase, Refusal, SignalResult,
};
pub use geom::Dir;
pub use obs::{CompactObs, DenseObs, OwnEvent, encode_cell, own_events, victim_code};
pub use sim::{AgentStatus, GridSim, HZ, N_AGENTS, StepOutcome, VictimState, VictimStatus};
pub use visibility::{
    DEFAULT_CACHE_LIMIT, DEFAULT_HALF_ANGLE_DEG, DEFAULT_RANGE, FovParams, Visibility,
};

/// The channel layout of an observed cell (`[u8; CHANNELS]`, the thesis's
/// (ROW, COL, 6)): which channel holds what, and the object codes of
/// channel `OBJECT`. The table is in the documentation of [`CompactObs`]'s
/// module, `grid/obs.rs`.
pub mod layout {
    pub use super::obs::{
        AGENT, CARRIED, CHANNEL_MAX, CHANNELS, DIR, MARKER, OBJECT, STATE, object,
    };
}

#[cfg(test)]
mod tests;
