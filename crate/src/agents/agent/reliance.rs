//! Which teammates the agent can count on. Not a task.
//!
//! A teammate is unresponsive when it shows no sign of life (no message, no
//! move seen, no marker placed: [`Belief::active`](crate::agents::belief::Belief))
//! and leaves a request only it could serve unanswered, or leaves three in a
//! row unanswered, or has not shown any sign at all since the mission
//! started. It is judged from what the agent may know, as a person would
//! judge a silent teammate: a human player who never answers is an
//! unresponsive teammate like any other, and one who speaks or moves again
//! is counted on again.
//!
//! While no teammate of a role can be counted on, the agent routes around
//! what only that role does: without an engineer, rubble stays where it was
//! seen, rooms known to collapse are not entered, nobody is asked to clear
//! the way, and a victim that cannot reach a zone is not carried (or is put
//! down); without a helper, critical victims wait; a teammate that never
//! moves is an obstacle.
//!
//! Invariant: a request this agent posted that only one role can serve and
//! that nobody answered within [`ANSWER_WITHIN`] steps counts once against
//! every teammate of that role, and is withdrawn (a trapped request stays:
//! it says where the agent is until it is free).

use super::Agent;
use crate::agents::comms::{BusyReason, Message, MsgId, MsgKind, Outbox};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::N_AGENTS;
use crate::map::CellIdx;
use crate::role::Role;

/// Steps without a sign of life after which a teammate that left a request
/// unanswered is no longer counted on.
pub(super) const QUIET: u32 = 600;
/// A teammate never heard or seen moving by the end of the planning stage
/// (or by this step, if the planning stage is shorter) is not counted on.
pub(super) const NEVER_HEARD: u32 = 120;
/// Steps a request only one role can serve waits for any answer.
pub(super) const ANSWER_WITHIN: u32 = 240;
/// Unanswered requests in a row after which a teammate is not counted on
/// however lively it looks.
const IGNORED_LIMIT: u32 = 3;

/// The role that alone can serve a request, if one.
pub(super) fn only_role(kind: &MsgKind) -> Option<Role> {
    match kind {
        MsgKind::ClearRubble { .. } | MsgKind::Trapped { .. } => Some(Role::Engineer),
        MsgKind::NeedMedic { .. } | MsgKind::QueryVictimType { .. } => Some(Role::Medic),
        _ => None,
    }
}

impl Agent {
    /// Can the agent count on teammate `j` now?
    pub(super) fn responsive(&self, plan: &PlanMap, j: usize, step: u32) -> bool {
        let heard = self.belief.active[j];
        let never = heard == 0 && step > plan.planning_steps.max(NEVER_HEARD);
        let silent = step + 1 > heard + QUIET;
        let ignored = self.ignored[j];
        !(never || silent && ignored > 0 || ignored >= IGNORED_LIMIT)
    }

    /// Does some teammate with `role` (not this agent) respond?
    pub(super) fn has_responsive(&self, plan: &PlanMap, role: Role, step: u32) -> bool {
        (0..N_AGENTS)
            .any(|j| j != self.me && plan.roles[j] == role && self.responsive(plan, j, step))
    }

    /// No teammate of `role` can be counted on (none in the team, or none responds).
    pub(super) fn without(&self, role: Role) -> bool {
        self.without[role as usize]
    }

    /// Updates, once per step, who can be counted on, and gives up this
    /// agent's requests nobody answered.
    pub(super) fn review_teammates(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
        let step = view.step;
        for r in view.requests {
            if r.msg.from as usize != self.me
                || r.claimed_by.is_some()
                || r.msg.step + ANSWER_WITHIN != step
                || self.responded.contains(&r.msg.id)
            {
                continue;
            }
            let Some(role) = only_role(&r.msg.kind) else {
                continue;
            };
            for j in 0..N_AGENTS {
                if j != self.me && plan.roles[j] == role {
                    self.ignored[j] += 1;
                }
            }
            if matches!(r.msg.kind, MsgKind::Trapped { .. }) {
                // Still trapped: the request stays (it says where I am).
                continue;
            }
            *self.stats.entry("given up: unanswered").or_insert(0) += 1;
            // Nobody answered: withdraw it (it may be asked again).
            out.post(None, MsgKind::Cancel { request: r.msg.id });
            self.posted.retain(|_, id| *id != r.msg.id);
            self.posted_at
                .retain(|k, _| self.posted.contains_key(k) || k.0 != 2);
        }
        for role in Role::ALL {
            let without = !self.has_responsive(plan, role, step);
            if without
                && !self.without[role as usize]
                && (0..N_AGENTS).any(|j| j != self.me && plan.roles[j] == role)
            {
                let k = match role {
                    Role::Medic => "not counted on: medic",
                    Role::Engineer => "not counted on: engineer",
                    Role::Transporter => "not counted on: transporter",
                };
                *self.stats.entry(k).or_insert(0) += 1;
            }
            self.without[role as usize] = without;
        }
        self.still_mates.clear();
        for j in 0..N_AGENTS {
            if j != self.me
                && !self.responsive(plan, j, step)
                && let Some(c) = self.belief.mates[j].cell
                && self.belief.mates[j].step + 1 > self.belief.active[j]
            {
                // Last seen standing there, and it never moves: an obstacle.
                self.still_mates.push(c);
            }
        }
    }

    /// Notes what a message says about its sender's responsiveness.
    pub(super) fn note_answer(&mut self, m: &Message) {
        let j = m.from as usize;
        if j == self.me || j >= N_AGENTS {
            return;
        }
        let request = match m.kind {
            MsgKind::Accept { request }
            | MsgKind::Decline { request }
            | MsgKind::Done { request }
            | MsgKind::Busy { request, .. }
            | MsgKind::Arrived { request }
            | MsgKind::Holding { request }
            | MsgKind::VictimType { request, .. } => request,
            MsgKind::Clearing { .. } => {
                self.ignored[j] = 0;
                return;
            }
            _ => return,
        };
        self.ignored[j] = 0;
        self.responded.insert(request);
    }

    /// Answers the open requests this agent alone (by role) can serve and
    /// did not take at this choice: says why not, once per request.
    pub(super) fn answer_requests(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
        let taken = self.task.request();
        let mut busy: Vec<MsgId> = Vec::new();
        for r in view.requests {
            if r.msg.from as usize == self.me
                || r.claimed_by.is_some()
                || Some(r.msg.id) == taken
                || self.answered.contains(&r.msg.id)
                || self.serving.values().any(|&id| id == r.msg.id)
                || only_role(&r.msg.kind) != Some(self.role)
                || matches!(r.msg.kind, MsgKind::QueryVictimType { .. })
            {
                continue;
            }
            busy.push(r.msg.id);
        }
        if busy.is_empty() {
            return;
        }
        let reason = self.busy_reason(view);
        for id in busy {
            self.answered.insert(id);
            out.post(
                None,
                MsgKind::Busy {
                    request: id,
                    reason,
                },
            );
        }
        let _ = plan;
    }

    /// Why the agent cannot take a request now.
    fn busy_reason(&self, view: &AgentView) -> BusyReason {
        use super::Task;
        if view.carrying {
            return BusyReason::Carrying;
        }
        if self.trapped_req.is_some() {
            return BusyReason::Trapped;
        }
        match self.task {
            Task::Triage { .. } => BusyReason::Triaging,
            Task::Clear { .. } | Task::Rescue { .. } => BusyReason::Clearing,
            Task::Assist { .. } => BusyReason::Helping,
            Task::Carry { .. } | Task::Evacuate => BusyReason::Carrying,
            _ => BusyReason::Other,
        }
    }

    /// Is `c` the cell of a teammate that never moves?
    pub(super) fn still_mate_at(&self, c: CellIdx) -> bool {
        self.still_mates.contains(&c)
    }
}

#[cfg(test)]
mod tests {
    use super::super::Task;
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::grid::{AgentInput, Dir};

    /// B lies behind a rubble doorway; the engineer is walled off in a
    /// corner (it never answers in these tests: its seat gets no input).
    const DOORWAY: [&str; 7] = [
        "###########",
        "#.......#.#",
        "#.......#.#",
        "#.......###",
        "#####1#####",
        "#....B....#",
        "###########",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 5, Dir::South), (1, 9, Dir::North), (1, 1, Dir::North)];

    /// Steps the medic and the transporter; the engineer stands still and says nothing.
    fn step_without_engineer(b: &mut Bench) {
        let inputs = [b.act(MEDIC), AgentInput::default(), b.act(TRANSPORTER)];
        b.sim.step(&inputs);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_request_nobody_answers_is_given_up_and_the_silent_teammate_is_not_counted_on() {
        let mut b = Bench::new(&DOORWAY, POSES);
        let victim = b.at(5, 5);
        let asked = |b: &Bench| {
            b.said(MEDIC)
                .iter()
                .filter(|t| t.starts_with("rubble blocking"))
                .count()
        };
        // The medic sees the victim behind the rubble and asks the engineer.
        assert!(b.run_with(60, step_without_engineer, |b| asked(b) == 1));
        assert!(!b.agents[MEDIC].without(Role::Engineer), "not yet");
        let id = b.agents[MEDIC].posted[&(2, victim)];
        // Nobody answers: the request is withdrawn after ANSWER_WITHIN steps.
        let withdrawn = |b: &mut Bench| !b.requests().iter().any(|r| r.msg.id == id);
        assert!(b.run_with(ANSWER_WITHIN + 5, step_without_engineer, |b| {
            b.chat
                .iter()
                .any(|l| l.1 == MEDIC as u8 && l.2 == "never mind")
        }));
        assert!(withdrawn(&mut b));
        assert_eq!(b.agents[MEDIC].ignored[ENGINEER], 1);
        // The engineer has been silent all along: from now on the medic does
        // not count on it, does not ask again, and plans around the rubble.
        b.run_with(QUIET, step_without_engineer, |_| false);
        assert!(b.agents[MEDIC].without(Role::Engineer));
        assert!(
            !b.agents[MEDIC].without(Role::Transporter),
            "the transporter talks"
        );
        assert_eq!(asked(&b), 1, "asked once: {:?}", b.said(MEDIC));
        assert!(!matches!(b.agents[MEDIC].task, Task::Triage { victim: v } if v == victim));
        // A word from the engineer and it is counted on again.
        b.post(ENGINEER, MsgKind::Clearing { room: 0 });
        b.run_with(2, step_without_engineer, |_| false);
        assert!(!b.agents[MEDIC].without(Role::Engineer));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_one_role_that_can_serve_a_request_answers_it() {
        let mut b = Bench::new(&DOORWAY, POSES);
        let target = b.at(4, 5);
        // The engineer is walled off: it cannot reach the rubble, and says so.
        b.post(
            MEDIC,
            MsgKind::ClearRubble {
                target,
                room: 0,
                value: 20,
            },
        );
        let answered = |b: &Bench| b.said(ENGINEER).iter().any(|t| t.starts_with("can't"));
        assert!(b.run(20, answered), "{:?}", b.chat);
        assert!(b.said(TRANSPORTER).iter().all(|t| !t.starts_with("can't")));
        let later = b.said(ENGINEER).len();
        b.run(50, |_| false);
        let again = b.said(ENGINEER)[later..]
            .iter()
            .filter(|t| t.starts_with("can't"))
            .count();
        assert_eq!(again, 0, "once per request");
    }
}
