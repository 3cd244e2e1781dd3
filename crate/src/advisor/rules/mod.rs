//! The candidate rules, one per file, each with a test that it fires on a
//! scripted scenario and stays quiet when its condition is absent.
//!
//! A rule addresses the player who can act on its advice (the engineer for
//! rubble, the medic for an untreated victim, the nearest free teammate for
//! a second player) and, where the AI teammates have a message for it,
//! carries that message as a [`Directive`](crate::trial::Directive): what a
//! planning agent does with each kind is documented in `docs/advisor.md`.

mod critical_waiting;

pub use critical_waiting::CriticalWaiting;

mod beeps_ignored;
mod late_evacuation;
mod projection;
mod unanswered_help;

pub use beeps_ignored::BeepsIgnored;
pub use late_evacuation::LateEvacuation;
pub use projection::ProjectionRule;
pub use unanswered_help::UnansweredHelp;

use super::{Projector, Rule};
use crate::grid::GridSim;
use crate::map::{AreaIdx, CellIdx, NO_AREA};
use crate::role::Role;

/// One of each rule, in the order the engine asks them (`projector`: the
/// forecaster the projection rule reads; without one it stays quiet).
pub fn all(projector: Option<Box<dyn Projector>>) -> Vec<Box<dyn Rule>> {
    vec![
        Box::new(CriticalWaiting::default()),
        Box::new(UnansweredHelp::default()),
        Box::new(BeepsIgnored::default()),
        Box::new(LateEvacuation::default()),
        Box::new(ProjectionRule::new(projector)),
    ]
}

/// Squared distance in cells between two cells.
pub fn dist2(sim: &GridSim, a: CellIdx, b: CellIdx) -> u32 {
    let (ar, ac) = sim.building().row_col(a);
    let (br, bc) = sim.building().row_col(b);
    let (dr, dc) = (ar.abs_diff(br), ac.abs_diff(bc));
    (dr * dr + dc * dc) as u32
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
    let name = if a == NO_AREA {
        "the hallway".to_string()
    } else {
        sim.building().areas[a as usize].id.clone()
    };
    (a, name)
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
