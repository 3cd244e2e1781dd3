//! Rule tests of the grid simulator, on small text maps and on Saturn.

use super::ascii;
use super::obs::{CARRIED, CHANNELS, MARKER, object};
use super::placement;
use super::*;
use crate::grid::event::SignalResult;
use crate::grid::geom::Dir;
use crate::map::CellIdx;
use crate::role::Role;

fn sim(rows: &[&str], config: GridConfig) -> GridSim {
    GridSim::with_scenario(ascii::scenario(rows).unwrap(), config, 1).unwrap()
}

fn plain() -> GridConfig {
    GridConfig {
        planning: false,
        features: Features::none(),
        ..GridConfig::default()
    }
}

fn at(s: &GridSim, row: usize, col: usize) -> CellIdx {
    s.building().idx(row, col)
}

/// Agent 0 medic, 1 engineer, 2 transporter (the default roles).
fn pose(s: &mut GridSim, i: usize, row: usize, col: usize, dir: Dir) {
    let c = at(s, row, col);
    s.set_agent_pose(i, c, dir).unwrap();
}

/// Places all three agents: (row, col, dir) for medic, engineer, transporter.
fn poses(s: &mut GridSim, p: [(usize, usize, Dir); 3]) {
    let p = p.map(|(r, c, d)| (at(s, r, c), d));
    s.set_poses(p).unwrap();
}

fn only(s: &mut GridSim, i: usize, a: Action) -> StepOutcome {
    let mut inputs = [AgentInput::default(); N_AGENTS];
    inputs[i] = a.into();
    s.step(&inputs)
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn expected_displacement_equals_speed_limit() {
    let corridor = [
        "#".repeat(40),
        format!("#{}#", ".".repeat(38)),
        "#".repeat(40),
    ];
    let rows: Vec<&str> = corridor.iter().map(String::as_str).collect();
    let config = GridConfig {
        mission_steps: Some(1_000_000),
        ..plain()
    };
    let mut s = GridSim::with_scenario(ascii::scenario(&rows).unwrap(), config, 9).unwrap();
    // Park the other two out of the way at the far end, facing the wall.
    for (role_agent, action, expect) in [
        (0usize, Action::Forward3, 4.317 / 4.0),
        (0, Action::Forward1, 1.0),
        (1, Action::Forward1, 3.669 / 4.0),
        (1, Action::Forward2, 3.669 / 4.0),
        (2, Action::Forward3, 5.180 / 4.0),
        (2, Action::Forward2, 5.180 / 4.0),
    ] {
        let n = 4000;
        let mut total = 0usize;
        for k in 0..n {
            let mut p = [(1, 36, Dir::East), (1, 37, Dir::East), (1, 38, Dir::East)];
            p[role_agent] = (1, 1 + k % 20, Dir::East);
            poses(&mut s, p);
            let before = s.agents()[role_agent].cell;
            only(&mut s, role_agent, action);
            total += (s.agents()[role_agent].cell - before) as usize;
        }
        let mean = total as f64 / n as f64;
        assert!(
            (mean - expect).abs() < 0.04,
            "agent {role_agent} {action:?}: mean {mean}, expected {expect}"
        );
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn walls_and_rubble_stop_movement() {
    let mut s = sim(&["#####", "#.1.#", "#...#", "#####"], plain());
    poses(
        &mut s,
        [(1, 1, Dir::East), (1, 3, Dir::West), (2, 3, Dir::West)],
    );
    for _ in 0..10 {
        only(&mut s, 0, Action::Forward3);
    }
    assert_eq!(s.agents()[0].cell, at(&s, 1, 1), "rubble blocks");
    only(&mut s, 0, Action::TurnLeft);
    only(&mut s, 0, Action::Forward3);
    assert_eq!(s.agents()[0].cell, at(&s, 1, 1), "wall blocks");
    assert_eq!(s.agents()[0].dir, Dir::North);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn engineer_clears_one_block_per_toggle_and_others_cannot() {
    let mut s = sim(&["######", "#.3..#", "#....#", "######"], plain());
    poses(
        &mut s,
        [(2, 1, Dir::East), (1, 1, Dir::East), (2, 4, Dir::East)],
    );
    let rubble = at(&s, 1, 2);
    assert!(s.opaque()[rubble as usize]);
    let mut rewards = 0.0;
    for left in [2u8, 1, 0] {
        rewards += only(&mut s, 1, Action::Toggle).rewards[1];
        assert_eq!(s.rubble()[rubble as usize], left);
        assert!(s.events().iter().any(
            |e| matches!(e.kind, EventKind::RubbleCleared { remaining } if remaining == left)
        ));
    }
    assert_eq!(rewards, 3.0);
    assert!(
        !s.opaque()[rubble as usize],
        "cleared rubble no longer occludes"
    );
    // The medic facing rubble is refused.
    let mut s = sim(&["######", "#.3..#", "#....#", "######"], plain());
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 1, Dir::East), (2, 4, Dir::East)],
    );
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.rubble()[at(&s, 1, 2) as usize], 3);
    assert!(matches!(
        s.events()[0].kind,
        EventKind::Refused {
            reason: Refusal::WrongRole,
            ..
        }
    ));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn medic_stabilizes_regular_victims_only_medic() {
    let mut s = sim(&["######", "#.A..#", "#....#", "######"], plain());
    poses(
        &mut s,
        [(2, 4, Dir::West), (1, 1, Dir::East), (1, 4, Dir::West)],
    );
    only(&mut s, 1, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Unstabilized);
    pose(&mut s, 1, 2, 1, Dir::East);
    pose(&mut s, 0, 1, 1, Dir::East);
    let out = only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);
    assert_eq!(out.rewards[0], 1.0);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn critical_victim_needs_a_teammate_within_two_cells() {
    let rows = ["##########", "#.C......#", "#........#", "##########"];
    let mut s = sim(&rows, plain());
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 8, Dir::East), (1, 8, Dir::East)],
    );
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Unstabilized);
    assert!(matches!(
        s.events()[0].kind,
        EventKind::Refused {
            reason: Refusal::NeedsTeammate,
            ..
        }
    ));
    // Teammate at distance sqrt(5) > 2: still not enough.
    pose(&mut s, 1, 2, 4, Dir::East);
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Unstabilized);
    // Teammate at distance 2 (two cells east of the victim).
    pose(&mut s, 2, 1, 4, Dir::East);
    let out = only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);
    assert_eq!(out.rewards[0], 1.0);
}

/// The mission's `critical_players` counts the medic: with 3, one teammate
/// nearby is not enough and two are; with 1, the medic alone is.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn critical_victims_need_the_missions_critical_players() {
    let rows = ["##########", "#.C......#", "#........#", "##########"];
    let with = |players| {
        let mut sc = ascii::scenario(&rows).unwrap();
        sc.mission.critical_players = players;
        GridSim::with_scenario(sc, plain(), 1).unwrap()
    };
    let mut s = with(3);
    poses(
        &mut s,
        [(1, 1, Dir::East), (1, 4, Dir::East), (2, 8, Dir::East)],
    );
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Unstabilized);
    assert!(matches!(
        s.events()[0].kind,
        EventKind::Refused {
            reason: Refusal::NeedsTeammate,
            ..
        }
    ));
    pose(&mut s, 2, 2, 2, Dir::East);
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);

    let mut s = with(1);
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 8, Dir::East), (1, 8, Dir::East)],
    );
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn carry_and_evacuate_scores_only_in_the_right_zone() {
    let rows = ["#######", "#.B...#", "#.....#", "#ab...#", "#######"];
    let mut s = sim(&rows, plain());
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 5, Dir::East), (1, 3, Dir::West)],
    );
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);
    // Transporter picks it up (reward 1, paid once).
    let out = only(&mut s, 2, Action::PickUp);
    assert_eq!(out.rewards[2], 1.0);
    assert_eq!(s.agents()[2].carrying, Some(0));
    assert_eq!(s.victim_at(at(&s, 1, 2)), None);
    // Walk to (2,1) facing south: zone A below. Wrong zone keeps the victim.
    pose(&mut s, 0, 2, 4, Dir::East);
    pose(&mut s, 2, 2, 1, Dir::South);
    let out = only(&mut s, 2, Action::Toggle);
    assert_eq!(out.score, 0);
    assert_eq!(s.agents()[2].carrying, Some(0));
    assert!(
        s.events()
            .iter()
            .any(|e| matches!(e.kind, EventKind::VictimEvacuated { success: false, .. }))
    );
    // Zone B below (2,2).
    pose(&mut s, 2, 2, 2, Dir::South);
    let out = only(&mut s, 2, Action::Toggle);
    assert_eq!(out.score, 10);
    assert_eq!(out.rewards[2], 10.0);
    assert_eq!(s.victims()[0].state, VictimState::Evacuated);
    assert_eq!(s.agents()[2].carrying, None);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn who_may_carry_what() {
    let rows = ["#######", "#.A.C.#", "#.....#", "#######"];
    let mut s = sim(&rows, plain());
    poses(
        &mut s,
        [(2, 5, Dir::East), (1, 1, Dir::East), (2, 1, Dir::East)],
    );
    only(&mut s, 1, Action::PickUp);
    assert_eq!(
        s.agents()[1].carrying,
        None,
        "engineer cannot move an unstabilized victim"
    );
    pose(&mut s, 1, 2, 2, Dir::East);
    pose(&mut s, 0, 1, 1, Dir::East);
    only(&mut s, 0, Action::PickUp);
    assert_eq!(
        s.agents()[0].carrying,
        Some(0),
        "medic relocates a regular victim"
    );
    // Carrying slows the medic.
    assert!((s.speed_limit(0) - 2.374 / 4.0).abs() < 1e-9);
    // Put it down in front, then nobody carries an unstabilized critical victim.
    pose(&mut s, 0, 1, 3, Dir::West);
    only(&mut s, 0, Action::PickUp);
    assert_eq!(s.victim_at(at(&s, 1, 2)), Some(0));
    pose(&mut s, 0, 1, 3, Dir::East);
    only(&mut s, 0, Action::PickUp);
    assert_eq!(s.agents()[0].carrying, None);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn planning_stage_freezes_movement_but_allows_markers() {
    let config = GridConfig {
        planning: true,
        ..GridConfig::default()
    };
    let mut s = GridSim::new(config, 3).unwrap();
    assert_eq!(s.phase(), Phase::Planning);
    assert_eq!(s.planning_steps(), 480);
    assert_eq!(s.total_steps(), 480 + 3600);
    let start = s.agents()[2].cell;
    only(&mut s, 2, Action::Forward3);
    assert_eq!(s.agents()[2].cell, start);
    // Face a cell that can hold a marker.
    let dir = Dir::ALL
        .into_iter()
        .find(|&d| {
            s.set_agent_pose(2, start, d).unwrap();
            s.facing(2).is_some_and(|f| !s.building().cell(f).opaque())
        })
        .unwrap();
    s.set_agent_pose(2, start, dir).unwrap();
    let mut inputs = [AgentInput::default(); 3];
    inputs[2].marker = Some(MarkerCommand::Place(MarkerKind::Rubble));
    s.step(&inputs);
    let f = s.facing(2).unwrap();
    assert_eq!(s.marker_at(f), Some((MarkerKind::Rubble, 2)));
    while s.phase() == Phase::Planning {
        s.step(&[AgentInput::default(); 3]);
    }
    assert_eq!(s.step_count(), 480);
    let mut steps = 480;
    while !s.done() {
        s.step(&[AgentInput::default(); 3]);
        steps += 1;
    }
    assert_eq!(steps, 4080);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn markers_are_seen_by_everyone_except_in_a_blackout() {
    let rows = ["##########", "#........#", "#........#", "##########"];
    let mut config = plain();
    config.features.markers = true;
    let mut s = sim(&rows, config);
    // The engineer faces the wall and cannot see (1, 2).
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 8, Dir::East), (1, 8, Dir::East)],
    );
    let mut inputs = [AgentInput::default(); 3];
    inputs[0].marker = Some(MarkerCommand::Place(MarkerKind::CriticalVictim));
    s.step(&inputs);
    let m = at(&s, 1, 2);
    let mut obs = CompactObs::default();
    s.compact_obs(1, &mut obs);
    assert!(!obs.cells.contains(&m));
    assert_eq!(
        obs.markers,
        vec![(m, MarkerKind::CriticalVictim as u8 | (1 << 4))]
    );
    let mut dense = DenseObs::new(&s);
    dense.update(&mut s);
    assert_eq!(dense.agent(1)[m as usize * CHANNELS + MARKER], 5 | (1 << 4));
    // Removal by anyone.
    pose(&mut s, 2, 1, 3, Dir::West);
    let mut inputs = [AgentInput::default(); 3];
    inputs[2].marker = Some(MarkerCommand::Remove);
    s.step(&inputs);
    assert_eq!(s.marker_at(m), None);
    assert!(
        s.events()
            .iter()
            .any(|e| matches!(e.kind, EventKind::MarkerRemoved { placer: 0, .. }))
    );
    dense.update(&mut s);
    assert_eq!(dense.agent(1)[m as usize * CHANNELS + MARKER], 0);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn threat_plate_collapses_and_rearms_after_forty_seconds() {
    let rows = ["#########", "#.T.x...#", "#.......#", "#########"];
    let mut config = plain();
    config.features.secondary_collapse = true;
    let mut s = sim(&rows, config);
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 7, Dir::East), (2, 6, Dir::East)],
    );
    only(&mut s, 0, Action::Forward1);
    assert_eq!(s.agents()[0].cell, at(&s, 1, 2));
    let x = at(&s, 1, 4) as usize;
    assert_eq!(s.rubble()[x], 2);
    assert!(s.opaque()[x]);
    assert!(
        s.events()
            .iter()
            .any(|e| matches!(e.kind, EventKind::Collapse { cells: 1, .. }))
    );
    // Engineer clears it; stepping again within 40 s does nothing.
    pose(&mut s, 1, 1, 5, Dir::West);
    only(&mut s, 1, Action::Toggle);
    only(&mut s, 1, Action::Toggle);
    assert_eq!(s.rubble()[x], 0);
    pose(&mut s, 0, 1, 1, Dir::East);
    only(&mut s, 0, Action::Forward1);
    assert_eq!(s.rubble()[x], 0);
    for _ in 0..160 {
        s.step(&[AgentInput::default(); 3]);
    }
    pose(&mut s, 0, 1, 1, Dir::East);
    only(&mut s, 0, Action::Forward1);
    assert_eq!(s.rubble()[x], 2, "re-armed after 160 steps");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn signal_plates_answer_the_transporter_only() {
    let rows = ["#########", "#.S..C..#", "#.......#", "#########"];
    let mut config = plain();
    config.features.signals = true;
    let mut s = sim(&rows, config);
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 7, Dir::East), (2, 1, Dir::North)],
    );
    only(&mut s, 0, Action::Forward1);
    assert!(s.events().is_empty(), "the medic triggers nothing");
    pose(&mut s, 0, 2, 3, Dir::East);
    pose(&mut s, 2, 1, 1, Dir::East);
    only(&mut s, 2, Action::Forward1);
    assert!(s.events().iter().any(|e| matches!(
        e.kind,
        EventKind::Signal {
            result: SignalResult::CriticalVictim,
            ..
        }
    )));
}

/// What agent `i` sees of the victim at `cell` (channel `STATE`).
fn seen_code(s: &mut GridSim, i: usize, cell: CellIdx) -> u8 {
    let mut obs = CompactObs::default();
    s.compact_obs(i, &mut obs);
    let k = obs.cells.iter().position(|&c| c == cell).unwrap();
    assert_eq!(obs.contents[k][0], object::VICTIM);
    obs.contents[k][1]
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn task_visibility_hides_types_from_non_medics_only() {
    let rows = [
        "##########",
        "#.....A..#",
        "#.....B..#",
        "#.....C..#",
        "##########",
    ];
    for on in [true, false] {
        let mut config = plain();
        config.features.task_visibility = on;
        let mut s = sim(&rows, config);
        // The three stand side by side looking east at the three victims.
        poses(
            &mut s,
            [(1, 1, Dir::East), (2, 1, Dir::East), (3, 1, Dir::East)],
        );
        let (a, b, c) = (at(&s, 1, 6), at(&s, 2, 6), at(&s, 3, 6));
        let hide = |hidden: u8, shown: u8| if on { hidden } else { shown };
        assert_eq!(seen_code(&mut s, 0, a), 1, "the medic sees type A");
        assert_eq!(seen_code(&mut s, 0, b), 2, "the medic sees type B");
        for i in [1, 2] {
            assert_eq!(seen_code(&mut s, i, a), hide(7, 1), "A or B, unknown which");
            assert_eq!(seen_code(&mut s, i, b), hide(7, 2), "A or B, unknown which");
            assert_eq!(seen_code(&mut s, i, c), 3, "a critical victim shows");
        }
        // The medic stabilizes A and B, then steps back.
        pose(&mut s, 0, 1, 5, Dir::East);
        only(&mut s, 0, Action::Toggle);
        pose(&mut s, 0, 2, 5, Dir::East);
        only(&mut s, 0, Action::Toggle);
        assert_eq!(s.victims()[1].state, VictimState::Stabilized);
        pose(&mut s, 0, 1, 1, Dir::East);
        assert_eq!(
            seen_code(&mut s, 0, a),
            4,
            "the medic keeps seeing A once stabilized"
        );
        assert_eq!(
            seen_code(&mut s, 0, b),
            5,
            "the medic keeps seeing B once stabilized"
        );
        for i in [1, 2] {
            assert_eq!(
                seen_code(&mut s, i, a),
                hide(8, 4),
                "no type once stabilized"
            );
            assert_eq!(
                seen_code(&mut s, i, b),
                hide(8, 5),
                "no type once stabilized"
            );
        }
        pose(&mut s, 0, 1, 5, Dir::East);
        // What a carrier holds follows the same mask.
        only(&mut s, 0, Action::PickUp);
        let medic = s.agents()[0].cell;
        let mut obs = CompactObs::default();
        s.compact_obs(1, &mut obs);
        let k = obs.cells.iter().position(|&x| x == medic).unwrap();
        assert_eq!(obs.contents[k][CARRIED], hide(8, 4));
        assert_eq!(victim_code(&s, 0, Some(Role::Medic)), 4);
        assert_eq!(victim_code(&s, 0, None), 4, "the true state");
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn swap_trades_places_with_a_movable_victim() {
    let rows = ["#########", "#.A.B.C.#", "#.......#", "#########"];
    let config = GridConfig {
        allow_swap: true,
        ..plain()
    };
    let mut s = sim(&rows, config.clone());
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 1, Dir::East), (2, 7, Dir::West)],
    );
    // Not carrying: nothing to swap with.
    pose(&mut s, 0, 1, 3, Dir::East);
    only(&mut s, 0, Action::Swap);
    assert_eq!(s.agents()[0].cell, at(&s, 1, 3));
    assert!(matches!(
        s.events()[0].kind,
        EventKind::Refused {
            reason: Refusal::Nothing,
            ..
        }
    ));
    // Carrying A, facing B: the medic steps into B's cell, B lies behind.
    pose(&mut s, 0, 1, 1, Dir::East);
    only(&mut s, 0, Action::PickUp);
    assert_eq!(s.agents()[0].carrying, Some(0));
    pose(&mut s, 0, 1, 3, Dir::East);
    let out = only(&mut s, 0, Action::Swap);
    assert_eq!(out.rewards[0], 0.0);
    assert_eq!(s.agents()[0].cell, at(&s, 1, 4));
    assert_eq!(s.agent_at(at(&s, 1, 4)), Some(0));
    assert_eq!(s.agent_at(at(&s, 1, 3)), None);
    assert_eq!(s.victim_at(at(&s, 1, 3)), Some(1));
    assert_eq!(s.victims()[1].cell, Some(at(&s, 1, 3)));
    assert_eq!(
        s.agents()[0].carrying,
        Some(0),
        "the carried victim stays carried"
    );
    assert!(matches!(
        s.events()[0].kind,
        EventKind::VictimSwapped { victim: 1, .. }
    ));
    assert_eq!(s.events()[0].cell, at(&s, 1, 3));
    // An unstabilized critical victim cannot be moved.
    pose(&mut s, 0, 1, 5, Dir::East);
    only(&mut s, 0, Action::Swap);
    assert_eq!(s.agents()[0].cell, at(&s, 1, 5));
    assert_eq!(s.victim_at(at(&s, 1, 6)), Some(2));
    // Facing a teammate does nothing unless hand-over is on.
    pose(&mut s, 2, 2, 5, Dir::North);
    pose(&mut s, 0, 1, 5, Dir::South);
    only(&mut s, 0, Action::Swap);
    assert_eq!(s.agents()[0].carrying, Some(0));
    let mut h = sim(
        &rows,
        GridConfig {
            allow_hand_over: true,
            ..config
        },
    );
    poses(
        &mut h,
        [(1, 1, Dir::East), (2, 1, Dir::East), (2, 2, Dir::West)],
    );
    only(&mut h, 0, Action::PickUp);
    pose(&mut h, 0, 1, 2, Dir::South);
    only(&mut h, 0, Action::Swap);
    assert_eq!(
        (h.agents()[0].carrying, h.agents()[2].carrying),
        (None, Some(0))
    );
    assert!(matches!(
        h.events()[0].kind,
        EventKind::VictimHandedOver { victim: 0, to: 2 }
    ));
    // Without `allow_swap` the action is refused.
    let mut off = sim(&rows, plain());
    poses(
        &mut off,
        [(1, 1, Dir::East), (2, 1, Dir::East), (2, 7, Dir::West)],
    );
    only(&mut off, 0, Action::PickUp);
    pose(&mut off, 0, 1, 3, Dir::East);
    only(&mut off, 0, Action::Swap);
    assert_eq!(off.agents()[0].cell, at(&off, 1, 3));
    assert!(matches!(
        off.events()[0].kind,
        EventKind::Refused {
            reason: Refusal::NotAllowed,
            ..
        }
    ));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn forced_drop_leaves_the_victim_in_any_zone_without_scoring() {
    let rows = ["#######", "#.B.a.#", "#.....#", "#######"];
    let config = GridConfig {
        allow_forced_drop: true,
        ..plain()
    };
    let mut s = sim(&rows, config);
    poses(
        &mut s,
        [(1, 1, Dir::East), (2, 5, Dir::East), (2, 1, Dir::East)],
    );
    only(&mut s, 0, Action::Toggle);
    only(&mut s, 0, Action::PickUp);
    // Facing plain floor: refused, the victim stays carried.
    pose(&mut s, 0, 1, 2, Dir::South);
    only(&mut s, 0, Action::ForcedDrop);
    assert_eq!(s.agents()[0].carrying, Some(0));
    // Facing the A zone with a B victim: `toggle` refuses to drop it ...
    pose(&mut s, 0, 1, 3, Dir::East);
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.agents()[0].carrying, Some(0));
    assert!(s.events().iter().any(|e| matches!(
        e.kind,
        EventKind::Refused {
            reason: Refusal::WrongZone,
            ..
        }
    )));
    // ... and `forced_drop` puts it down there, for no points.
    let zone = at(&s, 1, 4);
    let out = only(&mut s, 0, Action::ForcedDrop);
    assert_eq!((out.score, out.rewards[0]), (0, 0.0));
    assert_eq!(s.agents()[0].carrying, None);
    assert_eq!(s.victim_at(zone), Some(0));
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);
    // It lies in the zone like any victim and can be picked up again.
    only(&mut s, 0, Action::PickUp);
    assert_eq!(s.agents()[0].carrying, Some(0));
}

fn random_inputs(rng: &mut crate::seed::SimRng) -> [AgentInput; 3] {
    use rand::RngExt;
    std::array::from_fn(|_| {
        let action = Action::BASIC[rng.random_range(0..Action::BASIC.len())];
        let marker = (rng.random_range(0..40) == 0)
            .then(|| MarkerCommand::Place(MarkerKind::ALL[rng.random_range(0..8usize)]));
        AgentInput { action, marker }
    })
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn same_seed_same_episode() {
    let run = |seed: u64| {
        let mut s = GridSim::new(GridConfig::default(), seed).unwrap();
        let mut rng = crate::seed::rng(77);
        for _ in 0..1500 {
            s.step(&random_inputs(&mut rng));
        }
        s.state_hash()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

/// Cells reachable from `from` by walking (4-neighbour moves): through
/// rubble when `dig`, never through victims.
fn reach(s: &GridSim, from: CellIdx, dig: bool) -> Vec<bool> {
    reach_past(s, from, dig, false)
}

/// As [`reach`], and through victims too when `past_victims` (they can be
/// carried or swapped aside).
fn reach_past(s: &GridSim, from: CellIdx, dig: bool, past_victims: bool) -> Vec<bool> {
    let b = s.building();
    let pass = |c: CellIdx| {
        b.cell(c).walkable()
            && (past_victims || s.victim_at(c).is_none())
            && (dig || s.rubble()[c as usize] == 0)
    };
    let mut seen = vec![false; b.len()];
    let mut stack = vec![from];
    seen[from as usize] = true;
    while let Some(c) = stack.pop() {
        for m in b.neighbours4(c) {
            if !seen[m as usize] && pass(m) {
                seen[m as usize] = true;
                stack.push(m);
            }
        }
    }
    seen
}

/// Can a player standing on a `seen` cell face victim `v`?
fn reaches_victim(s: &GridSim, seen: &[bool], v: usize) -> bool {
    let cell = s.victims()[v].cell.unwrap();
    s.building().neighbours4(cell).any(|m| seen[m as usize])
}

fn top_left(randomization: Randomization, collaboration: Collaboration) -> GridConfig {
    GridConfig {
        region: "top-left".to_string(),
        planning: false,
        mission_steps: Some(400),
        randomization,
        collaboration,
        ..GridConfig::default()
    }
}

/// Every placement of a layout is valid: victims on room floor in reach of
/// every agent, zones on floor, nothing on a plate, nothing overlapping.
/// A mission as designed may stack victims (Saturn A's G3 has one reached
/// only past another), so `past_victims` lets reach go through them.
fn check_layout(s: &GridSim) {
    let past_victims = s.config().randomization == Randomization::Fixed;
    let b = s.building();
    let mut victims = Vec::new();
    for v in s.victims() {
        let c = v.cell.unwrap();
        assert!(!victims.contains(&c), "two victims on one cell");
        victims.push(c);
        assert_eq!(s.rubble()[c as usize], 0);
        assert_eq!(s.zone_type(c), None, "victim in a zone");
        assert_eq!(s.threat_plate_at(c), None);
        assert_eq!(s.signal_plate_at(c), None);
    }
    for c in 0..b.len() as CellIdx {
        if s.zone_type(c).is_some() {
            assert!(b.cell(c).walkable(), "zone on a {:?}", b.cell(c));
            assert_eq!(s.rubble()[c as usize], 0, "rubble in a zone");
            assert_eq!(s.threat_plate_at(c), None);
            assert_eq!(s.signal_plate_at(c), None);
        }
        if s.rubble()[c as usize] > 0 && !b.cell(c).walkable() {
            // Saturn A's own data has three blocks on low furniture.
            assert!(
                s.mission().rubble[c as usize] > 0,
                "rubble put on a {:?}",
                b.cell(c)
            );
        }
    }
    for a in s.agents() {
        let seen = reach_past(s, a.cell, true, past_victims);
        for v in 0..s.victims().len() {
            assert!(
                reaches_victim(s, &seen, v),
                "an agent cannot reach victim {v}"
            );
        }
        for (z, _) in b.zones.iter().enumerate() {
            let cells: Vec<CellIdx> = (0..b.len() as CellIdx)
                .filter(|&c| b.zone_of(c) == Some(z))
                .collect();
            assert!(
                cells.iter().any(|&c| seen[c as usize]),
                "zone {z} out of reach"
            );
        }
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn randomization_levels_move_victims_then_rubble_and_zones() {
    let catalog = crate::catalog::Catalog::shared();
    for region in ["top-left", "full"] {
        let base = catalog.scenario("saturn-a", region).unwrap();
        let m = &base.mission;
        let plan = &base.building;
        let cells: Vec<CellIdx> = m.victims.iter().map(|v| v.cell).collect();
        let zones = |b: &crate::map::Building| -> Vec<Option<usize>> {
            (0..b.len() as CellIdx).map(|c| b.zone_of(c)).collect()
        };
        let mut heights: Vec<u8> = m.rubble.iter().copied().filter(|&h| h > 0).collect();
        heights.sort_unstable();
        let config = |randomization| GridConfig {
            region: region.to_string(),
            randomization,
            ..GridConfig::default()
        };
        // Fixed: the mission as designed.
        let s = GridSim::new(config(Randomization::Fixed), 11).unwrap();
        let now: Vec<CellIdx> = s.victims().iter().map(|v| v.cell.unwrap()).collect();
        assert_eq!(now, cells);
        assert_eq!(s.rubble(), &m.rubble[..]);
        check_layout(&s);
        let mut layouts = Vec::new();
        for seed in [11, 12] {
            // Victims: new cells on room floor, types kept, rubble and zones as designed.
            let s = GridSim::new(config(Randomization::Victims), seed).unwrap();
            let now: Vec<CellIdx> = s.victims().iter().map(|v| v.cell.unwrap()).collect();
            assert_ne!(now, cells, "{region}: victims moved");
            for (v, w) in s.victims().iter().zip(&m.victims) {
                assert_eq!(v.victim_type, w.victim_type);
                assert!(placement::room_floor(plan, v.cell.unwrap()));
            }
            assert_eq!(zones(s.building()), zones(plan));
            for c in 0..plan.len() {
                if !now.contains(&(c as CellIdx)) {
                    assert_eq!(s.rubble()[c], m.rubble[c], "rubble as designed");
                }
            }
            check_layout(&s);
            layouts.push(now);
            // All: victims, rubble and zones move; plates stay.
            let s = GridSim::new(config(Randomization::All), seed).unwrap();
            let b = s.building();
            assert_ne!(zones(b), zones(plan), "{region}: zones moved");
            for (z, zone) in plan.zones.iter().enumerate() {
                let shape = |b: &crate::map::Building| -> Vec<(usize, usize)> {
                    let cs: Vec<(usize, usize)> = (0..b.len() as CellIdx)
                        .filter(|&c| b.zone_of(c) == Some(z))
                        .map(|c| b.row_col(c))
                        .collect();
                    let (r0, c0) = (
                        cs.iter().map(|p| p.0).min().unwrap(),
                        cs.iter().map(|p| p.1).min().unwrap(),
                    );
                    cs.iter().map(|&(r, c)| (r - r0, c - c0)).collect()
                };
                assert_eq!(shape(b), shape(plan), "zone {} keeps its shape", zone.id);
            }
            let mut now_heights: Vec<u8> = s.rubble().iter().copied().filter(|&h| h > 0).collect();
            now_heights.sort_unstable();
            assert_eq!(now_heights, heights, "the same rubble, elsewhere");
            assert_ne!(s.rubble(), &m.rubble[..]);
            for (k, t) in m.threat_plates.iter().enumerate() {
                assert_eq!(s.threat_plate_at(t.cell), Some(k as u16));
            }
            for (k, p) in m.signal_plates.iter().enumerate() {
                assert_eq!(s.signal_plate_at(p.cell), Some(k as u16));
            }
            for v in s.victims() {
                assert!(placement::room_floor(b, v.cell.unwrap()));
            }
            check_layout(&s);
        }
        assert_ne!(
            layouts[0], layouts[1],
            "{region}: the layout follows the seed"
        );
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn agents_start_where_they_can_reach_the_victims() {
    // The top-left region has a pocket outside the building, north of its
    // wall and east of a furniture arc, from which no victim can be reached.
    let config = top_left(Randomization::Fixed, Collaboration::Mission);
    let s = GridSim::new(config.clone(), 0).unwrap();
    let b = s.building();
    let victim = s.victims()[0].cell.unwrap();
    let pocket = (0..b.len() as CellIdx)
        .filter(|&c| {
            b.cell(c).walkable()
                && s.rubble()[c as usize] == 0
                && s.victim_at(c).is_none()
                && !b
                    .neighbours4(victim)
                    .any(|m| reach(&s, c, true)[m as usize])
        })
        .count();
    assert!(pocket > 100, "the pocket is there ({pocket} cells)");
    for seed in 0..100 {
        let s = GridSim::new(config.clone(), seed).unwrap();
        check_layout(&s);
        assert_eq!(crate::trial::sealed_starts(&s), 0, "seed {seed}");
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn hard_requirement_seals_victims_behind_rubble_and_soft_opens_them() {
    for level in [
        Randomization::Fixed,
        Randomization::Victims,
        Randomization::All,
    ] {
        for seed in 0..20 {
            let hard = GridSim::new(top_left(level, Collaboration::Hard), seed).unwrap();
            check_layout(&hard);
            for a in hard.agents() {
                let walk = reach(&hard, a.cell, false);
                for v in 0..hard.victims().len() {
                    assert!(
                        !reaches_victim(&hard, &walk, v),
                        "{level:?} seed {seed}: victim {v} reached without clearing"
                    );
                }
            }
            let soft = GridSim::new(top_left(level, Collaboration::Soft), seed).unwrap();
            check_layout(&soft);
            for a in soft.agents() {
                let walk = reach(&soft, a.cell, false);
                for v in 0..soft.victims().len() {
                    assert!(
                        reaches_victim(&soft, &walk, v),
                        "{level:?} seed {seed}: victim {v} needs clearing"
                    );
                }
            }
        }
    }
    // On the full mission too (where G3 stacks two victims, so "every
    // victim" is every one reachable at all), and the mission's own layout
    // is neither hard nor soft.
    let full = |collaboration| GridConfig {
        collaboration,
        ..GridConfig::default()
    };
    let reached = |s: &GridSim, dig| {
        let walk = reach(s, s.agents()[0].cell, dig);
        (0..s.victims().len())
            .filter(|&v| reaches_victim(s, &walk, v))
            .count()
    };
    let hard = GridSim::new(full(Collaboration::Hard), 3).unwrap();
    assert_eq!(reached(&hard, false), 0);
    assert_eq!(reached(&hard, true), hard.victims().len() - 1);
    let soft = GridSim::new(full(Collaboration::Soft), 3).unwrap();
    assert_eq!(reached(&soft, false), soft.victims().len() - 1);
    let mission = GridSim::new(full(Collaboration::Mission), 3).unwrap();
    let open = reached(&mission, false);
    assert!(
        0 < open && open < mission.victims().len() - 1,
        "{open} open"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn hard_requirement_makes_the_engineer_dig_first() {
    // One room, no doors: the victim is ringed with rubble.
    let rows = [
        "#########",
        "#.......#",
        "#...A...#",
        "#.......#",
        "#########",
    ];
    let config = GridConfig {
        collaboration: Collaboration::Hard,
        ..plain()
    };
    let mut s = sim(&rows, config);
    let victim = at(&s, 2, 4);
    for m in s.building().neighbours4(victim) {
        assert!(s.rubble()[m as usize] > 0, "ring cell {m} filled");
    }
    poses(
        &mut s,
        [(2, 2, Dir::East), (2, 1, Dir::East), (1, 1, Dir::East)],
    );
    // The medic cannot get to the victim ...
    only(&mut s, 0, Action::Forward1);
    assert_eq!(s.agents()[0].cell, at(&s, 2, 2));
    // ... the engineer clears the rubble, then the medic reaches it.
    pose(&mut s, 0, 1, 3, Dir::South);
    pose(&mut s, 1, 2, 2, Dir::East);
    while s.rubble()[at(&s, 2, 3) as usize] > 0 {
        only(&mut s, 1, Action::Toggle);
    }
    pose(&mut s, 1, 3, 1, Dir::East);
    pose(&mut s, 0, 2, 3, Dir::East);
    only(&mut s, 0, Action::Toggle);
    assert_eq!(s.victims()[0].state, VictimState::Stabilized);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn saturn_c_rubble_falls_at_seven_minutes() {
    let config = GridConfig {
        mission: "saturn-c".to_string(),
        planning: false,
        ..GridConfig::default()
    };
    let mut s = GridSim::new(config, 2).unwrap();
    let mut fell = None;
    for step in 0..2000u32 {
        s.step(&[AgentInput::default(); 3]);
        if s.events()
            .iter()
            .any(|e| matches!(e.kind, EventKind::RubbleFell { .. }))
        {
            fell = Some(step + 1);
        }
    }
    assert_eq!(fell, Some(420 * 4));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn bad_configs_are_errors() {
    let e = GridSim::new(
        GridConfig {
            mission: "saturn-z".to_string(),
            ..GridConfig::default()
        },
        1,
    )
    .unwrap_err();
    assert!(e.to_string().contains("saturn-z"), "{e}");
    let e = GridConfig::from_json("cfg.json", r#"{"mision": "saturn-a"}"#).unwrap_err();
    assert!(
        e.to_string().contains("cfg.json") && e.to_string().contains("mision"),
        "{e}"
    );
    let e = GridConfig::from_json(
        "cfg.json",
        r#"{"fov": {"range": 0, "half_angle_deg": 25.5}}"#,
    )
    .unwrap_err();
    assert!(e.to_string().contains("fov.range"), "{e}");
    let e = GridConfig::from_json("cfg.json", r#"{"allow_hand_over": true}"#).unwrap_err();
    assert!(e.to_string().contains("allow_hand_over"), "{e}");
    let e = GridConfig::from_json("cfg.json", r#"{"collaboration": "medium"}"#).unwrap_err();
    assert!(
        e.to_string().contains("collaboration") && e.to_string().contains("medium"),
        "{e}"
    );
    let c = GridConfig::from_json("cfg.json", r#"{"collaboration": "hard"}"#).unwrap();
    assert_eq!(c.collaboration, Collaboration::Hard);
}

#[cfg(not(target_arch = "wasm32"))]
mod properties {
    use super::*;
    use proptest::prelude::*;

    fn check_invariants(s: &GridSim, scored: u32) {
        let b = s.building();
        let total = s.mission().victims.len();
        let mut seen = 0;
        for (k, v) in s.victims().iter().enumerate() {
            seen += 1;
            match (v.state, v.cell, v.carried_by) {
                (VictimState::Evacuated, None, None) => {}
                (_, Some(c), None) => assert_eq!(s.victim_at(c), Some(k as u16)),
                (_, None, Some(a)) => assert_eq!(s.agents()[a as usize].carrying, Some(k as u16)),
                other => panic!("victim {k} in an impossible state {other:?}"),
            }
        }
        assert_eq!(seen, total);
        for (i, a) in s.agents().iter().enumerate() {
            assert!(
                b.cell(a.cell).walkable(),
                "agent {i} in a {:?}",
                b.cell(a.cell)
            );
            assert_eq!(s.rubble()[a.cell as usize], 0, "agent {i} inside rubble");
            assert_eq!(s.agent_at(a.cell), Some(i as u8));
        }
        assert_eq!(s.score(), scored);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn invariants_hold_under_random_play(seed in 0u64..1000, region in 0usize..2) {
            let config = GridConfig {
                region: ["top-left", "full"][region].to_string(),
                planning: false,
                randomization: Randomization::All,
                allow_swap: true,
                allow_forced_drop: true,
                ..GridConfig::default()
            };
            let mut s = GridSim::new(config, seed).unwrap();
            let mut rng = crate::seed::rng(seed ^ 0xabc);
            let mut scored = 0;
            for _ in 0..600 {
                use rand::RngExt;
                let inputs: [AgentInput; 3] = std::array::from_fn(|_| {
                    Action::ALL[rng.random_range(0..Action::ALL.len())].into()
                });
                s.step(&inputs);
                for e in s.events() {
                    if let EventKind::VictimEvacuated { points, success: true, .. } = e.kind {
                        scored += points;
                    }
                }
                check_invariants(&s, scored);
            }
        }
    }
}

/// A fixed seed and input script give this state hash on every target: the
/// same test runs natively and in Chromium (wasm32), so a mismatch on either
/// shows a cross-target difference (or a rule change, which must update it).
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn golden_episode_is_identical_on_every_target() {
    let mut s = GridSim::new(GridConfig::default(), 2026).unwrap();
    let mut rng = crate::seed::rng(99);
    while !s.done() {
        s.step(&random_inputs(&mut rng));
    }
    assert_eq!(s.step_count(), 4080);
    assert_eq!(format!("{:016x}", s.state_hash()), GOLDEN_HASH);
}

const GOLDEN_HASH: &str = "aa2bb4238f48cc2a";

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn saturn_d_blackout_hides_markers_from_six_to_four_minutes_left() {
    let config = GridConfig {
        mission: "saturn-d".to_string(),
        planning: false,
        ..GridConfig::default()
    };
    let mut s = GridSim::new(config, 4).unwrap();
    let start = s.agents()[0].cell;
    let dir = Dir::ALL
        .into_iter()
        .find(|&d| {
            s.set_agent_pose(0, start, d).unwrap();
            s.facing(0).is_some_and(|f| !s.building().cell(f).opaque())
        })
        .unwrap();
    s.set_agent_pose(0, start, dir).unwrap();
    let mut inputs = [AgentInput::default(); 3];
    inputs[0].marker = Some(MarkerCommand::Place(MarkerKind::Sos));
    s.step(&inputs);
    let mut obs = CompactObs::default();
    let mut dark = Vec::new();
    while !s.done() {
        s.step(&[AgentInput::default(); 3]);
        s.compact_obs(1, &mut obs);
        if obs.markers.is_empty() {
            dark.push(s.step_count());
        }
    }
    assert_eq!(dark.first(), Some(&(540 * 4)));
    assert_eq!(dark.last(), Some(&(660 * 4 - 1)));
    assert_eq!(dark.len(), 120 * 4);
}
