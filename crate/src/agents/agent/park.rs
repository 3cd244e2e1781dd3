//! Idle: wait where nobody needs to pass.
//!
//! Its only candidate is the fallback `Task::Idle` that `choose` always adds
//! (with a tiny utility); other tasks wait the same way (a carrier behind
//! rubble, an escort close to the medic). Invariant: a waiting agent makes
//! way first (for the engineer near it, keeping the engineer's way to the
//! rubble open, and for a teammate right next to it), then stands off doors,
//! rubble and corridors.

use super::{Agent, Nav};
use crate::agents::path::{BLOCKED, Goal, Planner};
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{Action, Dir};
use crate::map::CellIdx;
use crate::role::Role;

impl Agent {
    /// Waiting: stand out of doorways and corridors, where nobody needs to pass.
    pub(super) fn park(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
        planner: &mut Planner,
    ) -> Action {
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

    /// Waiting next to a teammate in a pocket: stand where the teammate can
    /// still get past to the rubble (a 1-cell corridor deadlocks otherwise).
    pub(super) fn make_way(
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

    /// One step to the free neighbour farthest from `from` (teammates that need
    /// the way), if any.
    pub(super) fn step_away(
        &self,
        plan: &PlanMap,
        view: &AgentView,
        from: &[CellIdx],
    ) -> Option<Action> {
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
    pub(super) fn look_around(&mut self, view: &AgentView) -> Action {
        if view.step % 6 < 3 {
            Action::TurnLeft
        } else {
            Action::Still
        }
    }
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, MEDIC, TRANSPORTER};
    use super::*;
    use crate::grid::AgentInput;

    /// Would [`Agent::park`] call `c` a good place to wait, on an empty map?
    fn good(plan: &PlanMap, c: CellIdx) -> bool {
        let around: Vec<CellIdx> = Dir::ALL.iter().filter_map(|&d| plan.step(c, d)).collect();
        plan.walk[c as usize]
            && !plan.door[c as usize]
            && around.iter().all(|&n| !plan.door[n as usize])
            && around.iter().filter(|&&n| plan.walk[n as usize]).count() >= 3
    }

    /// Agent `i` parks for `steps` steps, the others stand still.
    fn park(b: &mut Bench, i: usize, steps: u32) {
        for _ in 0..steps {
            b.look(i);
            let a = b.with(i, |a, plan, view, planner, _| a.park(plan, view, planner));
            let mut inputs = [AgentInput::default(); 3];
            inputs[i] = a.into();
            b.sim.step(&inputs);
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_waiting_agent_leaves_the_corridor_and_the_doorway() {
        let rows = [
            "#########",
            "#.......#",
            "#.......#",
            "#.......#",
            "####D####",
            "####.####",
            "####.####",
            "#########",
        ];
        let poses = [(1, 1, Dir::North), (1, 7, Dir::North), (6, 4, Dir::North)];
        let mut b = Bench::new(&rows, poses);
        assert!(!good(&b.plan, b.sim.agents()[TRANSPORTER].cell));
        park(&mut b, TRANSPORTER, 40);
        let c = b.sim.agents()[TRANSPORTER].cell;
        assert!(good(&b.plan, c), "parked at {:?}", b.plan.row_col(c));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_waiting_agent_steps_away_from_a_teammate_next_to_it() {
        let rows = [
            "##########",
            "#........#",
            "#........#",
            "#........#",
            "##########",
        ];
        let poses = [(2, 5, Dir::West), (1, 1, Dir::North), (2, 4, Dir::East)];
        let mut b = Bench::new(&rows, poses);
        let medic = b.sim.agents()[MEDIC].cell;
        park(&mut b, TRANSPORTER, 6);
        let c = b.sim.agents()[TRANSPORTER].cell;
        assert!(
            b.plan.manhattan(c, medic) >= 2,
            "at {:?}",
            b.plan.row_col(c)
        );
    }
}
