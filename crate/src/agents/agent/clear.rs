//! Clear (engineer): reach a target, digging through the rubble on the way,
//! for a teammate's clear-rubble request; and [`Agent::request_clear`], by
//! which the others ask for it.
//!
//! The engineer also clears where a teammate put a rubble marker.
//!
//! Invariant: an agent has at most one open clear request per goal (keyed by
//! the goal's first cell) until it is served, declined or withdrawn (after
//! `ANSWER_WITHIN` steps without an answer, or 400 steps unserved), and asks
//! nobody while no engineer can be counted on; the engineer reports it done
//! only when no rubble is left in front of it at the target.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, disc, steps};
use crate::agents::comms::{MsgId, MsgKind, Outbox, Request};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, MarkerCommand, MarkerKind};
use crate::map::CellIdx;
use crate::role::Role;

/// Points a teammate's rubble marker is worth clearing (as a clear request
/// to reach an evacuation zone).
const MARKED_RUBBLE: f64 = 20.0;

impl Agent {
    /// The engineer's clear candidate for a teammate's clear-rubble request.
    pub(super) fn clear_candidate(&self, ch: &Choice, r: &Request) -> Option<(Task, f64)> {
        let MsgKind::ClearRubble { target, value, .. } = r.msg.kind else {
            return None;
        };
        if self.role != Role::Engineer {
            return None;
        }
        let task = Task::Clear {
            target,
            req: Some(r.msg.id),
        };
        let d = ch.face_dist(target);
        (d != BLOCKED && !self.cooling(task.key(), ch.step))
            .then(|| (task, value as f64 / (steps(d) + TIME_OFFSET)))
    }

    /// The engineer's clear candidates for rubble markers teammates placed:
    /// the rubble on the marker, or next to it, or the marker's cell if the
    /// engineer has not seen it yet.
    pub(super) fn marker_clear_candidates(&self, ch: &Choice, cands: &mut Vec<(Task, f64)>) {
        if self.role != Role::Engineer {
            return;
        }
        for &(cell, _) in &self.belief.rubble_marks {
            let target =
                if self.belief.rubble[cell as usize] > 0 || self.belief.seen[cell as usize] == 0 {
                    Some(cell)
                } else {
                    disc(ch.plan, cell, 2)
                        .into_iter()
                        .filter(|&c| self.belief.rubble[c as usize] > 0)
                        .min_by_key(|&c| (ch.plan.manhattan(c, cell), c))
                };
            let Some(target) = target else { continue };
            let task = Task::Clear { target, req: None };
            let d = ch.face_dist(target);
            if d != BLOCKED && !self.cooling(task.key(), ch.step) {
                cands.push((task, MARKED_RUBBLE / (steps(d) + TIME_OFFSET)));
            }
        }
    }

    /// Engineer: digs its way to `target`; done when nothing is left in front of it there.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn exec_clear(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        target: CellIdx,
        req: Option<MsgId>,
    ) -> Exec {
        let step = view.step;
        let goal = vec![target];
        match self.nav(plan, view, planner, &Goal::face(goal)) {
            Nav::Arrived
                if plan
                    .step(view.cell, view.dir)
                    .is_some_and(|f| self.belief.rubble[f as usize] > 0) =>
            {
                Exec::Act(Action::Toggle)
            }
            Nav::Arrived => {
                if let Some(req) = req {
                    out.post(None, MsgKind::Done { request: req });
                }
                if plan.markers && self.marker_at(target) == Some(MarkerKind::Rubble) {
                    // The teammate's marker asked for it: done, take it away.
                    self.pending_marker = Some(MarkerCommand::Remove);
                }
                self.cool_task(step + 300);
                Exec::Done
            }
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable => self.give_up(step + 200, req, out),
        }
    }

    /// Asks the engineer to clear the first rubble on the way to `goal`.
    pub(super) fn request_clear(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        goal: &Goal,
        extra: u32,
        out: &mut Outbox,
    ) {
        let Some(&key_cell) = goal.cells.first() else {
            return;
        };
        if self.without(Role::Engineer) {
            // Nobody would come.
            return;
        }
        let key = (2u8, key_cell);
        if self.posted.contains_key(&key) {
            return;
        }
        // The route an engineer would dig, from here.
        let fwd = self.forward_cost(plan, view.carrying);
        let step = view.step;
        let mut path = Vec::new();
        let this = &*self;
        let ok = planner.astar(
            plan,
            view.cell,
            view.dir,
            goal,
            100,
            fwd,
            plan.len() * 4,
            |c| {
                let k = this.cell_cost(plan, step, c, fwd, true);
                if k != BLOCKED && this.belief.rubble[c as usize] > 0 {
                    k + 400
                } else {
                    k
                }
            },
            &mut path,
        );
        if !ok {
            return;
        }
        let Some(&(target, _)) = path
            .iter()
            .find(|&&(c, _)| self.belief.rubble[c as usize] > 0)
        else {
            return;
        };
        let room = plan
            .room_of(key_cell)
            .or_else(|| plan.room_of(target))
            .unwrap_or(plan.area[target as usize]);
        let value = self.stake(plan) + extra;
        let id = out.post(
            None,
            MsgKind::ClearRubble {
                target,
                room,
                value,
            },
        );
        self.posted.insert(key, id);
        self.posted_at.insert(key, step);
    }
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::grid::{AgentInput, Dir};

    /// B lies behind a rubble doorway the medic (at the top, facing south) sees.
    const DOORWAY: [&str; 7] = [
        "###########",
        "#.........#",
        "#.........#",
        "#.........#",
        "#####1#####",
        "#....B....#",
        "###########",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 5, Dir::South), (1, 1, Dir::North), (1, 9, Dir::North)];

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn only_the_engineer_takes_clear_requests() {
        let mut b = Bench::new(&DOORWAY, POSES);
        let target = b.at(4, 5);
        let kind = MsgKind::ClearRubble {
            target,
            room: 0,
            value: 20,
        };
        b.post(MEDIC, kind);
        b.sim.step(&[AgentInput::default(); 3]);
        let id = b.requests()[0].msg.id;
        let clear = Task::Clear {
            target,
            req: Some(id),
        };
        assert!(b.utility(ENGINEER, |t| *t == clear).is_some());
        for i in [MEDIC, TRANSPORTER] {
            assert!(b.utility(i, |t| matches!(t, Task::Clear { .. })).is_none());
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_goal_is_asked_about_once_until_the_request_is_served() {
        let mut b = Bench::new(&DOORWAY, POSES);
        let victim = b.at(5, 5);
        b.look(MEDIC);
        let ask = |b: &mut Bench| {
            b.with(MEDIC, |a, plan, view, planner, out| {
                a.request_clear(plan, view, planner, &Goal::face(vec![victim]), 10, out);
            });
        };
        let asked = |b: &Bench| {
            b.said(MEDIC)
                .iter()
                .filter(|t| t.starts_with("rubble blocking"))
                .count()
        };
        ask(&mut b);
        ask(&mut b);
        assert_eq!(asked(&b), 1);
        let id = b.agents[MEDIC].posted[&(2, victim)];
        b.post(ENGINEER, MsgKind::Done { request: id });
        b.sim.step(&[AgentInput::default(); 3]);
        b.with(MEDIC, |a, plan, view, _, out| {
            for m in view.messages {
                a.on_message(plan, view, m, out);
            }
        });
        assert!(!b.agents[MEDIC].posted.contains_key(&(2, victim)));
        ask(&mut b);
        assert_eq!(asked(&b), 2, "served: it may ask again");
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_rubble_marker_sends_the_engineer_to_clear_it() {
        // Rubble in a corner, in nobody's way; the medic faces it and marks it.
        let rows = [
            "##########",
            "#........#",
            "#........#",
            "#........#",
            "#1.......#",
            "##########",
        ];
        let poses = [(4, 2, Dir::West), (1, 8, Dir::West), (2, 8, Dir::West)];
        let mut b = Bench::new(&rows, poses);
        let rubble = b.at(4, 1);
        let mark = AgentInput {
            action: Action::Still,
            marker: Some(MarkerCommand::Place(MarkerKind::Rubble)),
        };
        b.sim
            .step(&[mark, AgentInput::default(), AgentInput::default()]);
        assert_eq!(
            b.sim.marker_at(rubble),
            Some((MarkerKind::Rubble, MEDIC as u8))
        );
        let cleared = |b: &Bench| b.sim.rubble()[rubble as usize] == 0;
        assert!(b.run(400, cleared), "{:?}", b.chat);
        assert!(
            b.run(20, |b| b.sim.marker_at(rubble).is_none()),
            "marker removed"
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_engineer_reports_done_when_the_rubble_is_gone() {
        let mut b = Bench::new(&DOORWAY, POSES);
        let target = b.at(4, 5);
        let kind = MsgKind::ClearRubble {
            target,
            room: 0,
            value: 20,
        };
        b.post(MEDIC, kind);
        let done = |b: &Bench| b.said(ENGINEER).contains(&"done");
        assert!(b.run(400, done), "{:?}", b.chat);
        assert_eq!(b.sim.rubble()[target as usize], 0);
    }
}
