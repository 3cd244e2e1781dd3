//! Markers placed as ASIST players did: on victims, at threat-room doors, on
//! blocking rubble (and, from other tasks, "no victim", victim types after
//! triage and SOS). Not a task: [`Agent::act`] places at most one marker per
//! step, a pending one first.
//!
//! Invariant: a marker chance is drawn once per (cell, kind) decision (once
//! per room for threat doors), not retried every step, and nothing is placed
//! where the agent sees a marker already.

use super::Agent;
use crate::agents::plan_map::PlanMap;
use crate::agents::view::AgentView;
use crate::grid::{MarkerCommand, MarkerKind};
use crate::map::{CellIdx, NO_AREA};
use crate::role::Role;

impl Agent {
    pub(super) fn decide_marker(&mut self, cell: CellIdx, kind: MarkerKind, p: f64) -> bool {
        if self.marker_decided.insert((cell, kind as u8)) {
            self.chance(p)
        } else {
            false
        }
    }

    pub(super) fn marker_at(&self, c: CellIdx) -> Option<MarkerKind> {
        self.belief
            .markers
            .iter()
            .find(|&&(m, _)| m == c)
            .and_then(|&(_, code)| MarkerKind::from_code(code & 0x0f))
    }

    /// Markers placed in passing: on victims a non-medic finds, at threat-room
    /// doors (engineer), on blocking rubble.
    pub(super) fn marker_opportunity(
        &mut self,
        plan: &PlanMap,
        view: &AgentView,
    ) -> Option<MarkerCommand> {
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
}
#[cfg(test)]
mod tests {
    use super::super::bench::{Bench, MEDIC, TRANSPORTER};
    use super::*;
    use crate::agents::AgentParams;
    use crate::grid::Dir;

    const ROWS: [&str; 5] = [
        "#########",
        "#.......#",
        "#...A...#",
        "#.......#",
        "#########",
    ];
    /// The medic and the transporter face the victim from either side.
    const POSES: [(usize, usize, Dir); 3] =
        [(2, 3, Dir::East), (1, 1, Dir::North), (2, 5, Dir::West)];

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_marker_chance_is_drawn_once_per_cell_and_kind() {
        let mut b = Bench::new(&ROWS, POSES);
        let a = &mut b.agents[TRANSPORTER];
        assert!(a.decide_marker(5, MarkerKind::RegularVictim, 1.0));
        assert!(!a.decide_marker(5, MarkerKind::RegularVictim, 1.0));
        assert!(a.decide_marker(5, MarkerKind::CriticalVictim, 1.0));
        assert!(!a.decide_marker(6, MarkerKind::Rubble, 0.0));
        assert!(!a.decide_marker(6, MarkerKind::Rubble, 1.0), "decided: no");
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn victims_are_marked_by_non_medics_where_no_marker_is() {
        let mut params = AgentParams::default();
        params.markers.regular = 1.0;
        let opportunity = |b: &mut Bench, i: usize| {
            b.look(i);
            b.with(i, |a, plan, view, _, _| a.marker_opportunity(plan, view))
        };
        let mut b = Bench::with_params(&ROWS, POSES, &params);
        assert_eq!(
            opportunity(&mut b, TRANSPORTER),
            Some(MarkerCommand::Place(MarkerKind::RegularVictim))
        );
        assert_eq!(
            opportunity(&mut b, MEDIC),
            None,
            "the medic triages instead"
        );
        let mut b = Bench::with_params(&ROWS, POSES, &params);
        let victim = b.at(2, 4);
        b.look(TRANSPORTER);
        b.agents[TRANSPORTER].belief.markers = vec![(victim, MarkerKind::Abrasion as u8 | 1 << 4)];
        let none = b.with(TRANSPORTER, |a, plan, view, _, _| {
            a.marker_opportunity(plan, view)
        });
        assert_eq!(none, None, "a marker is there already");
    }
}
