//! Rescue and being trapped. A non-engineer that can reach less than a
//! quarter of the building says it is trapped (at most every 200 steps,
//! naming the rubble around its pocket) and says when it is free again; the
//! engineer answers trapped requests and SOS markers by digging the pocket
//! open.
//!
//! Invariant: at most one trapped request of an agent is open (a new one
//! cancels the old), and the agent closes it at its first choice after it
//! reaches a quarter of the building again.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, steps};
use crate::agents::comms::{MsgId, MsgKind, Outbox, Request};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, Dir, MarkerCommand, MarkerKind};
use crate::map::CellIdx;
use crate::role::Role;

impl Agent {
    /// Notices being trapped while choosing (a non-engineer that reaches less
    /// than a quarter of the building), or being free again. `planner` holds
    /// the distances from the agent's cell, and holds them again afterwards.
    pub(super) fn notice_trapped(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        fwd: u32,
        rubble_ok: bool,
    ) {
        let trapped = !rubble_ok && {
            let reach = planner.dist().iter().filter(|&&d| d != BLOCKED).count();
            reach * 4 < plan.walkable_cells
        };
        if trapped {
            self.on_trapped(plan, view, planner, out);
            self.distances_from_here(plan, view, planner, fwd, rubble_ok);
        } else if let Some(id) = self.trapped_req.take() {
            // Free again.
            out.post(None, MsgKind::Done { request: id });
        }
    }

    /// The engineer's rescue candidate for a teammate's trapped request.
    pub(super) fn rescue_candidate(&self, ch: &Choice, r: &Request) -> Option<(Task, f64)> {
        let MsgKind::Trapped { cell, value, .. } = r.msg.kind else {
            return None;
        };
        if self.role != Role::Engineer {
            return None;
        }
        let task = Task::Rescue {
            cell,
            req: Some(r.msg.id),
        };
        let d = ch.face_dist(cell);
        (d != BLOCKED && !self.cooling(task.key(), ch.step))
            .then(|| (task, value as f64 / (steps(d) + TIME_OFFSET)))
    }

    /// The engineer's rescue candidates for SOS markers teammates placed.
    pub(super) fn sos_candidates(&self, ch: &Choice, cands: &mut Vec<(Task, f64)>) {
        if self.role != Role::Engineer {
            return;
        }
        for &(cell, placer) in &self.belief.sos {
            let task = Task::Rescue { cell, req: None };
            let d = ch.face_dist(cell);
            if placer as usize != self.me && d != BLOCKED && !self.cooling(task.key(), ch.step) {
                cands.push((task, 40.0 / (steps(d) + TIME_OFFSET)));
            }
        }
    }

    /// Engineer: open the rubble around a trapped teammate's pocket.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn exec_rescue(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        cell: CellIdx,
        req: Option<MsgId>,
    ) -> Exec {
        let step = view.step;
        let mut mc = cell;
        if let Some(req) = req
            && let Some(r) = view.requests.iter().find(|r| r.msg.id == req)
        {
            let m = &self.belief.mates[r.msg.from as usize];
            if let Some(c) = m.cell
                && m.step >= r.msg.step
            {
                mc = c;
            }
        }
        let finish = |this: &mut Agent, out: &mut Outbox| {
            if let Some(req) = req {
                out.post(None, MsgKind::Done { request: req });
            }
            this.belief.sos.retain(|&(c, _)| c != cell);
            this.cool_task(step + 40);
            Exec::Done
        };
        // The rubble the teammate said closes it in, where not yet seen cleared.
        let told: Vec<CellIdx> = req
            .and_then(|id| view.requests.iter().find(|r| r.msg.id == id))
            .map(|r| match &r.msg.kind {
                MsgKind::Trapped { rubble, .. } => rubble
                    .iter()
                    .copied()
                    .filter(|&c| {
                        self.belief.rubble[c as usize] > 0
                            || self.belief.seen[c as usize] <= r.msg.step
                    })
                    .collect(),
                _ => Vec::new(),
            })
            .unwrap_or_default();
        if req.is_some() && !view.requests.iter().any(|r| Some(r.msg.id) == req) {
            // The teammate said it is free (or gave up).
            self.cool_task(step + 40);
            return Exec::Done;
        }
        let near = self.belief.seen[mc as usize] + 20 > step + 1;
        let mut goal = vec![mc];
        if !told.is_empty() {
            goal = told;
        } else if near {
            // The pocket the teammate can walk in, as far as I can tell.
            let fwd = 100;
            let this = &*self;
            let dist = planner.distances(plan, mc, |c| {
                if plan.walk[c as usize]
                    && !this.belief.occupied[c as usize]
                    && this.belief.rubble[c as usize] == 0
                {
                    fwd
                } else {
                    BLOCKED
                }
            });
            let reach = dist.iter().filter(|&&d| d != BLOCKED).count();
            if reach * 4 >= plan.walkable_cells {
                return finish(self, out);
            }
            let boundary = self.rubble_around(plan, dist);
            if !boundary.is_empty() {
                goal = boundary.into_iter().map(|(_, c)| c).collect();
            }
        }
        match self.nav(plan, view, planner, &Goal::face(goal)) {
            Nav::Arrived => {
                if plan
                    .step(view.cell, view.dir)
                    .is_some_and(|f| self.belief.rubble[f as usize] > 0)
                {
                    Exec::Act(Action::Toggle)
                } else if near {
                    finish(self, out)
                } else {
                    Exec::Act(Action::Still)
                }
            }
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable if step < self.task_since + 80 => {
                // Teammates in the pocket are in the way: they will move.
                self.route_goal = None;
                Exec::Act(self.look_around(view))
            }
            Nav::Unreachable => self.give_up(step + 100, req, out),
        }
    }

    /// Can this agent (not an engineer) reach only a small part of the building?
    pub(super) fn is_trapped(
        &self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
    ) -> bool {
        if self.role == Role::Engineer {
            return false;
        }
        let fwd = self.forward_cost(plan, view.carrying);
        let step = view.step;
        let dist = planner.distances(plan, view.cell, |c| {
            self.cell_cost(plan, step, c, fwd, false)
        });
        let reach = dist.iter().filter(|&&d| d != BLOCKED).count();
        reach * 4 < plan.walkable_cells
    }

    /// Rubble cells next to the pocket this agent can walk in, nearest first.
    pub(super) fn pocket_rubble(
        &self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
    ) -> Vec<CellIdx> {
        let fwd = self.forward_cost(plan, view.carrying);
        let step = view.step;
        let dist = planner.distances(plan, view.cell, |c| {
            self.cell_cost(plan, step, c, fwd, false)
        });
        let mut out = self.rubble_around(plan, dist);
        out.sort_unstable();
        out.into_iter().take(12).map(|(_, c)| c).collect()
    }

    /// Rubble cells (as this agent believes) next to the cells `dist`
    /// reaches, each once with the distance of the first reached cell found
    /// beside it, in cell order.
    fn rubble_around(&self, plan: &PlanMap, dist: &[u32]) -> Vec<(u32, CellIdx)> {
        let mut out: Vec<(u32, CellIdx)> = Vec::new();
        for (c, &d) in dist.iter().enumerate() {
            if d == BLOCKED {
                continue;
            }
            for dir in Dir::ALL {
                if let Some(n) = plan.step(c as CellIdx, dir)
                    && self.belief.rubble[n as usize] > 0
                    && !out.iter().any(|&(_, x)| x == n)
                {
                    out.push((d, n));
                }
            }
        }
        out
    }

    pub(super) fn on_trapped(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
    ) {
        // Ask again every 200 steps; rarely while no engineer answers.
        let every = if self.without(Role::Engineer) {
            800
        } else {
            200
        };
        if self.trapped_posted.is_some_and(|s| s + every > view.step) {
            return;
        }
        self.trapped_posted = Some(view.step);
        let room = plan.area[view.cell as usize];
        let value = 40 + self.stake(plan);
        let rubble = self.pocket_rubble(plan, view, planner);
        let rubble_cells = rubble.clone();
        let id = out.post(
            None,
            MsgKind::Trapped {
                cell: view.cell,
                room,
                value,
                rubble,
            },
        );
        self.clear_targets.insert(id, rubble_cells);
        if let Some(old) = self.trapped_req.replace(id) {
            out.post(None, MsgKind::Cancel { request: old });
        }
        if plan.markers
            && let Some(f) = plan.step(view.cell, view.dir)
            && plan.walk[f as usize]
            && self.marker_at(f).is_none()
            && self.chance(self.params.markers.sos)
        {
            self.pending_marker = Some(MarkerCommand::Place(MarkerKind::Sos));
        }
    }
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::grid::AgentInput;

    /// The medic stands in a one-cell pocket closed by rubble.
    const POCKET: [&str; 8] = [
        "################",
        "#..............#",
        "#..............#",
        "#......###.....#",
        "#......#.2.....#",
        "#......###.....#",
        "#a..........A..#",
        "################",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(4, 8, Dir::East), (1, 2, Dir::East), (2, 2, Dir::East)];

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_trapped_agent_asks_once_and_says_when_it_is_free() {
        let mut b = Bench::new(&POCKET, POSES);
        let pocket = b.at(4, 8);
        let out = |b: &Bench| b.sim.agents()[MEDIC].cell != pocket;
        assert!(b.run(900, out));
        let steps = b.sim.step_count();
        let asked = b
            .said(MEDIC)
            .iter()
            .filter(|t| t.contains("trapped"))
            .count();
        assert!(
            asked >= 1 && asked as u32 <= 1 + steps / 200,
            "{asked} calls in {steps} steps"
        );
        let free = |b: &Bench| b.agents[MEDIC].trapped_req.is_none();
        assert!(b.run(100, free));
        let said = b.said(MEDIC);
        let first = said.iter().position(|t| t.contains("trapped")).unwrap();
        assert!(said[first..].contains(&"done"), "{said:?}");
        b.step();
        let open = b.requests();
        assert!(
            !open
                .iter()
                .any(|r| matches!(r.msg.kind, MsgKind::Trapped { .. }) && r.msg.from == 0),
            "{open:?}"
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_engineer_answers_trapped_requests_and_sos_markers() {
        let mut b = Bench::new(&POCKET, POSES);
        let (cell, rubble) = (b.at(4, 8), b.at(4, 9));
        let kind = MsgKind::Trapped {
            cell,
            room: 0,
            value: 40,
            rubble: vec![rubble],
        };
        b.post(MEDIC, kind);
        b.sim.step(&[AgentInput::default(); 3]);
        let id = b.requests()[0].msg.id;
        let rescue = Task::Rescue {
            cell,
            req: Some(id),
        };
        assert!(b.utility(ENGINEER, |t| *t == rescue).is_some());
        assert!(
            b.utility(TRANSPORTER, |t| matches!(t, Task::Rescue { .. }))
                .is_none()
        );
        // An SOS marker a teammate placed; not one the engineer placed itself.
        let sos = b.at(2, 12);
        b.agents[ENGINEER].belief.sos = vec![(sos, MEDIC as u8)];
        let by_marker = Task::Rescue {
            cell: sos,
            req: None,
        };
        assert!(b.utility(ENGINEER, |t| *t == by_marker).is_some());
        b.agents[ENGINEER].belief.sos = vec![(sos, ENGINEER as u8)];
        assert!(b.utility(ENGINEER, |t| *t == by_marker).is_none());
    }
}
