//! Team communication: structured messages, their chat text, and the shared
//! priority queue of open requests.
//!
//! Every message an agent sends is also a chat line (what a human teammate or
//! the session log sees). Messages posted during a step are delivered to
//! everyone at the start of the next step, so the order in which agents act
//! within a step cannot favour anyone.

use super::plan_map::PlanMap;
use crate::map::{AreaIdx, CellIdx, VictimType};
use serde::{Deserialize, Serialize};

pub type MsgId = u32;

/// What a signal plate or a search says about a room.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoomStatus {
    /// Searched, nothing left to do.
    Clear,
    /// Holds unstabilized regular victims (no critical one).
    Regular,
    /// Holds an unstabilized critical victim.
    Critical,
}

/// The content of a message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MsgKind {
    // ----- requests (enter the shared queue) -----
    /// Critical victim: a second player must come within the critical radius.
    Gather { victim: CellIdx, room: AreaIdx },
    /// Rubble keeps the sender from reaching `target`; engineer, clear the way.
    /// `value`: the points the sender thinks are at stake.
    ClearRubble {
        target: CellIdx,
        room: AreaIdx,
        value: u32,
    },
    /// A stabilized victim waits for a carrier.
    MoveVictim {
        victim: CellIdx,
        room: AreaIdx,
        victim_type: Option<VictimType>,
    },
    /// What type was the victim that lay at `victim`?
    QueryVictimType { victim: CellIdx, room: AreaIdx },
    /// The sender is trapped behind rubble (`value`: points at stake;
    /// `rubble`: the rubble cells it sees closing it in).
    Trapped {
        cell: CellIdx,
        room: AreaIdx,
        value: u32,
        rubble: Vec<CellIdx>,
    },
    /// Stand in the doorway `door` of `room` while the sender is inside
    /// (a collapse cannot fill a cell someone stands on).
    HoldDoor { room: AreaIdx, door: CellIdx },
    /// Medic, come to the victim on `victim` (the sender's marker or where
    /// it stands); `critical`: the sender says it is critical (and stays as
    /// the second player).
    NeedMedic {
        victim: CellIdx,
        room: AreaIdx,
        critical: bool,
    },
    // ----- responses -----
    /// The sender takes the request.
    Accept { request: MsgId },
    /// The sender will not take the request.
    Decline { request: MsgId },
    /// The request is fulfilled.
    Done { request: MsgId },
    /// The request no longer stands.
    Cancel { request: MsgId },
    /// The sender is in place for a [`MsgKind::Gather`] request.
    Arrived { request: MsgId },
    /// Answer to a [`MsgKind::QueryVictimType`].
    VictimType {
        request: MsgId,
        victim: CellIdx,
        victim_type: VictimType,
    },
    /// The sender stands in the doorway of a [`MsgKind::HoldDoor`] request.
    Holding { request: MsgId },
    /// The sender cannot take the request now, and why (the request stays open).
    Busy { request: MsgId, reason: BusyReason },
    // ----- information -----
    /// A victim seen (type when the sender knows it).
    VictimFound {
        victim: CellIdx,
        room: AreaIdx,
        victim_type: Option<VictimType>,
        critical: bool,
    },
    /// What the sender knows about a room.
    Room { room: AreaIdx, status: RoomStatus },
    /// A threat plate the sender stepped on.
    ThreatPlate { cell: CellIdx, room: AreaIdx },
    /// The sender is going to search a room.
    Heading { room: AreaIdx },
    /// Rooms with threat plates (the engineer's map shows them).
    ThreatRooms { rooms: Vec<AreaIdx> },
    /// The sender (the engineer) is going to clear rubble in a room.
    Clearing { room: AreaIdx },
    /// The sender carries a victim to an evacuation zone.
    Evacuating,
    /// Planning-stage talk, and a person's free chat.
    Plan { text: String },
}

/// Why a teammate cannot take a request now ([`MsgKind::Busy`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BusyReason {
    Carrying,
    Trapped,
    Triaging,
    Clearing,
    Helping,
    /// Another task is worth more now.
    Other,
}

/// Priority class of a request (lower is more urgent).
pub fn priority(kind: &MsgKind) -> Option<u8> {
    match kind {
        MsgKind::Trapped { .. } => Some(0),
        MsgKind::Gather { .. } | MsgKind::NeedMedic { .. } | MsgKind::HoldDoor { .. } => Some(1),
        MsgKind::ClearRubble { .. } => Some(2),
        MsgKind::MoveVictim { .. } => Some(3),
        MsgKind::QueryVictimType { .. } => Some(4),
        _ => None,
    }
}

/// A message as heard by the team.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Message {
    pub id: MsgId,
    /// Step at which it was sent (delivered at the next one).
    pub step: u32,
    pub from: u8,
    /// Addressee (`None`: the whole team).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub to: Option<u8>,
    #[serde(flatten)]
    pub kind: MsgKind,
}

/// An open request in the shared queue.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub msg: Message,
    pub priority: u8,
    /// The teammate who accepted it, and when.
    pub claimed_by: Option<(u8, u32)>,
}

impl Request {
    /// The cell the request is about.
    pub fn cell(&self) -> CellIdx {
        match self.msg.kind {
            MsgKind::Gather { victim, .. }
            | MsgKind::NeedMedic { victim, .. }
            | MsgKind::MoveVictim { victim, .. }
            | MsgKind::QueryVictimType { victim, .. } => victim,
            MsgKind::ClearRubble { target, .. } => target,
            MsgKind::Trapped { cell, .. } => cell,
            MsgKind::HoldDoor { door, .. } => door,
            _ => 0,
        }
    }
}

/// A chat line produced by a message.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChatLine {
    pub step: u32,
    pub from: u8,
    /// Addressees (empty: everyone).
    pub to: Vec<u8>,
    pub text: String,
}

/// Requests older than this many steps leave the queue.
pub const REQUEST_TTL: u32 = 1200;

/// The team's message board.
#[derive(Clone, Debug, Default)]
pub struct Board {
    next_id: MsgId,
    pending: Vec<Message>,
    delivered: Vec<Message>,
    requests: Vec<Request>,
    chat: Vec<ChatLine>,
}

/// Where agents post during a step.
#[derive(Debug)]
pub struct Outbox<'a> {
    pub(crate) next_id: &'a mut MsgId,
    pub(crate) pending: &'a mut Vec<Message>,
    pub(crate) chat: &'a mut Vec<ChatLine>,
    pub(crate) plan: &'a PlanMap,
    pub(crate) from: u8,
    pub(crate) step: u32,
}

impl Outbox<'_> {
    /// Sends a message (delivered next step); returns its id.
    pub fn post(&mut self, to: Option<u8>, kind: MsgKind) -> MsgId {
        let id = *self.next_id;
        *self.next_id += 1;
        let msg = Message {
            id,
            step: self.step,
            from: self.from,
            to,
            kind,
        };
        self.chat.push(ChatLine {
            step: self.step,
            from: self.from,
            to: to.into_iter().collect(),
            text: chat_text(&msg, self.plan),
        });
        self.pending.push(msg);
        id
    }
}

impl Board {
    /// Messages delivered this step.
    pub fn delivered(&self) -> &[Message] {
        &self.delivered
    }

    /// Open requests, most urgent first (then oldest first).
    pub fn requests(&self) -> &[Request] {
        &self.requests
    }

    /// Chat lines sent since the last [`Board::deliver`].
    pub fn chat(&self) -> &[ChatLine] {
        &self.chat
    }

    /// Parts for agents to read and post at the same time.
    pub(crate) fn split<'a>(
        &'a mut self,
        plan: &'a PlanMap,
        from: u8,
        step: u32,
    ) -> (&'a [Message], &'a [Request], Outbox<'a>) {
        (
            &self.delivered,
            &self.requests,
            Outbox {
                next_id: &mut self.next_id,
                pending: &mut self.pending,
                chat: &mut self.chat,
                plan,
                from,
                step,
            },
        )
    }

    /// Posts a message from outside the team's agents (a human player's UI).
    pub fn post(&mut self, plan: &PlanMap, from: u8, to: Option<u8>, step: u32, kind: MsgKind) {
        let (_, _, mut out) = self.split(plan, from, step);
        out.post(to, kind);
    }

    /// Posts a message without a chat line (an advisor relaying a request
    /// for a teammate; see [`crate::trial::Directive`]); returns its id.
    pub fn relay(&mut self, from: u8, to: Option<u8>, step: u32, kind: MsgKind) -> MsgId {
        let id = self.next_id;
        self.next_id += 1;
        self.pending.push(Message {
            id,
            step,
            from,
            to,
            kind,
        });
        id
    }

    /// Starts a step: delivers what was posted and updates the queue.
    pub fn deliver(&mut self, step: u32) {
        self.chat.clear();
        self.delivered.clear();
        std::mem::swap(&mut self.delivered, &mut self.pending);
        for m in &self.delivered {
            if let Some(p) = priority(&m.kind) {
                self.requests.push(Request {
                    msg: m.clone(),
                    priority: p,
                    claimed_by: None,
                });
                continue;
            }
            match m.kind {
                MsgKind::Accept { request } => {
                    if let Some(r) = self.requests.iter_mut().find(|r| r.msg.id == request)
                        && r.claimed_by.is_none()
                        && r.msg.from != m.from
                    {
                        r.claimed_by = Some((m.from, m.step));
                    }
                }
                MsgKind::Decline { request } => {
                    if let Some(r) = self.requests.iter_mut().find(|r| r.msg.id == request)
                        && r.claimed_by.is_some_and(|(a, _)| a == m.from)
                    {
                        r.claimed_by = None;
                    }
                }
                MsgKind::Done { request } | MsgKind::Cancel { request } => {
                    self.requests.retain(|r| r.msg.id != request);
                }
                MsgKind::VictimType { request, .. } => {
                    self.requests.retain(|r| r.msg.id != request);
                }
                _ => {}
            }
        }
        self.requests.retain(|r| r.msg.step + REQUEST_TTL > step);
        self.requests.sort_by_key(|r| (r.priority, r.msg.id));
    }
}

fn type_name(t: VictimType) -> &'static str {
    match t {
        VictimType::A => "an A (abrasion)",
        VictimType::B => "a B (bone damage)",
        VictimType::C => "a critical",
    }
}

/// The chat text of a message, in the register of ASIST team chat.
pub fn chat_text(m: &Message, plan: &PlanMap) -> String {
    let room = |a: AreaIdx| plan.area_name(a).to_string();
    match &m.kind {
        MsgKind::Gather { room: r, .. } => {
            format!("critical victim in {}, need a second player", room(*r))
        }
        MsgKind::ClearRubble { room: r, .. } => {
            format!(
                "rubble blocking the way to {}, engineer can you clear it?",
                room(*r)
            )
        }
        MsgKind::MoveVictim {
            room: r,
            victim_type,
            ..
        } => match victim_type {
            Some(t) => format!(
                "stabilized {} in {}, ready to move",
                type_name(*t),
                room(*r)
            ),
            None => format!("stabilized victim in {}, ready to move", room(*r)),
        },
        MsgKind::QueryVictimType { room: r, .. } => {
            format!("what type was the victim in {}?", room(*r))
        }
        MsgKind::Trapped { room: r, .. } => {
            format!("I'm trapped in {}, need the engineer", room(*r))
        }
        MsgKind::HoldDoor { room: r, .. } => {
            format!("can you hold the door of {} for me?", room(*r))
        }
        MsgKind::NeedMedic {
            room: r, critical, ..
        } => {
            if *critical {
                format!("critical victim in {}, medic can you come?", room(*r))
            } else {
                format!("victim in {}, medic can you come?", room(*r))
            }
        }
        MsgKind::Holding { .. } => "I'm holding the door".to_string(),
        MsgKind::Busy { reason, .. } => match reason {
            BusyReason::Carrying => "can't, carrying a victim",
            BusyReason::Trapped => "can't, I'm trapped",
            BusyReason::Triaging => "can't, triaging a victim",
            BusyReason::Clearing => "can't, clearing rubble",
            BusyReason::Helping => "can't, helping with a critical victim",
            BusyReason::Other => "can't right now",
        }
        .to_string(),
        MsgKind::Clearing { room: r } => format!("going to clear rubble in {}", room(*r)),
        MsgKind::Evacuating => "evacuating".to_string(),
        MsgKind::Accept { .. } => "on my way".to_string(),
        MsgKind::Arrived { .. } => "I'm at the critical victim, waiting for the medic".to_string(),
        MsgKind::Decline { .. } => "can't right now".to_string(),
        MsgKind::Done { .. } => "done".to_string(),
        MsgKind::Cancel { .. } => "never mind".to_string(),
        MsgKind::VictimType { victim_type, .. } => format!("it was {}", type_name(*victim_type)),
        MsgKind::VictimFound {
            room: r,
            victim_type,
            critical,
            ..
        } => match (critical, victim_type) {
            (true, _) => format!("critical victim in {}", room(*r)),
            (false, Some(t)) => format!("{} victim in {}", type_name(*t), room(*r))
                .replace("an A (abrasion) victim", "A victim")
                .replace("a B (bone damage) victim", "B victim"),
            (false, None) => format!("regular victim in {}", room(*r)),
        },
        MsgKind::Room { room: r, status } => match status {
            RoomStatus::Clear => format!("{} is clear", room(*r)),
            RoomStatus::Regular => format!("signal: regular victims in {}", room(*r)),
            RoomStatus::Critical => format!("signal: critical victim in {}", room(*r)),
        },
        MsgKind::ThreatPlate { room: r, .. } => {
            format!("careful, threat plate at the entrance of {}", room(*r))
        }
        MsgKind::Heading { room: r } => format!("I'll check {}", room(*r)),
        MsgKind::ThreatRooms { rooms } => {
            let names: Vec<String> = rooms.iter().map(|&r| room(r)).collect();
            format!("threat rooms on my map: {}", names.join(", "))
        }
        MsgKind::Plan { text } => text.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{GridConfig, GridSim, ascii};

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn requests_queue_claims_and_completion() {
        let sim = GridSim::with_scenario(
            ascii::scenario(&["#######", "#..C..#", "#######"]).unwrap(),
            GridConfig::default(),
            1,
        )
        .unwrap();
        let plan = PlanMap::new(&sim);
        let mut board = Board::default();
        board.post(
            &plan,
            0,
            None,
            0,
            MsgKind::MoveVictim {
                victim: 7,
                room: 0,
                victim_type: None,
            },
        );
        board.post(&plan, 0, None, 0, MsgKind::Gather { victim: 7, room: 0 });
        assert!(board.requests().is_empty(), "delivered next step");
        assert_eq!(
            board.chat()[1].text,
            "critical victim in room, need a second player"
        );
        board.deliver(1);
        assert_eq!(board.delivered().len(), 2);
        // Most urgent first.
        assert!(matches!(
            board.requests()[0].msg.kind,
            MsgKind::Gather { .. }
        ));
        let gather = board.requests()[0].msg.id;
        board.post(&plan, 1, None, 1, MsgKind::Accept { request: gather });
        board.post(&plan, 2, None, 1, MsgKind::Accept { request: gather });
        board.deliver(2);
        assert_eq!(board.requests()[0].claimed_by, Some((1, 1)), "first come");
        board.post(&plan, 1, None, 2, MsgKind::Decline { request: gather });
        board.deliver(3);
        assert_eq!(board.requests()[0].claimed_by, None);
        board.post(&plan, 0, None, 3, MsgKind::Done { request: gather });
        board.deliver(4);
        assert_eq!(board.requests().len(), 1);
        board.deliver(4 + REQUEST_TTL);
        assert!(board.requests().is_empty(), "old requests expire");
    }
}
