//! What the agent hears and tells: team messages, its own events (refusals,
//! collapses, signal readings), reports of victims it found, and the
//! planning-stage talk. Not a task.
//!
//! Invariant: the agent ignores its own messages, and every message that
//! may open or close a task for it sets `reconsider`, so its next choice
//! takes the message into account.

use super::Agent;
use crate::agents::comms::{Message, MsgKind, Outbox, RoomStatus};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, AgentInput, OwnEvent, Refusal};
use crate::map::{CellIdx, NO_AREA};
use crate::role::Role;

impl Agent {
    pub(super) fn on_message(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        m: &Message,
        out: &mut Outbox,
    ) {
        if m.from as usize == self.me {
            return;
        }
        match &m.kind {
            MsgKind::QueryVictimType { victim, .. }
                if m.to.is_none_or(|t| t as usize == self.me) =>
            {
                let known = self
                    .triaged
                    .get(victim)
                    .copied()
                    .or_else(|| self.belief.hints.get(victim).copied());
                if let Some(t) = known {
                    out.post(
                        Some(m.from),
                        MsgKind::VictimType {
                            request: m.id,
                            victim: *victim,
                            victim_type: t,
                        },
                    );
                }
            }
            MsgKind::VictimType {
                victim,
                victim_type,
                ..
            } => {
                if let Some(c) = &mut self.carried
                    && c.from == *victim
                {
                    c.vtype = Some(*victim_type);
                    c.regular = !victim_type.is_critical();
                    c.target = None;
                    self.route_goal = None;
                }
                self.belief.hints.insert(*victim, *victim_type);
            }
            MsgKind::Done { request } | MsgKind::Decline { request } => {
                if matches!(m.kind, MsgKind::Done { .. })
                    && let Some(cells) = self.clear_targets.remove(request)
                {
                    // Take the engineer's word for it (and go and see).
                    for c in cells {
                        self.belief.told_cleared(c);
                    }
                }
                // My request was served (or refused): I may ask again.
                let mine: Vec<(u8, CellIdx)> = self
                    .posted
                    .iter()
                    .filter(|&(k, &id)| id == *request && k.0 == 2)
                    .map(|(k, _)| *k)
                    .collect();
                for k in mine {
                    self.posted.remove(&k);
                    self.posted_at.remove(&k);
                }
                self.cooldown
                    .retain(|&(k, _), _| k != 2 && k != 4 && k != 1);
                self.route_goal = None;
                self.reconsider = true;
            }
            MsgKind::Cancel { .. } => {
                // A cleared path or a finished request may open tasks again.
                self.cooldown
                    .retain(|&(k, _), _| k != 2 && k != 4 && k != 1);
                self.reconsider = true;
            }
            MsgKind::Gather { .. }
            | MsgKind::Trapped { .. }
            | MsgKind::ClearRubble { .. }
            | MsgKind::MoveVictim { .. }
            | MsgKind::NeedMedic { .. }
            | MsgKind::HoldDoor { .. } => self.reconsider = true,
            MsgKind::Holding { request } => self.on_holding(*request),
            MsgKind::Arrived { request } => {
                let mine = self
                    .posted
                    .iter()
                    .find(|&(k, id)| k.0 == 1 && id == request)
                    .map(|(k, _)| k.1);
                if let Some(victim) = mine {
                    // The helper waits at the victim: go there now.
                    self.cooldown.remove(&(2, victim));
                    self.belief.mates[m.from as usize].cell = Some(victim);
                    self.belief.mates[m.from as usize].step = m.step;
                    self.reconsider = true;
                    self.last_choice = 0;
                }
            }
            _ => {}
        }
        let _ = (plan, view);
    }

    pub(super) fn on_events(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
        for e in view.events {
            match e {
                OwnEvent::Refused {
                    reason: Refusal::WrongZone,
                    ..
                } => {
                    if let Some(c) = &mut self.carried
                        && let Some(t) = c.target
                    {
                        c.tried[t.index()] = true;
                        if c.vtype == Some(t) {
                            c.vtype = None;
                        }
                        c.target = None;
                        self.route_goal = None;
                    }
                }
                OwnEvent::Refused {
                    action: Action::PickUp,
                    reason: Refusal::WrongRole,
                } => {
                    self.cool_task(view.step + 400);
                    self.end_task(view.step);
                }
                OwnEvent::Collapse { cell } => {
                    let room = plan.room_near(*cell).unwrap_or(NO_AREA);
                    if self.reported.insert((room, 9)) {
                        out.post(None, MsgKind::ThreatPlate { cell: *cell, room });
                    }
                    self.route_goal = None;
                }
                OwnEvent::Signal { rooms, result, .. } => {
                    let status = match result {
                        crate::grid::SignalResult::NoVictim => RoomStatus::Clear,
                        crate::grid::SignalResult::RegularVictim => RoomStatus::Regular,
                        crate::grid::SignalResult::CriticalVictim => RoomStatus::Critical,
                    };
                    self.reconsider = true;
                    let p = self.params.chat.report_signal;
                    if let Some(&r) = rooms.first()
                        && self.reported.insert((r, status as u8))
                        && self.chance(p)
                    {
                        out.post(None, MsgKind::Room { room: r, status });
                    }
                }
                _ => {}
            }
        }
        let _ = plan;
    }

    /// Tells the team about a victim just seen (the medic mostly keeps its
    /// regular finds to itself: it will triage them).
    pub(super) fn report_found(&mut self, plan: &PlanMap, c: CellIdx, out: &mut Outbox) {
        let Some(v) = self.belief.victims.get(&c).copied() else {
            return;
        };
        if v.stabilized {
            return;
        }
        let mut p = self.params.chat.report_victim;
        if self.role == Role::Medic && !v.critical() {
            p *= 0.3;
        }
        if !self.chance(p) {
            return;
        }
        let room = plan.room_of(c).unwrap_or(NO_AREA);
        out.post(
            None,
            MsgKind::VictimFound {
                victim: c,
                room,
                victim_type: v.vtype,
                critical: v.critical(),
            },
        );
    }

    pub(super) fn planning_talk(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        out: &mut Outbox,
    ) -> AgentInput {
        if !self.spoke_in_planning {
            self.spoke_in_planning = true;
            if !view.threat_rooms.is_empty() && self.chance(self.params.chat.planning) {
                out.post(
                    None,
                    MsgKind::ThreatRooms {
                        rooms: view.threat_rooms.to_vec(),
                    },
                );
            }
            if self.chance(self.params.chat.planning) {
                let text = match self.role {
                    Role::Medic => "medic here, I'll triage; call me for critical victims",
                    Role::Engineer => "engineer, I'll stay close to the medic and clear rubble",
                    Role::Transporter => {
                        "transporter, I'll check the signal plates and move victims"
                    }
                };
                out.post(
                    None,
                    MsgKind::Plan {
                        text: text.to_string(),
                    },
                );
            }
        }
        let _ = (plan, view);
        self.last_action = Action::Still;
        AgentInput::default()
    }
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::super::carry::Carried;
    use super::*;
    use crate::grid::Dir;
    use crate::map::VictimType;

    const ROWS: [&str; 5] = [
        "#########",
        "#.......#",
        "#.......#",
        "#a.....b#",
        "#########",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 1, Dir::East), (2, 1, Dir::East), (1, 7, Dir::West)];

    fn msg(from: usize, to: Option<usize>, kind: MsgKind) -> Message {
        Message {
            id: 7,
            step: 0,
            from: from as u8,
            to: to.map(|t| t as u8),
            kind,
        }
    }

    fn hear(b: &mut Bench, i: usize, m: &Message) {
        b.with(i, |a, plan, view, _, out| a.on_message(plan, view, m, out));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn own_messages_are_ignored_and_others_make_the_agent_reconsider() {
        let mut b = Bench::new(&ROWS, POSES);
        let c = b.at(2, 4);
        let gather = msg(MEDIC, None, MsgKind::Gather { victim: c, room: 0 });
        for (i, expect) in [(MEDIC, false), (ENGINEER, true), (TRANSPORTER, true)] {
            b.agents[i].reconsider = false;
            hear(&mut b, i, &gather);
            assert_eq!(b.agents[i].reconsider, expect, "agent {i}");
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_medic_tells_the_type_of_a_victim_it_triaged() {
        let mut b = Bench::new(&ROWS, POSES);
        let c = b.at(2, 4);
        b.agents[MEDIC].triaged.insert(c, VictimType::B);
        let query = |to| {
            msg(
                TRANSPORTER,
                to,
                MsgKind::QueryVictimType { victim: c, room: 0 },
            )
        };
        hear(&mut b, MEDIC, &query(Some(ENGINEER)));
        assert!(b.said(MEDIC).is_empty(), "asked someone else");
        hear(&mut b, MEDIC, &query(Some(MEDIC)));
        assert_eq!(b.said(MEDIC), ["it was a B (bone damage)"]);
        // The carrier who asked takes the answer and picks a zone again.
        b.agents[TRANSPORTER].carried = Some(Carried {
            vtype: None,
            regular: false,
            tried: [false; 3],
            target: Some(VictimType::A),
            from: c,
            req: None,
            asked: true,
        });
        let answer = MsgKind::VictimType {
            request: 7,
            victim: c,
            victim_type: VictimType::B,
        };
        hear(&mut b, TRANSPORTER, &msg(MEDIC, Some(TRANSPORTER), answer));
        let carried = b.agents[TRANSPORTER].carried.clone().unwrap();
        assert_eq!(carried.vtype, Some(VictimType::B));
        assert!(carried.regular);
        assert_eq!(carried.target, None);
    }
}
