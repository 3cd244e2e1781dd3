//! Stabilized victims wait while the time left runs short.
//!
//! A stabilized victim scores only once it is carried into an evacuation
//! zone of its type. For every stabilized victim lying on the floor, the
//! rule estimates the time a carrier needs: the way from the free player
//! (not carrying) who would get it there soonest to the victim, at that
//! player's speed, plus the way from the victim to the nearest zone of its
//! type, at its carrying speed. Ways are shortest paths over the floor
//! free of rubble, or the straight line where rubble closes every path.
//! When the time left is less than that plus [`MARGIN_STEPS`], and the
//! carry can still be made, it tells the transporter (the fastest carrier)
//! to go now, or, when the transporter is carrying or too far, the player
//! who would be quickest. Its directive is the move-victim request the
//! medic posts after stabilizing a victim, on behalf of the medic (of
//! another teammate when the medic is the one addressed) to that player.

use super::{dist2, place, seat_of, title};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::MsgKind;
use crate::grid::{EventKind, GridSim, HZ, VictimState};
use crate::map::{CellIdx, VictimType};
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};
use std::collections::{BTreeMap, VecDeque};

/// Time kept in hand beyond the estimated carry (30 s: turns, doors,
/// teammates in the way, and reading the advice).
pub const MARGIN_STEPS: u32 = 30 * HZ;

/// How old a victim's map of ways may be when its answer matters (1 s:
/// rubble is cleared a block at a time, and a path search on every tick
/// would be wasted).
pub const REFRESH_STEPS: u32 = HZ;

const FAR: u32 = u32::MAX;

/// The ways from one victim's cell.
#[derive(Debug)]
struct Ways {
    cell: CellIdx,
    at: u32,
    /// [`LateEvacuation::opened`] when it was searched.
    opened: u32,
    /// Cells from the victim to every cell ([`FAR`]: no path).
    dist: Vec<u32>,
    /// Cells from the victim to where a carrier faces a zone of its type
    /// (`None`: the region has no such zone).
    zone: Option<f64>,
    /// Rubble closes every path to the zone: `zone` is the straight line.
    zone_straight: bool,
}

#[derive(Debug, Default)]
pub struct LateEvacuation {
    ways: BTreeMap<u16, Ways>,
    /// Cells cleared of their last rubble so far.
    opened: u32,
}

/// Shortest paths (4 neighbours, floor without rubble) from `from`; and the
/// cells to the nearest cell from which a carrier faces a zone of type `t`.
fn search(sim: &GridSim, from: CellIdx, t: VictimType) -> (Vec<u32>, Option<u32>) {
    let b = sim.building();
    let (w, h) = (b.width, b.height);
    let open = |c: CellIdx| b.cell(c).walkable() && sim.rubble()[c as usize] == 0;
    let mut dist = vec![FAR; b.len()];
    let mut zone = None;
    let mut queue = VecDeque::from([from]);
    dist[from as usize] = 0;
    while let Some(c) = queue.pop_front() {
        let (r, col) = b.row_col(c);
        let d = dist[c as usize];
        let next = [
            (r > 0).then(|| b.idx(r - 1, col)),
            (r + 1 < h).then(|| b.idx(r + 1, col)),
            (col > 0).then(|| b.idx(r, col - 1)),
            (col + 1 < w).then(|| b.idx(r, col + 1)),
        ];
        for n in next.into_iter().flatten() {
            if zone.is_none() && sim.zone_type(n) == Some(t) {
                zone = Some(d);
            }
            if dist[n as usize] == FAR && open(n) {
                dist[n as usize] = d + 1;
                queue.push_back(n);
            }
        }
    }
    (dist, zone)
}

/// Straight-line cells from `from` to the nearest cell of a zone of type `t`.
fn straight_to_zone(sim: &GridSim, from: CellIdx, t: VictimType) -> Option<f64> {
    (0..sim.building().len() as CellIdx)
        .filter(|&c| sim.zone_type(c) == Some(t))
        .map(|c| dist2(sim, from, c))
        .min()
        .map(|d| f64::from(d).sqrt())
}

/// Cells per step of `role`: (free, carrying), as `GridSim::speed_limit`.
fn speeds(role: Role) -> (f64, f64) {
    let (free, carrying) = role.speeds();
    (free / f64::from(HZ), carrying / f64::from(HZ))
}

/// `m:ss` of a number of steps.
fn clock(steps: u32) -> String {
    let s = steps.div_ceil(HZ);
    format!("{}:{:02}", s / 60, s % 60)
}

/// What carrying one victim out takes.
struct Estimate {
    /// Steps each free player needs, by seat.
    need: Vec<(usize, u32)>,
    /// Some of it is a straight line (rubble closes every path).
    straight: bool,
}

impl Ways {
    fn new(sim: &GridSim, cell: CellIdx, t: VictimType, opened: u32) -> Ways {
        let (dist, zone) = search(sim, cell, t);
        let zone_straight = zone.is_none();
        let zone = zone
            .map(f64::from)
            .or_else(|| straight_to_zone(sim, cell, t));
        Ways {
            cell,
            at: sim.step_count(),
            opened,
            dist,
            zone,
            zone_straight,
        }
    }

    /// The steps each free player needs to bring the victim to its zone.
    fn estimate(&self, sim: &GridSim) -> Option<Estimate> {
        let mut straight = self.zone_straight;
        let zone = self.zone?;
        let need = sim
            .agents()
            .iter()
            .enumerate()
            .filter(|(_, a)| a.carrying.is_none())
            .map(|(i, a)| {
                let to_victim = match self.dist[a.cell as usize] {
                    FAR => {
                        straight = true;
                        f64::from(dist2(sim, a.cell, self.cell)).sqrt()
                    }
                    d => f64::from(d),
                };
                let (free, loaded) = speeds(a.role);
                (i, (to_victim / free + zone / loaded).ceil() as u32)
            })
            .collect();
        Some(Estimate { need, straight })
    }
}

impl LateEvacuation {
    /// What carrying victim `v` (lying on `cell`) out takes now. A map of
    /// ways is exact until a cell is cleared of rubble; rubble falling clears
    /// the cache, so between those events cleared rubble is the only change
    /// and an older map can only overstate a path. It is searched again when
    /// a cell was cleared since, it is [`REFRESH_STEPS`] old, and its answer
    /// might matter (the advice would be given, or a way was a straight line).
    fn estimate(
        &mut self,
        sim: &GridSim,
        v: u16,
        cell: CellIdx,
        t: VictimType,
        left: u32,
    ) -> Option<Estimate> {
        let step = sim.step_count();
        if self.ways.get(&v).is_none_or(|w| w.cell != cell) {
            self.ways.insert(v, Ways::new(sim, cell, t, self.opened));
        }
        let ways = &self.ways[&v];
        let est = ways.estimate(sim)?;
        let fastest = est.need.iter().map(|&(_, n)| n).min()?;
        let matters = est.straight || left < fastest + MARGIN_STEPS;
        if ways.opened == self.opened || !matters || step < ways.at + REFRESH_STEPS {
            return Some(est);
        }
        let ways = Ways::new(sim, cell, t, self.opened);
        let est = ways.estimate(sim);
        self.ways.insert(v, ways);
        est
    }
}

impl Rule for LateEvacuation {
    fn kind(&self) -> InterventionType {
        InterventionType::LateEvacuation
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let step = sim.step_count();
        let left = sim.total_steps().saturating_sub(step);
        let mut fell = false;
        for e in ctx.events {
            match e.kind {
                EventKind::Collapse { .. } | EventKind::RubbleFell { .. } => fell = true,
                EventKind::RubbleCleared { remaining: 0 } => self.opened += 1,
                _ => {}
            }
        }
        let lying: Vec<(u16, CellIdx, VictimType)> = sim
            .victims()
            .iter()
            .enumerate()
            .filter(|(_, v)| v.state == VictimState::Stabilized)
            .filter_map(|(i, v)| v.cell.map(|c| (i as u16, c, v.victim_type)))
            .collect();
        self.ways
            .retain(|v, _| !fell && lying.iter().any(|l| l.0 == *v));
        let mut out = Vec::new();
        for (v, cell, t) in lying {
            let Some(Estimate { need, .. }) = self.estimate(sim, v, cell, t, left) else {
                continue;
            };
            let Some(&(best, fastest)) = need.iter().min_by_key(|&&(i, n)| (n, i)) else {
                continue;
            };
            if fastest > left || left >= fastest + MARGIN_STEPS {
                // Too late for anyone, or time enough.
                continue;
            }
            let transporter = seat_of(sim, Role::Transporter)
                .and_then(|s| need.iter().find(|&&(i, _)| i == s).copied())
                .filter(|&(_, n)| n <= left);
            let (to, needs) = transporter.unwrap_or((best, fastest));
            let on_behalf = seat_of(sim, Role::Medic)
                .filter(|&m| m != to)
                .unwrap_or(if to == 0 { 1 } else { 0 });
            let (room, name) = place(sim, cell);
            out.push(Candidate {
                kind: InterventionType::LateEvacuation,
                receivers: vec![to],
                subject: u32::from(v),
                content: format!(
                    "{}, {} left: the stabilized {t} victim in {name} needs about {} to reach \
                     the {t} zone; go now.",
                    title(sim.agents()[to].role),
                    clock(left),
                    clock(needs)
                ),
                explanation: format!(
                    "victim {} ({t}, stabilized) needs {} s to evacuate (fastest: the {}), \
                     {} s are left, margin {} s",
                    sim.victims()[v as usize].id,
                    needs / HZ,
                    sim.agents()[best].role.name(),
                    left / HZ,
                    MARGIN_STEPS / HZ
                ),
                directive: Some(Directive {
                    on_behalf,
                    to: Some(to),
                    kind: MsgKind::MoveVictim {
                        victim: cell,
                        room,
                        victim_type: Some(t),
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
    use crate::grid::{Action, Dir, Features, GridConfig};

    const MAP: [&str; 4] = [
        "######################",
        "#A..................a#",
        "#....................#",
        "######################",
    ];

    /// A 200-step mission on `rows`.
    fn harness(rows: &[&str]) -> Harness {
        Harness::with_config(
            rows,
            GridConfig {
                planning: false,
                mission_steps: Some(200),
                features: Features::none(),
                ..GridConfig::default()
            },
        )
    }

    /// The medic stabilizes the victim it faces (one step).
    fn stabilize(h: &mut Harness) {
        h.step([Action::Toggle, Action::Still, Action::Still]);
        assert!(
            h.sim
                .victims()
                .iter()
                .any(|v| v.state == VictimState::Stabilized)
        );
    }

    #[test]
    fn tells_the_transporter_to_go_while_the_carry_still_fits() {
        let mut h = harness(&MAP);
        h.poses([(1, 2, Dir::West), (2, 15, Dir::North), (2, 10, Dir::North)]);
        stabilize(&mut h);
        // The transporter needs 22 steps (10 cells to the victim, 18 on to
        // the zone, at 1.295 cells a step): the rule speaks once fewer than
        // 22 + MARGIN_STEPS are left, at step 59 of 200.
        let mut rule = LateEvacuation::default();
        assert!(h.idle(57, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![2]);
        assert_eq!(c.subject, 0);
        assert_eq!(
            c.content,
            "Transporter, 0:36 left: the stabilized A victim in room needs about 0:06 to \
             reach the A zone; go now."
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(2)));
        assert_eq!(
            d.kind,
            MsgKind::MoveVictim {
                victim: h.at(1, 1),
                room: 0,
                victim_type: Some(VictimType::A),
            }
        );
        // While it holds, until the carry no longer fits in the time left.
        assert_eq!(h.idle(119, &mut rule).len(), 119);
        assert!(h.idle(10, &mut rule).is_empty());
    }

    #[test]
    fn the_quickest_player_when_the_transporter_is_too_far() {
        let mut h = harness(&[
            "######################",
            "#................A..a#",
            "#....................#",
            "######################",
        ]);
        // The medic needs 5 steps, the transporter 14.
        h.poses([(1, 16, Dir::East), (2, 2, Dir::North), (1, 1, Dir::North)]);
        stabilize(&mut h);
        let mut rule = LateEvacuation::default();
        let got = h.idle(185, &mut rule);
        assert!(got.iter().all(|c| c.receivers == vec![2]), "{got:?}");
        assert!(!got.is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].receivers, vec![0]);
        assert!(
            got[0].content.starts_with("Medic, 0:04 left"),
            "{}",
            got[0].content
        );
        let d = got[0].directive.as_ref().unwrap();
        assert_eq!(d.to, Some(0));
        assert_ne!(d.on_behalf, 0);
    }

    /// The step of the first advice, with the engineer clearing the rubble
    /// in the wall at step 56 or not.
    fn first_advice(clear: bool) -> u32 {
        let mut h = harness(&[
            "######################",
            "#A.......#..........a#",
            "#........1...........#",
            "#........#...........#",
            "#........#...........#",
            "#....................#",
            "######################",
        ]);
        h.poses([(1, 2, Dir::West), (2, 8, Dir::East), (2, 1, Dir::North)]);
        stabilize(&mut h);
        let mut rule = LateEvacuation::default();
        assert!(h.check(&mut rule).is_empty());
        loop {
            let step = h.sim.step_count() + 1;
            assert!(step < 100, "no advice");
            let engineer = if clear && step == 56 {
                Action::Toggle
            } else {
                Action::Still
            };
            h.step([Action::Still, engineer, Action::Still]);
            if !h.check(&mut rule).is_empty() {
                assert_eq!(h.sim.rubble()[h.at(2, 9) as usize] == 0, clear);
                return step;
            }
        }
    }

    #[test]
    fn the_way_follows_cleared_rubble() {
        // Round the wall, the carry takes the transporter 21 steps (1 to the
        // victim, 26 on); through the cleared gap 17 (1 and 20).
        assert_eq!(first_advice(false), 200 - (21 + MARGIN_STEPS) + 1);
        assert_eq!(first_advice(true), 200 - (17 + MARGIN_STEPS) + 1);
    }

    #[test]
    fn quiet_with_time_enough_or_no_stabilized_victim() {
        let mut h = harness(&MAP);
        h.poses([(1, 2, Dir::West), (2, 15, Dir::North), (2, 10, Dir::North)]);
        let mut rule = LateEvacuation::default();
        // Unstabilized all along.
        assert!(h.idle(199, &mut rule).is_empty());

        let mut h = Harness::with_config(
            &MAP,
            GridConfig {
                planning: false,
                features: Features::none(),
                ..GridConfig::default()
            },
        );
        h.poses([(1, 2, Dir::West), (2, 15, Dir::North), (2, 10, Dir::North)]);
        stabilize(&mut h);
        let mut rule = LateEvacuation::default();
        assert!(h.idle(400, &mut rule).is_empty());
    }
}
