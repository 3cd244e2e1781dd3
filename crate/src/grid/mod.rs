//! The grid simulator: the team's fine-grained world on 1 m cells (the thesis's
//! micromanagement environment, chapter 5).

pub mod ascii;
pub mod config;
pub mod event;
pub mod geom;
pub mod obs;
pub mod sim;
pub mod visibility;

pub use config::{Features, GridConfig, Randomization, Role};
pub use event::{Action, AgentInput, Event, EventKind, MarkerCommand, MarkerKind, Phase, Refusal};
pub use obs::{CompactObs, DenseObs, OwnEvent};
pub use sim::{GridSim, N_AGENTS, StepOutcome, VictimState};

#[cfg(test)]
mod tests;
