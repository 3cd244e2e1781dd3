//! The advisor seam: software that watches a trial and speaks to people.
//!
//! An [`Advisor`] gets read-only access to the trial after every tick and
//! returns [`Advice`]. It cannot change the simulation: what it gives reaches
//! people (their [`PlayerFrame`](super::PlayerFrame)s) and the session log,
//! and replay re-simulates from the logged inputs only, so a session replays
//! exactly whatever an advisor (or the floating point of a model inside one)
//! did.

use crate::features::FeatureRow;
use crate::grid::{Event, GridSim, N_AGENTS};
use crate::log::{ChatData, PlayerSpec};

/// What an advisor sees after a tick.
#[derive(Clone, Copy, Debug)]
pub struct AdvisorContext<'a> {
    /// The whole state (an advisor may know more than any player).
    pub sim: &'a GridSim,
    /// The forecasting features at each window end so far
    /// ([`Trial::feature_windows`](super::Trial::feature_windows)).
    pub windows: &'a [FeatureRow],
    pub players: &'a [PlayerSpec; N_AGENTS],
    /// The events of the tick.
    pub events: &'a [Event],
    /// The chat of the tick.
    pub chat: &'a [ChatData],
}

/// One intervention an advisor gives now.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Advice {
    /// Seats that receive it.
    pub receivers: Vec<usize>,
    /// The text they are shown.
    pub content: String,
    /// Why the advisor gave it (logged, not shown).
    pub explanation: String,
}

/// Software that watches a trial and gives interventions.
pub trait Advisor: std::fmt::Debug + Send {
    /// The advisor's id in the log (`data.advisor`, the prefix of intervention ids).
    fn id(&self) -> &str;

    /// Called after every tick; returns what to say now (usually nothing).
    fn advise(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Advice>;
}
