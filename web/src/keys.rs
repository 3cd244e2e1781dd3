//! Keyboard → simulator input. Pure, so it is unit-tested natively and in the browser.

use usar_core::grid::{Action, AgentInput, MarkerCommand, MarkerKind};

/// What a key press asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyCommand {
    /// An input for the participant's next step.
    Act(AgentInput),
    /// Move keyboard focus to the chat box.
    FocusChat,
}

/// Maps a `KeyboardEvent.key` value (and the Shift state) to a command.
/// Returns `None` for keys the game does not use.
pub fn map_key(key: &str, shift: bool) -> Option<KeyCommand> {
    let act = |a: Action| Some(KeyCommand::Act(a.into()));
    match key {
        "w" | "W" | "ArrowUp" => {
            if shift {
                act(Action::Forward3)
            } else {
                act(Action::Forward1)
            }
        }
        "a" | "A" | "ArrowLeft" => act(Action::TurnLeft),
        "d" | "D" | "ArrowRight" => act(Action::TurnRight),
        " " | "Spacebar" => act(Action::Toggle),
        "e" | "E" => act(Action::PickUp),
        "Enter" => Some(KeyCommand::FocusChat),
        _ => {
            // Digits 1–8 place a marker (Shift+digit gives symbols on most layouts,
            // so accept those via `code` in the caller; here only the digit itself).
            let mut chars = key.chars();
            let (Some(c), None) = (chars.next(), chars.next()) else {
                return None;
            };
            let d = c.to_digit(10)?;
            let kind = MarkerKind::from_code(d as u8)?;
            Some(KeyCommand::Act(AgentInput {
                action: Action::Still,
                marker: Some(MarkerCommand::Place(kind)),
            }))
        }
    }
}

/// Merges a newly pressed command into the input already queued for the next
/// step: a marker and a movement can share a step; a later movement replaces an
/// earlier one.
pub fn merge(queued: AgentInput, new: AgentInput) -> AgentInput {
    AgentInput {
        action: if new.action == Action::Still {
            queued.action
        } else {
            new.action
        },
        marker: new.marker.or(queued.marker),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn action(key: &str, shift: bool) -> Option<Action> {
        match map_key(key, shift) {
            Some(KeyCommand::Act(i)) => Some(i.action),
            _ => None,
        }
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn movement_keys() {
        assert_eq!(action("w", false), Some(Action::Forward1));
        assert_eq!(action("W", true), Some(Action::Forward3));
        assert_eq!(action("ArrowUp", false), Some(Action::Forward1));
        assert_eq!(action("ArrowUp", true), Some(Action::Forward3));
        assert_eq!(action("a", false), Some(Action::TurnLeft));
        assert_eq!(action("ArrowLeft", false), Some(Action::TurnLeft));
        assert_eq!(action("d", false), Some(Action::TurnRight));
        assert_eq!(action("ArrowRight", false), Some(Action::TurnRight));
        assert_eq!(action(" ", false), Some(Action::Toggle));
        assert_eq!(action("e", false), Some(Action::PickUp));
        assert_eq!(action("E", true), Some(Action::PickUp));
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn markers_chat_and_unused() {
        for d in 1..=8u8 {
            let Some(KeyCommand::Act(i)) = map_key(&d.to_string(), false) else {
                panic!("digit {d}");
            };
            assert_eq!(i.action, Action::Still);
            assert_eq!(
                i.marker,
                Some(MarkerCommand::Place(MarkerKind::from_code(d).unwrap()))
            );
        }
        assert_eq!(map_key("Enter", false), Some(KeyCommand::FocusChat));
        for k in ["0", "9", "x", "Escape", "Shift", "Tab", "F5"] {
            assert_eq!(map_key(k, false), None, "{k}");
        }
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn merging_keeps_marker_and_latest_move() {
        let m = AgentInput {
            action: Action::Still,
            marker: Some(MarkerCommand::Place(MarkerKind::Sos)),
        };
        let q = merge(Action::Forward1.into(), m);
        assert_eq!(q.action, Action::Forward1);
        assert_eq!(q.marker, m.marker);
        let q = merge(q, Action::TurnLeft.into());
        assert_eq!(q.action, Action::TurnLeft);
        assert_eq!(q.marker, m.marker);
    }
}
