//! Actions that agents take and events that the simulator reports.

use crate::map::{CellIdx, VictimType};
use serde::{Deserialize, Serialize};

/// The actions of the grid simulator, the same for every role.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Action {
    #[default]
    Still = 0,
    #[serde(rename = "forward_1")]
    Forward1 = 1,
    #[serde(rename = "forward_2")]
    Forward2 = 2,
    #[serde(rename = "forward_3")]
    Forward3 = 3,
    TurnLeft = 4,
    TurnRight = 5,
    /// Act on the facing cell; what it does depends on the role and on what is there.
    Toggle = 6,
    /// Pick up the facing victim, or put the carried victim down in front.
    PickUp = 7,
    /// (config `allow_swap`) Carrying, trade places with the movable victim in
    /// front; with `allow_hand_over`, facing a teammate, hand the carried
    /// victim over (or exchange carried victims).
    Swap = 8,
    /// (config `allow_forced_drop`) Put the carried victim down in the facing
    /// evacuation zone whatever its type; it does not score.
    ForcedDrop = 9,
}

impl Action {
    pub const ALL: [Action; 10] = [
        Action::Still,
        Action::Forward1,
        Action::Forward2,
        Action::Forward3,
        Action::TurnLeft,
        Action::TurnRight,
        Action::Toggle,
        Action::PickUp,
        Action::Swap,
        Action::ForcedDrop,
    ];
    /// The eight actions available without optional flags.
    pub const BASIC: [Action; 8] = [
        Action::Still,
        Action::Forward1,
        Action::Forward2,
        Action::Forward3,
        Action::TurnLeft,
        Action::TurnRight,
        Action::Toggle,
        Action::PickUp,
    ];

    pub fn from_index(i: u8) -> Option<Action> {
        Action::ALL.get(i as usize).copied()
    }

    /// The action's name in logs and configs (its serde name).
    pub fn name(self) -> &'static str {
        match self {
            Action::Still => "still",
            Action::Forward1 => "forward_1",
            Action::Forward2 => "forward_2",
            Action::Forward3 => "forward_3",
            Action::TurnLeft => "turn_left",
            Action::TurnRight => "turn_right",
            Action::Toggle => "toggle",
            Action::PickUp => "pick_up",
            Action::Swap => "swap",
            Action::ForcedDrop => "forced_drop",
        }
    }
}

#[cfg(test)]
mod action_tests {
    use super::Action;

    #[test]
    fn names_are_the_serde_names() {
        for a in Action::ALL {
            assert_eq!(serde_json::to_value(a).unwrap(), a.name(), "{a:?}");
        }
    }
}

/// The eight marker blocks of Study 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum MarkerKind {
    Abrasion = 1,
    BoneDamage = 2,
    NoVictim = 3,
    RegularVictim = 4,
    CriticalVictim = 5,
    Rubble = 6,
    Threat = 7,
    Sos = 8,
}

impl MarkerKind {
    pub const ALL: [MarkerKind; 8] = [
        MarkerKind::Abrasion,
        MarkerKind::BoneDamage,
        MarkerKind::NoVictim,
        MarkerKind::RegularVictim,
        MarkerKind::CriticalVictim,
        MarkerKind::Rubble,
        MarkerKind::Threat,
        MarkerKind::Sos,
    ];

    pub fn from_code(c: u8) -> Option<MarkerKind> {
        MarkerKind::ALL.get((c as usize).wrapping_sub(1)).copied()
    }

    /// The testbed's block name suffix (`{colour}_{name}`).
    pub fn testbed_name(self) -> &'static str {
        match self {
            MarkerKind::Abrasion => "abrasion",
            MarkerKind::BoneDamage => "bonedamage",
            MarkerKind::NoVictim => "novictim",
            MarkerKind::RegularVictim => "regularvictim",
            MarkerKind::CriticalVictim => "criticalvictim",
            MarkerKind::Rubble => "rubble",
            MarkerKind::Threat => "threat",
            MarkerKind::Sos => "sos",
        }
    }
}

/// A marker command that goes with an action in the same step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerCommand {
    /// Place a marker on the facing cell (replacing any marker there).
    Place(MarkerKind),
    /// Remove the marker on the facing cell.
    Remove,
}

/// What one agent does in one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct AgentInput {
    pub action: Action,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker: Option<MarkerCommand>,
}

impl From<Action> for AgentInput {
    fn from(action: Action) -> Self {
        AgentInput {
            action,
            marker: None,
        }
    }
}

/// What a signal plate reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalResult {
    NoVictim,
    RegularVictim,
    CriticalVictim,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Planning,
    Mission,
    Ended,
}

/// Why an action did nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Refusal {
    /// This role cannot act on what it faces.
    WrongRole,
    /// A critical victim needs a second player within the critical radius.
    NeedsTeammate,
    /// The carried victim's type does not match the evacuation zone.
    WrongZone,
    /// Nothing to act on, or no room to put a victim.
    Nothing,
    /// The action is not allowed now (planning stage, or disabled by config).
    NotAllowed,
}

/// Something that happened, with the step, the acting agent and the cell.
/// `step` is the number of the step during which it happened (the first step
/// of an episode is 1), the same for every event of one `GridSim::step` call.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub step: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agent: Option<u8>,
    pub cell: CellIdx,
    #[serde(flatten)]
    pub kind: EventKind,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventKind {
    PhaseChanged {
        phase: Phase,
    },
    RubbleCleared {
        remaining: u8,
    },
    TriageProgress {
        victim: u16,
        toggles: u32,
    },
    VictimStabilized {
        victim: u16,
        victim_type: VictimType,
    },
    VictimPickedUp {
        victim: u16,
        victim_type: VictimType,
        stabilized: bool,
    },
    VictimDropped {
        victim: u16,
        victim_type: VictimType,
        stabilized: bool,
    },
    VictimEvacuated {
        victim: u16,
        victim_type: VictimType,
        zone: u8,
        success: bool,
        points: u32,
    },
    VictimHandedOver {
        victim: u16,
        to: u8,
    },
    /// A carrier traded places with a lying victim (`swap`); the event's cell
    /// is where the victim now lies (the carrier's old cell).
    VictimSwapped {
        victim: u16,
        victim_type: VictimType,
        stabilized: bool,
    },
    MarkerPlaced {
        marker: MarkerKind,
    },
    MarkerRemoved {
        marker: MarkerKind,
        placer: u8,
    },
    Collapse {
        plate: u16,
        cells: u16,
    },
    Signal {
        plate: u16,
        result: SignalResult,
    },
    RubbleFell {
        cells: u16,
    },
    BlackoutStarted,
    BlackoutEnded,
    Refused {
        action: Action,
        reason: Refusal,
    },
}
