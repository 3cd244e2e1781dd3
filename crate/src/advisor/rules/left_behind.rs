//! A stabilized victim left lying where nobody will score it.
//!
//! A victim scores only once it is carried to an evacuation zone of its
//! type; a stabilized one lying on the floor is worth nothing yet. When a
//! stabilized victim (not carried, not evacuated) has had no player within
//! [`NEAR_CELLS`] for [`WAIT_STEPS`], the rule asks the transporter to move
//! it, or, while the transporter carries a victim, the nearest player who
//! carries nothing. The directive is the medic's "ready to move" request
//! (`MoveVictim`, with the victim's type), addressed to that player; when
//! that player is the medic, the request comes from the transporter, since
//! an agent does not answer requests in its own name.

use super::{metres, nearest_seat, place, seat_of, title};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::MsgKind;
use crate::grid::{GridSim, HZ, VictimState};
use crate::map::{CellIdx, VictimType};
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};
use std::collections::BTreeMap;

/// How long a stabilized victim lies with nobody near it before the advisor
/// asks for a carrier (60 s: longer than a medic takes to triage the next
/// victim in the room, so a victim waiting for a carrier already on the way
/// is not reported).
pub const WAIT_STEPS: u32 = 60 * HZ;

/// A player within this many cells (Euclidean) of the victim is looking
/// after it (3 cells: about the reach of a player who is about to pick it up).
pub const NEAR_CELLS: u32 = 3;

#[derive(Debug, Default)]
pub struct LeftBehind {
    /// Steps each victim (by index) has lain stabilized with nobody near it.
    alone: BTreeMap<u16, u32>,
}

/// The letter of a victim's type in advice, and of the zone that takes it.
fn type_words(t: VictimType) -> (&'static str, &'static str) {
    match t {
        VictimType::A => ("A", "A"),
        VictimType::B => ("B", "B"),
        VictimType::C => ("critical", "C"),
    }
}

/// The seat that should carry the victim on `cell`: the transporter, or the
/// nearest player carrying nothing while the transporter carries a victim.
fn carrier(sim: &GridSim, cell: CellIdx) -> Option<usize> {
    let free = |i: usize| sim.agents()[i].carrying.is_none();
    match seat_of(sim, Role::Transporter) {
        Some(t) if free(t) => Some(t),
        _ => nearest_seat(sim, cell, free),
    }
}

impl Rule for LeftBehind {
    fn kind(&self) -> InterventionType {
        InterventionType::LeftBehind
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let mut out = Vec::new();
        for (v, status) in sim.victims().iter().enumerate() {
            let v = v as u16;
            // `cell` is `None` while the victim is carried or once it is out.
            let (Some(cell), VictimState::Stabilized) = (status.cell, status.state) else {
                self.alone.remove(&v);
                continue;
            };
            let near = sim
                .agents()
                .iter()
                .any(|a| super::dist2(sim, a.cell, cell) <= NEAR_CELLS * NEAR_CELLS);
            if near {
                self.alone.remove(&v);
                continue;
            }
            let waited = self.alone.entry(v).or_default();
            *waited += 1;
            if *waited < WAIT_STEPS {
                continue;
            }
            let Some(to) = carrier(sim, cell) else {
                continue;
            };
            let on_behalf = [Role::Medic, Role::Transporter]
                .into_iter()
                .filter_map(|r| seat_of(sim, r))
                .chain(0..sim.agents().len())
                .find(|&s| s != to)
                .expect("a team has more than one seat");
            let (room, name) = place(sim, cell);
            let (what, zone) = type_words(status.victim_type);
            let dist = metres(sim, sim.agents()[to].cell, cell);
            out.push(Candidate {
                kind: InterventionType::LeftBehind,
                receivers: vec![to],
                subject: cell,
                content: format!(
                    "{}, a stabilized {what} victim has been waiting in {name} for {} s, \
                     {dist} m from you: it scores only once it reaches the {zone} zone.",
                    title(sim.agents()[to].role),
                    *waited / HZ
                ),
                explanation: format!(
                    "victim {} ({what}) is stabilized and has had nobody within {NEAR_CELLS} \
                     cells for {} s",
                    status.id,
                    *waited / HZ
                ),
                directive: Some(Directive {
                    on_behalf,
                    to: Some(to),
                    kind: MsgKind::MoveVictim {
                        victim: cell,
                        room,
                        victim_type: Some(status.victim_type),
                    },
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
    use crate::grid::{Action, Dir, N_AGENTS};

    const MAP: [&str; 5] = [
        "############",
        "#B........A#",
        "#..........#",
        "#..........#",
        "############",
    ];

    /// The medic stabilizes the B victim at (1, 1) and everyone walks away.
    fn stabilized_b() -> Harness {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 2, Dir::West), (3, 6, Dir::North), (3, 9, Dir::North)]);
        let mut a = [Action::Still; N_AGENTS];
        a[0] = Action::Toggle;
        h.step(a);
        assert_eq!(h.sim.victims()[0].state, VictimState::Stabilized);
        h.poses([(3, 4, Dir::North), (1, 6, Dir::North), (2, 9, Dir::North)]);
        h
    }

    #[test]
    fn asks_the_transporter_to_move_a_victim_nobody_is_near() {
        let mut h = stabilized_b();
        let mut rule = LeftBehind::default();
        assert!(h.idle(WAIT_STEPS - 1, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.kind, InterventionType::LeftBehind);
        assert_eq!(c.receivers, vec![2]);
        assert_eq!(c.subject, h.at(1, 1));
        assert!(
            c.content.starts_with(
                "Transporter, a stabilized B victim has been waiting in room for 60 s, 8 m from you"
            ),
            "{}",
            c.content
        );
        assert!(c.content.ends_with("reaches the B zone."), "{}", c.content);
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(2)));
        assert_eq!(
            d.kind,
            MsgKind::MoveVictim {
                victim: h.at(1, 1),
                room: 0,
                victim_type: Some(VictimType::B),
            }
        );
        // It keeps proposing while the victim lies there alone.
        assert_eq!(h.idle(3, &mut rule).len(), 3);
    }

    /// The transporter carries the B victim; the medic stabilizes the A
    /// victim at (1, 10) and everyone but the transporter walks away.
    fn transporter_carries(medic: (usize, usize), engineer: (usize, usize)) -> Harness {
        let mut h = stabilized_b();
        h.poses([(1, 9, Dir::East), (3, 6, Dir::North), (1, 2, Dir::West)]);
        h.step([Action::Toggle, Action::Still, Action::PickUp]);
        assert_eq!(h.sim.agents()[2].carrying, Some(0));
        assert_eq!(h.sim.victims()[1].state, VictimState::Stabilized);
        h.poses([
            (medic.0, medic.1, Dir::North),
            (engineer.0, engineer.1, Dir::North),
            (2, 1, Dir::North),
        ]);
        h
    }

    #[test]
    fn asks_the_nearest_free_player_while_the_transporter_carries() {
        let mut h = transporter_carries((3, 2), (3, 6));
        let mut rule = LeftBehind::default();
        let got = h.idle(WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(
            c.receivers,
            vec![1],
            "the engineer is nearer than the medic"
        );
        assert_eq!(c.subject, h.at(1, 10));
        assert!(
            c.content
                .starts_with("Engineer, a stabilized A victim has been waiting"),
            "{}",
            c.content
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(1)));
        assert!(matches!(
            d.kind,
            MsgKind::MoveVictim {
                victim_type: Some(VictimType::A),
                ..
            }
        ));
    }

    #[test]
    fn a_request_to_the_medic_comes_from_the_transporter() {
        let mut h = transporter_carries((3, 6), (3, 2));
        let mut rule = LeftBehind::default();
        let got = h.idle(WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].receivers, vec![0]);
        let d = got[0].directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (2, Some(0)));
    }

    #[test]
    fn quiet_while_someone_is_near_or_the_victim_is_not_stabilized() {
        let mut rule = LeftBehind::default();
        let mut h = stabilized_b();
        // The transporter stands two cells from the victim.
        h.poses([(3, 4, Dir::North), (1, 6, Dir::North), (2, 3, Dir::North)]);
        assert!(h.idle(2 * WAIT_STEPS, &mut rule).is_empty());
        // Nobody stabilized anything: the victims are the medic's business.
        let mut h = Harness::new(&MAP);
        h.poses([(3, 4, Dir::North), (1, 6, Dir::North), (3, 9, Dir::North)]);
        assert!(h.idle(2 * WAIT_STEPS, &mut rule).is_empty());
    }

    #[test]
    fn a_visit_starts_the_wait_again() {
        let mut h = stabilized_b();
        let mut rule = LeftBehind::default();
        assert!(h.idle(WAIT_STEPS - 10, &mut rule).is_empty());
        h.poses([(3, 4, Dir::North), (1, 6, Dir::North), (2, 2, Dir::North)]);
        assert!(h.idle(1, &mut rule).is_empty());
        h.poses([(3, 4, Dir::North), (1, 6, Dir::North), (2, 9, Dir::North)]);
        assert!(h.idle(WAIT_STEPS - 1, &mut rule).is_empty());
        assert_eq!(h.idle(1, &mut rule).len(), 1);
    }
}
