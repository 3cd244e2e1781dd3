//! The candidate rules, one per file, each with a test that it fires on a
//! scripted scenario and stays quiet when its condition is absent.
//!
//! A rule addresses the player who can act on its advice (the engineer for
//! rubble, the medic for an untreated victim, the nearest free teammate for
//! a second player) and, where the AI teammates have a message for it,
//! carries that message as a [`Directive`](crate::trial::Directive): what a
//! planning agent does with each kind is documented in `docs/advisor.md`.

mod beeps_ignored;
mod critical_waiting;
mod late_evacuation;
mod left_behind;
mod marker_unacted;
mod projection;
mod rubble_blocking;
mod trapped;
mod unanswered_help;

pub use beeps_ignored::BeepsIgnored;
pub use critical_waiting::CriticalWaiting;
pub use late_evacuation::LateEvacuation;
pub use left_behind::LeftBehind;
pub use marker_unacted::MarkerUnacted;
pub use projection::ProjectionRule;
pub use rubble_blocking::RubbleBlocking;
pub use trapped::Trapped;
pub use unanswered_help::UnansweredHelp;

use super::{Projector, Rule};
use crate::grid::{Dir, GridSim, VictimState};
use crate::map::{AreaIdx, CellIdx, NO_AREA, VictimType};
use crate::role::Role;

/// One of each rule, in the order the engine asks them (`projector`: the
/// forecaster the projection rule reads; without one it stays quiet).
pub fn all(projector: Option<Box<dyn Projector>>) -> Vec<Box<dyn Rule>> {
    vec![
        Box::new(CriticalWaiting::default()),
        Box::new(LeftBehind::default()),
        Box::new(RubbleBlocking::default()),
        Box::new(Trapped::default()),
        Box::new(MarkerUnacted::default()),
        Box::new(UnansweredHelp::default()),
        Box::new(BeepsIgnored::default()),
        Box::new(LateEvacuation::default()),
        Box::new(ProjectionRule::new(projector)),
    ]
}

/// What a clear-rubble request is worth when no untreated victim lies in
/// the room behind the rubble: a regular victim's points, since the way may
/// still lead to one nobody has found.
pub const CLEAR_VALUE_EMPTY: u32 = 10;

/// Squared distance in cells between two cells.
pub fn dist2(sim: &GridSim, a: CellIdx, b: CellIdx) -> u32 {
    let (ar, ac) = sim.building().row_col(a);
    let (br, bc) = sim.building().row_col(b);
    let (dr, dc) = (ar.abs_diff(br), ac.abs_diff(bc));
    (dr * dr + dc * dc) as u32
}

/// Manhattan distance in cells between two cells.
pub fn manhattan(sim: &GridSim, a: CellIdx, b: CellIdx) -> u32 {
    let (ar, ac) = sim.building().row_col(a);
    let (br, bc) = sim.building().row_col(b);
    (ar.abs_diff(br) + ac.abs_diff(bc)) as u32
}

/// The cell one step from `cell` towards `dir`, if inside the grid.
pub fn step_towards(sim: &GridSim, cell: CellIdx, dir: Dir) -> Option<CellIdx> {
    let b = sim.building();
    let (r, c) = b.row_col(cell);
    let (dr, dc) = dir.delta();
    let (r, c) = (
        r.checked_add_signed(dr as isize)?,
        c.checked_add_signed(dc as isize)?,
    );
    (r < b.height && c < b.width).then(|| b.idx(r, c))
}

/// The four neighbours of `cell` inside the grid (north, east, south, west).
pub fn neighbours(sim: &GridSim, cell: CellIdx) -> impl Iterator<Item = CellIdx> + '_ {
    Dir::ALL
        .into_iter()
        .filter_map(move |d| step_towards(sim, cell, d))
}

/// Points of a victim of type `t` in this mission.
pub fn points_of(sim: &GridSim, t: VictimType) -> u32 {
    let p = &sim.mission().points;
    if t.is_critical() {
        p.critical
    } else {
        p.regular
    }
}

/// Points of the unstabilized victims lying in area `room` (none for
/// [`NO_AREA`], the unlabelled cells).
pub fn open_points(sim: &GridSim, room: AreaIdx) -> u32 {
    if room == NO_AREA {
        return 0;
    }
    sim.victims()
        .iter()
        .filter(|v| v.state == VictimState::Unstabilized)
        .filter(|v| v.cell.is_some_and(|c| sim.building().area_of(c) == room))
        .map(|v| points_of(sim, v.victim_type))
        .sum()
}

/// What clearing the way into `room` is worth, for a clear-rubble request:
/// the points of its untreated victims, or [`CLEAR_VALUE_EMPTY`].
pub fn clear_value(sim: &GridSim, room: AreaIdx) -> u32 {
    match open_points(sim, room) {
        0 => CLEAR_VALUE_EMPTY,
        p => p,
    }
}

/// The name of the area `room` for advice (`M3`, or `the hallway`).
pub fn area_name(sim: &GridSim, room: AreaIdx) -> String {
    if room == NO_AREA {
        "the hallway".to_string()
    } else {
        sim.building().areas[room as usize].id.clone()
    }
}

/// Distance in metres (cells), rounded.
pub fn metres(sim: &GridSim, a: CellIdx, b: CellIdx) -> u32 {
    f64::from(dist2(sim, a, b)).sqrt().round() as u32
}

/// The seats within the critical radius of `cell`.
pub fn within_critical_radius(sim: &GridSim, cell: CellIdx) -> Vec<usize> {
    let r = sim.config().critical_radius;
    sim.agents()
        .iter()
        .enumerate()
        .filter(|(_, a)| dist2(sim, a.cell, cell) <= r * r)
        .map(|(i, _)| i)
        .collect()
}

/// The seat with role `role` (the first one, if a team has two).
pub fn seat_of(sim: &GridSim, role: Role) -> Option<usize> {
    sim.agents().iter().position(|a| a.role == role)
}

/// The seat nearest `cell` among those `pick` accepts (ties: lower seat).
pub fn nearest_seat(sim: &GridSim, cell: CellIdx, pick: impl Fn(usize) -> bool) -> Option<usize> {
    (0..sim.agents().len())
        .filter(|&i| pick(i))
        .min_by_key(|&i| (dist2(sim, sim.agents()[i].cell, cell), i))
}

/// The area of `cell` and its name for advice (`M3`, or `the hallway`).
pub fn place(sim: &GridSim, cell: CellIdx) -> (AreaIdx, String) {
    let a = sim.building().area_of(cell);
    (a, area_name(sim, a))
}

/// A role's name with a capital, to address a player (`Engineer`).
pub fn title(role: Role) -> String {
    let n = role.name();
    let mut c = n.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

#[cfg(test)]
pub(crate) mod testing;
