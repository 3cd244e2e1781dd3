//! Carry and evacuate: pick up a stabilized victim, then bring it to an
//! evacuation zone of its type.
//!
//! Candidates: stabilized victims in the belief that no teammate claimed,
//! valued by their points over the time to reach them plus the time to the
//! nearest possible zone (the medic's utility is scaled by `medic_carry`).
//! Invariant: during the mission, after the first part of [`Agent::act`],
//! `carried` is set exactly while the simulator says the agent carries
//! something; a zone type that refused the victim is not tried again until
//! every type was.

use super::{Agent, Choice, Exec, Nav, TIME_OFFSET, Task, steps};
use crate::agents::belief::VictimInfo;
use crate::agents::comms::{MsgId, MsgKind, Outbox};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, MarkerCommand};
use crate::map::{CellIdx, NO_AREA, VictimType};
use crate::role::Role;
use rand::RngExt;

/// Share of a victim's points credited to carrying it out.
const CARRY_WEIGHT: f64 = 1.0;

/// What the carrier knows about the victim it carries.
#[derive(Clone, Debug)]
pub(super) struct Carried {
    pub(super) vtype: Option<VictimType>,
    pub(super) regular: bool,
    /// Zone types tried without success.
    pub(super) tried: [bool; 3],
    /// Zone type the carrier is heading for.
    pub(super) target: Option<VictimType>,
    pub(super) from: CellIdx,
    pub(super) req: Option<MsgId>,
    pub(super) asked: bool,
}

impl Agent {
    /// The carry candidate for a stabilized victim `c` nobody else claimed.
    pub(super) fn carry_candidate(
        &self,
        ch: &Choice,
        c: CellIdx,
        v: &VictimInfo,
    ) -> Option<(Task, f64)> {
        let task = Task::Carry {
            victim: c,
            req: ch
                .requests
                .iter()
                .find(|r| matches!(r.msg.kind, MsgKind::MoveVictim { victim, .. } if victim == c))
                .map(|r| r.msg.id),
        };
        if self.cooling(task.key(), ch.step) || ch.claimed_by_other(c) {
            return None;
        }
        let d = ch.face_dist(c);
        if d == BLOCKED {
            return None;
        }
        let plan = ch.plan;
        let (_, v_loaded) = plan.speeds[self.me];
        let vtype = v.vtype.or_else(|| self.belief.hints.get(&c).copied());
        let value = match vtype {
            Some(t) => plan.points_of(t) as f64,
            None => ch.p_reg,
        };
        if self.without(Role::Engineer) && !self.zone_reachable(ch, vtype, v.regular) {
            // Nobody will clear the way to its zone: leave it where it is.
            return None;
        }
        let zone = self.zone_steps(plan, c, vtype, v.regular, v_loaded);
        let mut u = CARRY_WEIGHT * value * self.threat_factor(plan, c, ch.step)
            / (steps(d) + zone + TIME_OFFSET);
        if self.role == Role::Medic {
            u *= self.params.medic_carry;
        }
        Some((task, u))
    }

    /// Steps to carry a victim from `c` to the nearest zone of its (possible) types.
    pub(super) fn zone_steps(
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

    /// Can the agent reach a zone of the victim's possible types, as far as it knows?
    fn zone_reachable(&self, ch: &Choice, t: Option<VictimType>, regular: bool) -> bool {
        let types: &[VictimType] = match t {
            Some(VictimType::A) => &[VictimType::A],
            Some(VictimType::B) => &[VictimType::B],
            Some(VictimType::C) => &[VictimType::C],
            None if regular => &[VictimType::A, VictimType::B],
            None => &VictimType::ALL,
        };
        types.iter().any(|&ty| {
            self.zone_cells(ch.plan, ty)
                .into_iter()
                .any(|z| ch.face_dist(z) != BLOCKED)
        })
    }

    /// Zone cells believed to take victims of type `t` (or of unknown type).
    pub(super) fn zone_cells(&self, plan: &PlanMap, t: VictimType) -> Vec<CellIdx> {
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
            .filter(|&c| self.belief.zone[c as usize] == crate::agents::plan_map::ZONE_UNKNOWN)
            .collect()
    }

    /// Walks to the stabilized victim and picks it up ([`Agent::on_picked_up`]
    /// then turns the task into [`Task::Evacuate`]).
    pub(super) fn exec_carry(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        victim: CellIdx,
    ) -> Exec {
        let step = view.step;
        if view.carrying {
            return Exec::Done;
        }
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

    pub(super) fn exec_evacuate(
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
            Nav::Unreachable
                if self.role != Role::Engineer
                    && self.without(Role::Engineer)
                    && view.step > self.task_since + 40 =>
            {
                // Rubble between us and the zone, and nobody to clear it:
                // put the victim down and do something else.
                self.route_goal = None;
                match plan.step(view.cell, view.dir) {
                    Some(f)
                        if self.belief.free(plan, f)
                            && self.belief.zone[f as usize] == 0
                            && !self.belief.mates.iter().any(|m| m.cell == Some(f)) =>
                    {
                        self.cooldown.insert((4, f), view.step + 3000);
                        *self.stats.entry("put down: no way to a zone").or_insert(0) += 1;
                        Exec::Act(Action::PickUp)
                    }
                    _ => Exec::Act(Action::TurnLeft),
                }
            }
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

    pub(super) fn on_picked_up(&mut self, plan: &PlanMap, view: &AgentView, out: &mut Outbox) {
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

    pub(super) fn on_released(&mut self, view: &AgentView, out: &mut Outbox) {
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

    /// Points riding on this agent: what it carries.
    pub(super) fn stake(&self, plan: &PlanMap) -> u32 {
        match &self.carried {
            Some(c) => match c.vtype {
                Some(t) => plan.points_of(t),
                None if c.regular => plan.points[0],
                None => plan.points[1],
            },
            None => 0,
        }
    }
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::agents::AgentParams;
    use crate::agents::belief::VictimInfo;
    use crate::grid::{AgentInput, Dir};

    const ROOM: [&str; 6] = [
        "############",
        "#..........#",
        "#..........#",
        "#..........#",
        "#a........b#",
        "############",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 10, Dir::West), (3, 10, Dir::West), (2, 9, Dir::West)];

    /// Makes every agent believe a stabilized A victim lies on `c`.
    fn believe_stabilized(b: &mut Bench, c: CellIdx) {
        for a in &mut b.agents {
            let v = VictimInfo {
                vtype: Some(VictimType::A),
                regular: true,
                stabilized: true,
                seen: 1,
                direct: true,
            };
            a.belief.victims.insert(c, v);
            a.belief.occupied[c as usize] = true;
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_medics_carry_utility_is_scaled_by_medic_carry() {
        let utility = |medic_carry: f64| {
            let params = AgentParams {
                medic_carry,
                ..AgentParams::default()
            };
            let mut b = Bench::with_params(&ROOM, POSES, &params);
            let c = b.at(2, 5);
            believe_stabilized(&mut b, c);
            b.utility(
                MEDIC,
                |t| matches!(t, Task::Carry { victim, .. } if *victim == c),
            )
            .unwrap()
        };
        // Scaling by powers of two is exact.
        assert_eq!(utility(1.0), 4.0 * utility(0.25));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_carry_serves_the_move_request_unless_a_teammate_claimed_it() {
        let mut b = Bench::new(&ROOM, POSES);
        let c = b.at(2, 5);
        believe_stabilized(&mut b, c);
        let carry = |b: &mut Bench| {
            b.candidates(TRANSPORTER)
                .0
                .into_iter()
                .find_map(|(t, _)| match t {
                    Task::Carry { victim, req } if victim == c => Some(req),
                    _ => None,
                })
        };
        assert_eq!(carry(&mut b), Some(None));
        let kind = MsgKind::MoveVictim {
            victim: c,
            room: 0,
            victim_type: Some(VictimType::A),
        };
        b.post(MEDIC, kind);
        b.sim.step(&[AgentInput::default(); 3]);
        let id = b.requests()[0].msg.id;
        assert_eq!(carry(&mut b), Some(Some(id)));
        b.post(ENGINEER, MsgKind::Accept { request: id });
        b.sim.step(&[AgentInput::default(); 3]);
        assert_eq!(carry(&mut b), None);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn what_an_agent_carries_follows_the_simulator() {
        let rows = [
            "############",
            "#..........#",
            "#....A.....#",
            "#..........#",
            "#a.........#",
            "############",
        ];
        let mut b = Bench::new(&rows, POSES);
        let mut carried = false;
        for _ in 0..1500 {
            if b.sim.score() > 0 {
                break;
            }
            let inputs: [AgentInput; 3] = std::array::from_fn(|i| {
                let input = b.act(i);
                let sim_says = b.sim.agents()[i].carrying.is_some();
                assert_eq!(b.agents[i].carried.is_some(), sim_says, "agent {i}");
                input
            });
            carried |= b.agents.iter().any(|a| a.carried.is_some());
            b.sim.step(&inputs);
        }
        assert!(carried && b.sim.score() == 10, "the victim was carried out");
    }
}
