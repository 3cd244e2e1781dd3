//! A marker nobody acted on.
//!
//! Players leave marker blocks for each other. When, for [`WAIT_STEPS`] of
//! the mission after a marker was placed, no player of the role that acts
//! on it came within [`NEAR_CELLS`] of it, the rule reminds that player:
//!
//! - a victim marker (abrasion, bone damage, regular, critical) on or next
//!   to an untreated victim → the medic, with the placer's call for the
//!   medic (`NeedMedic` at the victim, `critical` when it is);
//! - a rubble marker with rubble on or near it → the engineer, with the
//!   placer's clear-rubble request (`ClearRubble`, worth the untreated
//!   victims of the rubble's room or
//!   [`CLEAR_VALUE_EMPTY`](super::CLEAR_VALUE_EMPTY));
//! - an SOS marker → the nearest player other than the placer (no
//!   directive: the planning engineer answers SOS markers by itself).
//!
//! "No victim" and threat markers are information only. Once the player
//! who acts on a marker has been near it, or the marker is removed or
//! replaced, the rule is done with it.

use super::{clear_value, dist2, manhattan, metres, nearest_seat, place, seat_of, title};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::MsgKind;
use crate::grid::{EventKind, GridSim, HZ, MarkerKind, Phase, VictimState};
use crate::map::CellIdx;
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};
use std::collections::BTreeMap;

/// Mission time after a marker was placed before the advisor reminds the
/// player it is for (60 s: time to finish what they were doing and come).
pub const WAIT_STEPS: u32 = 60 * HZ;

/// A player this close (cells, Euclidean) to a marker has seen it
/// (3 cells: close enough to have the marked victim or rubble in reach).
pub const NEAR_CELLS: u32 = 3;

/// How far (Manhattan cells) from a rubble marker the rubble it marks may
/// lie (2: a marker is placed in front of the pile, not always on it).
pub const RUBBLE_REACH: u32 = 2;

/// A marker the rule watches.
#[derive(Clone, Copy, Debug)]
struct Placed {
    kind: MarkerKind,
    placer: u8,
    /// Mission steps since it was placed.
    age: u32,
    /// The player it is for has been near it.
    acted: bool,
}

#[derive(Debug, Default)]
pub struct MarkerUnacted {
    markers: BTreeMap<CellIdx, Placed>,
}

fn is_victim_marker(kind: MarkerKind) -> bool {
    matches!(
        kind,
        MarkerKind::Abrasion
            | MarkerKind::BoneDamage
            | MarkerKind::RegularVictim
            | MarkerKind::CriticalVictim
    )
}

/// What a marker says, for advice.
fn marker_words(kind: MarkerKind) -> &'static str {
    match kind {
        MarkerKind::Abrasion => "an A victim",
        MarkerKind::BoneDamage => "a B victim",
        MarkerKind::RegularVictim => "a regular victim",
        MarkerKind::CriticalVictim => "a critical victim",
        MarkerKind::Rubble => "rubble",
        MarkerKind::Sos => "an SOS",
        MarkerKind::NoVictim => "no victim",
        MarkerKind::Threat => "a threat",
    }
}

/// The untreated victim a victim marker on `cell` is about: on the cell, or
/// the nearest beside it (ties: lower cell).
fn marked_victim(sim: &GridSim, cell: CellIdx) -> Option<(CellIdx, bool)> {
    sim.victims()
        .iter()
        .filter(|v| v.state == VictimState::Unstabilized)
        .filter_map(|v| v.cell.map(|c| (c, v.victim_type.is_critical())))
        .filter(|&(c, _)| manhattan(sim, c, cell) <= 1)
        .min_by_key(|&(c, _)| (manhattan(sim, c, cell), c))
}

/// The rubble a rubble marker on `cell` is about: on the cell, or the
/// nearest within [`RUBBLE_REACH`] (ties: lower cell).
fn marked_rubble(sim: &GridSim, cell: CellIdx) -> Option<CellIdx> {
    let b = sim.building();
    let (row, col) = b.row_col(cell);
    let r = RUBBLE_REACH as usize;
    let mut best: Option<(u32, CellIdx)> = None;
    for rr in row.saturating_sub(r)..=(row + r).min(b.height - 1) {
        for cc in col.saturating_sub(r)..=(col + r).min(b.width - 1) {
            let c = b.idx(rr, cc);
            let d = manhattan(sim, c, cell);
            if d <= RUBBLE_REACH && sim.rubble()[c as usize] > 0 && best.is_none_or(|x| (d, c) < x)
            {
                best = Some((d, c));
            }
        }
    }
    best.map(|(_, c)| c)
}

impl Rule for MarkerUnacted {
    fn kind(&self) -> InterventionType {
        InterventionType::MarkerUnacted
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let mut placed_now = Vec::new();
        for e in ctx.events {
            if let (EventKind::MarkerPlaced { marker }, Some(placer)) = (&e.kind, e.agent) {
                // A marker placed over another replaces it.
                self.markers.remove(&e.cell);
                if !matches!(marker, MarkerKind::NoVictim | MarkerKind::Threat) {
                    let p = Placed {
                        kind: *marker,
                        placer,
                        age: 0,
                        acted: false,
                    };
                    self.markers.insert(e.cell, p);
                    placed_now.push(e.cell);
                }
            }
        }
        self.markers
            .retain(|&c, p| sim.marker_at(c) == Some((p.kind, p.placer)));
        let mission = sim.phase() == Phase::Mission;
        let near = |seat: usize, c: CellIdx| {
            dist2(sim, sim.agents()[seat].cell, c) <= NEAR_CELLS * NEAR_CELLS
        };
        let mut out = Vec::new();
        for (&cell, p) in &mut self.markers {
            if p.acted {
                continue;
            }
            let placer = p.placer as usize;
            // The seats that act on it.
            let actors: Vec<usize> = match p.kind {
                MarkerKind::Rubble => seat_of(sim, Role::Engineer).into_iter().collect(),
                MarkerKind::Sos => (0..sim.agents().len()).filter(|&i| i != placer).collect(),
                _ => seat_of(sim, Role::Medic).into_iter().collect(),
            };
            if actors.iter().any(|&i| near(i, cell)) {
                p.acted = true;
                continue;
            }
            if !mission || placed_now.contains(&cell) {
                continue;
            }
            p.age += 1;
            if p.age < WAIT_STEPS {
                continue;
            }
            let (room, name) = place(sim, cell);
            let (to, directive, tail) = if is_victim_marker(p.kind) {
                let (Some(&medic), Some((victim, critical))) =
                    (actors.first(), marked_victim(sim, cell))
                else {
                    continue;
                };
                let kind = MsgKind::NeedMedic {
                    victim,
                    room,
                    critical,
                };
                (medic, Some(kind), "no medic has been to it yet.")
            } else if p.kind == MarkerKind::Rubble {
                let (Some(&engineer), Some(target)) = (actors.first(), marked_rubble(sim, cell))
                else {
                    continue;
                };
                let kind = MsgKind::ClearRubble {
                    target,
                    room,
                    value: clear_value(sim, room),
                };
                (engineer, Some(kind), "the rubble is still there.")
            } else {
                let Some(to) = nearest_seat(sim, cell, |i| i != placer) else {
                    continue;
                };
                (to, None, "nobody has been to it yet.")
            };
            let placer_role = sim.agents()[placer].role.name();
            let dist = metres(sim, sim.agents()[to].cell, cell);
            out.push(Candidate {
                kind: InterventionType::MarkerUnacted,
                receivers: vec![to],
                subject: cell,
                content: format!(
                    "{}, the {placer_role} marked {} in {name} {} s ago, {dist} m from you: {tail}",
                    title(sim.agents()[to].role),
                    marker_words(p.kind),
                    p.age / HZ
                ),
                explanation: format!(
                    "{:?} marker by the {placer_role} at cell {cell}: no {} within {NEAR_CELLS} \
                     cells for {} s",
                    p.kind,
                    if p.kind == MarkerKind::Sos {
                        "teammate".to_string()
                    } else {
                        sim.agents()[to].role.name().to_string()
                    },
                    p.age / HZ
                ),
                directive: directive.map(|kind| Directive {
                    on_behalf: placer,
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
    use crate::grid::{AgentInput, Dir, Features, MarkerCommand, N_AGENTS};

    /// A B victim at (2, 2), rubble at (2, 9), a critical victim at (3, 5).
    const MAP: [&str; 5] = [
        "############",
        "#..........#",
        "#.B......1.#",
        "#....C.....#",
        "############",
    ];

    fn harness(poses: [(usize, usize, Dir); 3]) -> Harness {
        let features = Features {
            markers: true,
            ..Features::none()
        };
        let mut h = Harness::with_features(&MAP, features);
        h.poses(poses);
        h
    }

    /// One step in which `seat` places or removes a marker on the cell it faces.
    fn mark(h: &mut Harness, rule: &mut dyn Rule, seat: usize, m: MarkerCommand) -> Vec<Candidate> {
        let mut inputs = [AgentInput::default(); N_AGENTS];
        inputs[seat].marker = Some(m);
        h.sim.step(&inputs);
        h.features.observe(&h.sim);
        h.check(rule)
    }

    /// The transporter marks the B victim; the medic is far.
    const VICTIM: [(usize, usize, Dir); 3] =
        [(1, 9, Dir::North), (3, 10, Dir::North), (2, 3, Dir::West)];

    #[test]
    fn reminds_the_medic_of_a_victim_marker() {
        let mut h = harness(VICTIM);
        let mut rule = MarkerUnacted::default();
        let place = MarkerCommand::Place(MarkerKind::RegularVictim);
        assert!(mark(&mut h, &mut rule, 2, place).is_empty());
        assert!(h.idle(WAIT_STEPS - 1, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.kind, InterventionType::MarkerUnacted);
        assert_eq!(c.receivers, vec![0]);
        assert_eq!(c.subject, h.at(2, 2));
        assert_eq!(
            c.content,
            "Medic, the transporter marked a regular victim in room 60 s ago, 7 m from you: \
             no medic has been to it yet."
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (2, Some(0)));
        assert_eq!(
            d.kind,
            MsgKind::NeedMedic {
                victim: h.at(2, 2),
                room: 0,
                critical: false,
            }
        );
        // Removing the marker ends it.
        assert_eq!(h.idle(1, &mut rule).len(), 1);
        let got = mark(&mut h, &mut rule, 2, MarkerCommand::Remove);
        assert!(got.is_empty(), "{got:?}");
        assert!(h.idle(WAIT_STEPS, &mut rule).is_empty());
    }

    #[test]
    fn reminds_the_engineer_of_a_rubble_marker() {
        // The medic marks the rubble from the west; the engineer is far.
        let mut h = harness([(2, 8, Dir::East), (1, 1, Dir::East), (3, 1, Dir::North)]);
        let mut rule = MarkerUnacted::default();
        mark(
            &mut h,
            &mut rule,
            0,
            MarkerCommand::Place(MarkerKind::Rubble),
        );
        let got = h.idle(WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![1]);
        assert_eq!(c.subject, h.at(2, 9));
        assert!(
            c.content
                .starts_with("Engineer, the medic marked rubble in room 60 s ago"),
            "{}",
            c.content
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(1)));
        assert_eq!(
            d.kind,
            MsgKind::ClearRubble {
                target: h.at(2, 9),
                room: 0,
                value: 60,
            }
        );
    }

    #[test]
    fn an_sos_goes_to_the_nearest_teammate_without_a_directive() {
        // The medic marks the floor south of it; the transporter is nearer
        // than the engineer.
        let mut h = harness([(1, 5, Dir::South), (1, 10, Dir::North), (3, 1, Dir::North)]);
        let mut rule = MarkerUnacted::default();
        mark(&mut h, &mut rule, 0, MarkerCommand::Place(MarkerKind::Sos));
        let got = h.idle(WAIT_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].receivers, vec![2]);
        assert_eq!(got[0].subject, h.at(2, 5));
        assert!(got[0].content.contains("marked an SOS"), "{got:?}");
        assert_eq!(got[0].directive, None);
    }

    #[test]
    fn quiet_once_the_medic_came_by() {
        let mut h = harness(VICTIM);
        let mut rule = MarkerUnacted::default();
        mark(
            &mut h,
            &mut rule,
            2,
            MarkerCommand::Place(MarkerKind::CriticalVictim),
        );
        assert!(h.idle(10 * HZ, &mut rule).is_empty());
        // The medic walks by within three cells, then leaves again.
        h.poses([(1, 4, Dir::North), (3, 10, Dir::North), (2, 3, Dir::West)]);
        assert!(h.idle(1, &mut rule).is_empty());
        h.poses(VICTIM);
        assert!(h.idle(2 * WAIT_STEPS, &mut rule).is_empty());
    }

    #[test]
    fn quiet_for_information_markers_and_before_the_wait() {
        let mut rule = MarkerUnacted::default();
        for kind in [MarkerKind::NoVictim, MarkerKind::Threat] {
            let mut h = harness(VICTIM);
            mark(&mut h, &mut rule, 2, MarkerCommand::Place(kind));
            assert!(h.idle(2 * WAIT_STEPS, &mut rule).is_empty(), "{kind:?}");
        }
        let mut h = harness(VICTIM);
        mark(
            &mut h,
            &mut rule,
            2,
            MarkerCommand::Place(MarkerKind::BoneDamage),
        );
        assert!(h.idle(WAIT_STEPS - 1, &mut rule).is_empty());
        // A victim marker over no untreated victim asks nothing of the medic.
        let mut h = harness([(3, 1, Dir::North), (3, 10, Dir::North), (1, 7, Dir::South)]);
        let mut rule = MarkerUnacted::default();
        mark(
            &mut h,
            &mut rule,
            2,
            MarkerCommand::Place(MarkerKind::Abrasion),
        );
        assert!(h.idle(2 * WAIT_STEPS, &mut rule).is_empty());
    }
}
