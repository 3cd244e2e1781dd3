//! Escort (engineer): stay within a few cells of the medic, ready for
//! rubble and critical victims, clearing rubble in front and keeping out of
//! the way.
//!
//! Candidate only while the medic was seen in the last 200 steps; its
//! utility is the constant `escort_utility`, so any real task wins.
//! Invariant: an escort lasts at most 120 steps before the engineer chooses
//! again.

use super::{Agent, Choice, Exec, Nav, Task, ring};
use crate::agents::path::{Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::Action;
use crate::role::Role;

impl Agent {
    /// The engineer's escort candidate: the medic was seen lately.
    pub(super) fn escort_candidate(&self, ch: &Choice) -> Option<(Task, f64)> {
        if self.role == Role::Engineer
            && let Some(m) = ch.plan.agent_with(Role::Medic)
            && self.belief.mates[m].cell.is_some()
            && self.belief.mates[m].step + 200 > ch.step
            && !self.cooling((8, m as u32), ch.step)
        {
            Some((Task::Escort { mate: m }, self.params.escort_utility))
        } else {
            None
        }
    }

    /// Engineer: keeps within a few cells of the medic for at most 120 steps.
    pub(super) fn exec_escort(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
        mate: usize,
    ) -> Exec {
        let step = view.step;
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
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, ENGINEER, MEDIC, TRANSPORTER};
    use super::*;
    use crate::agents::belief::Mate;
    use crate::grid::{AgentInput, Dir};

    const ROOM: [&str; 6] = [
        "##############",
        "#............#",
        "#............#",
        "#............#",
        "#a..........b#",
        "##############",
    ];
    const POSES: [(usize, usize, Dir); 3] =
        [(1, 2, Dir::East), (3, 12, Dir::West), (2, 12, Dir::West)];

    fn medic_seen(b: &mut Bench, i: usize, step: u32) {
        let cell = b.sim.agents()[MEDIC].cell;
        b.agents[i].belief.mates[MEDIC] = Mate {
            cell: Some(cell),
            step,
            carrying: false,
        };
    }

    fn escorts(b: &mut Bench, i: usize) -> bool {
        b.utility(i, |t| *t == Task::Escort { mate: MEDIC })
            .is_some()
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_engineer_escorts_a_medic_it_saw_lately() {
        let mut b = Bench::new(&ROOM, POSES);
        assert!(!escorts(&mut b, ENGINEER), "the medic's place is unknown");
        medic_seen(&mut b, ENGINEER, 0);
        medic_seen(&mut b, TRANSPORTER, 0);
        assert!(escorts(&mut b, ENGINEER));
        assert!(!escorts(&mut b, TRANSPORTER), "only the engineer escorts");
        for _ in 0..200 {
            b.sim.step(&[AgentInput::default(); 3]);
        }
        assert!(!escorts(&mut b, ENGINEER), "seen 200 steps ago");
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn an_escort_lasts_at_most_120_steps() {
        let mut b = Bench::new(&ROOM, POSES);
        for _ in 0..130 {
            b.sim.step(&[AgentInput::default(); 3]);
        }
        medic_seen(&mut b, ENGINEER, 130);
        let step = |b: &mut Bench, since: u32| {
            b.with(ENGINEER, |a, plan, view, planner, _| {
                a.task = Task::Escort { mate: MEDIC };
                a.task_since = since;
                matches!(a.exec_escort(plan, view, planner, MEDIC), Exec::Done)
            })
        };
        assert!(!step(&mut b, 20), "110 steps: still escorting");
        assert!(step(&mut b, 5), "125 steps: choose again");
    }
}
