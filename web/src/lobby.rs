//! What the hosted-play lobby panel shows, from the server's `Lobby` and
//! `Welcome` messages: one row per seat, the seats the participant may move
//! to, the start note, the quick-chat buttons and chat names. Pure Rust
//! (tested natively); the play page writes it into the DOM as text.

use usar_core::protocol::{QuickChatOption, SeatInfo};
use usar_core::role::Role;

/// Most quick-chat buttons shown (the rest are still typed as commands).
pub const MAX_QUICK_CHAT: usize = 12;

/// One seat of the lobby as a row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SeatRow {
    pub role: Role,
    /// Who sits there: a name, "AI teammate" or "free".
    pub who: String,
    /// `free`, `ai`, `connected` or `disconnected` (`data-state`).
    pub state: &'static str,
    pub ready: bool,
    /// The participant's own seat.
    pub me: bool,
    /// The participant may move here (before the start, a free seat).
    pub can_take: bool,
}

impl SeatRow {
    /// The row's text.
    pub fn text(&self) -> String {
        let mut notes = Vec::new();
        if self.me {
            notes.push("you");
        }
        match self.state {
            "disconnected" => notes.push("disconnected"),
            "ai" if self.who != "AI teammate" => notes.push("played by an AI teammate"),
            _ => {}
        }
        if self.ready {
            notes.push("ready");
        }
        let notes = if notes.is_empty() {
            String::new()
        } else {
            format!(" ({})", notes.join(", "))
        };
        format!("{}: {}{notes}", self.role.name(), self.who)
    }
}

/// The rows of `seats`, for the participant in `me` (if seated); `started`:
/// the mission runs (no seat changes any more).
pub fn rows(seats: &[SeatInfo], me: Option<Role>, started: bool) -> Vec<SeatRow> {
    seats
        .iter()
        .map(|s| {
            // Before the start a seat without a person is free (an AI
            // teammate takes it only if the mission starts that way).
            let state = match (&s.name, s.ai, s.connected) {
                (Some(_), _, true) => "connected",
                (Some(_), true, false) => "ai",
                (Some(_), false, false) => "disconnected",
                (None, true, _) if started => "ai",
                (None, _, _) => "free",
            };
            let who = match &s.name {
                Some(n) => n.clone(),
                None if state == "ai" => "AI teammate".to_string(),
                None => "free".to_string(),
            };
            let mine = me == Some(s.role);
            SeatRow {
                role: s.role,
                who,
                state,
                ready: s.ready,
                me: mine,
                can_take: !started && !mine && s.name.is_none(),
            }
        })
        .collect()
}

/// The line under the seats: how many people are in and what Start does.
pub fn note(seats: &[SeatInfo], started: bool) -> String {
    let people = seats.iter().filter(|s| s.name.is_some()).count();
    let total = seats.len().max(1);
    if started {
        return format!("{people} of {total} seats held by people; AI teammates play the rest.");
    }
    let free = total.saturating_sub(people);
    let ready = seats.iter().filter(|s| s.ready).count();
    match free {
        0 => "Everyone is here: the mission starts.".to_string(),
        1 => format!(
            "{people} of {total} players here ({ready} ready). Start now to play with an AI teammate in the free seat, or wait for one more player."
        ),
        n => format!(
            "{people} of {total} players here ({ready} ready). Start now to play with AI teammates in the {n} free seats, or wait for more players."
        ),
    }
}

/// The quick-chat buttons: (label, command) of each option with a command,
/// in the server's order, at most [`MAX_QUICK_CHAT`]; an option without a
/// label is labelled by its command.
pub fn quick_chat(options: &[QuickChatOption]) -> Vec<(String, String)> {
    options
        .iter()
        .filter(|o| !o.command.trim().is_empty())
        .take(MAX_QUICK_CHAT)
        .map(|o| {
            let label = if o.label.trim().is_empty() {
                o.command.trim()
            } else {
                o.label.trim()
            };
            (label.to_string(), o.command.trim().to_string())
        })
        .collect()
}

/// The chat name of a sender (a participant id): "name (role)" when a seat's
/// name is the id, else the id as it is.
pub fn sender_name(seats: &[SeatInfo], sender: &str) -> String {
    seats
        .iter()
        .find(|s| s.name.as_deref() == Some(sender))
        .map_or_else(
            || sender.to_string(),
            |s| format!("{sender} ({})", s.role.name()),
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seat(role: Role, name: Option<&str>, ai: bool, connected: bool, ready: bool) -> SeatInfo {
        SeatInfo {
            role,
            name: name.map(str::to_string),
            ai,
            connected,
            ready,
        }
    }

    fn lobby() -> Vec<SeatInfo> {
        vec![
            seat(Role::Medic, Some("Ada"), false, true, true),
            seat(Role::Engineer, None, false, false, false),
            seat(Role::Transporter, Some("Cy"), false, false, false),
        ]
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn rows_show_who_sits_where_and_which_seats_are_free() {
        let r = rows(&lobby(), Some(Role::Medic), false);
        assert_eq!(r.len(), 3);
        assert_eq!(r[0].text(), "medic: Ada (you, ready)");
        assert_eq!(
            (r[0].state, r[0].me, r[0].can_take),
            ("connected", true, false)
        );
        assert_eq!(r[1].text(), "engineer: free");
        assert!(r[1].can_take);
        assert_eq!(r[2].text(), "transporter: Cy (disconnected)");
        assert!(!r[2].can_take, "a held seat cannot be taken");
        // A seat an AI teammate would take at the start is still free before it.
        let mut s = lobby();
        s[1].ai = true;
        let r = rows(&s, Some(Role::Medic), false);
        assert_eq!(
            (r[1].state, r[1].text().as_str()),
            ("free", "engineer: free")
        );
        assert!(r[1].can_take);
        // Once the mission runs, nobody moves; a dropped-out seat is the AI's.
        let mut s = lobby();
        s[2].ai = true;
        let r = rows(&s, Some(Role::Medic), true);
        assert!(r.iter().all(|r| !r.can_take));
        assert_eq!(r[2].state, "ai");
        assert_eq!(r[2].text(), "transporter: Cy (played by an AI teammate)");
        s[1].ai = true;
        let r = rows(&s, None, true);
        assert_eq!(r[1].text(), "engineer: AI teammate");
        assert!(!r[0].me);
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn the_note_says_what_start_does() {
        let n = note(&lobby(), false);
        assert!(n.starts_with("2 of 3 players here (1 ready)"), "{n}");
        assert!(n.contains("an AI teammate in the free seat"), "{n}");
        let mut s = lobby();
        s[2].name = None;
        assert!(note(&s, false).contains("the 2 free seats"));
        s[1].name = Some("B".into());
        s[2].name = Some("C".into());
        assert_eq!(note(&s, false), "Everyone is here: the mission starts.");
        assert!(note(&s, true).starts_with("3 of 3 seats"));
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn quick_chat_buttons_and_chat_names() {
        let opt = |c: &str, l: &str| QuickChatOption {
            command: c.into(),
            label: l.into(),
        };
        let opts = vec![
            opt("/medic", "Need a medic"),
            opt("  ", "broken"),
            opt("/rubble", ""),
        ];
        assert_eq!(
            quick_chat(&opts),
            [
                ("Need a medic".to_string(), "/medic".to_string()),
                ("/rubble".to_string(), "/rubble".to_string())
            ]
        );
        let many: Vec<_> = (0..20).map(|i| opt(&format!("/c{i}"), "x")).collect();
        assert_eq!(quick_chat(&many).len(), MAX_QUICK_CHAT);
        assert_eq!(sender_name(&lobby(), "Ada"), "Ada (medic)");
        assert_eq!(sender_name(&lobby(), "engineer"), "engineer");
    }
}
