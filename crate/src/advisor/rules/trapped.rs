//! A player shut in by rubble.
//!
//! A collapse (or rubble in the only doorway) can leave a player in a
//! pocket they cannot leave. Every [`CHECK_EVERY`] steps the rule floods
//! each player's pocket (4-neighbour steps over walkable cells without
//! rubble; doors are walkable): a player who can reach no evacuation zone
//! and at most [`POCKET_CELLS`] cells, with rubble on the pocket's border
//! and a way out once that rubble is gone, is trapped. Victims and
//! teammates do not count as walls (they can be carried off or move away),
//! so a teammate in a doorway is not a trap.
//!
//! It tells the engineer; a trapped engineer is told nothing, since it can
//! dig itself out. The directive is the trapped player's own call for help
//! (`Trapped`, with the pocket's border rubble nearest first), worth
//! [`TRAPPED_VALUE`] plus the points of the victim the player carries.

use super::{metres, neighbours, place, points_of, seat_of, title};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::MsgKind;
use crate::grid::GridSim;
use crate::map::CellIdx;
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};

/// Steps between two checks (one flood fill per player each time; a second
/// is plenty for advice that is then not repeated for a while).
pub const CHECK_EVERY: u32 = 4;

/// A player who can reach more cells than this is not trapped (30: a small
/// office of the Saturn map; a player who reaches a hallway reaches more).
pub const POCKET_CELLS: usize = 30;

/// Points a trapped request is worth besides what the player carries (40,
/// what the planning agents put on their own calls: a player out of the
/// game loses the team more than a regular victim).
pub const TRAPPED_VALUE: u32 = 40;

/// At most this many rubble cells are named in the request (12, as the
/// planning agents do: enough to dig any pocket open).
pub const RUBBLE_LISTED: usize = 12;

#[derive(Debug, Default)]
pub struct Trapped {
    /// Scratch for the flood fills: cells reached so far.
    reached: Vec<bool>,
    /// The cells marked in `reached` (the pocket, when the fill did not
    /// escape), to clear them before the next fill.
    pocket: Vec<CellIdx>,
    stack: Vec<CellIdx>,
}

impl Trapped {
    /// Floods from `start` over walkable cells (and rubble too with
    /// `through_rubble`) until it holds more than [`POCKET_CELLS`] cells or
    /// touches an evacuation zone (a cell in or beside one, from where a
    /// carrier scores). Returns whether it escaped; when it did not,
    /// `self.pocket` holds every cell it reached.
    fn flood(&mut self, sim: &GridSim, start: CellIdx, through_rubble: bool) -> bool {
        self.reached.resize(sim.building().len(), false);
        for &c in &self.pocket {
            self.reached[c as usize] = false;
        }
        self.pocket.clear();
        self.stack.clear();
        self.stack.push(start);
        self.reached[start as usize] = true;
        self.pocket.push(start);
        let open = |c: CellIdx| {
            sim.building().cell(c).walkable() && (through_rubble || sim.rubble()[c as usize] == 0)
        };
        while let Some(c) = self.stack.pop() {
            if self.pocket.len() > POCKET_CELLS || sim.zone_type(c).is_some() {
                return true;
            }
            for n in neighbours(sim, c) {
                if sim.zone_type(n).is_some() {
                    return true;
                }
                if !self.reached[n as usize] && open(n) {
                    self.reached[n as usize] = true;
                    self.pocket.push(n);
                    self.stack.push(n);
                }
            }
        }
        false
    }

    /// If the player on `cell` is trapped: the size of its pocket and the
    /// rubble closing it in, nearest first (ties: lower cell).
    fn trapped_by(&mut self, sim: &GridSim, cell: CellIdx) -> Option<(usize, Vec<CellIdx>)> {
        if self.flood(sim, cell, false) {
            return None;
        }
        let reach = self.pocket.len();
        let mut rubble: Vec<CellIdx> = Vec::new();
        for &c in &self.pocket {
            for n in neighbours(sim, c) {
                if sim.rubble()[n as usize] > 0 && !rubble.contains(&n) {
                    rubble.push(n);
                }
            }
        }
        if rubble.is_empty() || !self.flood(sim, cell, true) {
            // Walls, not rubble, close it in: nobody can dig it open.
            return None;
        }
        rubble.sort_by_key(|&c| (super::manhattan(sim, c, cell), c));
        rubble.truncate(RUBBLE_LISTED);
        Some((reach, rubble))
    }
}

impl Rule for Trapped {
    fn kind(&self) -> InterventionType {
        InterventionType::Trapped
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let mut out = Vec::new();
        if !sim.step_count().is_multiple_of(CHECK_EVERY) {
            return out;
        }
        let Some(engineer) = seat_of(sim, Role::Engineer) else {
            return out;
        };
        for (i, a) in sim.agents().iter().enumerate() {
            if a.role == Role::Engineer {
                continue;
            }
            let Some((reach, rubble)) = self.trapped_by(sim, a.cell) else {
                continue;
            };
            let carried = a
                .carrying
                .map_or(0, |v| points_of(sim, sim.victims()[v as usize].victim_type));
            let (room, name) = place(sim, a.cell);
            let dist = metres(sim, sim.agents()[engineer].cell, a.cell);
            out.push(Candidate {
                kind: InterventionType::Trapped,
                receivers: vec![engineer],
                subject: i as u32,
                content: format!(
                    "{}, the {} is trapped by rubble in {name}, {dist} m from you: \
                     dig them out.",
                    title(sim.agents()[engineer].role),
                    a.role.name()
                ),
                explanation: format!(
                    "the {} can reach {reach} cells and no evacuation zone; {} rubble cells \
                     close the pocket",
                    a.role.name(),
                    rubble.len()
                ),
                directive: Some(Directive {
                    on_behalf: i,
                    to: Some(engineer),
                    kind: MsgKind::Trapped {
                        cell: a.cell,
                        room,
                        value: TRAPPED_VALUE + carried,
                        rubble,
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
    use crate::grid::{Action, Dir, VictimState};

    /// A two-cell pocket at (4, 8)–(4, 9) closed by rubble at (4, 10), with
    /// an A victim in it; an A zone at (6, 1).
    const MAP: [&str; 8] = [
        "################",
        "#..............#",
        "#..............#",
        "#......####....#",
        "#......#A.2....#",
        "#......####....#",
        "#a..........A..#",
        "################",
    ];

    #[test]
    fn tells_the_engineer_when_the_medic_is_shut_in() {
        let mut h = Harness::new(&MAP);
        h.poses([(4, 9, Dir::West), (1, 2, Dir::East), (2, 2, Dir::East)]);
        let mut rule = Trapped::default();
        // The medic picks the victim up (a medic may carry an untreated
        // regular victim): the request is worth its points too.
        h.step([Action::PickUp, Action::Still, Action::Still]);
        assert_eq!(h.sim.victims()[0].state, VictimState::Unstabilized);
        assert_eq!(h.sim.agents()[0].carrying, Some(0));
        assert!(h.check(&mut rule).is_empty(), "step 1: not a check step");
        assert!(h.idle(CHECK_EVERY - 2, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(h.sim.step_count() % CHECK_EVERY, 0);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.kind, InterventionType::Trapped);
        assert_eq!(c.receivers, vec![1]);
        assert_eq!(c.subject, 0);
        assert_eq!(
            c.content,
            "Engineer, the medic is trapped by rubble in room, 8 m from you: dig them out."
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(1)));
        assert_eq!(
            d.kind,
            MsgKind::Trapped {
                cell: h.at(4, 9),
                room: 0,
                value: TRAPPED_VALUE + 10,
                rubble: vec![h.at(4, 10)],
            }
        );
        // Checked again every few steps while it lasts.
        assert!(h.idle(CHECK_EVERY - 1, &mut rule).is_empty());
        assert_eq!(h.idle(1, &mut rule).len(), 1);
    }

    #[test]
    fn nobody_is_told_when_the_engineer_is_shut_in() {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 2, Dir::East), (4, 9, Dir::West), (2, 2, Dir::East)]);
        let mut rule = Trapped::default();
        assert!(h.idle(4 * CHECK_EVERY, &mut rule).is_empty());
    }

    #[test]
    fn quiet_in_the_open_in_a_large_room_and_in_a_closet() {
        let mut rule = Trapped::default();
        let mut h = Harness::new(&MAP);
        h.poses([(1, 5, Dir::East), (1, 2, Dir::East), (2, 2, Dir::East)]);
        assert!(h.idle(4 * CHECK_EVERY, &mut rule).is_empty());
        // The lower part is closed off by rubble but large (more than
        // POCKET_CELLS cells), and holds no zone.
        let mut h = Harness::new(&[
            "################",
            "#a.............#",
            "#..............#",
            "######1#########",
            "#..............#",
            "#..............#",
            "#..............#",
            "################",
        ]);
        h.poses([(5, 5, Dir::East), (1, 2, Dir::East), (2, 2, Dir::East)]);
        assert!(h.idle(4 * CHECK_EVERY, &mut rule).is_empty());
        // A small pocket with its zone inside.
        let mut h = Harness::new(&[
            "################",
            "#..............#",
            "#......####....#",
            "#......#a.2....#",
            "#......####....#",
            "################",
        ]);
        h.poses([(3, 9, Dir::West), (1, 2, Dir::East), (2, 2, Dir::East)]);
        assert!(h.idle(4 * CHECK_EVERY, &mut rule).is_empty());
        // Walls, not rubble: nothing the engineer could dig.
        let mut h = Harness::new(&[
            "################",
            "#a.............#",
            "#......###..2..#",
            "#......#.#.....#",
            "#......###.....#",
            "################",
        ]);
        h.poses([(3, 8, Dir::West), (1, 2, Dir::East), (2, 2, Dir::East)]);
        assert!(h.idle(4 * CHECK_EVERY, &mut rule).is_empty());
    }

    #[test]
    fn a_teammate_in_the_doorway_is_no_trap() {
        let mut h = Harness::new(&[
            "################",
            "#a.............#",
            "#..............#",
            "#......####....#",
            "#......#A......#",
            "#......####....#",
            "################",
        ]);
        // The transporter stands in the pocket's mouth.
        h.poses([(4, 9, Dir::West), (1, 2, Dir::East), (4, 10, Dir::West)]);
        let mut rule = Trapped::default();
        assert!(h.idle(4 * CHECK_EVERY, &mut rule).is_empty());
    }
}
