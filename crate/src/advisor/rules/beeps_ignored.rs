//! The transporter's signal said victims are in a room nobody went to.
//!
//! When the transporter steps on a signal plate at a room's entrance, the
//! plate beeps whether the rooms it reports on hold unstabilized victims
//! (regular or critical). If [`BEEP_WAIT_STEPS`] after such a beep nobody has
//! set foot in any of those rooms and victims there are still
//! unstabilized, the rule reminds the transporter (who heard the beep, and
//! is the only one who did) to mark the room for the medic. Its directive
//! is the report the transporter would have made, a room status (critical
//! or regular victims) on behalf of the transporter to the whole team.

use super::title;
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::{MsgKind, RoomStatus};
use crate::grid::{EventKind, GridSim, HZ, SignalResult, VictimState};
use crate::map::AreaIdx;
use crate::trial::{AdvisorContext, Directive};
use std::collections::BTreeMap;

/// How long after a beep nobody going into the room counts as ignoring it
/// (45 s: time enough to tell the medic and for the medic to get there).
pub const BEEP_WAIT_STEPS: u32 = 45 * HZ;

#[derive(Debug, Default)]
pub struct BeepsIgnored {
    /// Plates whose beep said victims are inside, and whose rooms nobody
    /// went into since: plate → (step of the beep, seat that heard it).
    heard: BTreeMap<u16, (u32, usize)>,
}

/// The unstabilized victims lying in `rooms`: (room of the first critical
/// one, else of the first one; whether one is critical; how many).
fn waiting_in(sim: &GridSim, rooms: &[AreaIdx]) -> Option<(AreaIdx, bool, usize)> {
    let mut first: Option<AreaIdx> = None;
    let mut critical: Option<AreaIdx> = None;
    let mut n = 0;
    for v in sim.victims() {
        let Some(c) = v.cell else { continue };
        let room = sim.building().area_of(c);
        if v.state != VictimState::Unstabilized || !rooms.contains(&room) {
            continue;
        }
        n += 1;
        first.get_or_insert(room);
        if v.victim_type.is_critical() {
            critical.get_or_insert(room);
        }
    }
    let room = critical.or(first)?;
    Some((room, critical.is_some(), n))
}

impl Rule for BeepsIgnored {
    fn kind(&self) -> InterventionType {
        InterventionType::BeepsIgnored
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let plates = &sim.mission().signal_plates;
        for e in ctx.events {
            let (EventKind::Signal { plate, result }, Some(seat)) = (&e.kind, e.agent) else {
                continue;
            };
            if *result == SignalResult::NoVictim {
                self.heard.remove(plate);
            } else {
                // The clock runs from the first beep nobody acted on.
                self.heard.entry(*plate).or_insert((e.step, seat as usize));
            }
        }
        // Someone went in, or nothing is left to do there: that beep is answered.
        self.heard.retain(|&p, _| {
            let Some(plate) = plates.get(p as usize) else {
                return false;
            };
            let inside = sim
                .agents()
                .iter()
                .any(|a| plate.rooms.contains(&sim.building().area_of(a.cell)));
            !inside && waiting_in(sim, &plate.rooms).is_some()
        });
        let step = sim.step_count();
        let mut out = Vec::new();
        for (&p, &(at, seat)) in &self.heard {
            let waited = step.saturating_sub(at);
            if waited < BEEP_WAIT_STEPS || seat >= sim.agents().len() {
                continue;
            }
            let rooms = &plates[p as usize].rooms;
            let Some((room, critical, n)) = waiting_in(sim, rooms) else {
                continue;
            };
            let name = sim
                .building()
                .areas
                .get(room as usize)
                .map_or("the room", |a| a.id.as_str());
            let (said, status) = if critical {
                ("a critical victim is inside", RoomStatus::Critical)
            } else {
                ("regular victims are inside", RoomStatus::Regular)
            };
            let ask = if sim.config().features.markers {
                "mark it for the medic"
            } else {
                "tell the medic"
            };
            out.push(Candidate {
                kind: InterventionType::BeepsIgnored,
                receivers: vec![seat],
                subject: u32::from(p),
                content: format!(
                    "{}, the beep at the door of {name} said {said} and nobody has gone in: {ask}.",
                    title(sim.agents()[seat].role)
                ),
                explanation: format!(
                    "signal plate {p} beeped {} s ago; {n} unstabilized victim(s) in {name}, \
                     nobody has entered",
                    waited / HZ
                ),
                directive: Some(Directive {
                    on_behalf: seat,
                    to: None,
                    kind: MsgKind::Room { room, status },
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
    use crate::grid::{Action, Dir, Features, GridConfig};
    use crate::map::AreaKind;

    /// A room (M3) west of a hallway; the plate at its door.
    const AREAS: [&str; 5] = [
        "##########",
        "#0000#111#",
        "#00001111#",
        "#0000#111#",
        "##########",
    ];

    fn harness(rows: &[&str]) -> Harness {
        let config = GridConfig {
            planning: false,
            features: Features {
                signals: true,
                markers: true,
                ..Features::none()
            },
            ..GridConfig::default()
        };
        let ids = [("M3", AreaKind::Room), ("hall", AreaKind::Hallway)];
        let mut h = Harness::with_areas(rows, &AREAS, &ids, config);
        // The transporter steps onto the plate.
        h.poses([(1, 8, Dir::West), (3, 8, Dir::West), (2, 7, Dir::West)]);
        h.step([Action::Still, Action::Still, Action::Forward1]);
        assert!(
            h.sim
                .events()
                .iter()
                .any(|e| matches!(e.kind, EventKind::Signal { .. })),
            "{:?}",
            h.sim.events()
        );
        h
    }

    const CRITICAL: [&str; 5] = [
        "##########",
        "#C...#...#",
        "#....DS..#",
        "#....#...#",
        "##########",
    ];

    #[test]
    fn reminds_the_transporter_of_a_beep_nobody_followed() {
        let mut h = harness(&CRITICAL);
        let mut rule = BeepsIgnored::default();
        assert!(h.check(&mut rule).is_empty());
        assert!(h.idle(BEEP_WAIT_STEPS - 1, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![2]);
        assert_eq!(c.subject, 0);
        assert_eq!(
            c.content,
            "Transporter, the beep at the door of M3 said a critical victim is inside and \
             nobody has gone in: mark it for the medic."
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (2, None));
        assert_eq!(
            d.kind,
            MsgKind::Room {
                room: 0,
                status: RoomStatus::Critical
            }
        );
    }

    #[test]
    fn regular_victims_are_reported_as_regular() {
        let mut h = harness(&[
            "##########",
            "#.A..#...#",
            "#....DS..#",
            "#...B#...#",
            "##########",
        ]);
        let mut rule = BeepsIgnored::default();
        assert!(h.check(&mut rule).is_empty());
        let got = h.idle(BEEP_WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert!(got[0].content.contains("regular victims are inside"));
        let d = got[0].directive.as_ref().unwrap();
        assert!(matches!(
            d.kind,
            MsgKind::Room {
                status: RoomStatus::Regular,
                ..
            }
        ));
    }

    #[test]
    fn quiet_once_someone_goes_in() {
        let mut h = harness(&CRITICAL);
        let mut rule = BeepsIgnored::default();
        assert!(h.check(&mut rule).is_empty());
        assert!(h.idle(BEEP_WAIT_STEPS / 2, &mut rule).is_empty());
        // The engineer goes in and comes out again.
        h.poses([(1, 8, Dir::West), (2, 3, Dir::West), (2, 8, Dir::West)]);
        assert!(h.idle(1, &mut rule).is_empty());
        h.poses([(1, 8, Dir::West), (3, 8, Dir::West), (2, 8, Dir::West)]);
        assert!(h.idle(2 * BEEP_WAIT_STEPS, &mut rule).is_empty());
    }

    #[test]
    fn quiet_when_the_beep_said_nobody_is_inside() {
        let mut h = harness(&[
            "##########",
            "#....#...#",
            "#....DS..#",
            "#....#.A.#",
            "##########",
        ]);
        let mut rule = BeepsIgnored::default();
        assert!(h.check(&mut rule).is_empty());
        assert!(h.idle(2 * BEEP_WAIT_STEPS, &mut rule).is_empty());
    }
}
