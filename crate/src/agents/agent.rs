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

use super::belief::{Belief, VictimInfo};
use super::comms::{Message, MsgId, MsgKind, Outbox, Request, RoomStatus};
use super::params::{AgentParams, exp_det};
use super::path::{BLOCKED, Goal, Planner};
use super::plan_map::PlanMap;
use super::view::{AgentView, OwnEvent};
use crate::grid::event::{Action, AgentInput, MarkerCommand, MarkerKind, Phase, Refusal};
use crate::grid::geom::Dir;
use crate::grid::visibility::Visibility;
use crate::map::{AreaIdx, CellIdx, NO_AREA, VictimType};
use crate::role::Role;
use crate::seed::{SimRng, rng};
use rand::RngExt;
use std::collections::{BTreeMap, BTreeSet};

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
        }
    }

    fn request(&self) -> Option<MsgId> {
        match *self {
            Task::Assist { req, .. }
            | Task::Carry { req, .. }
            | Task::Clear { req, .. }
            | Task::Rescue { req, .. } => req,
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
        }
    }
}

/// What the carrier knows about the victim it carries.
#[derive(Clone, Debug)]
struct Carried {
    vtype: Option<VictimType>,
    regular: bool,
    /// Zone types tried without success.
    tried: [bool; 3],
    /// Zone type the carrier is heading for.
    target: Option<VictimType>,
    from: CellIdx,
    req: Option<MsgId>,
    asked: bool,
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

/// Rough share of a victim's points credited to each link of the chain
/// find → stabilize → carry, for comparing tasks of different kinds.
const SEARCH_WEIGHT: f64 = 0.45;
const TRIAGE_WEIGHT: f64 = 0.8;
const CARRY_WEIGHT: f64 = 1.0;
const ASSIST_WEIGHT: f64 = 0.9;
/// Utility = value / (steps + this), in points per step.
const TIME_OFFSET: f64 = 5.0;
/// Steps after which an agent doubts rubble it saw.
const STALE_RUBBLE: u32 = 150;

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
    /// Steps spent per task kind (statistics).
    pub(crate) task_steps: BTreeMap<&'static str, u32>,
    /// Counts of planning failures (statistics for tuning).
    pub(crate) stats: BTreeMap<&'static str, u32>,
}

impl Agent {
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
            self.on_message(plan, view, m, out);
        }
        self.on_events(plan, view, out);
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

    /// Tells the team about a victim just seen (the medic mostly keeps its
    /// regular finds to itself: it will triage them).
    fn report_found(&mut self, plan: &PlanMap, c: CellIdx, out: &mut Outbox) {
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
        self.task = Task::Idle;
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
            } else if self.belief.seen[i] + STALE_RUBBLE < step + 1 {
                k += 1500;
            } else {
                return BLOCKED;
            }
        }
        if self.belief.threat[i] {
            k += 2000;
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

    // ----- messages and events -----

    fn on_message(&mut self, plan: &PlanMap, view: &AgentView, m: &Message, out: &mut Outbox) {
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
            | MsgKind::MoveVictim { .. } => self.reconsider = true,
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

    fn on_events(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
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
                        crate::grid::event::SignalResult::NoVictim => RoomStatus::Clear,
                        crate::grid::event::SignalResult::RegularVictim => RoomStatus::Regular,
                        crate::grid::event::SignalResult::CriticalVictim => RoomStatus::Critical,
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

    fn on_picked_up(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
        let from = self
            .pickup_cell
            .or_else(|| plan.step(view.cell, view.dir))
            .unwrap_or(view.cell);
        let info = self.belief.victim_gone(from);
        let mut vtype = info
            .and_then(|v| v.vtype)
            .or_else(|| self.triaged.get(&from).copied())
            .or_else(|| self.belief.hints.get(&from).copied());
        let code = self.belief.carried_code;
        if (4..=6).contains(&code) {
            vtype = Some(VictimType::ALL[code as usize - 4]);
        }
        let mut regular =
            info.is_some_and(|v| v.regular) || vtype.is_some_and(|t| !t.is_critical());
        if vtype.is_some() && self.chance(self.params.mistakes.forget_type) {
            vtype = None;
            regular = false;
        }
        let mut target = None;
        if let Some(t) = vtype
            && self.chance(self.params.mistakes.wrong_zone)
        {
            target = Some(match t {
                VictimType::A => VictimType::B,
                VictimType::B => VictimType::A,
                VictimType::C => [VictimType::A, VictimType::B][self.rng.random_range(0..2usize)],
            });
        }
        let req = self.task.request().or_else(|| {
            view.requests
                .iter()
                .find(
                    |r| matches!(r.msg.kind, MsgKind::MoveVictim { victim, .. } if victim == from),
                )
                .map(|r| r.msg.id)
        });
        self.carried = Some(Carried {
            vtype,
            regular,
            tried: [false; 3],
            target,
            from,
            req,
            asked: false,
        });
        let _ = out;
        self.task = Task::Evacuate;
        self.task_since = view.step;
        self.route_goal = None;
    }

    fn on_released(&mut self, view: &AgentView, out: &mut Outbox) {
        let c = self.carried.take();
        if self.last_action == Action::Toggle
            && let Some(c) = c
            && let Some(req) = c.req
        {
            out.post(None, MsgKind::Done { request: req });
        }
        if self.task == Task::Evacuate {
            self.end_task(view.step);
        }
    }

    fn planning_talk(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) -> AgentInput {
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

    // ----- markers -----

    fn decide_marker(&mut self, cell: CellIdx, kind: MarkerKind, p: f64) -> bool {
        if self.marker_decided.insert((cell, kind as u8)) {
            self.chance(p)
        } else {
            false
        }
    }

    fn marker_at(&self, c: CellIdx) -> Option<MarkerKind> {
        self.belief
            .markers
            .iter()
            .find(|&&(m, _)| m == c)
            .and_then(|&(_, code)| MarkerKind::from_code(code & 0x0f))
    }

    /// Markers placed in passing: on victims a non-medic finds, at threat-room
    /// doors (engineer), on blocking rubble.
    fn marker_opportunity(&mut self, plan: &PlanMap, view: &AgentView) -> Option<MarkerCommand> {
        if !plan.markers {
            return None;
        }
        let f = plan.step(view.cell, view.dir)?;
        if self.marker_at(f).is_some() {
            return None;
        }
        if let Some(v) = self.belief.victims.get(&f).copied()
            && !v.stabilized
            && self.role != Role::Medic
        {
            let (kind, p) = if v.critical() {
                (MarkerKind::CriticalVictim, self.params.markers.critical)
            } else {
                (MarkerKind::RegularVictim, self.params.markers.regular)
            };
            if self.decide_marker(f, kind, p) {
                return Some(MarkerCommand::Place(kind));
            }
            return None;
        }
        if self.role == Role::Engineer
            && plan.walk[f as usize]
            && self.belief.rubble[f as usize] == 0
        {
            let r = plan.area[f as usize];
            let own = plan.area[view.cell as usize];
            if r != NO_AREA
                && r != own
                && self.belief.rooms[r as usize].threat
                && !self.belief.rooms[r as usize].threat_marked
            {
                self.belief.rooms[r as usize].threat_marked = true;
                if self.chance(self.params.markers.threat) {
                    return Some(MarkerCommand::Place(MarkerKind::Threat));
                }
            }
        }
        if self.role != Role::Engineer && self.belief.rubble[f as usize] > 0 && self.blocked > 0 {
            let room = plan.room_near(f).unwrap_or(NO_AREA) as u32;
            if self.decide_marker(room, MarkerKind::Rubble, self.params.markers.rubble) {
                return Some(MarkerCommand::Place(MarkerKind::Rubble));
            }
        }
        None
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
            if d2 == nd && c2 != self.route[j + k].0 && self.belief.rubble[c2 as usize] == 0 {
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

    /// Zone cells believed to take victims of type `t` (or of unknown type).
    fn zone_cells(&self, plan: &PlanMap, t: VictimType) -> Vec<CellIdx> {
        let code = t.index() as u8 + 1;
        let known: Vec<CellIdx> = plan
            .zone_cells
            .iter()
            .copied()
            .filter(|&c| self.belief.zone[c as usize] == code)
            .collect();
        if !known.is_empty() {
            return known;
        }
        plan.zone_cells
            .iter()
            .copied()
            .filter(|&c| self.belief.zone[c as usize] == super::plan_map::ZONE_UNKNOWN)
            .collect()
    }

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
            return;
        }
        let rubble_ok = self.role == Role::Engineer;
        let fwd = self.forward_cost(plan, false);
        {
            let this = &*self;
            planner.distances(plan, view.cell, |c| {
                this.cell_cost(plan, step, c, fwd, rubble_ok)
            });
        }
        let trapped = !rubble_ok && {
            let reach = planner.dist().iter().filter(|&&d| d != BLOCKED).count();
            reach * 4 < plan.walkable_cells
        };
        if trapped {
            self.on_trapped(plan, view, planner, out);
            let this = &*self;
            planner.distances(plan, view.cell, |c| {
                this.cell_cost(plan, step, c, fwd, rubble_ok)
            });
        } else if let Some(id) = self.trapped_req.take() {
            // Free again.
            out.post(None, MsgKind::Done { request: id });
        }
        let dist = planner.dist();
        let face_dist = |c: CellIdx| -> u32 {
            let mut best = BLOCKED;
            for d in Dir::ALL {
                if let Some(n) = plan.step(c, d) {
                    best = best.min(dist[n as usize]);
                }
            }
            best
        };
        let steps = |d: u32| d as f64 / 100.0;
        let [p_reg, p_crit] = plan.points.map(f64::from);
        let (_, v_loaded) = plan.speeds[self.me];
        let mut cands: Vec<(Task, f64)> = Vec::new();
        let claimed_by_other = |cell: CellIdx, reqs: &[Request]| {
            reqs.iter().any(|r| {
                r.cell() == cell
                    && r.claimed_by
                        .is_some_and(|(a, at)| a as usize != self.me && at + 600 > step)
            })
        };
        let gather_req = |cell: CellIdx| {
            view.requests
                .iter()
                .find(|r| matches!(r.msg.kind, MsgKind::Gather { victim, .. } if victim == cell))
        };
        // Victims.
        let mut unreachable_victims = Vec::new();
        for (&c, v) in &self.belief.victims {
            if !v.stabilized {
                if self.role == Role::Medic {
                    let task = Task::Triage { victim: c };
                    if self.cooling(task.key(), step) {
                        continue;
                    }
                    let d = face_dist(c);
                    if d == BLOCKED {
                        unreachable_victims.push(c);
                        continue;
                    }
                    let t = steps(d);
                    let (value, extra) = if v.critical() {
                        (p_crit, self.partner_wait(plan, c, step, t))
                    } else {
                        (p_reg, plan.triage_toggles as f64)
                    };
                    let trust = if v.direct { 1.0 } else { 0.85 };
                    let u = TRIAGE_WEIGHT * value * trust * self.threat_factor(plan, c, step)
                        / (t + extra + TIME_OFFSET);
                    cands.push((task, u));
                } else if v.critical()
                    && let Some(r) = gather_req(c)
                    && !claimed_by_other(c, view.requests)
                {
                    let task = Task::Assist {
                        victim: c,
                        req: Some(r.msg.id),
                    };
                    if self.cooling(task.key(), step) {
                        continue;
                    }
                    let d = near_dist(plan, dist, c, plan.critical_radius);
                    if d == BLOCKED {
                        continue;
                    }
                    let mut u = ASSIST_WEIGHT * p_crit / (steps(d) + TIME_OFFSET);
                    if self.role == Role::Transporter {
                        u *= 1.15;
                    }
                    cands.push((task, u));
                }
            } else {
                let task = Task::Carry {
                    victim: c,
                    req: view
                        .requests
                        .iter()
                        .find(|r| matches!(r.msg.kind, MsgKind::MoveVictim { victim, .. } if victim == c))
                        .map(|r| r.msg.id),
                };
                if self.cooling(task.key(), step) || claimed_by_other(c, view.requests) {
                    continue;
                }
                let d = face_dist(c);
                if d == BLOCKED {
                    continue;
                }
                let vtype = v.vtype.or_else(|| self.belief.hints.get(&c).copied());
                let value = match vtype {
                    Some(t) => plan.points_of(t) as f64,
                    None => p_reg,
                };
                let zone = self.zone_steps(plan, c, vtype, v.regular, v_loaded);
                let mut u = CARRY_WEIGHT * value * self.threat_factor(plan, c, step)
                    / (steps(d) + zone + TIME_OFFSET);
                if self.role == Role::Medic {
                    u *= self.params.medic_carry;
                }
                cands.push((task, u));
            }
        }
        // Requests.
        for r in view.requests {
            if r.msg.from as usize == self.me || claimed_by_other(r.cell(), view.requests) {
                continue;
            }
            match r.msg.kind {
                MsgKind::Trapped { cell, value, .. } if self.role == Role::Engineer => {
                    let task = Task::Rescue {
                        cell,
                        req: Some(r.msg.id),
                    };
                    let d = face_dist(cell);
                    if d != BLOCKED && !self.cooling(task.key(), step) {
                        cands.push((task, value as f64 / (steps(d) + TIME_OFFSET)));
                    }
                }
                MsgKind::ClearRubble { target, value, .. } if self.role == Role::Engineer => {
                    let task = Task::Clear {
                        target,
                        req: Some(r.msg.id),
                    };
                    let d = face_dist(target);
                    if d != BLOCKED && !self.cooling(task.key(), step) {
                        cands.push((task, value as f64 / (steps(d) + TIME_OFFSET)));
                    }
                }
                MsgKind::Gather { victim, .. } if self.role != Role::Medic => {
                    if self.belief.victims.contains_key(&victim) {
                        continue;
                    }
                    let task = Task::Assist {
                        victim,
                        req: Some(r.msg.id),
                    };
                    let d = near_dist(plan, dist, victim, plan.critical_radius);
                    if d != BLOCKED && !self.cooling(task.key(), step) {
                        cands.push((task, ASSIST_WEIGHT * p_crit / (steps(d) + TIME_OFFSET)));
                    }
                }
                _ => {}
            }
        }
        if self.role == Role::Engineer {
            for &(cell, placer) in &self.belief.sos {
                let task = Task::Rescue { cell, req: None };
                let d = face_dist(cell);
                if placer as usize != self.me && d != BLOCKED && !self.cooling(task.key(), step) {
                    cands.push((task, 40.0 / (steps(d) + TIME_OFFSET)));
                }
            }
        }
        // Rooms.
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
        // Escort.
        if self.role == Role::Engineer
            && let Some(m) = plan.agent_with(Role::Medic)
            && self.belief.mates[m].cell.is_some()
            && self.belief.mates[m].step + 200 > step
            && !self.cooling((8, m as u32), step)
        {
            cands.push((Task::Escort { mate: m }, self.params.escort_utility));
        }
        cands.push((Task::Idle, 1e-4));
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
        } else if let (Task::Search { target, .. }, Task::Search { .. }) = (&self.task, &chosen) {
            let _ = target;
        }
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

    /// Expected extra wait (steps) for a second player at a critical victim.
    fn partner_wait(&self, plan: &PlanMap, victim: CellIdx, step: u32, my_t: f64) -> f64 {
        let mut best = f64::INFINITY;
        for (j, m) in self.belief.mates.iter().enumerate() {
            if j == self.me {
                continue;
            }
            if let Some(c) = m.cell
                && m.step + 300 > step
            {
                let v = plan.speeds[j].0;
                let t = plan.manhattan(c, victim) as f64 * 1.4 / v;
                best = best.min(t);
            }
        }
        if !best.is_finite() {
            best = 60.0;
        }
        (best - my_t).max(0.0)
    }

    /// Steps to carry a victim from `c` to the nearest zone of its (possible) types.
    fn zone_steps(
        &self,
        plan: &PlanMap,
        c: CellIdx,
        t: Option<VictimType>,
        regular: bool,
        v: f64,
    ) -> f64 {
        let types: &[VictimType] = match t {
            Some(VictimType::A) => &[VictimType::A],
            Some(VictimType::B) => &[VictimType::B],
            Some(VictimType::C) => &[VictimType::C],
            None if regular => &[VictimType::A, VictimType::B],
            None => &VictimType::ALL,
        };
        let mut best = u32::MAX;
        for &ty in types {
            for z in self.zone_cells(plan, ty) {
                best = best.min(plan.manhattan(z, c));
            }
        }
        if best == u32::MAX {
            return 200.0;
        }
        best as f64 * 1.25 / v
    }

    /// Asks the engineer to clear the first rubble on the way to `goal`.
    fn request_clear(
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

    /// Points riding on this agent: what it carries.
    fn stake(&self, plan: &PlanMap) -> u32 {
        match &self.carried {
            Some(c) => match c.vtype {
                Some(t) => plan.points_of(t),
                None if c.regular => plan.points[0],
                None => plan.points[1],
            },
            None => 0,
        }
    }

    /// Can this agent (not an engineer) reach only a small part of the building?
    fn is_trapped(&self, plan: &PlanMap, view: &AgentView, planner: &mut Planner) -> bool {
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
    fn pocket_rubble(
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
        out.sort_unstable();
        out.into_iter().take(12).map(|(_, c)| c).collect()
    }

    fn on_trapped(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
    ) {
        if self.trapped_posted.is_some_and(|s| s + 200 > view.step) {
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
        if let Task::Triage { victim } = task {
            self.deferred.remove(&victim);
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
        let room_of_task = match task {
            Task::Search { room, .. } => Some(room),
            Task::Triage { victim } => plan.room_of(victim),
            _ => None,
        };
        let room_now = match self.task {
            Task::Search { room, .. } => Some(room),
            Task::Triage { victim } => plan.room_of(victim),
            _ => None,
        };
        if let Some(room) = room_of_task
            && room_now != Some(room)
            && self.chance(self.params.chat.announce_search)
        {
            out.post(None, MsgKind::Heading { room });
        }
        let new_kind = task.key() != self.task.key();
        self.task = task;
        self.task_since = step;
        self.route_goal = None;
        self.stuck = 0;
        self.skip.clear();
        self.looked.clear();
        self.waiting = None;
        if new_kind && self.params.decision_latency > 0 {
            self.latency = self.rng.random_range(0..=2 * self.params.decision_latency);
        }
    }

    // ----- executing tasks -----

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
            Task::Carry { victim, req } => {
                if view.carrying {
                    return Exec::Done;
                }
                let _ = req;
                let Some(v) = self.belief.victims.get(&victim).copied() else {
                    return Exec::Done;
                };
                if !v.stabilized {
                    return Exec::Done;
                }
                match self.nav(plan, view, planner, &Goal::face(vec![victim])) {
                    Nav::Arrived => {
                        if self.marker_at(victim).is_some()
                            && plan.markers
                            && self.chance(self.params.markers.cleanup)
                        {
                            self.pending_marker = Some(MarkerCommand::Remove);
                        }
                        Exec::Act(Action::PickUp)
                    }
                    Nav::Move(a) => Exec::Act(a),
                    Nav::Unreachable => {
                        self.cool_task(step + 200);
                        Exec::Done
                    }
                }
            }
            Task::Evacuate => self.exec_evacuate(plan, view, planner, out),
            Task::Rescue { cell, req } => self.exec_rescue(plan, view, planner, out, cell, req),
            Task::Clear { target, req } => {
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
                        self.cool_task(step + 300);
                        Exec::Done
                    }
                    Nav::Move(a) => Exec::Act(a),
                    Nav::Unreachable => self.give_up(step + 200, req, out),
                }
            }
            Task::Escort { mate } => {
                let Some(mc) = self.belief.mates[mate].cell else {
                    return Exec::Done;
                };
                if step > self.task_since + 120 {
                    return Exec::Done;
                }
                if plan.manhattan(mc, view.cell) <= 4 {
                    // Close enough: clear rubble in front, else keep out of the way.
                    if let Some(f) = plan.step(view.cell, view.dir)
                        && self.belief.rubble[f as usize] > 0
                    {
                        return Exec::Act(Action::Toggle);
                    }
                    return Exec::Act(self.park(plan, view, planner));
                }
                let cells = ring(plan, mc, 3);
                match self.nav(plan, view, planner, &Goal::stand(cells)) {
                    Nav::Move(a) => Exec::Act(a),
                    Nav::Arrived => Exec::Act(Action::Still),
                    Nav::Unreachable => {
                        self.cool_task(step + 60);
                        Exec::Done
                    }
                }
            }
        }
    }

    /// Engineer: open the rubble around a trapped teammate's pocket.
    #[allow(clippy::too_many_arguments)]
    fn exec_rescue(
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
            let mut boundary = Vec::new();
            for (c, &d) in dist.iter().enumerate() {
                if d == BLOCKED {
                    continue;
                }
                for dir in Dir::ALL {
                    if let Some(n) = plan.step(c as CellIdx, dir)
                        && self.belief.rubble[n as usize] > 0
                        && !boundary.contains(&n)
                    {
                        boundary.push(n);
                    }
                }
            }
            if !boundary.is_empty() {
                goal = boundary;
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

    /// Waiting next to a teammate in a pocket: stand where the teammate can
    /// still get past to the rubble (a 1-cell corridor deadlocks otherwise).
    fn make_way(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        mate: CellIdx,
    ) -> Option<Action> {
        // Other teammates stand where they stand.
        let others: Vec<CellIdx> = (0..self.belief.mates.len())
            .filter(|&j| j != self.me)
            .filter_map(|j| {
                let m = &self.belief.mates[j];
                (m.step + 2 >= view.step).then_some(m.cell).flatten()
            })
            .filter(|&c| c != mate)
            .collect();
        let fwd = 100;
        let this = &*self;
        let dist = planner.distances(plan, view.cell, |c| {
            if c == mate || this.belief.free(plan, c) {
                fwd
            } else {
                BLOCKED
            }
        });
        let pocket: Vec<CellIdx> = (0..plan.len() as CellIdx)
            .filter(|&c| dist[c as usize] != BLOCKED)
            .collect();
        if pocket.len() > 400 {
            return None;
        }
        let mut order: Vec<(u32, CellIdx)> =
            pocket.iter().map(|&c| (dist[c as usize], c)).collect();
        order.sort_unstable();
        let in_pocket = |c: CellIdx| pocket.binary_search(&c).is_ok();
        let near_rubble = |c: CellIdx| {
            Dir::ALL.iter().any(|&d| {
                plan.step(c, d)
                    .is_some_and(|n| self.belief.rubble[n as usize] > 0)
            })
        };
        if !pocket.iter().any(|&c| near_rubble(c)) {
            return None;
        }
        // Can the mate reach a cell next to the rubble with me standing on `me`?
        let passable = |me: CellIdx| {
            let mut seen = vec![mate];
            let mut k = 0;
            while k < seen.len() {
                let c = seen[k];
                k += 1;
                if near_rubble(c) {
                    return true;
                }
                for d in Dir::ALL {
                    if let Some(n) = plan.step(c, d)
                        && n != me
                        && in_pocket(n)
                        && !others.contains(&n)
                        && !seen.contains(&n)
                    {
                        seen.push(n);
                    }
                }
            }
            false
        };
        for &(_, c) in order.iter().take(40) {
            if c == mate || others.contains(&c) {
                continue;
            }
            if passable(c) {
                if c == view.cell {
                    return Some(self.look_around(view));
                }
                return match self.nav(plan, view, planner, &Goal::stand(vec![c])) {
                    Nav::Move(a) => Some(a),
                    _ => None,
                };
            }
        }
        None
    }

    /// Waiting: stand out of doorways and corridors, where nobody needs to pass.
    fn park(&mut self, plan: &PlanMap, view: &AgentView, planner: &mut Planner) -> Action {
        // The engineer nearby may need to get past me to the rubble.
        let engineer = plan
            .agent_with(Role::Engineer)
            .filter(|&e| e != self.me)
            .and_then(|e| {
                let m = &self.belief.mates[e];
                (m.step + 30 >= view.step).then_some(m.cell).flatten()
            })
            .filter(|&c| plan.manhattan(c, view.cell) <= 6);
        if let Some(ec) = engineer
            && let Some(a) = self.make_way(plan, view, planner, ec)
        {
            return a;
        }
        // A teammate right next to me may need my cell: step away from it.
        let adjacent: Vec<CellIdx> = (0..self.belief.mates.len())
            .filter(|&j| j != self.me)
            .filter_map(|j| {
                let m = &self.belief.mates[j];
                (m.step + 3 >= view.step).then_some(m.cell).flatten()
            })
            .filter(|&c| plan.manhattan(c, view.cell) == 1)
            .collect();
        if let Some(a) = self.step_away(plan, view, &adjacent) {
            return a;
        }
        let good = |this: &Agent, c: CellIdx| {
            let i = c as usize;
            if !plan.walk[i] || plan.door[i] || this.belief.threat[i] || this.belief.occupied[i] {
                return false;
            }
            let mut free = 0;
            for d in Dir::ALL {
                if let Some(n) = plan.step(c, d) {
                    if this.belief.rubble[n as usize] > 0 || plan.door[n as usize] {
                        return false;
                    }
                    if this.belief.free(plan, n) {
                        free += 1;
                    }
                }
            }
            free >= 3
        };
        if good(self, view.cell) {
            return self.look_around(view);
        }
        let target = match self.park_at {
            Some(c) if good(self, c) => c,
            _ => {
                let fwd = self.forward_cost(plan, view.carrying);
                let step = view.step;
                let this = &*self;
                let found = planner.nearest(
                    plan,
                    view.cell,
                    |c| this.cell_cost(plan, step, c, fwd, false),
                    |c| good(this, c),
                );
                match found {
                    Some((c, d)) if d < 1500 => c,
                    _ => return self.look_around(view),
                }
            }
        };
        self.park_at = Some(target);
        match self.nav(plan, view, planner, &Goal::stand(vec![target])) {
            Nav::Move(a) => a,
            _ => self.look_around(view),
        }
    }

    /// One step to the free neighbour farthest from `from` (teammates that need
    /// the way), if any.
    fn step_away(&self, plan: &PlanMap, view: &AgentView, from: &[CellIdx]) -> Option<Action> {
        if from.is_empty() {
            return None;
        }
        let mut best: Option<(u32, Dir)> = None;
        for d in Dir::ALL {
            let Some(n) = plan.step(view.cell, d) else {
                continue;
            };
            let taken = self
                .belief
                .mates
                .iter()
                .any(|m| m.cell == Some(n) && m.step + 2 >= view.step);
            if !self.belief.free(plan, n) || taken || self.belief.threat[n as usize] {
                continue;
            }
            let away: u32 = from.iter().map(|&a| plan.manhattan(a, n)).sum();
            if best.is_none_or(|(b, _)| away > b) {
                best = Some((away, d));
            }
        }
        let (_, d) = best?;
        Some(if d == view.dir {
            Action::Forward1
        } else if d == view.dir.left() {
            Action::TurnLeft
        } else {
            Action::TurnRight
        })
    }

    /// Waiting: turn around now and then to see what changed (a teammate may
    /// have cleared the way behind one's back).
    fn look_around(&mut self, view: &AgentView) -> Action {
        if view.step % 6 < 3 {
            Action::TurnLeft
        } else {
            Action::Still
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn exec_search(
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
    fn scouts(&self, plan: &PlanMap) -> bool {
        self.role == Role::Transporter && plan.signals
    }

    /// Known signal plates at a room's doors, or the doors themselves.
    fn scout_goal(&self, plan: &PlanMap, room: AreaIdx) -> Vec<CellIdx> {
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

    fn finish_search(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox, room: AreaIdx) {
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

    fn exec_triage(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        victim: CellIdx,
    ) -> Exec {
        let step = view.step;
        let Some(v) = self.belief.victims.get(&victim).copied() else {
            self.cancel_gather(victim, out);
            return Exec::Done;
        };
        if v.stabilized {
            self.after_triage(plan, view, out, victim, v);
            return Exec::Done;
        }
        match self.nav(plan, view, planner, &Goal::face(vec![victim])) {
            Nav::Arrived => {
                if v.critical() {
                    let since = *self.waiting.get_or_insert(step);
                    let claimer = self
                        .posted
                        .get(&(1, victim))
                        .and_then(|id| view.requests.iter().find(|r| r.msg.id == *id))
                        .and_then(|r| r.claimed_by);
                    let eta = claimer.map(|(j, _)| {
                        let m = &self.belief.mates[j as usize];
                        match m.cell {
                            Some(c) => {
                                plan.manhattan(c, victim) as f64 * 1.3 / plan.speeds[j as usize].0
                            }
                            None => 100.0,
                        }
                    });
                    let waited = step - since;
                    let far = self.params.defer_gather && eta.is_none();
                    if waited >= 12 && far && self.posted.contains_key(&(1, victim)) {
                        // The helper is far: do something else meanwhile and come
                        // back when it says it is there (the request stays open).
                        let back = eta.map_or(120, |e| (e as u32).clamp(20, 200));
                        self.cool_task(step + back);
                        self.deferred.insert(victim);
                        return Exec::Done;
                    }
                    // Patience runs from arrival; a helper on its way earns more.
                    let patience = self.params.gather_patience as f64
                        + eta.map_or(0.0, |e| e.min(self.params.gather_patience as f64));
                    if f64::from(step - since) > patience {
                        // Nobody came: leave it for later.
                        self.cool_task(step + 200);
                        self.cancel_gather(victim, out);
                        return Exec::Done;
                    }
                    if let std::collections::btree_map::Entry::Vacant(e) =
                        self.posted.entry((1, victim))
                    {
                        let room = plan.room_of(victim).unwrap_or(NO_AREA);
                        e.insert(out.post(None, MsgKind::Gather { victim, room }));
                    }
                }
                Exec::Act(Action::Toggle)
            }
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable => {
                self.cool_task(step + 250);
                self.cancel_gather(victim, out);
                if plan.agent_with(Role::Engineer).is_some() {
                    let v = if v.critical() {
                        plan.points[1]
                    } else {
                        plan.points[0]
                    };
                    self.request_clear(plan, view, planner, &Goal::face(vec![victim]), v, out);
                }
                Exec::Done
            }
        }
    }

    fn cancel_gather(&mut self, victim: CellIdx, out: &mut Outbox) {
        self.deferred.remove(&victim);
        if let Some(id) = self.posted.remove(&(1, victim)) {
            out.post(None, MsgKind::Cancel { request: id });
        }
    }

    fn after_triage(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        out: &mut Outbox,
        victim: CellIdx,
        v: VictimInfo,
    ) {
        self.deferred.remove(&victim);
        if let Some(id) = self.posted.remove(&(1, victim)) {
            out.post(None, MsgKind::Done { request: id });
        }
        if let Some(id) = self.posted.remove(&(2, victim)) {
            out.post(None, MsgKind::Cancel { request: id });
        }
        let t = v.vtype.or_else(|| self.belief.hints.get(&victim).copied());
        if let Some(t) = t {
            self.triaged.insert(victim, t);
        }
        let facing = plan.step(view.cell, view.dir) == Some(victim);
        if plan.markers
            && facing
            && self.marker_at(victim).is_none()
            && let Some(t) = t
            && self.chance(self.params.markers.victim_type)
        {
            let kind = match t {
                VictimType::A => MarkerKind::Abrasion,
                VictimType::B => MarkerKind::BoneDamage,
                VictimType::C => MarkerKind::CriticalVictim,
            };
            self.pending_marker = Some(MarkerCommand::Place(kind));
        }
        let room = plan.room_of(victim).unwrap_or(NO_AREA);
        out.post(
            None,
            MsgKind::MoveVictim {
                victim,
                room,
                victim_type: t,
            },
        );
    }

    #[allow(clippy::too_many_arguments)]
    fn exec_assist(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
        victim: CellIdx,
        req: Option<MsgId>,
    ) -> Exec {
        let step = view.step;
        if let Some(v) = self.belief.victims.get(&victim).copied() {
            if v.stabilized {
                // Stabilized: carry it if nobody else does.
                self.reconsider = true;
                self.last_choice = 0;
                return Exec::Done;
            }
        } else if self.belief.seen[victim as usize] > self.task_since + 1 {
            return Exec::Done;
        }
        if req.is_some_and(|id| !view.requests.iter().any(|r| r.msg.id == id)) {
            // The request was withdrawn.
            return Exec::Done;
        }
        if self.taken_by_other(view, req) {
            // Someone else answered first.
            return Exec::Done;
        }
        if step > self.task_since + 3 * self.params.gather_patience {
            return self.give_up(step + 200, req, out);
        }
        let r = plan.critical_radius;
        let r2 = r * r;
        let mut cells: Vec<CellIdx> = disc(plan, victim, r)
            .into_iter()
            .filter(|&c| {
                let d2 = plan.dist2(c, victim);
                d2 > 1 && d2 <= r2 && self.belief.free(plan, c)
            })
            .collect();
        let spare = !cells.is_empty();
        if cells.is_empty() {
            cells = disc(plan, victim, r)
                .into_iter()
                .filter(|&c| c != victim && self.belief.free(plan, c))
                .collect();
        }
        let my_d2 = plan.dist2(view.cell, victim);
        // Next to the victim I may hold the medic's only way to it: step back
        // to a cell within the radius that is not next to it, if there is one.
        let inside = my_d2 <= r2 && (my_d2 > 1 || !spare);
        if inside {
            if let Some(req) = req
                && self.arrived.insert(req)
            {
                out.post(None, MsgKind::Arrived { request: req });
            }
            return Exec::Act(Action::Still);
        }
        match self.nav(plan, view, planner, &Goal::stand(cells)) {
            Nav::Arrived => Exec::Act(Action::Still),
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable if my_d2 <= r2 => Exec::Act(Action::Still),
            Nav::Unreachable => self.give_up(step + 200, req, out),
        }
    }

    fn exec_evacuate(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        out: &mut Outbox,
    ) -> Exec {
        if !view.carrying {
            return Exec::Done;
        }
        let Some(mut c) = self.carried.clone() else {
            return Exec::Done;
        };
        if c.target.is_none_or(|t| c.tried[t.index()]) {
            let mut options: Vec<VictimType> = match c.vtype {
                Some(t) => vec![t],
                None if c.regular => vec![VictimType::A, VictimType::B],
                None => VictimType::ALL.to_vec(),
            };
            options.retain(|t| !c.tried[t.index()]);
            if options.is_empty() {
                c.tried = [false; 3];
                options = VictimType::ALL.to_vec();
            }
            if c.vtype.is_none() && !c.asked {
                c.asked = true;
                let to = plan.agent_with(Role::Medic).filter(|&m| m != self.me);
                let room = plan.room_of(c.from).unwrap_or(NO_AREA);
                out.post(
                    to.map(|m| m as u8),
                    MsgKind::QueryVictimType {
                        victim: c.from,
                        room,
                    },
                );
            }
            // The nearest zone among the options.
            let mut best = (u32::MAX, options[0]);
            for &t in &options {
                for z in self.zone_cells(plan, t) {
                    let d = plan.manhattan(z, view.cell);
                    if d < best.0 {
                        best = (d, t);
                    }
                }
            }
            c.target = Some(best.1);
            self.route_goal = None;
        }
        let t = c.target.expect("set above");
        let cells = self.zone_cells(plan, t);
        if cells.is_empty() {
            // No zone of that type on this map (or a mistaken type): try another.
            c.tried[t.index()] = true;
            c.target = None;
            self.carried = Some(c);
            return Exec::Act(Action::Still);
        }
        self.carried = Some(c);
        match self.nav(plan, view, planner, &Goal::face(cells)) {
            Nav::Arrived => Exec::Act(Action::Toggle),
            Nav::Move(a) => Exec::Act(a),
            Nav::Unreachable => {
                // Rubble between us and the zone: ask the engineer, wait.
                if self.role != Role::Engineer && plan.agent_with(Role::Engineer).is_some() {
                    if self.is_trapped(plan, view, planner) {
                        self.on_trapped(plan, view, planner, out);
                    } else {
                        let goal = Goal::face(self.zone_cells(plan, t));
                        self.request_clear(plan, view, planner, &goal, 20, out);
                    }
                }
                self.route_goal = None;
                Exec::Act(self.park(plan, view, planner))
            }
        }
    }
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
