//! Assist (non-medics): stand within the critical radius of a critical
//! victim until the medic has stabilized it.
//!
//! Candidates: known critical victims with an open gather request that no
//! teammate claimed, or on which the medic put a critical-victim marker, and
//! gather requests about victims the agent has not seen. Invariant: the helper does not wait on a cell next to the victim
//! while another cell within the radius is free (it would stand in the
//! medic's way), says once per request that it has arrived, and gives the
//! task up, declining the request, after `3 × gather_patience` steps.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, disc, near_dist, steps};
use crate::agents::belief::VictimInfo;
use crate::agents::comms::{MsgId, MsgKind, Outbox, Request};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, MarkerKind};
use crate::map::CellIdx;
use crate::role::Role;

/// Share of a critical victim's points credited to the second player.
const ASSIST_WEIGHT: f64 = 0.9;

impl Agent {
    /// A non-medic's assist candidate for a critical victim `c` it knows of,
    /// when the medic called for a second player and nobody else answered.
    pub(super) fn assist_victim_candidate(
        &self,
        ch: &Choice,
        c: CellIdx,
        v: &VictimInfo,
    ) -> Option<(Task, f64)> {
        if !v.critical() {
            return None;
        }
        let req = ch.gather_req(c).map(|r| r.msg.id);
        if req.is_none() && !self.medic_marked(ch.plan, c) {
            return None;
        }
        if ch.claimed_by_other(c) {
            return None;
        }
        let task = Task::Assist { victim: c, req };
        if self.cooling(task.key(), ch.step) {
            return None;
        }
        let d = near_dist(ch.plan, ch.dist, c, ch.plan.critical_radius);
        if d == BLOCKED {
            return None;
        }
        let mut u = ASSIST_WEIGHT * ch.p_crit / (steps(d) + TIME_OFFSET);
        if self.role == Role::Transporter {
            u *= 1.15;
        }
        Some((task, u))
    }

    /// Has the medic (a teammate) put a critical-victim marker on `c`? The
    /// medic marks a critical victim it cannot stabilize alone: a call for a
    /// second player, as a gather request is.
    pub(super) fn medic_marked(&self, plan: &PlanMap, c: CellIdx) -> bool {
        self.belief.markers.iter().any(|&(m, code)| {
            let placer = (code >> 4) as usize;
            m == c
                && code & 0x0f == MarkerKind::CriticalVictim as u8
                && placer >= 1
                && placer - 1 != self.me
                && plan.roles.get(placer - 1) == Some(&Role::Medic)
        })
    }

    /// A non-medic's assist candidate for a gather request about a victim it has not seen.
    pub(super) fn assist_request_candidate(&self, ch: &Choice, r: &Request) -> Option<(Task, f64)> {
        let MsgKind::Gather { victim, .. } = r.msg.kind else {
            return None;
        };
        if self.role == Role::Medic || self.belief.victims.contains_key(&victim) {
            return None;
        }
        let task = Task::Assist {
            victim,
            req: Some(r.msg.id),
        };
        let d = near_dist(ch.plan, ch.dist, victim, ch.plan.critical_radius);
        (d != BLOCKED && !self.cooling(task.key(), ch.step))
            .then(|| (task, ASSIST_WEIGHT * ch.p_crit / (steps(d) + TIME_OFFSET)))
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn exec_assist(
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
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::grid::{AgentInput, Dir};

    const WALLED: [&str; 6] = [
        "##############",
        "#......#.....#",
        "#..C...#.....#",
        "#......#.....#",
        "#......#.....#",
        "##############",
    ];
    /// The medic and the engineer are walled off; the transporter faces the victim.
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 12, Dir::West), (4, 12, Dir::West), (2, 6, Dir::West)];

    fn wait(b: &mut Bench) {
        b.sim.step(&[AgentInput::default(); 3]);
    }

    fn assist_for(b: &mut Bench, i: usize, c: CellIdx) -> Option<Option<MsgId>> {
        b.candidates(i).0.into_iter().find_map(|(t, _)| match t {
            Task::Assist { victim, req } if victim == c => Some(req),
            _ => None,
        })
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn helpers_answer_gather_requests_nobody_claimed() {
        for known in [false, true] {
            let mut b = Bench::new(&WALLED, POSES);
            let c = b.at(2, 3);
            if known {
                b.look(TRANSPORTER);
                assert!(b.agents[TRANSPORTER].belief.victims.contains_key(&c));
            }
            assert_eq!(assist_for(&mut b, TRANSPORTER, c), None, "nobody called");
            b.post(MEDIC, MsgKind::Gather { victim: c, room: 0 });
            wait(&mut b);
            let id = b.requests()[0].msg.id;
            assert_eq!(assist_for(&mut b, TRANSPORTER, c), Some(Some(id)));
            assert_eq!(
                assist_for(&mut b, MEDIC, c),
                None,
                "the medic never assists"
            );
            b.post(ENGINEER, MsgKind::Accept { request: id });
            wait(&mut b);
            assert_eq!(
                assist_for(&mut b, TRANSPORTER, c),
                None,
                "the engineer took it (known: {known})"
            );
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_helper_waits_within_the_radius_out_of_the_medics_way() {
        let mut b = Bench::new(&WALLED, POSES);
        let c = b.at(2, 3);
        b.post(MEDIC, MsgKind::Gather { victim: c, room: 0 });
        let arrived = |b: &Bench| b.said(TRANSPORTER).iter().any(|t| t.starts_with("I'm at"));
        assert!(b.run(200, arrived), "{:?}", b.chat);
        let r2 = b.plan.critical_radius.pow(2);
        let d2 = b.plan.dist2(b.sim.agents()[TRANSPORTER].cell, c);
        assert!((2..=r2).contains(&d2), "distance² {d2}");
        // It says so once.
        b.run(20, |_| false);
        assert_eq!(
            b.said(TRANSPORTER)
                .iter()
                .filter(|t| t.starts_with("I'm at"))
                .count(),
            1
        );
    }
}
