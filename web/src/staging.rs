//! Scripted scenes (scene mode, `mode=scene&scene=…`): a known mission,
//! seed and pose in front of a victim, rubble, a door, a zone, a teammate,
//! or one step before a signal plate, for the view's screenshot tests and the
//! documentation's pictures.
//!
//! Staging is a trusted side (it holds the whole `GridSim`, as the
//! spectator's pages do); what the scene draws is the participant's frame
//! only ([`frame`]: `spectate::agent_frame` and the agent's own events), so
//! a scene shows exactly what a participant in that pose would see.

use crate::spectate;
use usar_core::grid::{Dir, GridSim, VictimState, own_events};
use usar_core::map::{Cell, CellIdx};
use usar_core::trial::PlayerFrame;

/// The cell `from` faces when it looks along `d`, if on the plan.
fn step(sim: &GridSim, from: CellIdx, d: Dir) -> Option<CellIdx> {
    let b = sim.building();
    let (r, c) = b.row_col(from);
    let (dr, dc) = d.delta();
    let (nr, nc) = (r as i64 + dr as i64, c as i64 + dc as i64);
    if nr < 0 || nc < 0 || nr as usize >= b.height || nc as usize >= b.width {
        return None;
    }
    Some(b.idx(nr as usize, nc as usize))
}

/// Whether a signal plate at `cell` would report a victim (a regular or
/// critical one not yet stabilized in one of its rooms).
fn reports_a_victim(sim: &GridSim, cell: CellIdx) -> bool {
    let Some(s) = sim.signal_plate_at(cell) else {
        return false;
    };
    let b = sim.building();
    let rooms = &sim.mission().signal_plates[s as usize].rooms;
    sim.victims().iter().any(|v| {
        v.state == VictimState::Unstabilized
            && v.cell.is_some_and(|c| rooms.contains(&b.area_of(c)))
    })
}

/// Whether `cell` holds the thing a scene of `kind` shows.
fn is_kind(sim: &GridSim, kind: &str, cell: CellIdx) -> bool {
    match kind {
        "victim" => sim.victim_at(cell).is_some(),
        "rubble" => sim.rubble()[cell as usize] > 0,
        "door" => sim.building().cell(cell) == Cell::Door && sim.enterable(cell),
        "zone" => sim.zone_type(cell).is_some() && sim.victim_at(cell).is_none(),
        "teammate" => sim.agent_at(cell) == Some(1),
        "signal" => reports_a_victim(sim, cell),
        _ => false,
    }
}

/// Where agent 0 stands for a scene of `kind`: facing the first cell (in
/// index order) that holds it, from the first free floor cell next to it
/// (approaching from the south, west, north, then east); for a `signal`
/// scene, one step before the plate, facing it. `None` if the mission has
/// no such thing.
pub fn pose_for(sim: &GridSim, kind: &str) -> Option<(CellIdx, Dir)> {
    let n = sim.building().len() as CellIdx;
    (0..n).filter(|&c| is_kind(sim, kind, c)).find_map(|c| {
        Dir::ALL.into_iter().find_map(|d| {
            // Standing behind `c` as seen looking along `d`.
            let from = step(sim, c, d.left().left())?;
            let floor = matches!(sim.building().cell(from), Cell::Floor | Cell::Door);
            let free = floor
                && (sim.enterable(from) || sim.agent_at(from) == Some(0))
                && sim.victim_at(from).is_none()
                && sim.rubble()[from as usize] == 0
                && sim.signal_plate_at(from).is_none()
                && sim.threat_plate_at(from).is_none();
            free.then_some((from, d))
        })
    })
}

/// Puts agent 0 where `scene` says (a kind of [`pose_for`], or
/// `row,col,dir`); the pose, or why it cannot.
pub fn stage(sim: &mut GridSim, scene: &str) -> Result<(CellIdx, Dir), String> {
    let pose = match crate::shell::parse_pose(scene) {
        Some((r, c, d)) => {
            let b = sim.building();
            if r >= b.height || c >= b.width {
                return Err(format!("scene {scene}: no cell at row {r}, column {c}"));
            }
            (b.idx(r, c), Dir::ALL[d as usize])
        }
        None => pose_for(sim, scene).ok_or_else(|| {
            format!("scene {scene}: the mission has no {scene} a player can stand in front of")
        })?,
    };
    sim.set_agent_pose(0, pose.0, pose.1)
        .map_err(|e| format!("scene {scene}: {e}"))?;
    Ok(pose)
}

/// Agent 0's frame as the participant in seat 0 would get it: the
/// observation, pose, carried victim, markers and the agent's own events of
/// the latest step (no chat: a scene has no team talk).
pub fn frame(sim: &GridSim, vis: &usar_core::grid::Visibility, f: &mut PlayerFrame) {
    spectate::agent_frame(sim, vis, 0, f);
    own_events(sim, 0, &mut f.events);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::target::{self, Rules};
    use usar_core::grid::layout::{OBJECT, object};
    use usar_core::grid::{Action, AgentInput, GridConfig, N_AGENTS, OwnEvent};
    use usar_core::role::Role;

    fn sim(mission: &str, role: Role) -> GridSim {
        let others: Vec<Role> = Role::ALL.into_iter().filter(|&r| r != role).collect();
        let config = GridConfig {
            mission: mission.into(),
            roles: [role, others[0], others[1]],
            planning: false,
            ..GridConfig::default()
        };
        GridSim::new(config, 1).unwrap()
    }

    #[test]
    fn each_scene_puts_the_thing_in_front_of_the_participant() {
        for (kind, obj) in [
            ("victim", object::VICTIM),
            ("rubble", object::RUBBLE),
            ("door", object::DOOR),
            ("zone", object::ZONE),
        ] {
            let mut s = sim("training", Role::Medic);
            let (cell, dir) = stage(&mut s, kind).unwrap();
            let vis = spectate::visibility(&s);
            let mut f = PlayerFrame::default();
            frame(&s, &vis, &mut f);
            assert_eq!((f.cell, f.dir), (cell, dir));
            let front = target::facing(s.building(), cell, dir as u8).unwrap();
            let k = f
                .obs
                .cells
                .iter()
                .position(|&c| c == front)
                .expect("in view");
            assert_eq!(f.obs.contents[k][OBJECT], obj, "{kind}");
            let t = target::target(&f, s.building(), &Rules::default());
            assert_eq!(t.object, kind, "{kind}: {}", t.text());
        }
        let mut s = sim("training", Role::Medic);
        let (cell, dir) = stage(&mut s, "teammate").unwrap();
        let front = target::facing(s.building(), cell, dir as u8).unwrap();
        assert_eq!(s.agent_at(front), Some(1));
    }

    #[test]
    fn the_signal_scene_beeps_on_the_first_step_forward() {
        let mut s = sim("saturn-a", Role::Transporter);
        stage(&mut s, "signal").unwrap();
        let mut inputs = [AgentInput::default(); N_AGENTS];
        inputs[0] = Action::Forward1.into();
        s.step(&inputs);
        let vis = spectate::visibility(&s);
        let mut f = PlayerFrame::default();
        frame(&s, &vis, &mut f);
        assert!(
            f.events
                .iter()
                .any(|e| matches!(e, OwnEvent::Signal { .. })),
            "{:?}",
            f.events
        );
    }

    #[test]
    fn a_pose_by_row_and_column() {
        let mut s = sim("training", Role::Engineer);
        let (cell, _) = pose_for(&s, "door").unwrap();
        let (r, c) = s.building().row_col(cell);
        let (got, d) = stage(&mut s, &format!("{r},{c},2")).unwrap();
        assert_eq!((got, d), (cell, Dir::South));
        assert!(stage(&mut s, "9999,0,0").is_err());
        assert!(stage(&mut s, "piano").is_err());
    }
}
