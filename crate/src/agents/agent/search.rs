//! Search: look at the unseen floor of a room. Where signal plates are on,
//! the transporter scouts instead: it reads a room's plate at the door and
//! leaves the search to the others.
//!
//! Candidates: every room not cooling down, valued by the points its unseen
//! floor may hold and what signals and markers promise, less where a teammate
//! is or said it is heading. Invariant: a search ends only when the share of
//! the room seen since the task began reaches
//! [`AgentParams::search_coverage`](crate::agents::AgentParams::search_coverage)
//! (all of it when a signal promises a victim not found yet) or nothing
//! unseen in it is reachable; the room is then marked searched and cools
//! down, so it is not chosen again at once.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, disc, steps};
use crate::agents::comms::{MsgKind, Outbox, RoomStatus};
use crate::agents::params::exp_det;
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, MarkerCommand, MarkerKind};
use crate::map::{AreaIdx, CellIdx};
use crate::role::Role;

/// Share of a victim's points credited to finding it.
const SEARCH_WEIGHT: f64 = 0.45;

impl Agent {
    /// Search candidates: every room not cooling down, valued by what its
    /// unseen floor may hold and what signals and markers promise.
    pub(super) fn search_candidates(&self, ch: &Choice, cands: &mut Vec<(Task, f64)>) {
        let (plan, step, dist) = (ch.plan, ch.step, ch.dist);
        let (p_reg, p_crit) = (ch.p_reg, ch.p_crit);
        let total = plan.room_cells_total.max(1) as f64;
        let per_cell = plan.max_score as f64 / total;
        let headings: Vec<AreaIdx> = plan
            .rooms
            .iter()
            .copied()
            .filter(|&r| {
                self.belief.rooms[r as usize]
                    .heading
                    .is_some_and(|(who, at)| who as usize != self.me && at + 300 > step)
            })
            .collect();
        for &r in &plan.rooms {
            let key = (1u8, r as u32);
            if self.cooling(key, step) {
                continue;
            }
            let cells = &plan.area_cells[r as usize];
            let mut d = BLOCKED;
            for &c in cells {
                d = d.min(dist[c as usize]);
            }
            if d == BLOCKED {
                continue;
            }
            let rb = &self.belief.rooms[r as usize];
            let base = per_cell * cells.len() as f64;
            let unseen = rb.unseen as f64 / cells.len() as f64;
            let mut value = if rb.searched == 0 {
                base * unseen
            } else {
                let age = (step + 1).saturating_sub(rb.searched) as f64;
                let revisit = base * (self.params.revisit_rate * age / 1000.0).min(1.0);
                if unseen > 0.2 {
                    // Searched, but much of it is still out of sight (behind
                    // rubble the engineer may clear, or searched by others).
                    let k = if self.role == Role::Engineer {
                        0.6
                    } else if self.without(Role::Engineer) {
                        // Nobody will clear the way to the rest of it.
                        0.0
                    } else {
                        0.3
                    };
                    revisit.max(k * base * unseen)
                } else {
                    revisit
                }
            };
            let (open_reg, open_crit) = self.belief.open_victims_in(plan, r);
            if let Some((status, at)) = rb.signal
                && at + 1 > rb.searched
            {
                match status {
                    RoomStatus::Critical if open_crit == 0 => value += p_crit,
                    RoomStatus::Regular if open_reg == 0 => value += p_reg,
                    RoomStatus::Clear => value *= 0.15,
                    _ => {}
                }
            }
            if rb.critical_mark > 0 && open_crit == 0 && rb.searched < rb.critical_mark {
                value += 0.8 * p_crit;
            }
            if rb.regular_mark > 0 && open_reg == 0 && rb.searched < rb.regular_mark {
                value += 0.5 * p_reg;
            }
            // Someone else is there already.
            for (j, m) in self.belief.mates.iter().enumerate() {
                if j != self.me
                    && !m.cell.is_some_and(|c| self.still_mate_at(c))
                    && m.step + 40 >= step
                    && m.cell.is_some_and(|c| plan.area[c as usize] == r)
                {
                    value *= 0.35;
                }
            }
            // Leave the part of the building a teammate announced to others.
            let mut spread = 1.0f64;
            for &h in &headings {
                let d = plan.manhattan(plan.centre[h as usize], plan.centre[r as usize]) as f64;
                spread = spread.min(1.0 - 0.75 * exp_det(-d / 12.0));
            }
            value *= spread;
            if value <= 0.05 {
                continue;
            }
            let mut t = steps(d) + cells.len() as f64 / 6.0;
            if !self.scouts(plan)
                && plan.signals
                && plan.agent_with(Role::Transporter).is_some()
                && rb.signal.is_none()
                && rb.searched == 0
            {
                // The transporter's plate reading will tell soon.
                value *= self.params.unscouted_factor;
            }
            if self.scouts(plan) {
                if rb.signal.is_none() && rb.searched == 0 {
                    // A plate reading is quick and tells the medic where to go.
                    t = steps(d) + 2.0;
                    value = value.max(base * 0.6) * self.params.scout_priority;
                } else {
                    value *= 0.3;
                }
            }
            let since = if rb.searched == 0 { 0 } else { step };
            let task = Task::Search {
                room: r,
                since,
                target: None,
            };
            if self.role == Role::Engineer
                && self.params.tether > 0.0
                && let Some(m) = plan.agent_with(Role::Medic)
                && let Some(mc) = self.belief.mates[m].cell
                && self.belief.mates[m].step + 300 > step
            {
                // Stay within reach of the medic: critical victims need two.
                let d = plan.manhattan(mc, plan.centre[r as usize]) as f64;
                value *= exp_det(-d / self.params.tether);
            }
            let tf = self.threat_factor(plan, plan.centre[r as usize], step);
            cands.push((task, SEARCH_WEIGHT * value * tf / (t + TIME_OFFSET)));
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn exec_search(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        room: AreaIdx,
        since: u32,
        target: Option<CellIdx>,
    ) -> Exec {
        let step = view.step;
        if self.scouts(plan) {
            let rb = &self.belief.rooms[room as usize];
            if rb.signal.is_some_and(|(_, at)| at >= self.task_since) {
                // Read the plate: the medic takes it from here.
                self.belief.rooms[room as usize].searched = step + 1;
                self.cooldown.insert((1, room as u32), step + 400);
                return Exec::Done;
            }
            if rb.signal.is_none() {
                let goal = self.scout_goal(plan, room);
                if !goal.is_empty() {
                    match self.nav(plan, view, planner, &Goal::stand(goal)) {
                        Nav::Arrived => {
                            // On a door or plate without a reading: look inside instead.
                            self.belief.rooms[room as usize].signal =
                                Some((RoomStatus::Regular, 0));
                        }
                        Nav::Move(a) => return Exec::Act(a),
                        Nav::Unreachable => {}
                    }
                }
            }
        }
        let cells = &plan.area_cells[room as usize];
        let seen_since = |c: CellIdx| self.belief.seen[c as usize] > since;
        let valid = target.is_some_and(|t| !seen_since(t) && !self.skip.contains(&t));
        let target = if valid {
            target
        } else {
            let seen = cells.iter().filter(|&&c| seen_since(c)).count();
            let rb = &self.belief.rooms[room as usize];
            let (open_reg, open_crit) = self.belief.open_victims_in(plan, room);
            let promised = match rb.signal {
                Some((RoomStatus::Critical, s)) => open_crit == 0 && s + 1 > since,
                Some((RoomStatus::Regular, s)) => open_reg == 0 && s + 1 > since,
                _ => false,
            };
            let coverage = if promised {
                1.0
            } else {
                self.params.search_coverage
            };
            if seen as f64 >= coverage * cells.len() as f64 {
                self.finish_search(plan, view, out, room);
                return Exec::Done;
            }
            let rubble_ok = self.role == Role::Engineer;
            let fwd = self.forward_cost(plan, view.carrying);
            let this = &*self;
            let found = planner.nearest(
                plan,
                view.cell,
                |c| this.cell_cost(plan, step, c, fwd, rubble_ok),
                |c| {
                    plan.area[c as usize] == room
                        && this.belief.seen[c as usize] <= since
                        && !this.skip.contains(&c)
                },
            );
            match found {
                Some((c, _)) => Some(c),
                None => {
                    self.finish_search(plan, view, out, room);
                    return Exec::Done;
                }
            }
        };
        let t = target.expect("set above");
        if let Task::Search { target, .. } = &mut self.task {
            *target = Some(t);
        }
        // Look around before walking: turn where the most unseen floor would show.
        if plan.room_of(view.cell) == Some(room) || plan.manhattan(view.cell, t) <= 8 {
            let mut best = (0usize, view.dir);
            if !self.looked.contains(&(view.cell, view.dir)) {
                self.looked.push((view.cell, view.dir));
            }
            for d in [view.dir.left(), view.dir.right(), view.dir.left().left()] {
                if self.looked.contains(&(view.cell, d)) {
                    // Looked that way already: what the belief promises is hidden.
                    continue;
                }
                let mut out = std::mem::take(&mut self.scratch);
                self.vis
                    .compute_into(&self.belief.opaque, view.cell, d, &mut out);
                let k = out
                    .iter()
                    .filter(|&&c| {
                        plan.area[c as usize] == room
                            && plan.walk[c as usize]
                            && self.belief.seen[c as usize] <= since
                    })
                    .count();
                self.scratch = out;
                if k > best.0 {
                    best = (k, d);
                }
            }
            if best.0 >= 4 {
                return Exec::Act(if best.1 == view.dir.left() {
                    Action::TurnLeft
                } else {
                    Action::TurnRight
                });
            }
        }
        match self.nav(plan, view, planner, &Goal::stand(vec![t])) {
            Nav::Arrived => Exec::Act(Action::TurnLeft),
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable => {
                self.skip.push(t);
                Exec::Act(Action::Still)
            }
        }
    }

    /// Does this agent read signal plates instead of searching rooms?
    pub(super) fn scouts(&self, plan: &PlanMap) -> bool {
        self.role == Role::Transporter && plan.signals
    }

    /// Known signal plates at a room's doors, or the doors themselves.
    pub(super) fn scout_goal(&self, plan: &PlanMap, room: AreaIdx) -> Vec<CellIdx> {
        let doors = &plan.doors[room as usize];
        let mut plates = Vec::new();
        for &d in doors {
            for r in disc(plan, d, 2) {
                if self.belief.signal[r as usize] && !plates.contains(&r) {
                    plates.push(r);
                }
            }
        }
        if plates.is_empty() {
            doors.clone()
        } else {
            plates
        }
    }

    pub(super) fn finish_search(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        out: &mut Outbox,
        room: AreaIdx,
    ) {
        let step = view.step;
        let rb = self.belief.rooms[room as usize];
        let anything = self
            .belief
            .victims
            .keys()
            .any(|&c| plan.area[c as usize] == room);
        let (open_reg, open_crit) = self.belief.open_victims_in(plan, room);
        let promised = match rb.signal {
            Some((RoomStatus::Critical, s)) => open_crit == 0 && s + 1 > rb.searched,
            Some((RoomStatus::Regular, s)) => open_reg == 0 && s + 1 > rb.searched,
            _ => false,
        };
        self.belief.rooms[room as usize].searched = step + 1;
        self.cooldown.insert((1, room as u32), step + 300);
        if promised && self.role != Role::Engineer && plan.agent_with(Role::Engineer).is_some() {
            // The signal said there is a victim: it must be behind rubble.
            let hidden = plan.area_cells[room as usize]
                .iter()
                .copied()
                .find(|&c| self.belief.seen[c as usize] == 0 || self.belief.rubble[c as usize] > 0);
            if let Some(c) = hidden {
                self.pending_clear = Some(c);
            }
        }
        if anything {
            return;
        }
        if plan.markers
            && let Some(f) = plan.step(view.cell, view.dir)
            && plan.walk[f as usize]
            && plan.area[f as usize] == room
            && self.marker_at(f).is_none()
            && self.decide_marker(
                room as u32,
                MarkerKind::NoVictim,
                self.params.markers.no_victim,
            )
        {
            self.pending_marker = Some(MarkerCommand::Place(MarkerKind::NoVictim));
        }
        if self.chance(self.params.chat.report_room * 0.5) {
            out.post(
                None,
                MsgKind::Room {
                    room,
                    status: RoomStatus::Clear,
                },
            );
        }
    }
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, MEDIC, TRANSPORTER};
    use super::*;
    use crate::agents::AgentParams;
    use crate::grid::Dir;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_room_is_searched_to_coverage_then_cools_down() {
        let rows = [
            "############",
            "#..........#",
            "#..........#",
            "#A.........#",
            "#a........b#",
            "############",
        ];
        // A room is worth the points that may be in it: one victim here.
        let mut params = AgentParams::default();
        // Nobody reports the room clear: each agent must search it itself.
        params.chat.report_room = 0.0;
        let poses = [(1, 10, Dir::West), (2, 10, Dir::West), (3, 10, Dir::West)];
        let mut b = Bench::with_params(&rows, poses, &params);
        b.step();
        let room = b.plan.rooms[0];
        let is_search = |t: &Task| matches!(t, Task::Search { room: r, .. } if *r == room);
        for i in [MEDIC, TRANSPORTER] {
            assert!(b.utility(i, is_search).is_some_and(|u| u > 0.0));
        }
        let searched = |b: &Bench| b.agents[TRANSPORTER].belief.rooms[room as usize].searched > 0;
        assert!(b.run(600, searched), "the transporter finishes its search");
        let a = &b.agents[TRANSPORTER];
        let cells = &b.plan.area_cells[room as usize];
        let seen = cells
            .iter()
            .filter(|&&c| a.belief.seen[c as usize] > 0)
            .count();
        assert!(
            seen as f64 >= a.params.search_coverage * cells.len() as f64,
            "{seen} of {} cells seen",
            cells.len()
        );
        assert_eq!(
            b.utility(TRANSPORTER, is_search),
            None,
            "a searched room cools down"
        );
    }
}
