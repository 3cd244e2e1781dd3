//! One faux-human agent: belief, task choice, planning and acting.
//!
//! Three levels, as in the thesis's hierarchical planner:
//! 1. **Task** (room level): the agent scores every task its belief allows —
//!    search a room, triage a victim, help with a critical victim, carry a
//!    stabilized victim, clear rubble, free a teammate, escort the medic — by
//!    value over expected time (points per step), and samples one with a
//!    softmax of temperature [`AgentParams::temperature`].
//! 2. **Goal**: the task becomes a boolean mask of target cells, to stand on
//!    or to face ([`Goal`]).
//! 3. **Path and actions**: A* over (cell, heading) plans the route; the
//!    route becomes `turn_*`, `forward_k`, `toggle` (the engineer clears the
//!    rubble on its route as it goes) and `pick_up`. Stuck detection marks what
//!    blocks the agent and replans; a task that keeps failing is dropped for a
//!    while.
//!
//! This file holds the agent's state, the act loop (`Agent::act`), the
//! choice between tasks (`choose`, which asks every task's file for its
//! candidates, in a fixed order) and the navigation all tasks share. Each
//! task lives in a file of its own, with its candidates, its execution and
//! its tests: `search.rs`, `triage.rs`, `assist.rs`, `carry.rs` (carry and
//! evacuate), `clear.rs` (the engineer's rubble clearing, and the requests
//! for it), `rescue.rs` (being trapped, and digging a teammate out),
//! `escort.rs` and `park.rs` (idle waiting). `markers.rs` and `messages.rs`
//! are not tasks: the markers placed in passing, and what the agent hears
//! and tells. `bench.rs` is the harness of the tests.
//!
//! Invariant: the agent reads only its [`AgentView`] and the public
//! [`PlanMap`]; every random draw comes from its own generator, in an order
//! fixed by its inputs (so an episode replays from its seed).

use crate::agents::belief::{Belief, VictimInfo};
use crate::agents::comms::{MsgId, MsgKind, Outbox, Request};
use crate::agents::params::{AgentParams, exp_det};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, AgentInput, Dir, MarkerCommand, N_AGENTS, Phase, Visibility};
use crate::map::{AreaIdx, CellIdx, NO_AREA, VictimType};
use crate::role::Role;
use crate::seed::{SimRng, rng};
use rand::RngExt;
use std::collections::{BTreeMap, BTreeSet};

mod assist;
mod carry;
mod clear;
mod escort;
mod hold;
mod markers;
mod messages;
mod park;
mod reliance;
mod rescue;
mod search;
mod triage;

use carry::Carried;

/// A room-level task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Task {
    Idle,
    /// Look at the unseen floor of a room (`since`: cells seen after this step count).
    Search {
        room: AreaIdx,
        since: u32,
        target: Option<CellIdx>,
    },
    /// Medic: stabilize the victim on a cell.
    Triage {
        victim: CellIdx,
    },
    /// Stand within the critical radius of a critical victim until the medic has stabilized it.
    Assist {
        victim: CellIdx,
        req: Option<MsgId>,
    },
    /// Pick up the stabilized victim on a cell (then evacuate it).
    Carry {
        victim: CellIdx,
        req: Option<MsgId>,
    },
    /// Bring the carried victim to a zone of its type.
    Evacuate,
    /// Engineer: reach `target`, clearing rubble on the way.
    Clear {
        target: CellIdx,
        req: Option<MsgId>,
    },
    /// Engineer: dig a trapped teammate out.
    Rescue {
        cell: CellIdx,
        req: Option<MsgId>,
    },
    /// Engineer: stay near the medic (ready for rubble and critical victims).
    Escort {
        mate: usize,
    },
    /// Stand in a doorway while a teammate is inside (no engineer to dig it out).
    Hold {
        door: CellIdx,
        req: Option<MsgId>,
    },
}

impl Task {
    /// Identity of a task for cooldowns and stickiness.
    fn key(&self) -> (u8, u32) {
        match *self {
            Task::Idle => (0, 0),
            Task::Search { room, .. } => (1, room as u32),
            Task::Triage { victim } => (2, victim),
            Task::Assist { victim, .. } => (3, victim),
            Task::Carry { victim, .. } => (4, victim),
            Task::Evacuate => (5, 0),
            Task::Clear { target, .. } => (6, target),
            Task::Rescue { cell, .. } => (7, cell),
            Task::Escort { mate } => (8, mate as u32),
            Task::Hold { door, .. } => (9, door),
        }
    }

    fn request(&self) -> Option<MsgId> {
        match *self {
            Task::Assist { req, .. }
            | Task::Carry { req, .. }
            | Task::Clear { req, .. }
            | Task::Rescue { req, .. }
            | Task::Hold { req, .. } => req,
            _ => None,
        }
    }

    /// Short name (for statistics and debugging).
    pub fn name(&self) -> &'static str {
        match self {
            Task::Idle => "idle",
            Task::Search { .. } => "search",
            Task::Triage { .. } => "triage",
            Task::Assist { .. } => "assist",
            Task::Carry { .. } => "carry",
            Task::Evacuate => "evacuate",
            Task::Clear { .. } => "clear",
            Task::Rescue { .. } => "rescue",
            Task::Escort { .. } => "escort",
            Task::Hold { .. } => "hold",
        }
    }
}

enum Nav {
    Arrived,
    Move(Action),
    Unreachable,
}

enum Exec {
    Act(Action),
    Done,
}

/// Utility = value / (steps + this), in points per step.
const TIME_OFFSET: f64 = 5.0;
/// Steps after which an agent doubts rubble it saw.
const STALE_RUBBLE: u32 = 150;
/// Utility multiplier of a task in a known threat room while no engineer
/// can be counted on to dig the agent out.
const NO_DIGGER_THREAT: f64 = 0.02;

#[derive(Clone, Debug)]
pub(crate) struct Agent {
    /// Field-of-view geometry, to imagine what a pose would show (on the belief).
    vis: Visibility,
    scratch: Vec<CellIdx>,
    pub(crate) me: usize,
    role: Role,
    params: AgentParams,
    rng: SimRng,
    pub(crate) belief: Belief,
    pub(crate) task: Task,
    task_since: u32,
    route: Vec<(CellIdx, Dir)>,
    route_goal: Option<Goal>,
    latency: u32,
    last_pose: (CellIdx, Dir),
    last_action: Action,
    /// Consecutive forward moves that did not move the agent.
    blocked: u32,
    /// Times the agent got stuck during the current task.
    stuck: u32,
    /// Cells treated as blocked until a step (teammates in the way, dead ends).
    avoid: Vec<(CellIdx, u32)>,
    /// Tasks not to take again before a step.
    cooldown: BTreeMap<(u8, u32), u32>,
    carried: Option<Carried>,
    /// Medic: types of the victims it triaged, by the cell they lay on.
    triaged: BTreeMap<CellIdx, VictimType>,
    /// Requests this agent posted and that are still open, by (kind, cell).
    posted: BTreeMap<(u8, CellIdx), MsgId>,
    /// Rubble this agent asked the engineer to clear, by request.
    clear_targets: BTreeMap<MsgId, Vec<CellIdx>>,
    /// When each posted request was sent.
    posted_at: BTreeMap<(u8, CellIdx), u32>,
    /// (cell, marker kind) already decided on, so each is drawn once.
    marker_decided: BTreeSet<(CellIdx, u8)>,
    reconsider: bool,
    last_choice: u32,
    trapped_posted: Option<u32>,
    /// The open request about this agent being trapped.
    trapped_req: Option<MsgId>,
    pickup_cell: Option<CellIdx>,
    pending_marker: Option<MarkerCommand>,
    /// Medic: first step it waited at the current critical victim.
    waiting: Option<u32>,
    /// Medic: critical victims left for later with their gather request open.
    deferred: BTreeSet<CellIdx>,
    /// Helper: gather requests it announced being in place for.
    arrived: BTreeSet<MsgId>,
    /// Where the agent waits out of the way.
    park_at: Option<CellIdx>,
    /// Steps spent waiting for a teammate to clear the only way.
    mate_wait: u32,
    /// The last goal A* could not reach, with the belief version and step.
    failed: Option<(Goal, u32, u32)>,
    /// A cell hidden behind rubble to ask the engineer about.
    pending_clear: Option<CellIdx>,
    /// Search targets found unreachable during the current search.
    skip: Vec<CellIdx>,
    /// Poses the agent looked from during the current search.
    looked: Vec<(CellIdx, Dir)>,
    spoke_in_planning: bool,
    /// Room reports already made (room, status).
    reported: BTreeSet<(AreaIdx, u8)>,
    /// Requests only a teammate's role could serve that it left unanswered
    /// (since its last answer to anything), by teammate.
    ignored: [u32; N_AGENTS],
    /// Requests of this agent someone answered.
    responded: BTreeSet<MsgId>,
    /// Teammates' requests this agent said it cannot take.
    answered: BTreeSet<MsgId>,
    /// Medic: calls for the medic it took, by the victim's cell.
    serving: BTreeMap<CellIdx, MsgId>,
    /// Roles (by index) no teammate of which can be counted on this step.
    without: [bool; 3],
    /// Cells of teammates that never move (obstacles).
    still_mates: Vec<CellIdx>,
    /// Cells the agent, or a teammate it saw, stood on (no armed plate there).
    trod: Vec<bool>,
    /// No engineer to count on, and a teammate to hold doors: go into rooms
    /// with a door holder (see `hold.rs`).
    gating: bool,
    /// The room the agent is going into or is in, and its door holder.
    entry: Option<hold::Entry>,
    /// Hold requests to close at the end of the step.
    release: Vec<MsgId>,
    /// The last room the agent came into, and the cell it came in by.
    entered_via: Option<(AreaIdx, CellIdx)>,
    /// Steps spent per task kind (statistics).
    pub(crate) task_steps: BTreeMap<&'static str, u32>,
    /// Counts of planning failures (statistics for tuning).
    pub(crate) stats: BTreeMap<&'static str, u32>,
}

impl Agent {
    /// A new random stream, the rest unchanged ([`super::Team::reseed`]).
    pub(crate) fn reseed(&mut self, seed: u64) {
        self.rng = rng(seed);
    }

    pub(crate) fn new(
        plan: &PlanMap,
        me: usize,
        params: AgentParams,
        seed: u64,
        vis: Visibility,
    ) -> Agent {
        Agent {
            vis,
            scratch: Vec::new(),
            me,
            role: plan.roles[me],
            params,
            rng: rng(seed),
            belief: Belief::new(plan, me),
            task: Task::Idle,
            task_since: 0,
            route: Vec::new(),
            route_goal: None,
            latency: 0,
            last_pose: (CellIdx::MAX, Dir::North),
            last_action: Action::Still,
            blocked: 0,
            stuck: 0,
            avoid: Vec::new(),
            cooldown: BTreeMap::new(),
            carried: None,
            triaged: BTreeMap::new(),
            posted: BTreeMap::new(),
            posted_at: BTreeMap::new(),
            clear_targets: BTreeMap::new(),
            marker_decided: BTreeSet::new(),
            reconsider: false,
            last_choice: 0,
            trapped_posted: None,
            trapped_req: None,
            pickup_cell: None,
            pending_clear: None,
            park_at: None,
            mate_wait: 0,
            failed: None,
            waiting: None,
            deferred: BTreeSet::new(),
            arrived: BTreeSet::new(),
            pending_marker: None,
            skip: Vec::new(),
            looked: Vec::new(),
            spoke_in_planning: false,
            reported: BTreeSet::new(),
            ignored: [0; N_AGENTS],
            responded: BTreeSet::new(),
            answered: BTreeSet::new(),
            serving: BTreeMap::new(),
            without: [false; 3],
            still_mates: Vec::new(),
            trod: vec![false; plan.len()],
            gating: false,
            entry: None,
            release: Vec::new(),
            entered_via: None,
            task_steps: BTreeMap::new(),
            stats: BTreeMap::new(),
        }
    }

    pub(crate) fn params(&self) -> &AgentParams {
        &self.params
    }

    fn chance(&mut self, p: f64) -> bool {
        if p <= 0.0 {
            false
        } else if p >= 1.0 {
            true
        } else {
            self.rng.random_bool(p)
        }
    }

    /// One step of the agent: the input for the simulator's next step.
    pub(crate) fn act(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
    ) -> AgentInput {
        let news = self.belief.observe(plan, view);
        for m in view.messages {
            self.belief.hear(plan, m);
            self.note_answer(m);
            self.on_message(plan, view, m, out);
        }
        self.on_events(plan, view, out);
        self.review_teammates(plan, view, out);
        self.tread(plan, view);
        self.track_pose(view);
        match view.phase {
            Phase::Planning => {
                // Agents pick their first rooms one after the other, hearing the
                // earlier picks, as teams split the building while planning.
                if view.step == 1 + 2 * self.me as u32 {
                    self.choose(plan, view, planner, out);
                    self.latency = 0;
                }
                return self.planning_talk(plan, view, out);
            }
            Phase::Ended => return AgentInput::default(),
            Phase::Mission => {}
        }
        if view.carrying && self.carried.is_none() {
            self.on_picked_up(plan, view, out);
        } else if !view.carrying && self.carried.is_some() {
            self.on_released(view, out);
        }
        if news.new_victim || news.victim_changed {
            self.reconsider = true;
        }
        for &c in &news.found {
            self.report_found(plan, c, out);
        }
        self.check_done(plan, view, out);
        let mut action = Action::Still;
        if self.latency > 0 {
            self.latency -= 1;
        } else {
            for _ in 0..3 {
                let due = self.reconsider && view.step >= self.last_choice + 4;
                // An idle agent looks for work again every few steps, not every step.
                let idle_due = self.task == Task::Idle
                    && (view.step >= self.last_choice + 4 || self.task_since == view.step);
                if idle_due || due {
                    self.reconsider = false;
                    self.choose(plan, view, planner, out);
                    if self.latency > 0 {
                        self.latency -= 1;
                        break;
                    }
                }
                match self.execute(plan, view, planner, out) {
                    Exec::Act(a) => {
                        action = a;
                        break;
                    }
                    Exec::Done => self.end_task(view.step),
                }
            }
        }
        self.flush_hold(out);
        if let Some(c) = self.pending_clear.take() {
            self.request_clear(plan, view, planner, &Goal::face(vec![c]), 20, out);
        }
        // Requests of mine that went unanswered are withdrawn, to be asked again.
        let step = view.step;
        let stale: Vec<(u8, CellIdx)> = self
            .posted_at
            .iter()
            .filter(|&(k, &at)| k.0 == 2 && at + 400 < step)
            .map(|(k, _)| *k)
            .collect();
        for k in stale {
            self.posted_at.remove(&k);
            if let Some(id) = self.posted.remove(&k) {
                out.post(None, MsgKind::Cancel { request: id });
            }
        }
        *self.task_steps.entry(self.task.name()).or_insert(0) += 1;
        if self.chance(self.params.mistakes.slip) {
            action = [
                Action::TurnLeft,
                Action::TurnRight,
                Action::Forward1,
                Action::Still,
            ][self.rng.random_range(0..4usize)];
        }
        let marker = self
            .pending_marker
            .take()
            .or_else(|| self.marker_opportunity(plan, view));
        if action == Action::PickUp {
            self.pickup_cell = plan.step(view.cell, view.dir);
        }
        self.last_action = action;
        AgentInput { action, marker }
    }

    // ----- bookkeeping -----

    /// Ends the current task if the belief says it is complete.
    fn check_done(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
        match self.task {
            Task::Triage { victim } => {
                if let Some(v) = self.belief.victims.get(&victim).copied()
                    && v.stabilized
                {
                    self.after_triage(plan, view, out, victim, v);
                    self.end_task(view.step);
                }
            }
            Task::Assist { victim, .. }
                if self
                    .belief
                    .victims
                    .get(&victim)
                    .is_some_and(|v| v.stabilized) =>
            {
                self.end_task(view.step);
                self.reconsider = false;
            }
            _ => {}
        }
    }

    /// Has another agent taken request `id`?
    fn taken_by_other(&self, view: &AgentView, id: Option<MsgId>) -> bool {
        let Some(id) = id else { return false };
        view.requests
            .iter()
            .any(|r| r.msg.id == id && r.claimed_by.is_some_and(|(a, _)| a as usize != self.me))
    }

    /// Is request `id` open and taken by this agent?
    fn holds(&self, view: &AgentView, id: MsgId) -> bool {
        view.requests
            .iter()
            .any(|r| r.msg.id == id && r.claimed_by.is_some_and(|(a, _)| a as usize == self.me))
    }

    fn track_pose(&mut self, view: &AgentView) {
        let pose = (view.cell, view.dir);
        let forward = matches!(
            self.last_action,
            Action::Forward1 | Action::Forward2 | Action::Forward3
        );
        if pose.0 != self.last_pose.0 {
            self.blocked = 0;
        } else if forward {
            self.blocked += 1;
        }
        self.last_pose = pose;
        let step = view.step;
        self.avoid.retain(|&(_, until)| until > step);
    }

    fn end_task(&mut self, step: u32) {
        self.start_task(Task::Idle, step);
    }

    /// Takes up `task` from `step`, forgetting the previous task's progress.
    fn start_task(&mut self, task: Task, step: u32) {
        self.task = task;
        self.task_since = step;
        self.route_goal = None;
        self.stuck = 0;
        self.skip.clear();
        self.looked.clear();
        self.waiting = None;
    }

    /// The current task is not taken up again before `until`.
    fn cool_task(&mut self, until: u32) {
        self.cooldown.insert(self.task.key(), until);
    }

    /// Gives the current task up until `until`, declining the request it served.
    fn give_up(&mut self, until: u32, req: Option<MsgId>, out: &mut Outbox) -> Exec {
        self.cool_task(until);
        if let Some(req) = req {
            out.post(None, MsgKind::Decline { request: req });
        }
        Exec::Done
    }

    fn cooling(&self, key: (u8, u32), step: u32) -> bool {
        self.cooldown.get(&key).is_some_and(|&u| u > step)
    }

    fn forward_cost(&self, plan: &PlanMap, carrying: bool) -> u32 {
        let (free, loaded) = plan.speeds[self.me];
        let v = if carrying { loaded } else { free };
        (100.0 / v.clamp(0.05, 3.0)).round() as u32
    }

    /// Cost of entering `c` for this agent now ([`BLOCKED`] if it will not).
    /// Rubble not seen for [`STALE_RUBBLE`] steps may have been cleared: the
    /// agent will try its luck there, at a price.
    fn cell_cost(&self, plan: &PlanMap, step: u32, c: CellIdx, fwd: u32, rubble_ok: bool) -> u32 {
        let i = c as usize;
        if !plan.walk[i] || self.belief.occupied[i] {
            return BLOCKED;
        }
        let mut k = fwd;
        let h = self.belief.rubble[i];
        if h > 0 {
            if rubble_ok {
                k += 100 * h as u32;
            } else if self.belief.seen[i] + STALE_RUBBLE < step + 1 && !self.without(Role::Engineer)
            {
                // (Nobody clears rubble while no engineer can be counted on.)
                k += 1500;
            } else {
                return BLOCKED;
            }
        }
        if !self.still_mates.is_empty() && self.still_mate_at(c) {
            return BLOCKED;
        }
        if self.belief.threat[i] {
            let armed = self
                .belief
                .collapsed
                .get(&c)
                .is_none_or(|&at| step >= at + plan.collapse_rearm_steps);
            if self.gating && armed {
                // A plate that fired and may fire again: a last resort
                // while nobody digs.
                k += hold::ARMED_PLATE;
            } else {
                k += 2000;
            }
        }

        for (j, m) in self.belief.mates.iter().enumerate() {
            if j != self.me && m.cell == Some(c) && m.step + 3 >= step {
                k += 300;
            }
        }
        if self.avoid.iter().any(|&(a, _)| a == c) {
            return BLOCKED;
        }
        k
    }

    // ----- navigation -----

    fn route_ok(&self, plan: &PlanMap, step: u32, j: usize, fwd: u32, rubble_ok: bool) -> bool {
        self.route.iter().skip(j + 1).take(10).all(|&(c, _)| {
            c == self.route[j].0 || self.cell_cost(plan, step, c, fwd, rubble_ok) != BLOCKED
        })
    }

    fn plan_route(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        goal: &Goal,
    ) -> bool {
        let rubble_ok = self.role == Role::Engineer;
        let fwd = self.forward_cost(plan, view.carrying);
        let step = view.step;
        let mut path = std::mem::take(&mut self.route);
        let this = &*self;
        let ok = planner.astar(
            plan,
            view.cell,
            view.dir,
            goal,
            100,
            fwd,
            plan.len() * 4,
            |c| this.cell_cost(plan, step, c, fwd, rubble_ok),
            &mut path,
        );
        self.route = path;
        self.route_goal = ok.then(|| goal.clone());
        ok
    }

    fn nav(&mut self, plan: &PlanMap, view: &AgentView, planner: &mut Planner, goal: &Goal) -> Nav {
        if goal.reached(plan, view.cell, view.dir) {
            return Nav::Arrived;
        }
        let rubble_ok = self.role == Role::Engineer;
        let fwd = self.forward_cost(plan, view.carrying);
        if self.blocked >= self.params.stuck_steps {
            // Something we cannot see as an obstacle (a teammate, usually) is in the way.
            self.blocked = 0;
            self.stuck += 1;
            *self.stats.entry("blocked").or_insert(0) += 1;
            if let Some(ahead) = plan.step(view.cell, view.dir) {
                let until = view.step + 12 + self.rng.random_range(0..12u32);
                self.avoid.push((ahead, until));
            }
            self.route_goal = None;
        }
        let mut pos = None;
        if self.route_goal.as_ref() == Some(goal) {
            pos = self.route.iter().position(|&p| p == (view.cell, view.dir));
            if let Some(j) = pos
                && !self.route_ok(plan, view.step, j, fwd, rubble_ok)
            {
                pos = None;
            }
        }
        let j = match pos {
            Some(j) => {
                self.mate_wait = 0;
                j
            }
            None => {
                if let Some((g, version, at)) = &self.failed
                    && g == goal
                    && *version == self.belief.version
                    && view.step < at + 6
                {
                    // Nothing changed since the last try: still unreachable.
                    return Nav::Unreachable;
                }
                if !self.plan_route(plan, view, planner, goal) {
                    self.failed = Some((goal.clone(), self.belief.version, view.step));
                    if !self.avoid.is_empty() {
                        // Only a teammate in the way? Then wait for it to pass.
                        let saved = std::mem::take(&mut self.avoid);
                        let open = self.plan_route(plan, view, planner, goal);
                        self.avoid = saved;
                        self.route_goal = None;
                        self.mate_wait += 1;
                        if open && self.mate_wait <= 24 {
                            *self.stats.entry("waiting for a teammate").or_insert(0) += 1;
                            return Nav::Move(self.look_around(view));
                        }
                    }
                    let k: &'static str = match self.task {
                        Task::Evacuate => "unreachable: evacuate",
                        Task::Search { .. } => "unreachable: search",
                        Task::Triage { .. } => "unreachable: triage",
                        Task::Carry { .. } => "unreachable: carry",
                        Task::Assist { .. } => "unreachable: assist",
                        _ => "unreachable: other",
                    };
                    *self.stats.entry(k).or_insert(0) += 1;
                    return Nav::Unreachable;
                }
                0
            }
        };
        if j + 1 >= self.route.len() {
            self.route_goal = None;
            return Nav::Move(Action::Still);
        }
        let (nc, nd) = self.route[j + 1];
        if self.gating || self.entry.is_some() {
            let ahead: Vec<CellIdx> = self.route[j + 1..]
                .iter()
                .take(12)
                .map(|&(c, _)| c)
                .collect();
            if let Some(a) = self.door_gate(plan, view, nc, &ahead) {
                return Nav::Move(a);
            }
        }
        if nc == view.cell {
            return Nav::Move(if nd == view.dir.left() {
                Action::TurnLeft
            } else {
                Action::TurnRight
            });
        }
        if self.belief.rubble[nc as usize] > 0 {
            return Nav::Move(if rubble_ok {
                Action::Toggle
            } else {
                Action::Still
            });
        }
        // A teammate in the way: give way if it has priority, else wait for it.
        for (m, mate) in self.belief.mates.iter().enumerate() {
            if m != self.me && mate.cell == Some(nc) && mate.step == view.step {
                self.blocked += 1;
                let digging = matches!(self.task, Task::Rescue { .. } | Task::Clear { .. });
                let yields = (mate.carrying && !view.carrying || m < self.me) && !digging;
                if yields && self.blocked >= 2 {
                    self.avoid.push((nc, view.step + 10));
                    self.route_goal = None;
                    // Back off out of the way of a carrier.
                    if mate.carrying
                        && !view.carrying
                        && let Some(a) = self.step_away(plan, view, &[nc])
                    {
                        return Nav::Move(a);
                    }
                }
                return Nav::Move(Action::Still);
            }
        }
        let mut k = 1;
        while k < 3 && j + k + 1 < self.route.len() {
            let (c2, d2) = self.route[j + k + 1];
            let crossing =
                self.gating && plan.area[c2 as usize] != plan.area[self.route[j + k].0 as usize];
            if d2 == nd
                && c2 != self.route[j + k].0
                && self.belief.rubble[c2 as usize] == 0
                && !crossing
            {
                k += 1;
            } else {
                break;
            }
        }
        Nav::Move(match k {
            1 => Action::Forward1,
            2 => Action::Forward2,
            _ => Action::Forward3,
        })
    }

    // ----- task choice -----

    /// Fills the planner's distance field from the agent's cell.
    fn distances_from_here(
        &self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        fwd: u32,
        rubble_ok: bool,
    ) {
        let step = view.step;
        planner.distances(plan, view.cell, |c| {
            self.cell_cost(plan, step, c, fwd, rubble_ok)
        });
    }

    /// Every task the agent could take now, with its utility, in a fixed
    /// order (victims, requests, SOS markers, rooms, escort, idle); and the
    /// victims it cannot reach (rubble hides them). `dist`: route costs from
    /// the agent's cell.
    fn candidates(
        &self,
        plan: &PlanMap,
        view: &AgentView,
        dist: &[u32],
    ) -> (Vec<(Task, f64)>, Vec<CellIdx>) {
        let step = view.step;
        let [p_reg, p_crit] = plan.points.map(f64::from);
        let ch = Choice {
            plan,
            requests: view.requests,
            step,
            me: self.me,
            dist,
            p_reg,
            p_crit,
        };
        let mut cands: Vec<(Task, f64)> = Vec::new();
        // Victims.
        let mut unreachable_victims = Vec::new();
        for (&c, v) in &self.belief.victims {
            let cand = if v.stabilized {
                self.carry_candidate(&ch, c, v)
            } else if self.role == Role::Medic {
                self.triage_candidate(&ch, c, v, &mut unreachable_victims)
            } else {
                self.assist_victim_candidate(&ch, c, v)
            };
            cands.extend(cand);
        }
        // Requests (each matches at most one kind).
        for r in view.requests {
            if r.msg.from as usize == self.me || ch.claimed_by_other(r.cell()) {
                continue;
            }
            cands.extend(self.rescue_candidate(&ch, r));
            cands.extend(self.clear_candidate(&ch, r));
            cands.extend(self.assist_request_candidate(&ch, r));
            cands.extend(self.hold_candidate(&ch, r));
        }
        self.sos_candidates(&ch, &mut cands);
        self.marker_clear_candidates(&ch, &mut cands);
        // Rooms.
        self.search_candidates(&ch, &mut cands);
        // Escort.
        cands.extend(self.escort_candidate(&ch));
        cands.push((Task::Idle, 1e-4));
        (cands, unreachable_victims)
    }

    /// Chooses the next task: one of [`Agent::candidates`], drawn by
    /// [`Agent::sample`] after hysteresis for the current task. The order of
    /// the candidates and the draws are part of the agent's behaviour:
    /// changing them changes every episode.
    fn choose(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
    ) {
        let step = view.step;
        self.last_choice = step;
        if view.carrying {
            if self.task != Task::Evacuate {
                self.task = Task::Evacuate;
                self.route_goal = None;
            }
            self.answer_requests(plan, view, out);
            return;
        }
        let rubble_ok = self.role == Role::Engineer;
        let fwd = self.forward_cost(plan, false);
        self.distances_from_here(plan, view, planner, fwd, rubble_ok);
        self.notice_trapped(plan, view, planner, out, fwd, rubble_ok);
        let (mut cands, unreachable_victims) = self.candidates(plan, view, planner.dist());
        // Hysteresis for the current task.
        let current = self.task.key();
        let committed = self.task.request().is_some_and(|r| self.holds(view, r));
        for (t, u) in &mut cands {
            if t.key() == current && current.0 != 0 {
                *u *= self.params.stickiness;
                if committed {
                    *u *= self.params.commitment;
                }
            }
        }
        let pick = self.sample(&cands);
        let chosen = cands[pick].0.clone();
        // Ask the engineer about the most valuable victim rubble hides.
        if self.role != Role::Engineer
            && plan.agent_with(Role::Engineer).is_some()
            && let Some(&c) = unreachable_victims.first()
        {
            let v = self.belief.victims.get(&c).map_or(10, |v| {
                if v.critical() {
                    plan.points[1]
                } else {
                    plan.points[0]
                }
            });
            self.request_clear(plan, view, planner, &Goal::face(vec![c]), v, out);
        }
        if chosen.key() != current || self.task == Task::Idle {
            self.switch_to(plan, view, chosen, out);
        }
        self.answer_requests(plan, view, out);
    }

    /// Non-engineers go into threat rooms reluctantly unless the engineer is near.
    fn threat_factor(&self, plan: &PlanMap, c: CellIdx, step: u32) -> f64 {
        if self.role == Role::Engineer {
            return 1.0;
        }
        let Some(r) = plan.room_of(c) else {
            return 1.0;
        };
        if !self.belief.rooms[r as usize].threat {
            return 1.0;
        }
        if self.without(Role::Engineer) {
            // A collapse there would trap for good: with a teammate to hold
            // the door, go in as anywhere else (see `hold.rs`); alone, only
            // from inside.
            return if self.gating || plan.room_of(self.last_pose.0) == Some(r) {
                1.0
            } else {
                NO_DIGGER_THREAT
            };
        }
        if let Some(e) = plan.agent_with(Role::Engineer)
            && let Some(ec) = self.belief.mates[e].cell
            && self.belief.mates[e].step + 60 > step
            && plan.manhattan(ec, c) <= 12
        {
            return 0.9;
        }
        self.params.threat_aversion
    }

    /// Softmax draw over utilities (argmax when the temperature is 0).
    fn sample(&mut self, cands: &[(Task, f64)]) -> usize {
        let mut best = 0;
        for (i, (_, u)) in cands.iter().enumerate() {
            if *u > cands[best].1 {
                best = i;
            }
        }
        let temp = self.params.temperature;
        if temp <= 0.0 || cands.len() == 1 {
            return best;
        }
        let umax = cands[best].1;
        let weights: Vec<f64> = cands
            .iter()
            .map(|(_, u)| exp_det((u - umax) / temp))
            .collect();
        let total: f64 = weights.iter().sum();
        let mut x = self.rng.random_range(0.0..total);
        for (i, w) in weights.iter().enumerate() {
            if x < *w {
                return i;
            }
            x -= w;
        }
        best
    }

    fn switch_to(&mut self, plan: &PlanMap, view: &AgentView, task: Task, out: &mut Outbox) {
        // Leave the old task politely.
        if let Some(req) = self.task.request()
            && self.task.request() != task.request()
            && self.holds(view, req)
        {
            out.post(None, MsgKind::Decline { request: req });
        }
        if let Task::Triage { victim } = self.task
            && !self.deferred.contains(&victim)
            && let Some(id) = self.posted.remove(&(1, victim))
        {
            out.post(None, MsgKind::Cancel { request: id });
        }
        if let Task::Triage { victim } = self.task
            && self.task != task
            && let Some(id) = self.serving.remove(&victim)
        {
            out.post(None, MsgKind::Decline { request: id });
        }
        if let Task::Triage { victim } = task {
            self.deferred.remove(&victim);
            // A teammate called the medic to this victim: answer.
            if let Some(r) = view.requests.iter().find(|r| {
                matches!(r.msg.kind, MsgKind::NeedMedic { victim: v, .. } if plan.manhattan(v, victim) <= 1)
                    && r.claimed_by.is_none()
                    && !self.serving.values().any(|&id| id == r.msg.id)
            }) {
                self.serving.insert(victim, r.msg.id);
                out.post(None, MsgKind::Accept { request: r.msg.id });
            }
        }
        let step = view.step;
        if let Some(req) = task.request()
            && view
                .requests
                .iter()
                .any(|r| r.msg.id == req && r.claimed_by.is_none())
            && self.chance(self.params.chat.acknowledge)
        {
            out.post(None, MsgKind::Accept { request: req });
        }
        if let Task::Triage { victim } = task
            && self
                .belief
                .victims
                .get(&victim)
                .is_some_and(VictimInfo::critical)
            && !self.posted.contains_key(&(1, victim))
        {
            let room = plan.room_of(victim).unwrap_or(NO_AREA);
            let id = out.post(None, MsgKind::Gather { victim, room });
            self.posted.insert((1, victim), id);
        }
        // The room a search or a triage takes the agent to.
        let room_of = |task: &Task| match *task {
            Task::Search { room, .. } => Some(room),
            Task::Triage { victim } => plan.room_of(victim),
            _ => None,
        };
        if let Some(room) = room_of(&task)
            && room_of(&self.task) != Some(room)
            && self.chance(self.params.chat.announce_search)
        {
            out.post(None, MsgKind::Heading { room });
        }
        let new_kind = task.key() != self.task.key();
        self.start_task(task, step);
        if new_kind && self.params.decision_latency > 0 {
            self.latency = self.rng.random_range(0..=2 * self.params.decision_latency);
        }
    }

    // ----- executing tasks -----

    /// One step of the current task (each task's `exec_*` is in its file).
    fn execute(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
    ) -> Exec {
        let step = view.step;
        if self.stuck >= 4 || step > self.task_since + 1500 {
            *self
                .stats
                .entry(if self.stuck >= 4 {
                    "abandoned: stuck"
                } else {
                    "abandoned: timeout"
                })
                .or_insert(0) += 1;
            let req = self.task.request().filter(|&req| self.holds(view, req));
            return self.give_up(step + 150, req, out);
        }
        match self.task.clone() {
            Task::Idle => Exec::Act(self.park(plan, view, planner)),
            Task::Search {
                room,
                since,
                target,
            } => self.exec_search(plan, view, planner, out, room, since, target),
            Task::Triage { victim } => self.exec_triage(plan, view, planner, out, victim),
            Task::Assist { victim, req } => self.exec_assist(plan, view, planner, out, victim, req),
            Task::Carry { victim, .. } => self.exec_carry(plan, view, planner, victim),
            Task::Evacuate => self.exec_evacuate(plan, view, planner, out),
            Task::Rescue { cell, req } => self.exec_rescue(plan, view, planner, out, cell, req),
            Task::Clear { target, req } => self.exec_clear(plan, view, planner, out, target, req),
            Task::Escort { mate } => self.exec_escort(plan, view, planner, mate),
            Task::Hold { door, req } => self.exec_hold(plan, view, planner, out, door, req),
        }
    }
}

/// What the task files' candidate functions read while the agent chooses.
struct Choice<'a> {
    plan: &'a PlanMap,
    /// The team's open requests.
    requests: &'a [Request],
    step: u32,
    me: usize,
    /// Route cost (100 per step) from the agent's cell to every cell ([`BLOCKED`]: unreachable).
    dist: &'a [u32],
    /// Points of a regular and of a critical victim.
    p_reg: f64,
    p_crit: f64,
}

impl Choice<'_> {
    /// Route cost to a cell from which the agent faces `c`.
    fn face_dist(&self, c: CellIdx) -> u32 {
        let mut best = BLOCKED;
        for d in Dir::ALL {
            if let Some(n) = self.plan.step(c, d) {
                best = best.min(self.dist[n as usize]);
            }
        }
        best
    }

    /// Has a teammate claimed a request about `cell` (in the last 600 steps)?
    fn claimed_by_other(&self, cell: CellIdx) -> bool {
        self.requests.iter().any(|r| {
            r.cell() == cell
                && r.claimed_by
                    .is_some_and(|(a, at)| a as usize != self.me && at + 600 > self.step)
        })
    }

    /// The open gather request about the victim on `cell`.
    fn gather_req(&self, cell: CellIdx) -> Option<&Request> {
        self.requests
            .iter()
            .find(|r| matches!(r.msg.kind, MsgKind::Gather { victim, .. } if victim == cell))
    }
}

/// Route cost in steps.
fn steps(d: u32) -> f64 {
    d as f64 / 100.0
}

/// Cells within Euclidean `r` of `c` (inside the grid), `c` included.
fn disc(plan: &PlanMap, c: CellIdx, r: u32) -> Vec<CellIdx> {
    let (row, col) = plan.row_col(c);
    let r = r as usize;
    let mut out = Vec::new();
    for rr in row.saturating_sub(r)..=(row + r).min(plan.height - 1) {
        for cc in col.saturating_sub(r)..=(col + r).min(plan.width - 1) {
            let x = plan.idx(rr, cc);
            if plan.dist2(x, c) <= (r * r) as u32 {
                out.push(x);
            }
        }
    }
    out
}

/// Walkable cells within Manhattan distance `r` of `c` (but `c`).
fn ring(plan: &PlanMap, c: CellIdx, r: u32) -> Vec<CellIdx> {
    disc(plan, c, r)
        .into_iter()
        .filter(|&x| x != c && plan.walk[x as usize] && plan.manhattan(x, c) <= r)
        .collect()
}

/// Distance to the nearest cell within the critical radius of `c`.
fn near_dist(plan: &PlanMap, dist: &[u32], c: CellIdx, r: u32) -> u32 {
    disc(plan, c, r)
        .into_iter()
        .filter(|&x| x != c)
        .map(|x| dist[x as usize])
        .min()
        .unwrap_or(BLOCKED)
}
#[cfg(test)]
mod bench;

#[cfg(test)]
mod tests {
    use super::bench::{Bench, ENGINEER, MEDIC};
    use super::*;

    const ROOM: [&str; 6] = [
        "############",
        "#..........#",
        "#....A.....#",
        "#..........#",
        "#a........b#",
        "############",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 10, Dir::West), (3, 10, Dir::West), (2, 9, Dir::West)];

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn candidates_come_in_a_fixed_order() {
        // `choose` draws over the candidates in this order (victims,
        // requests, rooms, escort, idle), so the order is behaviour: a task
        // file that pushed its candidates elsewhere would fail here.
        let mut b = Bench::new(&ROOM, POSES);
        b.step();
        let target = b.at(1, 1);
        b.post(
            MEDIC,
            MsgKind::ClearRubble {
                target,
                room: 0,
                value: 20,
            },
        );
        b.step();
        let group = |t: &Task| match t {
            Task::Triage { .. } | Task::Assist { .. } | Task::Carry { .. } => 0,
            Task::Clear { .. } | Task::Rescue { .. } | Task::Hold { .. } => 1,
            Task::Search { .. } => 2,
            Task::Escort { .. } => 3,
            Task::Idle => 4,
            Task::Evacuate => 9,
        };
        let mut kinds = BTreeSet::new();
        for i in [MEDIC, ENGINEER] {
            let (cands, _) = b.candidates(i);
            let groups: Vec<u8> = cands.iter().map(|(t, _)| group(t)).collect();
            assert!(groups.windows(2).all(|w| w[0] <= w[1]), "{cands:?}");
            assert_eq!(cands.last().map(|c| &c.0), Some(&Task::Idle));
            kinds.extend(groups);
        }
        // Victims (the medic's triage), requests (the engineer's clear) and rooms.
        assert!(
            kinds.is_superset(&BTreeSet::from([0, 1, 2, 4])),
            "{kinds:?}"
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn greedy_sampling_takes_the_best_without_a_draw() {
        let greedy = AgentParams {
            temperature: 0.0,
            ..AgentParams::default()
        };
        let mut b = Bench::with_params(&ROOM, POSES, &greedy);
        let a = &mut b.agents[MEDIC];
        let before = a.rng.clone();
        let cands = [(Task::Idle, 0.1), (Task::Evacuate, 0.3), (Task::Idle, 0.2)];
        assert_eq!(a.sample(&cands), 1);
        assert_eq!(a.rng, before, "no random draw at temperature 0");
        // With a temperature, equal utilities are both drawn.
        let mut b = Bench::new(&ROOM, POSES);
        let a = &mut b.agents[MEDIC];
        a.params.temperature = 1.0;
        let picks: BTreeSet<usize> = (0..64)
            .map(|_| a.sample(&[(Task::Idle, 1.0), (Task::Evacuate, 1.0)]))
            .collect();
        assert_eq!(picks, BTreeSet::from([0, 1]));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn seen_rubble_blocks_walkers_until_it_is_old() {
        let mut b = Bench::new(&ROOM, POSES);
        let c = b.at(3, 3);
        let plan = &b.plan;
        for a in &mut b.agents {
            a.belief.rubble[c as usize] = 2;
            a.belief.seen[c as usize] = 10; // seen at step 9
        }
        let medic = &b.agents[MEDIC];
        assert_eq!(medic.cell_cost(plan, 20, c, 100, false), BLOCKED);
        // Not seen for STALE_RUBBLE steps: it may be gone, at a price.
        let stale = 10 + STALE_RUBBLE;
        assert_eq!(medic.cell_cost(plan, stale - 1, c, 100, false), BLOCKED);
        assert_eq!(medic.cell_cost(plan, stale, c, 100, false), 1600);
        // The engineer digs: one step per block.
        assert_eq!(b.agents[ENGINEER].cell_cost(plan, 20, c, 100, true), 300);
    }
}
