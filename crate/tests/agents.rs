//! The faux-human agents on small text maps: the chain clean → stabilize →
//! evacuate, critical victims that need two, a trapped teammate freed, and
//! decisions that depend on observations only.

use usar_core::agents::{AgentParams, Team};
use usar_core::grid::Dir;
use usar_core::grid::ascii;
use usar_core::grid::{
    AgentInput, EventKind, Features, GridConfig, GridSim, N_AGENTS, Refusal, VictimState,
};
use usar_core::map::{CellIdx, VictimType};

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

fn config(steps: u32) -> GridConfig {
    GridConfig {
        planning: false,
        mission_steps: Some(steps),
        ..GridConfig::default()
    }
}

fn sim(rows: &[&str], config: GridConfig, seed: u64) -> GridSim {
    GridSim::with_scenario(ascii::scenario(rows).unwrap(), config, seed).unwrap()
}

fn at(s: &GridSim, row: usize, col: usize) -> CellIdx {
    s.building().idx(row, col)
}

/// Medic, engineer, transporter at (row, col), facing `dir`.
fn place(s: &mut GridSim, p: [(usize, usize, Dir); N_AGENTS]) {
    let p = p.map(|(r, c, d)| (at(s, r, c), d));
    s.set_poses(p).unwrap();
}

/// Plays until done or `until(sim)`; returns every event and chat text.
fn play(
    s: &mut GridSim,
    team: &mut Team,
    mut until: impl FnMut(&GridSim) -> bool,
) -> (Vec<usar_core::grid::Event>, Vec<String>) {
    let mut events = Vec::new();
    let mut chat = Vec::new();
    while !s.done() && !until(s) {
        let inputs = team.act(s);
        chat.extend(team.chat().iter().map(|c| c.text.clone()));
        s.step(&inputs);
        events.extend(s.events().iter().cloned());
    }
    (events, chat)
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn team_clears_stabilizes_and_evacuates() {
    // The victim's room is sealed by three blocks of rubble: only the engineer
    // gets in; then the medic stabilizes, and someone carries it to zone A.
    let rows = [
        "##############",
        "#a...........#",
        "#............#",
        "######3#######",
        "#.....A......#",
        "#............#",
        "#............#",
        "##############",
    ];
    let mut s = sim(&rows, config(1500), 3);
    place(
        &mut s,
        [(1, 10, Dir::West), (2, 12, Dir::West), (1, 8, Dir::West)],
    );
    let mut team = Team::new(&s, AgentParams::default());
    let (events, _) = play(&mut s, &mut team, |s| s.score() > 0);
    let cleared = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::RubbleCleared { .. }) && e.agent == Some(1))
        .count();
    assert!(
        cleared >= 3,
        "the engineer clears the doorway ({cleared} blocks)"
    );
    let stabilized = events
        .iter()
        .position(|e| matches!(e.kind, EventKind::VictimStabilized { .. }));
    let evacuated = events.iter().position(|e| {
        matches!(
            e.kind,
            EventKind::VictimEvacuated {
                success: true,
                victim_type: VictimType::A,
                ..
            }
        )
    });
    assert!(
        stabilized.is_some() && evacuated.is_some(),
        "events: {events:?}"
    );
    assert!(stabilized < evacuated);
    assert_eq!(s.score(), 10);
    assert_eq!(s.victims()[0].state, VictimState::Evacuated);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn critical_victim_is_saved_by_two_together() {
    let rows = [
        "############",
        "#..........#",
        "#....C.....#",
        "#..........#",
        "#c.........#",
        "############",
    ];
    let mut s = sim(&rows, config(1200), 5);
    place(
        &mut s,
        [(1, 10, Dir::West), (3, 10, Dir::West), (4, 9, Dir::West)],
    );
    let mut team = Team::new(&s, AgentParams::default());
    let radius2 = s.config().critical_radius.pow(2) as i64;
    let mut helper_near_at_triage = false;
    let mut chat = Vec::new();
    while !s.done() && s.score() == 0 {
        let inputs = team.act(&s);
        chat.extend(team.chat().iter().map(|c| c.text.clone()));
        s.step(&inputs);
        for e in s.events() {
            if let EventKind::VictimStabilized { .. } = e.kind {
                let (vr, vc) = s.building().row_col(e.cell);
                helper_near_at_triage = (0..N_AGENTS).any(|j| {
                    let (r, c) = s.building().row_col(s.agents()[j].cell);
                    let (dr, dc) = (r as i64 - vr as i64, c as i64 - vc as i64);
                    Some(j as u8) != e.agent && dr * dr + dc * dc <= radius2
                });
            }
        }
    }
    assert_eq!(s.score(), 50, "the critical victim is evacuated");
    assert!(
        helper_near_at_triage,
        "a second player stood by at the triage"
    );
    assert!(
        chat.iter().any(|t| t.contains("need a second player")),
        "the medic called for help: {chat:?}"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn critical_victim_is_not_saved_by_the_medic_alone() {
    // The teammates are walled off: the medic calls, waits, and cannot triage.
    let rows = [
        "#############",
        "#...C..#....#",
        "#......#....#",
        "#c.....#....#",
        "#############",
    ];
    let mut s = sim(&rows, config(400), 5);
    place(
        &mut s,
        [(2, 5, Dir::West), (1, 10, Dir::West), (2, 10, Dir::West)],
    );
    let mut team = Team::new(&s, AgentParams::default());
    let (events, chat) = play(&mut s, &mut team, |_| false);
    assert_eq!(s.victims()[0].state, VictimState::Unstabilized);
    assert!(events.iter().any(|e| matches!(
        e.kind,
        EventKind::Refused {
            reason: Refusal::NeedsTeammate,
            ..
        }
    ) && e.agent == Some(0)));
    assert!(chat.iter().any(|t| t.contains("need a second player")));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn engineer_frees_a_trapped_teammate() {
    // The medic stands in a one-cell pocket closed by rubble; the victim is outside.
    let rows = [
        "################",
        "#..............#",
        "#..............#",
        "#......###.....#",
        "#......#.2.....#",
        "#......###.....#",
        "#a..........A..#",
        "################",
    ];
    let mut s = sim(&rows, config(900), 9);
    place(
        &mut s,
        [(4, 8, Dir::East), (1, 2, Dir::East), (2, 2, Dir::East)],
    );
    let pocket = at(&s, 4, 8);
    let rubble = at(&s, 4, 9);
    let mut team = Team::new(&s, AgentParams::default());
    let (events, chat) = play(&mut s, &mut team, |s| s.agents()[0].cell != pocket);
    assert!(
        chat.iter().any(|t| t.contains("trapped")),
        "the medic asks for help: {chat:?}"
    );
    assert!(
        events.iter().any(|e| e.agent == Some(1)
            && e.cell == rubble
            && matches!(e.kind, EventKind::RubbleCleared { remaining: 0 })),
        "the engineer clears the pocket's rubble"
    );
    assert_ne!(s.agents()[0].cell, pocket, "the medic got out");
}

/// FNV-1a over the inputs and chat of `steps` steps of the top-left region.
fn run_hash(seed: u64, steps: u32) -> u64 {
    let config = GridConfig {
        region: "top-left".to_string(),
        planning: false,
        mission_steps: Some(steps),
        ..GridConfig::default()
    };
    let mut s = GridSim::new(config, seed).unwrap();
    let mut team = Team::new(&s, AgentParams::default());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    while !s.done() {
        let inputs = team.act(&s);
        for c in team.chat() {
            eat(c.text.as_bytes());
        }
        eat(serde_json::to_string(&inputs).unwrap().as_bytes());
        s.step(&inputs);
    }
    eat(&s.state_hash().to_le_bytes());
    h
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn same_seed_same_team() {
    let a = run_hash(11, 300);
    assert_eq!(a, run_hash(11, 300));
    assert_ne!(a, run_hash(12, 300));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn decisions_do_not_depend_on_hidden_state() {
    // Two worlds that differ only inside a sealed box nobody can see into:
    // a victim and a rubble pile sit elsewhere. The team acts identically.
    let world_a = [
        "####################",
        "#..................#",
        "#..................#",
        "#..#####...........#",
        "#..#A.3#...........#",
        "#..#...#.....B.....#",
        "#..#####...........#",
        "#a.............b...#",
        "####################",
    ];
    let world_b = [
        "####################",
        "#..................#",
        "#..................#",
        "#..#####...........#",
        "#..#...#...........#",
        "#..#3.A#.....B.....#",
        "#..#####...........#",
        "#a.............b...#",
        "####################",
    ];
    let mut a = sim(&world_a, config(700), 21);
    let mut b = sim(&world_b, config(700), 21);
    let poses = [(1, 17, Dir::West), (2, 17, Dir::West), (7, 18, Dir::North)];
    place(&mut a, poses);
    place(&mut b, poses);
    assert_ne!(a.state_hash(), b.state_hash(), "the hidden parts differ");
    let mut ta = Team::new(&a, AgentParams::default());
    let mut tb = Team::new(&b, AgentParams::default());
    let mut compared = 0;
    while !a.done() {
        let ia: [AgentInput; N_AGENTS] = ta.act(&a);
        let ib = tb.act(&b);
        assert_eq!(ia, ib, "step {}", a.step_count());
        let ca: Vec<_> = ta.chat().iter().map(|c| c.text.clone()).collect();
        let cb: Vec<_> = tb.chat().iter().map(|c| c.text.clone()).collect();
        assert_eq!(ca, cb);
        a.step(&ia);
        b.step(&ib);
        compared += 1;
    }
    assert_eq!(compared, 700);
    // The visible victim was handled the same way in both worlds.
    assert_eq!(a.score(), b.score());
    // And nobody ever saw into the box.
    for i in 0..N_AGENTS {
        for (r, c) in [(4, 4), (4, 6), (5, 4), (5, 6)] {
            assert_eq!(ta.belief(i).seen[at(&a, r, c) as usize], 0);
        }
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_mixed_team_plays_the_free_roles() {
    // A human plays the medic (here: stands still); the team plays the others.
    let config = GridConfig {
        region: "top-left".to_string(),
        planning: false,
        mission_steps: Some(200),
        ..GridConfig::default()
    };
    let mut s = GridSim::new(config, 4).unwrap();
    let mut team = Team::new(&s, AgentParams::default());
    let start = s.agents()[0].cell;
    let mut moved = [false; N_AGENTS];
    while !s.done() {
        let mut inputs = [AgentInput::default(); N_AGENTS];
        for (i, input) in inputs.iter_mut().enumerate().skip(1) {
            *input = team.act_for(&s, i);
        }
        let before: Vec<CellIdx> = s.agents().iter().map(|a| a.cell).collect();
        s.step(&inputs);
        for i in 0..N_AGENTS {
            moved[i] |= s.agents()[i].cell != before[i];
        }
    }
    assert_eq!(s.agents()[0].cell, start);
    assert!(moved[1] && moved[2], "the AI teammates move");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn plain_environment_without_optional_features() {
    // Without markers, signals or task visibility the agents still play.
    let rows = [
        "############",
        "#..........#",
        "#....B.....#",
        "#..........#",
        "#b.........#",
        "############",
    ];
    let config = GridConfig {
        features: Features::none(),
        ..config(600)
    };
    let mut s = sim(&rows, config, 2);
    place(
        &mut s,
        [(1, 10, Dir::West), (3, 10, Dir::West), (4, 9, Dir::West)],
    );
    let mut team = Team::new(&s, AgentParams::default());
    let (events, _) = play(&mut s, &mut team, |s| s.score() > 0);
    assert_eq!(s.score(), 10);
    assert!(
        !events
            .iter()
            .any(|e| matches!(e.kind, EventKind::MarkerPlaced { .. })),
        "no markers when the feature is off"
    );
}
