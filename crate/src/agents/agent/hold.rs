//! Hold the door: how two players without an engineer go into rooms.
//!
//! A threat plate just inside a room's entrance fills the doorway with
//! rubble when someone steps on it; only the engineer digs that open, so
//! without one a collapse traps whoever is inside for the rest of the
//! mission. Nobody but the engineer knows which rooms have plates, but a
//! collapse never fills a cell a player stands on. So while no engineer can
//! be counted on ([`Agent::without`]), a non-engineer going deeper into a
//! room than the cell inside its door asks a teammate to stand in the
//! doorway (`HoldDoor`), waits for it there, and releases it when it comes
//! out (or, at a critical victim, to come and help). Cells the agent, or a
//! teammate it watched, stood on without a collapse are safe and need no
//! holder; a plate that fired is avoided while it may fire again.
//!
//! Invariant: while gating, the agent never moves from a cell inside a
//! room onto an untrodden cell of it until a teammate
//! stands in one of its doors, the request has found no taker within
//! [`NOBODY_COMES`] steps, or the taker has not arrived within
//! [`HOLDER_ETA`]; every `HoldDoor` request it posts ends with `Done` when it
//! leaves the room or releases the holder.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, steps};
use crate::agents::comms::{MsgId, MsgKind, Outbox, Request};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, Dir, N_AGENTS};
use crate::map::{AreaIdx, CellIdx};
use crate::role::Role;

/// Steps an unclaimed hold request is waited for.
const NOBODY_COMES: u32 = 40;
/// Steps a claimed hold request is waited for.
const HOLDER_ETA: u32 = 200;
/// Points riding on a held door (the holder's utility, over its distance).
const HOLD_VALUE: f64 = 80.0;
/// Extra route cost of a known threat plate that may fire again, while gating.
pub(super) const ARMED_PLATE: u32 = 8000;
/// A holder gives up after this many steps.
const HOLD_MAX: u32 = 700;

/// Waiting at a room's entrance for a door holder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Entry {
    pub(super) room: AreaIdx,
    /// When the agent first waited (`None`: not yet).
    pub(super) since: Option<u32>,
    /// The agent's hold request for the room.
    pub(super) req: Option<MsgId>,
    /// A hold request to post (for this door) at the end of the step.
    pub(super) ask: Option<CellIdx>,
    /// A teammate holds a door of the room (or the agent went in anyway).
    pub(super) open: bool,
    /// The agent has been inside the room.
    pub(super) inside: bool,
    /// The holder said it is in the doorway.
    pub(super) holding: bool,
}

impl Agent {
    /// Is `c` inside room `r` (not on a door)?
    fn interior(plan: &PlanMap, c: CellIdx, r: AreaIdx) -> bool {
        plan.area[c as usize] == r && !plan.door[c as usize]
    }

    /// A cell known not to hold an armed threat plate.
    pub(super) fn safe_cell(&self, plan: &PlanMap, c: CellIdx) -> bool {
        let i = c as usize;
        self.trod[i] || plan.door[i] || self.belief.signal[i] || plan.room_of(c).is_none()
    }

    /// Updates what the agent has trodden (its cells, the straight run of a
    /// multi-cell move, teammates seen), once per step.
    pub(super) fn tread(&mut self, plan: &PlanMap, view: &AgentView) {
        let (from, to) = (self.last_pose.0, view.cell);
        self.trod[to as usize] = true;
        if from != to
            && (from as usize) < plan.len()
            && let Some(r) = plan.room_of(to)
            && Self::interior(plan, to, r)
            && !Self::interior(plan, from, r)
        {
            // Came into a room: by this cell (a door, or the opening).
            self.entered_via = Some((r, from));
        }
        if from != to && (from as usize) < plan.len() {
            let (fr, fc) = plan.row_col(from);
            let (tr, tc) = plan.row_col(to);
            if fr == tr || fc == tc {
                let n = plan.manhattan(from, to);
                let mut c = from;
                for _ in 0..n {
                    let d = if tr > fr {
                        Dir::South
                    } else if tr < fr {
                        Dir::North
                    } else if tc > fc {
                        Dir::East
                    } else {
                        Dir::West
                    };
                    let Some(n) = plan.step(c, d) else { break };
                    c = n;
                    self.trod[c as usize] = true;
                }
            }
        }
        for j in 0..N_AGENTS {
            let m = &self.belief.mates[j];
            if j != self.me
                && m.step == view.step
                && let Some(c) = m.cell
            {
                self.trod[c as usize] = true;
            }
        }
        self.gating = self.role != Role::Engineer
            && self.without(Role::Engineer)
            && (0..N_AGENTS).any(|j| {
                j != self.me
                    && self.responsive(plan, j, view.step)
                    && self.belief.trapped[j].is_none()
            });
        if self.gating {
            *self.stats.entry("door: gating steps").or_insert(0) += 1;
        }
    }

    /// Called by `nav` before moving to `next`: waits at a room's entrance
    /// for a door holder, asks for one on the way, releases it on the way
    /// out. `Some(action)`: do that instead of moving.
    pub(super) fn door_gate(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        next: CellIdx,
        ahead: &[CellIdx],
    ) -> Option<Action> {
        let step = view.step;
        let here = plan.area[view.cell as usize];
        if let Some(e) = &mut self.entry
            && Self::interior(plan, view.cell, e.room)
        {
            e.inside = true;
        }
        // Left the room, heading out of it, or no longer going there:
        // release the holder.
        if let Some(e) = self.entry {
            let leaving = e.inside
                && (!Self::interior(plan, view.cell, e.room)
                    || !Self::interior(plan, next, e.room));
            let elsewhere = !e.inside && !ahead.iter().any(|&c| Self::interior(plan, c, e.room));
            if leaving || elsewhere {
                if let Some(id) = e.req {
                    self.release.push(id);
                }
                self.entry = None;
            }
        }
        if !self.gating {
            return None;
        }
        if matches!(self.task, Task::Hold { .. }) {
            // Going to hold a door: a teammate waits for it.
            return None;
        }
        // On the way: ask for a holder before getting there.
        if self.entry.is_none()
            && let Some(k) = ahead.iter().position(|&c| {
                plan.room_of(c).is_some_and(|r| {
                    r != here
                        && !plan.door[c as usize]
                        && !self.safe_cell(plan, c)
                        && self.holder_outside(plan, r, step)
                })
            })
        {
            let room = plan.area[ahead[k] as usize];
            // The cell by which the route goes in.
            let first = ahead
                .iter()
                .position(|&c| Self::interior(plan, c, room))
                .unwrap_or(k);
            let door = if first == 0 {
                view.cell
            } else {
                ahead[first - 1]
            };
            self.entry = Some(Entry {
                room,
                since: None,
                req: None,
                ask: Some(door),
                open: false,
                inside: false,
                holding: false,
            });
            return None;
        }
        let room = plan.room_of(view.cell)?;
        if !Self::interior(plan, view.cell, room)
            || !Self::interior(plan, next, room)
            || self.safe_cell(plan, next)
        {
            return None;
        }
        // About to go deeper into the room than its entrance.
        if !self.holder_outside(plan, room, step) {
            // The teammate who could hold the door is in there: follow
            // its steps instead.
            return None;
        }
        let mut e = self.entry.filter(|e| e.room == room).unwrap_or(Entry {
            room,
            since: None,
            req: None,
            ask: None,
            open: false,
            inside: true,
            holding: false,
        });
        if e.open {
            self.entry = Some(e);
            return None;
        }
        let via = self.entered_via.filter(|&(r, _)| r == room).map(|(_, c)| c);
        let held = e.holding
            || (0..N_AGENTS).any(|j| {
                let m = &self.belief.mates[j];
                j != self.me
                    && m.step + 2 >= step
                    && m.cell
                        .is_some_and(|c| Some(c) == via || plan.doors[room as usize].contains(&c))
            });
        let since = *e.since.get_or_insert(step);
        if e.req.is_none() && e.ask.is_none() {
            e.ask = Some(
                self.entered_via
                    .filter(|&(r, _)| r == room)
                    .map_or_else(|| self.nearest_door(plan, room, view.cell), |(_, c)| c),
            );
        }
        let claimed = e.req.and_then(|id| {
            view.requests
                .iter()
                .find(|r| r.msg.id == id)
                .and_then(|r| r.claimed_by)
        });
        let limit = if claimed.is_some() {
            HOLDER_ETA
        } else {
            NOBODY_COMES
        };
        if held || step > since + limit {
            *self
                .stats
                .entry(if held { "door held" } else { "went in unheld" })
                .or_insert(0) += 1;
            e.open = true;
            self.entry = Some(e);
            return None;
        }
        self.entry = Some(e);
        *self.stats.entry("waiting for a door holder").or_insert(0) += 1;
        Some(Action::Still)
    }

    /// Is a teammate who could hold the door of `room` outside it (as far
    /// as the agent knows)?
    fn holder_outside(&self, plan: &PlanMap, room: AreaIdx, step: u32) -> bool {
        (0..N_AGENTS).any(|j| {
            j != self.me
                && self.responsive(plan, j, step)
                && self.belief.trapped[j].is_none()
                && self.belief.mates[j]
                    .cell
                    .is_none_or(|c| !Self::interior(plan, c, room))
        })
    }

    /// Posts what [`Agent::door_gate`] decided during the step: a hold
    /// request, the release of a holder.
    pub(super) fn flush_hold(&mut self, out: &mut Outbox) {
        for id in std::mem::take(&mut self.release) {
            out.post(None, MsgKind::Done { request: id });
        }
        if let Some(e) = &mut self.entry
            && let Some(door) = e.ask.take()
        {
            e.req = Some(out.post(None, MsgKind::HoldDoor { room: e.room, door }));
        }
    }

    /// Hears that the holder is in place.
    pub(super) fn on_holding(&mut self, request: MsgId) {
        if let Some(e) = &mut self.entry
            && e.req == Some(request)
        {
            e.holding = true;
        }
    }

    /// Releases the door holder (to come in and help at a critical victim).
    pub(super) fn release_holder(&mut self, out: &mut Outbox) {
        if let Some(e) = &mut self.entry
            && let Some(id) = e.req.take()
        {
            out.post(None, MsgKind::Done { request: id });
            e.open = false;
            e.holding = false;
            e.since = None;
        }
    }

    /// The door of room `r` nearest to `c`.
    fn nearest_door(&self, plan: &PlanMap, r: AreaIdx, c: CellIdx) -> CellIdx {
        plan.doors[r as usize]
            .iter()
            .copied()
            .min_by_key(|&d| (plan.manhattan(d, c), d))
            .unwrap_or(c)
    }

    /// The hold candidate for a teammate's hold request.
    pub(super) fn hold_candidate(&self, ch: &Choice, r: &Request) -> Option<(Task, f64)> {
        let MsgKind::HoldDoor { door, room } = r.msg.kind else {
            return None;
        };
        if Self::interior(ch.plan, self.last_pose.0, room) {
            // In there myself: nobody holds the door from inside.
            return None;
        }
        let task = Task::Hold {
            door,
            req: Some(r.msg.id),
        };
        let d = ch.dist[door as usize].min(ch.face_dist(door));
        (d != BLOCKED && !self.cooling(task.key(), ch.step))
            .then(|| (task, HOLD_VALUE / (steps(d) + TIME_OFFSET)))
    }

    /// The holder: stand in the doorway, facing in, until released.
    pub(super) fn exec_hold(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        door: CellIdx,
        req: Option<MsgId>,
    ) -> Exec {
        let step = view.step;
        let request = req.and_then(|id| view.requests.iter().find(|r| r.msg.id == id));
        let room = request.and_then(|r| match r.msg.kind {
            MsgKind::HoldDoor { room, .. } => Some(room),
            _ => None,
        });
        let Some(room) = room else {
            // Released: step out of the doorway, away from the room.
            if view.cell == door
                && let Some(a) = self.step_out(plan, view)
            {
                return Exec::Act(a);
            }
            return Exec::Done;
        };
        if step > self.task_since + HOLD_MAX {
            return self.give_up(step + 200, req, out);
        }
        let from = request.map_or(usize::MAX, |r| r.msg.from as usize);
        if view.cell == door {
            if let Some(id) = req
                && self.arrived.insert(id)
            {
                out.post(None, MsgKind::Holding { request: id });
            }
            // Face into the room, to see (and remember) where the teammate walks.
            let inside = Dir::ALL.into_iter().find(|&d| {
                plan.step(door, d)
                    .is_some_and(|n| Self::interior(plan, n, room))
            });
            return Exec::Act(match inside {
                Some(d) if d == view.dir => Action::Still,
                Some(d) if d == view.dir.left() => Action::TurnLeft,
                Some(_) => Action::TurnRight,
                None => Action::Still,
            });
        }
        let mate_on_door = self
            .belief
            .mates
            .get(from)
            .is_some_and(|m| m.cell == Some(door) && m.step + 2 >= step);
        let goal = if mate_on_door {
            // It is passing the door: wait beside it, outside.
            let cells: Vec<CellIdx> = Dir::ALL
                .into_iter()
                .filter_map(|d| plan.step(door, d))
                .filter(|&n| !Self::interior(plan, n, room) && self.belief.free(plan, n))
                .collect();
            if cells.contains(&view.cell) {
                return Exec::Act(Action::Still);
            }
            Goal::stand(cells)
        } else {
            Goal::stand(vec![door])
        };
        match self.nav(plan, view, planner, &goal) {
            Nav::Arrived => Exec::Act(Action::Still),
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable => self.give_up(step + 200, req, out),
        }
    }

    /// One step off a door cell, away from the rooms beside it.
    fn step_out(&self, plan: &PlanMap, view: &AgentView) -> Option<Action> {
        let inside: Vec<CellIdx> = Dir::ALL
            .into_iter()
            .filter_map(|d| plan.step(view.cell, d))
            .filter(|&n| plan.room_of(n).is_some() && !plan.door[n as usize])
            .collect();
        self.step_away(plan, view, &inside)
    }
}
