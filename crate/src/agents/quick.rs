//! Quick chat: the few requests a person sends with one button or a slash
//! command ("/medic", "/rubble M3", …), and what each one tells the AI
//! teammates.
//!
//! [`QuickChat::parse`] reads a slash command or a quick chat's canonical
//! text ([`QuickChat::text`], what the log and every teammate see); anything
//! else is free chat. [`Team::quick_chat`](super::Team::quick_chat) turns a
//! request into the structured messages the agents act on, placed where the
//! sender is or where it put its marker: only what the sender itself knows
//! (its pose, its own observation, its own markers) goes into them.

use super::comms::{MsgKind, Request};
use super::plan_map::PlanMap;
use crate::grid::layout::{OBJECT, STATE, object};
use crate::grid::{CompactObs, Dir, MarkerKind};
use crate::map::{AreaIdx, CellIdx, NO_AREA, VictimType};
use crate::role::Role;
use serde::{Deserialize, Serialize};

/// One quick-chat request a page offers as a button and a slash command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QuickChatButton {
    pub command: &'static str,
    pub label: &'static str,
}

/// The buttons, in the order a page shows them. `command` starts with '/'.
pub const QUICK_CHAT: &[QuickChatButton] = &[
    QuickChatButton {
        command: "/medic",
        label: "Need medic",
    },
    QuickChatButton {
        command: "/critical",
        label: "Critical victim, need help",
    },
    QuickChatButton {
        command: "/carrier",
        label: "Need a carrier",
    },
    QuickChatButton {
        command: "/engineer",
        label: "Rubble, need engineer",
    },
    QuickChatButton {
        command: "/rubble",
        label: "Clearing rubble here",
    },
    QuickChatButton {
        command: "/trapped",
        label: "I'm trapped",
    },
    QuickChatButton {
        command: "/evacuating",
        label: "Evacuating",
    },
    QuickChatButton {
        command: "/omw",
        label: "On my way",
    },
];

/// A parsed quick-chat request.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum QuickChat {
    /// `/medic`: medic, come to the victim at my marker (or where I stand).
    NeedMedic,
    /// `/critical`: a critical victim at my marker needs a second player
    /// (sent by the medic) or the medic (sent by anyone else, who stays by it).
    CriticalHere,
    /// `/carrier`: a stabilized victim at my marker waits for a carrier.
    NeedCarrier,
    /// `/engineer`: rubble here (my rubble marker, or in front of me), engineer please clear it.
    NeedEngineer,
    /// `/rubble [ROOM]`: I am going to clear rubble in ROOM (`None`: where I am).
    ClearingRubble { room: Option<String> },
    /// `/trapped`: I am trapped behind rubble, need the engineer.
    Trapped,
    /// `/evacuating`: I am carrying a victim to a zone.
    Evacuating,
    /// `/omw`: on my way (takes the newest open request I can serve).
    OnMyWay,
}

impl QuickChat {
    /// A slash command ("/medic", "/rubble M3", ...) or a quick-chat's canonical
    /// text (what `text()` returns) → the request; anything else → None.
    /// Case and surrounding blanks do not matter; a room must be an area of
    /// the building (`M3`, `H1A`, …), else the command is not understood.
    pub fn parse(text: &str) -> Option<QuickChat> {
        let norm = normalize(text);
        if let Some(cmd) = norm.strip_prefix('/') {
            let mut words = cmd.split(' ');
            let head = words.next()?;
            let args: Vec<&str> = words.collect();
            let bare = |q: QuickChat| args.is_empty().then_some(q);
            return match head {
                "medic" => bare(QuickChat::NeedMedic),
                "critical" => bare(QuickChat::CriticalHere),
                "carrier" => bare(QuickChat::NeedCarrier),
                "engineer" => bare(QuickChat::NeedEngineer),
                "trapped" => bare(QuickChat::Trapped),
                "evacuating" | "evac" => bare(QuickChat::Evacuating),
                "omw" | "ok" => bare(QuickChat::OnMyWay),
                "rubble" => match args.as_slice() {
                    [] => Some(QuickChat::ClearingRubble { room: None }),
                    [room] => Some(QuickChat::ClearingRubble {
                        room: Some(area_id(room)?),
                    }),
                    _ => None,
                },
                _ => None,
            };
        }
        if let Some(room) = norm.strip_prefix("going to clear rubble in ") {
            return Some(QuickChat::ClearingRubble {
                room: Some(area_id(room)?),
            });
        }
        let fixed = [
            QuickChat::NeedMedic,
            QuickChat::CriticalHere,
            QuickChat::NeedCarrier,
            QuickChat::NeedEngineer,
            QuickChat::ClearingRubble { room: None },
            QuickChat::Trapped,
            QuickChat::Evacuating,
            QuickChat::OnMyWay,
        ];
        fixed.into_iter().find(|q| normalize(&q.text()) == norm)
    }

    /// The canonical chat text, as the log and every teammate see it
    /// (e.g. "need medic at my marker", "going to clear rubble in M3", "evacuating").
    pub fn text(&self) -> String {
        match self {
            QuickChat::NeedMedic => "need medic at my marker".to_string(),
            QuickChat::CriticalHere => "critical victim at my marker, need help".to_string(),
            QuickChat::NeedCarrier => "stabilized victim at my marker, need a carrier".to_string(),
            QuickChat::NeedEngineer => "rubble here, need engineer".to_string(),
            QuickChat::ClearingRubble { room: Some(r) } => format!("going to clear rubble in {r}"),
            QuickChat::ClearingRubble { room: None } => "going to clear rubble here".to_string(),
            QuickChat::Trapped => "I'm trapped, need the engineer".to_string(),
            QuickChat::Evacuating => "evacuating".to_string(),
            QuickChat::OnMyWay => "on my way".to_string(),
        }
    }

    /// The slash command of the request (`/rubble M3`).
    pub fn command(&self) -> String {
        match self {
            QuickChat::NeedMedic => "/medic".to_string(),
            QuickChat::CriticalHere => "/critical".to_string(),
            QuickChat::NeedCarrier => "/carrier".to_string(),
            QuickChat::NeedEngineer => "/engineer".to_string(),
            QuickChat::ClearingRubble { room: Some(r) } => format!("/rubble {r}"),
            QuickChat::ClearingRubble { room: None } => "/rubble".to_string(),
            QuickChat::Trapped => "/trapped".to_string(),
            QuickChat::Evacuating => "/evacuating".to_string(),
            QuickChat::OnMyWay => "/omw".to_string(),
        }
    }
}

/// Lower case, single blanks, no trailing full stop or exclamation mark.
fn normalize(text: &str) -> String {
    let words: Vec<&str> = text.split_whitespace().collect();
    let mut s = words.join(" ").to_lowercase();
    while s.ends_with(['.', '!']) {
        s.pop();
    }
    s
}

/// The building's spelling of an area id, whatever the case.
fn area_id(name: &str) -> Option<String> {
    crate::catalog::Catalog::shared()
        .building
        .areas
        .iter()
        .find(|a| a.id.eq_ignore_ascii_case(name))
        .map(|a| a.id.clone())
}

/// What the sender of a quick chat knows, to place its request.
#[derive(Debug)]
pub(crate) struct Sender<'a> {
    pub(crate) seat: usize,
    pub(crate) role: Role,
    pub(crate) cell: CellIdx,
    pub(crate) dir: Dir,
    /// The sender's own observation.
    pub(crate) obs: &'a CompactObs,
    /// Markers the sender placed (cell, kind), in placement order.
    pub(crate) markers: Vec<(CellIdx, MarkerKind)>,
    /// The team's open requests.
    pub(crate) requests: &'a [Request],
}

/// How far (Manhattan) a marker may be from its placer to count as "my marker".
const MY_MARKER: u32 = 8;

impl Sender<'_> {
    /// The nearest of the sender's markers of one of `kinds` within [`MY_MARKER`].
    fn my_marker(&self, plan: &PlanMap, kinds: &[MarkerKind]) -> Option<(CellIdx, MarkerKind)> {
        self.markers
            .iter()
            .rev()
            .filter(|(c, k)| kinds.contains(k) && plan.manhattan(*c, self.cell) <= MY_MARKER)
            .min_by_key(|(c, _)| plan.manhattan(*c, self.cell))
            .copied()
    }

    /// The nearest cell the sender sees whose contents pass `pick`.
    fn nearest_seen(&self, plan: &PlanMap, pick: impl Fn([u8; 6]) -> bool) -> Option<CellIdx> {
        self.obs
            .cells
            .iter()
            .zip(&self.obs.contents)
            .filter(|(c, e)| **c != self.cell && pick(**e))
            .min_by_key(|(c, _)| (plan.manhattan(**c, self.cell), **c))
            .map(|(c, _)| *c)
    }

    fn seen(&self, c: CellIdx) -> Option<[u8; 6]> {
        let k = self.obs.cells.iter().position(|&x| x == c)?;
        Some(self.obs.contents[k])
    }

    /// The victim the sender means: its victim marker, the victim it faces,
    /// or the nearest one it sees (`stabilized`: which kind), else its cell.
    fn victim(&self, plan: &PlanMap, kinds: &[MarkerKind], stabilized: bool) -> CellIdx {
        if let Some((c, _)) = self.my_marker(plan, kinds) {
            return c;
        }
        let wanted =
            |e: [u8; 6]| e[OBJECT] == object::VICTIM && is_stabilized(e[STATE]) == stabilized;
        if let Some(f) = plan.step(self.cell, self.dir)
            && self.seen(f).is_some_and(wanted)
        {
            return f;
        }
        self.nearest_seen(plan, wanted).unwrap_or(self.cell)
    }

    fn room(&self, plan: &PlanMap, c: CellIdx) -> AreaIdx {
        plan.room_near(c).unwrap_or(plan.area[c as usize])
    }

    /// The messages a quick chat stands for, and the request as resolved
    /// for the sender (a room it left out filled in).
    pub(crate) fn messages(&self, plan: &PlanMap, q: &QuickChat) -> (QuickChat, Vec<MsgKind>) {
        use MarkerKind as K;
        const VICTIM_MARKS: [MarkerKind; 4] = [
            K::CriticalVictim,
            K::RegularVictim,
            K::Abrasion,
            K::BoneDamage,
        ];
        let mut out = Vec::new();
        let mut resolved = q.clone();
        match q {
            QuickChat::NeedMedic => {
                let victim = self.victim(plan, &VICTIM_MARKS, false);
                let critical = self.my_marker(plan, &VICTIM_MARKS).map(|(_, k)| k)
                    == Some(K::CriticalVictim)
                    || self
                        .seen(victim)
                        .is_some_and(|e| e[OBJECT] == object::VICTIM && e[STATE] == 3);
                let room = self.room(plan, victim);
                out.push(MsgKind::NeedMedic {
                    victim,
                    room,
                    critical,
                });
            }
            QuickChat::CriticalHere => {
                let victim = self.victim(plan, &[K::CriticalVictim], false);
                let room = self.room(plan, victim);
                out.push(if self.role == Role::Medic {
                    MsgKind::Gather { victim, room }
                } else {
                    MsgKind::NeedMedic {
                        victim,
                        room,
                        critical: true,
                    }
                });
            }
            QuickChat::NeedCarrier => {
                let victim = self.victim(plan, &VICTIM_MARKS, true);
                let victim_type = match self.my_marker(plan, &VICTIM_MARKS) {
                    Some((c, K::Abrasion)) if c == victim => Some(VictimType::A),
                    Some((c, K::BoneDamage)) if c == victim => Some(VictimType::B),
                    Some((c, K::CriticalVictim)) if c == victim => Some(VictimType::C),
                    _ => match self.seen(victim).map(|e| e[STATE]) {
                        Some(4) => Some(VictimType::A),
                        Some(5) => Some(VictimType::B),
                        Some(6) => Some(VictimType::C),
                        _ => None,
                    },
                };
                let room = self.room(plan, victim);
                out.push(MsgKind::MoveVictim {
                    victim,
                    room,
                    victim_type,
                });
            }
            QuickChat::NeedEngineer => {
                let rubble = |e: [u8; 6]| e[OBJECT] == object::RUBBLE;
                let target = self
                    .my_marker(plan, &[K::Rubble])
                    .map(|(c, _)| c)
                    .or_else(|| {
                        plan.step(self.cell, self.dir)
                            .filter(|&f| self.seen(f).is_some_and(rubble))
                    })
                    .or_else(|| self.nearest_seen(plan, rubble))
                    .unwrap_or(self.cell);
                let room = self.room(plan, target);
                out.push(MsgKind::ClearRubble {
                    target,
                    room,
                    value: 20,
                });
            }
            QuickChat::ClearingRubble { room } => {
                let area = match room {
                    Some(name) => plan.area_ids.iter().position(|id| id == name),
                    None => Some(self.room(plan, self.cell) as usize),
                };
                if let Some(a) = area.filter(|&a| a != NO_AREA as usize) {
                    resolved = QuickChat::ClearingRubble {
                        room: Some(plan.area_ids[a].clone()),
                    };
                    out.push(MsgKind::Clearing { room: a as AreaIdx });
                }
            }
            QuickChat::Trapped => {
                let mut rubble: Vec<CellIdx> = self
                    .obs
                    .cells
                    .iter()
                    .zip(&self.obs.contents)
                    .filter(|(c, e)| {
                        e[OBJECT] == object::RUBBLE && plan.manhattan(**c, self.cell) <= 6
                    })
                    .map(|(c, _)| *c)
                    .collect();
                rubble.sort_by_key(|&c| (plan.manhattan(c, self.cell), c));
                rubble.truncate(12);
                out.push(MsgKind::Trapped {
                    cell: self.cell,
                    room: plan.area[self.cell as usize],
                    value: 40,
                    rubble,
                });
            }
            QuickChat::Evacuating => out.push(MsgKind::Evacuating),
            QuickChat::OnMyWay => {
                let serves = |k: &MsgKind| match k {
                    MsgKind::Gather { .. } => self.role != Role::Medic,
                    MsgKind::NeedMedic { .. } => self.role == Role::Medic,
                    MsgKind::ClearRubble { .. } | MsgKind::Trapped { .. } => {
                        self.role == Role::Engineer
                    }
                    MsgKind::MoveVictim { .. } => true,
                    _ => false,
                };
                if let Some(r) = self
                    .requests
                    .iter()
                    .filter(|r| {
                        r.msg.from as usize != self.seat
                            && r.claimed_by.is_none()
                            && serves(&r.msg.kind)
                    })
                    .max_by_key(|r| r.msg.id)
                {
                    out.push(MsgKind::Accept { request: r.msg.id });
                }
            }
        }
        (resolved, out)
    }
}

/// Is a victim code of the observation (channel `STATE`) a stabilized victim?
fn is_stabilized(code: u8) -> bool {
    matches!(code, 4..=6) || code > 7
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn every_button_parses_and_its_text_parses_back() {
        for b in QUICK_CHAT {
            assert!(b.command.starts_with('/'), "{b:?}");
            let q = QuickChat::parse(b.command).unwrap_or_else(|| panic!("{b:?}"));
            assert_eq!(q.command(), b.command);
            assert_eq!(QuickChat::parse(&q.text()), Some(q.clone()), "{q:?}");
            assert_eq!(QuickChat::parse(&q.command()), Some(q.clone()));
        }
        // Every variant is offered as a button.
        let offered: Vec<QuickChat> = QUICK_CHAT
            .iter()
            .filter_map(|b| QuickChat::parse(b.command))
            .collect();
        assert_eq!(offered.len(), QUICK_CHAT.len());
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn rooms_are_the_buildings_area_ids_in_any_case() {
        let m3 = QuickChat::ClearingRubble {
            room: Some("M3".to_string()),
        };
        assert_eq!(QuickChat::parse("/rubble M3"), Some(m3.clone()));
        assert_eq!(QuickChat::parse("  /RUBBLE   m3 "), Some(m3.clone()));
        assert_eq!(m3.text(), "going to clear rubble in M3");
        assert_eq!(QuickChat::parse("Going to clear rubble in m3."), Some(m3));
        let h1a = QuickChat::parse("/rubble h1a").unwrap();
        assert_eq!(h1a.text(), "going to clear rubble in H1A");
        assert_eq!(QuickChat::parse("/rubble Z99"), None, "no such room");
        assert_eq!(QuickChat::parse("going to clear rubble in Z99"), None);
        assert_eq!(QuickChat::parse("/rubble M3 M4"), None);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn free_chat_is_not_a_quick_chat() {
        assert_eq!(
            QuickChat::parse("NEED MEDIC AT MY MARKER!"),
            Some(QuickChat::NeedMedic)
        );
        assert_eq!(QuickChat::parse("On my way"), Some(QuickChat::OnMyWay));
        assert_eq!(QuickChat::parse("/omw"), Some(QuickChat::OnMyWay));
        assert_eq!(QuickChat::parse("/evac"), Some(QuickChat::Evacuating));
        for text in [
            "",
            "/",
            "/medic please",
            "/dance",
            "medic",
            "need medic at my marker in M3",
            "I'll check C3",
        ] {
            assert_eq!(QuickChat::parse(text), None, "{text:?}");
        }
    }
}
