//! What one participant may know at one tick.

use crate::grid::{CompactObs, Dir, OwnEvent, Phase};
use crate::log::{ChatData, InterventionData, VictimCounts};
use crate::map::CellIdx;
use crate::role::Role;
use serde::{Deserialize, Serialize};

/// Everything a participant's page is given at one tick, and nothing more:
/// their own observation and pose, their own events, the shared marker map
/// (hidden during a blackout), the chat and interventions addressed to them,
/// and what every player sees on the HUD (score, phase, mission clock).
///
/// Pages draw only from frames (plus what they remember of earlier frames),
/// so a page fed by a server and a page running its own [`Trial`](super::Trial)
/// share their drawing code, and what a participant may see is a type, not
/// a convention. The building plan itself is public (`catalog`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlayerFrame {
    /// The participant's seat (agent index) and role.
    pub seat: u8,
    pub role: Role,
    /// Steps taken.
    pub step: u32,
    pub phase: Phase,
    pub planning_steps: u32,
    pub total_steps: u32,
    /// Team score (M1), shown to everyone.
    pub score: u32,
    /// Victims the team has evacuated, per type (shown at the end).
    pub evacuated: VictimCounts,
    pub blackout: bool,
    pub cell: CellIdx,
    pub dir: Dir,
    /// What the participant carries, as a victim code their role may know
    /// (`grid::obs::victim_code`).
    pub carrying: Option<u8>,
    /// The participant's own observation; its `markers` are the shared map.
    pub obs: CompactObs,
    /// The participant's refusals, collapses and signal readings of the last step.
    pub events: Vec<OwnEvent>,
    /// Chat of the last tick they may read (to everyone, to them, or their own).
    pub chat: Vec<ChatData>,
    /// Interventions of the last tick addressed to them.
    pub interventions: Vec<InterventionData>,
}

impl Default for PlayerFrame {
    fn default() -> PlayerFrame {
        PlayerFrame {
            seat: 0,
            role: Role::Medic,
            step: 0,
            phase: Phase::Planning,
            planning_steps: 0,
            total_steps: 0,
            score: 0,
            evacuated: VictimCounts::default(),
            blackout: false,
            cell: 0,
            dir: Dir::North,
            carrying: None,
            obs: CompactObs::default(),
            events: Vec::new(),
            chat: Vec::new(),
            interventions: Vec::new(),
        }
    }
}

impl PlayerFrame {
    /// Steps left in the current stage (planning, then the mission).
    pub fn stage_steps_left(&self) -> u32 {
        match self.phase {
            Phase::Planning => self.planning_steps.saturating_sub(self.step),
            _ => self.total_steps.saturating_sub(self.step),
        }
    }

    /// Markers on the shared map, and how many of them `seat` placed.
    pub fn marker_counts(&self) -> (usize, usize) {
        let mine = self
            .obs
            .markers
            .iter()
            .filter(|&&(_, code)| code >> 4 == self.seat + 1)
            .count();
        (self.obs.markers.len(), mine)
    }
}
