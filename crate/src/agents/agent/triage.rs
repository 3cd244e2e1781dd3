//! Triage (medic): stabilize a victim believed unstabilized.
//!
//! Candidates: every unstabilized victim in the medic's belief that is not
//! cooling down; the ones rubble hides are collected so that `choose` asks
//! the engineer about the most valuable. Invariant: a critical victim is
//! triaged with a gather request posted (the medic waits at it for a second
//! player, within its patience), and every gather request the medic posted
//! ends as done (stabilized), cancelled (given up) or, with
//! `defer_gather`, stays open on purpose while the victim is deferred.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, steps};
use crate::agents::belief::VictimInfo;
use crate::agents::comms::{MsgKind, Outbox};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, MarkerCommand, MarkerKind};
use crate::map::{CellIdx, NO_AREA, VictimType};
use crate::role::Role;

/// Share of a victim's points credited to stabilizing it.
const TRIAGE_WEIGHT: f64 = 0.8;

impl Agent {
    /// The medic's triage candidate for an unstabilized victim `c`; a victim
    /// it cannot reach goes to `unreachable` instead (to ask the engineer).
    pub(super) fn triage_candidate(
        &self,
        ch: &Choice,
        c: CellIdx,
        v: &VictimInfo,
        unreachable: &mut Vec<CellIdx>,
    ) -> Option<(Task, f64)> {
        let task = Task::Triage { victim: c };
        if self.cooling(task.key(), ch.step) {
            return None;
        }
        let d = ch.face_dist(c);
        if d == BLOCKED {
            unreachable.push(c);
            return None;
        }
        let t = steps(d);
        let (value, extra) = if v.critical() {
            if self.without(Role::Engineer) && self.without(Role::Transporter) {
                // Nobody to stand by: it cannot be stabilized now.
                return None;
            }
            (ch.p_crit, self.partner_wait(ch.plan, c, ch.step, t))
        } else {
            (ch.p_reg, ch.plan.triage_toggles as f64)
        };
        let trust = if v.direct { 1.0 } else { 0.85 };
        let u = TRIAGE_WEIGHT * value * trust * self.threat_factor(ch.plan, c, ch.step)
            / (t + extra + TIME_OFFSET);
        Some((task, u))
    }

    /// Expected extra wait (steps) for a second player at a critical victim.
    pub(super) fn partner_wait(
        &self,
        plan: &PlanMap,
        victim: CellIdx,
        step: u32,
        my_t: f64,
    ) -> f64 {
        let mut best = f64::INFINITY;
        for (j, m) in self.belief.mates.iter().enumerate() {
            if j == self.me || !self.responsive(plan, j, step) {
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

    pub(super) fn exec_triage(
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
                    // The door holder is the second player: let it come in.
                    self.release_holder(out);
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

    pub(super) fn cancel_gather(&mut self, victim: CellIdx, out: &mut Outbox) {
        self.deferred.remove(&victim);
        if let Some(id) = self.serving.remove(&victim) {
            out.post(None, MsgKind::Decline { request: id });
        }
        if let Some(id) = self.posted.remove(&(1, victim)) {
            out.post(None, MsgKind::Cancel { request: id });
        }
    }

    pub(super) fn after_triage(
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
        if let Some(id) = self.serving.remove(&victim) {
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
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::grid::{Dir, VictimState};

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_medic_triages_what_it_can_reach_and_reports_the_rest() {
        // A in front of the medic, B behind a rubble doorway it sees.
        let rows = [
            "###########",
            "#.........#",
            "#....A....#",
            "#.........#",
            "#####1#####",
            "#....B....#",
            "###########",
        ];
        let poses = [(1, 5, Dir::South), (1, 1, Dir::North), (1, 9, Dir::North)];
        let mut b = Bench::new(&rows, poses);
        let (a, hidden) = (b.at(2, 5), b.at(5, 5));
        for i in 0..3 {
            b.look(i);
        }
        assert!(b.agents[MEDIC].belief.victims.contains_key(&hidden));
        let (cands, unreachable) = b.candidates(MEDIC);
        let triage: Vec<CellIdx> = cands
            .iter()
            .filter_map(|(t, _)| match t {
                Task::Triage { victim } => Some(*victim),
                _ => None,
            })
            .collect();
        assert_eq!(triage, [a]);
        assert_eq!(unreachable, [hidden]);
        for i in [ENGINEER, TRANSPORTER] {
            assert!(b.utility(i, |t| matches!(t, Task::Triage { .. })).is_none());
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_call_for_the_medic_is_answered_and_served() {
        // The victim is behind the medic's back; the transporter calls it over.
        let rows = [
            "############",
            "#..........#",
            "#..........#",
            "#..........#",
            "#.A........#",
            "############",
        ];
        let poses = [(1, 9, Dir::East), (1, 10, Dir::North), (4, 3, Dir::West)];
        let mut b = Bench::new(&rows, poses);
        let victim = b.at(4, 2);
        b.post(
            TRANSPORTER,
            MsgKind::NeedMedic {
                victim,
                room: 0,
                critical: false,
            },
        );
        let stabilized = |b: &Bench| b.sim.victims()[0].state != VictimState::Unstabilized;
        assert!(b.run(400, stabilized), "{:?}", b.chat);
        b.run(5, |_| false);
        let said = b.said(MEDIC);
        assert!(said.contains(&"on my way"), "{said:?}");
        assert!(said.contains(&"done"), "{said:?}");
        assert!(
            b.requests()
                .iter()
                .all(|r| !matches!(r.msg.kind, MsgKind::NeedMedic { .. }))
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_critical_triage_goes_with_a_gather_request_until_it_is_done() {
        let rows = [
            "############",
            "#..........#",
            "#....C.....#",
            "#..........#",
            "#c.........#",
            "############",
        ];
        let poses = [(1, 10, Dir::West), (3, 10, Dir::West), (4, 9, Dir::West)];
        let mut b = Bench::new(&rows, poses);
        let c = b.at(2, 5);
        let triaging = |b: &Bench| b.agents[MEDIC].task == Task::Triage { victim: c };
        assert!(b.run(100, triaging));
        assert!(b.agents[MEDIC].posted.contains_key(&(1, c)));
        assert!(
            b.said(MEDIC)
                .iter()
                .any(|t| t.contains("need a second player"))
        );
        let stabilized = |b: &Bench| b.sim.victims()[0].state != VictimState::Unstabilized;
        assert!(b.run(1000, stabilized));
        let knows = |b: &Bench| {
            b.agents[MEDIC]
                .belief
                .victims
                .get(&c)
                .is_some_and(|v| v.stabilized)
        };
        assert!(b.run(10, knows));
        b.step();
        assert!(!b.agents[MEDIC].posted.contains_key(&(1, c)));
        assert!(b.said(MEDIC).contains(&"done"));
    }
}
