//! The guided tutorial of the training mission (`tutorial=on`): short
//! prompts that advance as the player does each thing once (move, turn,
//! find a victim, the role's own action, place a marker, chat), then free
//! practice.
//!
//! Pure Rust, fed the participant's frames, the input they sent and whether
//! they chatted: it reads nothing else, so it teaches from what the player
//! sees.

use usar_core::grid::layout::{OBJECT, object};
use usar_core::grid::{Action, OwnEvent};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// The tutorial's steps, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Step {
    Move,
    Turn,
    FindVictim,
    RoleAction,
    Marker,
    Chat,
    Practice,
}

impl Step {
    pub const ALL: [Step; 7] = [
        Step::Move,
        Step::Turn,
        Step::FindVictim,
        Step::RoleAction,
        Step::Marker,
        Step::Chat,
        Step::Practice,
    ];

    /// The step's name (`#tutorial[data-step]`).
    pub fn name(self) -> &'static str {
        match self {
            Step::Move => "move",
            Step::Turn => "turn",
            Step::FindVictim => "find-victim",
            Step::RoleAction => "role-action",
            Step::Marker => "marker",
            Step::Chat => "chat",
            Step::Practice => "practice",
        }
    }
}

/// Where a player is in the tutorial.
#[derive(Clone, Debug, PartialEq)]
pub struct Tutorial {
    pub role: Role,
    pub step: Step,
    pose: Option<(u32, u8)>,
    mine: Option<usize>,
}

impl Tutorial {
    pub fn new(role: Role) -> Tutorial {
        Tutorial {
            role,
            step: Step::Move,
            pose: None,
            mine: None,
        }
    }

    /// Steps done so far.
    pub fn done(&self) -> usize {
        Step::ALL.iter().position(|&s| s == self.step).unwrap_or(0)
    }

    /// Takes in the next frame `f`, the action the player sent for the step
    /// it shows (`sent`) and whether they chatted since the last frame;
    /// true when the step changed.
    pub fn update(&mut self, f: &PlayerFrame, sent: Option<Action>, chatted: bool) -> bool {
        let pose = (f.cell, f.dir as u8);
        let (_, mine) = f.marker_counts();
        let prev_pose = self.pose.replace(pose).unwrap_or(pose);
        let prev_mine = self.mine.replace(mine).unwrap_or(mine);
        let refused = |a: Action| {
            f.events
                .iter()
                .any(|e| matches!(e, OwnEvent::Refused { action, .. } if *action == a))
        };
        let done = match self.step {
            Step::Move => pose.0 != prev_pose.0,
            Step::Turn => pose.1 != prev_pose.1,
            Step::FindVictim => f.obs.contents.iter().any(|e| e[OBJECT] == object::VICTIM),
            Step::RoleAction => match self.role {
                // Stabilizing a victim, or clearing rubble: Space that did something.
                Role::Medic | Role::Engineer => {
                    sent == Some(Action::Toggle) && !refused(Action::Toggle)
                }
                // Reading a signal plate, or carrying a victim.
                Role::Transporter => {
                    f.carrying.is_some()
                        || f.events
                            .iter()
                            .any(|e| matches!(e, OwnEvent::Signal { .. }))
                }
            },
            Step::Marker => mine > prev_mine,
            Step::Chat => chatted,
            Step::Practice => false,
        };
        if done {
            self.step = Step::ALL[(self.done() + 1).min(Step::ALL.len() - 1)];
        }
        done
    }

    /// The prompt of the current step.
    pub fn prompt(&self) -> String {
        let n = Step::ALL.len() - 1;
        let k = self.done() + 1;
        let text = match self.step {
            Step::Move => "Walk forward with W (or ↑). Hold Shift to go faster.".to_string(),
            Step::Turn => "Turn with A and D (or ← and →). The map on the left turns its arrow with you.".to_string(),
            Step::FindVictim => {
                "Find a victim: explore the rooms until you see a person lying on the floor.".to_string()
            }
            Step::RoleAction => match self.role {
                Role::Medic => "Stand in front of a victim and press Space to stabilize it (a critical one, type C, needs a teammate within 2 m). The line at the bottom says what Space will do.".to_string(),
                Role::Engineer => "Stand in front of rubble (grey blocks) and press Space to clear it, one block a press.".to_string(),
                Role::Transporter => "Walk over a purple signal plate at a door to hear whether victims are in the room (one beep regular, two critical), or pick up a stabilized victim with E.".to_string(),
            },
            Step::Marker => "Place a marker on the floor in front with a digit key 1–8 (H shows which is which). Your teammates see it on their maps.".to_string(),
            Step::Chat => "Press Enter, type a message to your team, and press Enter again.".to_string(),
            Step::Practice => {
                return "Well done. Free practice: rescue victims and bring them to the zone of their letter. Press H for the keys at any time.".to_string()
            }
        };
        format!("{k}/{n}: {text}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::grid::layout::CHANNELS;
    use usar_core::grid::{Dir, MarkerKind, Refusal};

    #[test]
    fn the_steps_advance_in_order_as_the_player_does_each_thing() {
        let mut t = Tutorial::new(Role::Engineer);
        let mut f = PlayerFrame {
            cell: 10,
            ..PlayerFrame::default()
        };
        assert!(!t.update(&f, None, false));
        assert_eq!(t.step, Step::Move);
        assert!(t.prompt().starts_with("1/6"));
        // Turning first does not skip the walking step.
        f.dir = Dir::East;
        assert!(!t.update(&f, Some(Action::TurnRight), false));
        f.cell = 11;
        assert!(t.update(&f, Some(Action::Forward1), false));
        assert_eq!(t.step, Step::Turn);
        f.dir = Dir::South;
        assert!(t.update(&f, Some(Action::TurnRight), false));
        let mut victim = [0u8; CHANNELS];
        victim[OBJECT] = object::VICTIM;
        f.obs.cells = vec![11, 12];
        f.obs.contents = vec![[1, 0, 0, 0, 0, 0], victim];
        assert!(t.update(&f, None, false));
        assert_eq!(t.step, Step::RoleAction);
        // A refused Space does not count.
        f.events = vec![OwnEvent::Refused {
            action: Action::Toggle,
            reason: Refusal::Nothing,
        }];
        assert!(!t.update(&f, Some(Action::Toggle), false));
        f.events.clear();
        assert!(t.update(&f, Some(Action::Toggle), false));
        assert_eq!(t.step, Step::Marker);
        f.obs.markers = vec![(12, 0x10 | MarkerKind::Rubble as u8)];
        assert!(t.update(&f, None, false));
        assert!(t.update(&f, None, true));
        assert_eq!(t.step, Step::Practice);
        assert_eq!(t.done(), 6);
        assert!(!t.update(&f, None, true), "practice is the last step");
    }
}
