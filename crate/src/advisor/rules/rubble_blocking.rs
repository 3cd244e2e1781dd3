//! Rubble in a teammate's way.
//!
//! Only the engineer can clear rubble. When a medic or transporter has
//! faced the same rubble cell for [`FACING_STEPS`] in a row, or tried to act
//! on it and was refused, the rule tells the engineer where the rubble is
//! and what lies behind it. The directive is the clear-rubble request the
//! blocked player would have sent (`ClearRubble` on that cell, worth the
//! points of the untreated victims in the room behind it, or
//! [`CLEAR_VALUE_EMPTY`](super::CLEAR_VALUE_EMPTY)). An engineer who faces
//! rubble can clear it: the rule says nothing then.

use super::{area_name, clear_value, metres, open_points, seat_of, step_towards, title};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::MsgKind;
use crate::grid::{EventKind, GridSim, HZ, N_AGENTS, Phase};
use crate::map::{AreaIdx, CellIdx, NO_AREA};
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};
use std::collections::BTreeSet;

/// How long a player faces rubble before the advisor calls it a block
/// (5 s: longer than turning past a pile on the way, shorter than waiting).
pub const FACING_STEPS: u32 = 5 * HZ;

/// How far past the rubble (cells along the player's heading) the rule
/// looks for the room the player is trying to enter (8: deeper than the
/// piles of the Saturn maps).
pub const BEYOND_CELLS: u32 = 8;

/// One player facing one rubble cell.
#[derive(Clone, Copy, Debug)]
struct Facing {
    cell: CellIdx,
    /// Mission steps in a row it has faced the cell.
    steps: u32,
    /// An action of the player was refused while it faced the cell.
    refused: bool,
}

#[derive(Debug, Default)]
pub struct RubbleBlocking {
    facing: [Option<Facing>; N_AGENTS],
}

/// The area the player at seat `i` would reach through the rubble on
/// `rubble`: the first open cell past it along the player's heading, or the
/// rubble's own area.
fn room_beyond(sim: &GridSim, i: usize, rubble: CellIdx) -> AreaIdx {
    let dir = sim.agents()[i].dir;
    let mut c = rubble;
    for _ in 0..BEYOND_CELLS {
        let Some(next) = step_towards(sim, c, dir) else {
            break;
        };
        if !sim.building().cell(next).walkable() {
            break;
        }
        if sim.rubble()[next as usize] == 0 {
            let a = sim.building().area_of(next);
            if a != NO_AREA {
                return a;
            }
            break;
        }
        c = next;
    }
    sim.building().area_of(rubble)
}

impl Rule for RubbleBlocking {
    fn kind(&self) -> InterventionType {
        InterventionType::RubbleBlocking
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        if sim.phase() != Phase::Mission {
            self.facing = [None; N_AGENTS];
            return Vec::new();
        }
        for (i, slot) in self.facing.iter_mut().enumerate() {
            let Some(cell) = sim.facing(i).filter(|&c| sim.rubble()[c as usize] > 0) else {
                *slot = None;
                continue;
            };
            let f = match slot {
                Some(f) if f.cell == cell => {
                    f.steps += 1;
                    f
                }
                _ => slot.insert(Facing {
                    cell,
                    steps: 1,
                    refused: false,
                }),
            };
            f.refused |= ctx.events.iter().any(|e| {
                e.agent == Some(i as u8)
                    && e.cell == cell
                    && matches!(e.kind, EventKind::Refused { .. })
            });
        }
        let Some(engineer) = seat_of(sim, Role::Engineer) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        let mut told = BTreeSet::new();
        for (i, f) in self.facing.iter().enumerate() {
            let Some(f) = f else { continue };
            if sim.agents()[i].role == Role::Engineer
                || !(f.refused || f.steps >= FACING_STEPS)
                || !told.insert(f.cell)
            {
                continue;
            }
            let room = room_beyond(sim, i, f.cell);
            let name = area_name(sim, room);
            let value = clear_value(sim, room);
            let blocked = sim.agents()[i].role.name();
            let dist = metres(sim, sim.agents()[engineer].cell, f.cell);
            let stake = match open_points(sim, room) {
                0 => "can you clear it?".to_string(),
                p => format!("{p} points of untreated victims are behind it."),
            };
            let why = if f.refused {
                "was refused acting on it".to_string()
            } else {
                format!("has faced it for {} s", f.steps / HZ)
            };
            out.push(Candidate {
                kind: InterventionType::RubbleBlocking,
                receivers: vec![engineer],
                subject: f.cell,
                content: format!(
                    "{}, rubble is blocking the {blocked}'s way to {name}, {dist} m from you: \
                     {stake}",
                    title(sim.agents()[engineer].role),
                ),
                explanation: format!(
                    "the {blocked} {why} (rubble at cell {}, room behind it worth {value})",
                    f.cell
                ),
                directive: Some(Directive {
                    on_behalf: i,
                    to: Some(engineer),
                    kind: MsgKind::ClearRubble {
                        target: f.cell,
                        room,
                        value,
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
    use crate::advisor::rules::CLEAR_VALUE_EMPTY;
    use crate::advisor::rules::testing::Harness;
    use crate::grid::{Action, Dir};

    /// Rubble at (3, 4) in the wall between the top and the bottom; a B and
    /// a critical victim below.
    const MAP: [&str; 6] = [
        "###########",
        "#.........#",
        "#.........#",
        "####1######",
        "#...B...C.#",
        "###########",
    ];

    /// The medic faces the rubble from above.
    const BLOCKED: [(usize, usize, Dir); 3] =
        [(2, 4, Dir::South), (1, 9, Dir::West), (1, 1, Dir::East)];

    #[test]
    fn tells_the_engineer_after_the_medic_faced_rubble_for_a_while() {
        let mut h = Harness::new(&MAP);
        h.poses(BLOCKED);
        let mut rule = RubbleBlocking::default();
        assert!(h.idle(FACING_STEPS - 1, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.kind, InterventionType::RubbleBlocking);
        assert_eq!(c.receivers, vec![1]);
        assert_eq!(c.subject, h.at(3, 4));
        assert_eq!(
            c.content,
            "Engineer, rubble is blocking the medic's way to room, 5 m from you: \
             60 points of untreated victims are behind it."
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(1)));
        assert_eq!(
            d.kind,
            MsgKind::ClearRubble {
                target: h.at(3, 4),
                room: 0,
                value: 60,
            }
        );
    }

    #[test]
    fn a_refused_action_on_rubble_is_a_block_at_once() {
        let mut h = Harness::new(&MAP);
        // The transporter is the one blocked this time.
        h.poses([(1, 1, Dir::East), (1, 9, Dir::West), (2, 4, Dir::South)]);
        let mut rule = RubbleBlocking::default();
        h.step([Action::Still, Action::Still, Action::Toggle]);
        let got = h.check(&mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].receivers, vec![1]);
        let d = got[0].directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (2, Some(1)));
        assert!(got[0].explanation.contains("refused"), "{got:?}");
    }

    #[test]
    fn an_empty_room_behind_is_worth_the_default() {
        let mut h = Harness::new(&[
            "###########",
            "#.........#",
            "#.........#",
            "####1######",
            "#.........#",
            "###########",
        ]);
        h.poses(BLOCKED);
        let mut rule = RubbleBlocking::default();
        let got = h.idle(FACING_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert!(got[0].content.ends_with("can you clear it?"), "{got:?}");
        let d = got[0].directive.as_ref().unwrap();
        assert!(matches!(d.kind, MsgKind::ClearRubble { value, .. } if value == CLEAR_VALUE_EMPTY));
    }

    #[test]
    fn quiet_for_the_engineer_and_for_a_glance() {
        let mut rule = RubbleBlocking::default();
        // The engineer faces the rubble: it can clear it.
        let mut h = Harness::new(&MAP);
        h.poses([(1, 1, Dir::East), (2, 4, Dir::South), (1, 9, Dir::West)]);
        assert!(h.idle(3 * FACING_STEPS, &mut rule).is_empty());
        h.step([Action::Still, Action::Toggle, Action::Still]);
        assert!(h.check(&mut rule).is_empty(), "its toggle clears it");
        // The medic turns away before the time is up, then back.
        let mut h = Harness::new(&MAP);
        h.poses(BLOCKED);
        assert!(h.idle(FACING_STEPS - 1, &mut rule).is_empty());
        h.step([Action::TurnLeft, Action::Still, Action::Still]);
        assert!(h.check(&mut rule).is_empty());
        h.step([Action::TurnRight, Action::Still, Action::Still]);
        assert!(h.check(&mut rule).is_empty());
        assert!(h.idle(FACING_STEPS - 2, &mut rule).is_empty());
        assert_eq!(h.idle(1, &mut rule).len(), 1, "the count starts again");
        // Nobody faces rubble.
        let mut h = Harness::new(&MAP);
        h.poses([(2, 4, Dir::North), (1, 9, Dir::West), (1, 1, Dir::East)]);
        assert!(h.idle(3 * FACING_STEPS, &mut rule).is_empty());
    }
}
