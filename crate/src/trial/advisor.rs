//! The advisor seam: software that watches a trial and speaks to people.
//!
//! An [`Advisor`] gets read-only access to the trial after every tick and
//! returns [`Advice`]. It cannot change the simulation: what it gives reaches
//! people (their [`PlayerFrame`](super::PlayerFrame)s), the AI teammates'
//! message board (a [`Directive`], which a planning agent weighs as it would
//! a teammate's request) and the session log. Replay re-simulates from the
//! logged inputs only, so a session replays exactly whatever an advisor (or
//! the floating point of a model inside one) did.

use crate::agents::{Board, MsgKind};
use crate::features::FeatureRow;
use crate::grid::{Event, GridSim, N_AGENTS, VictimState};
use crate::log::{ChatData, INTERVENTION_DURATION_MS, PlayerSpec};
use crate::map::CellIdx;

/// What an advisor sees after a tick.
#[derive(Clone, Copy, Debug)]
pub struct AdvisorContext<'a> {
    /// The whole state (an advisor may know more than any player).
    pub sim: &'a GridSim,
    /// The forecasting features at each window end so far
    /// ([`Trial::feature_windows`](super::Trial::feature_windows)).
    pub windows: &'a [FeatureRow],
    /// The features of the step just taken (`None` during planning).
    pub features: Option<&'a FeatureRow>,
    pub players: &'a [PlayerSpec; N_AGENTS],
    /// The AI teammates' message board (`None` when no seat has a planning
    /// agent): their open requests and what they said this tick.
    pub board: Option<&'a Board>,
    /// The events of the tick.
    pub events: &'a [Event],
    /// The chat of the tick.
    pub chat: &'a [ChatData],
}

/// A structured message an intervention stands for, posted on the AI
/// teammates' board as if `on_behalf` had sent it to `to` (`None`: the
/// team). It is posted without a chat line of its own: the intervention is
/// what people see. People ignore it; a planning agent weighs it as it would
/// the same request from a teammate.
#[derive(Clone, Debug, PartialEq)]
pub struct Directive {
    pub on_behalf: usize,
    pub to: Option<usize>,
    pub kind: MsgKind,
}

/// How long a relayed request stays on the AI teammates' board at most
/// (90 s): long enough to walk across the building, short enough that a
/// request nobody could serve does not keep pulling teammates back.
pub const RELAYED_TTL_STEPS: u32 = 90 * crate::grid::HZ;

impl Directive {
    /// Whether what it asks for still needs doing: an untreated victim is
    /// still there (`Gather`, `NeedMedic`), a stabilized one still waits
    /// (`MoveVictim`), the rubble is still there (`ClearRubble`,
    /// `Trapped`). The trial cancels a relayed request once it does not,
    /// as the player it stands for would have.
    pub fn still_needed(&self, sim: &GridSim) -> bool {
        let victim_in = |c: CellIdx, state: VictimState| {
            sim.victim_at(c)
                .is_some_and(|v| sim.victims()[v as usize].state == state)
        };
        let rubble = |c: CellIdx| sim.rubble().get(c as usize).is_some_and(|&h| h > 0);
        match &self.kind {
            MsgKind::Gather { victim, .. } | MsgKind::NeedMedic { victim, .. } => {
                victim_in(*victim, VictimState::Unstabilized)
            }
            MsgKind::MoveVictim { victim, .. } => victim_in(*victim, VictimState::Stabilized),
            MsgKind::ClearRubble { target, .. } => rubble(*target),
            MsgKind::Trapped { rubble: cells, .. } => cells.iter().any(|&c| rubble(c)),
            _ => true,
        }
    }
}

/// One intervention an advisor gives now, or a candidate it held back.
#[derive(Clone, Debug, PartialEq)]
pub struct Advice {
    /// Seats that receive it.
    pub receivers: Vec<usize>,
    /// The text they are shown.
    pub content: String,
    /// The intervention's kind in the log (`type`).
    pub kind: String,
    /// How long it is shown, in milliseconds.
    pub duration_ms: u32,
    /// Why the advisor gave it (logged, not shown).
    pub explanation: String,
    /// What it asks of the AI teammates (applied only when delivered, and
    /// only to seats a planning agent plays).
    pub directive: Option<Directive>,
    /// `Some(reason)`: held back; logged as `Intervention:Withheld`, shown to
    /// nobody, and its directive is not posted.
    pub withheld: Option<String>,
}

impl Advice {
    /// A plain chat intervention of kind `chat`, shown for the default time.
    pub fn chat(
        receivers: Vec<usize>,
        content: impl Into<String>,
        explanation: impl Into<String>,
    ) -> Advice {
        Advice {
            receivers,
            content: content.into(),
            kind: "chat".to_string(),
            duration_ms: INTERVENTION_DURATION_MS,
            explanation: explanation.into(),
            directive: None,
            withheld: None,
        }
    }
}

/// Software that watches a trial and gives interventions.
pub trait Advisor: std::fmt::Debug + Send {
    /// The advisor's id in the log (`data.advisor`, the prefix of intervention ids).
    fn id(&self) -> &str;

    /// Called after every tick; returns what to say now (usually nothing),
    /// and the candidates it held back.
    fn advise(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Advice>;
}
