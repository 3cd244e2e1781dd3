//! A critical victim waiting for a second player.
//!
//! A critical victim can be stabilized only with the medic and one more
//! player within the critical radius. When exactly one player has stood
//! near an untreated critical victim for [`WAIT_STEPS`], the rule asks for
//! the missing one: the nearest free teammate when the medic waits, the
//! medic when someone else does. The directive is the request the waiting
//! player would have sent (`Gather` or `NeedMedic`).

use super::{metres, nearest_seat, place, seat_of, title, within_critical_radius};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::MsgKind;
use crate::grid::{HZ, VictimState};
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};
use std::collections::BTreeMap;

/// How long one player waits alone at a critical victim before the advisor
/// asks for a second (10 s).
pub const WAIT_STEPS: u32 = 10 * HZ;

#[derive(Debug, Default)]
pub struct CriticalWaiting {
    /// Steps each victim (by index) has had exactly one player near it.
    waiting: BTreeMap<u16, u32>,
}

impl Rule for CriticalWaiting {
    fn kind(&self) -> InterventionType {
        InterventionType::CriticalWaiting
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let mut out = Vec::new();
        for (v, status) in sim.victims().iter().enumerate() {
            let v = v as u16;
            let (Some(cell), true, VictimState::Unstabilized) =
                (status.cell, status.victim_type.is_critical(), status.state)
            else {
                self.waiting.remove(&v);
                continue;
            };
            let near = within_critical_radius(sim, cell);
            let [alone] = near[..] else {
                self.waiting.remove(&v);
                continue;
            };
            let waited = self.waiting.entry(v).or_default();
            *waited += 1;
            if *waited < WAIT_STEPS {
                continue;
            }
            let (room, name) = place(sim, cell);
            let alone_role = sim.agents()[alone].role;
            let (to, kind) = if alone_role == Role::Medic {
                let Some(to) = nearest_seat(sim, cell, |i| {
                    i != alone && sim.agents()[i].carrying.is_none()
                }) else {
                    continue;
                };
                (to, MsgKind::Gather { victim: cell, room })
            } else {
                let Some(to) = seat_of(sim, Role::Medic) else {
                    continue;
                };
                let kind = MsgKind::NeedMedic {
                    victim: cell,
                    room,
                    critical: true,
                };
                (to, kind)
            };
            let dist = metres(sim, sim.agents()[to].cell, cell);
            out.push(Candidate {
                kind: InterventionType::CriticalWaiting,
                receivers: vec![to],
                subject: cell,
                content: format!(
                    "{}, the {} is waiting at a critical victim in {name}, {dist} m from you: \
                     it needs a second player within {} m.",
                    title(sim.agents()[to].role),
                    alone_role.name(),
                    sim.config().critical_radius
                ),
                explanation: format!(
                    "victim {} (critical) has had only the {} near it for {} s",
                    status.id,
                    alone_role.name(),
                    *waited / HZ
                ),
                directive: Some(Directive {
                    on_behalf: alone,
                    to: Some(to),
                    kind,
                }),
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::advisor::rules::testing::Harness;
    use crate::grid::Dir;

    const MAP: [&str; 5] = [
        "##########",
        "#C.......#",
        "#........#",
        "#........#",
        "##########",
    ];

    #[test]
    fn asks_the_nearest_teammate_when_the_medic_waits_alone() {
        let mut h = Harness::new(&MAP);
        // Medic next to the victim; engineer nearer than the transporter.
        h.poses([(1, 2, Dir::West), (3, 5, Dir::North), (3, 8, Dir::North)]);
        let mut rule = CriticalWaiting::default();
        let got = h.idle(WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![1]);
        assert_eq!(c.subject, h.at(1, 1));
        assert!(
            c.content.starts_with("Engineer, the medic is waiting"),
            "{}",
            c.content
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(1)));
        assert!(matches!(d.kind, MsgKind::Gather { .. }));
    }

    #[test]
    fn asks_for_the_medic_when_someone_else_waits() {
        let mut h = Harness::new(&MAP);
        h.poses([(3, 8, Dir::North), (1, 2, Dir::West), (3, 5, Dir::North)]);
        let mut rule = CriticalWaiting::default();
        let got = h.idle(WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].receivers, vec![0]);
        let d = got[0].directive.as_ref().unwrap();
        assert!(matches!(d.kind, MsgKind::NeedMedic { critical: true, .. }));
    }

    #[test]
    fn quiet_when_two_players_are_there_or_nobody_is() {
        let mut rule = CriticalWaiting::default();
        let mut h = Harness::new(&MAP);
        h.poses([(1, 2, Dir::West), (2, 1, Dir::North), (3, 8, Dir::North)]);
        assert!(h.idle(3 * WAIT_STEPS, &mut rule).is_empty());
        let mut h = Harness::new(&MAP);
        h.poses([(3, 6, Dir::West), (3, 7, Dir::North), (3, 8, Dir::North)]);
        assert!(h.idle(3 * WAIT_STEPS, &mut rule).is_empty());
    }

    #[test]
    fn quiet_before_the_wait_is_long() {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 2, Dir::West), (3, 5, Dir::North), (3, 8, Dir::North)]);
        let mut rule = CriticalWaiting::default();
        assert!(h.idle(WAIT_STEPS - 1, &mut rule).is_empty());
    }
}
