//! The faux-human agents on small text maps: the chain clean → stabilize →
//! evacuate, critical victims that need two, a trapped teammate freed, and
//! decisions that depend on observations only (against unseen victims and
//! rubble, the environment's random stream and a teammate's private state).

use usar_core::agents::{AgentParams, ChatHabits, Message, Observer, PlanMap, Request, Team};
use usar_core::catalog::{Catalog, Scenario};
use usar_core::grid::layout::CHANNELS;
use usar_core::grid::{
    Action, AgentInput, CompactObs, Dir, EventKind, Features, GridConfig, GridSim, N_AGENTS,
    OwnEvent, Phase, Refusal, VictimState, ascii,
};
use usar_core::map::{AreaIdx, Cell, CellIdx, VictimType};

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

// ----- decisions depend on observations only -----
//
// Two worlds that differ in something the agents cannot see yet are played
// side by side, each by its own team. For every agent, its decision at a
// step (its input to the simulator and what it says) is made from what it
// was given at that step and before (its pose, its observation, its own
// events and the message board); so while all of that is identical in both
// worlds, its decisions must be identical too. Once an agent's observation
// differs, its decisions may differ, and teammates' observations may differ
// later in turn: the check is per agent, up to its own first differing
// observation. An agent that read hidden state (the simulator's victims or
// rubble, its generator, a teammate's mind) would decide differently before
// it observed a difference, and fail.

/// Everything agent `i` is given in one step: its [`AgentView`], owned.
///
/// [`AgentView`]: usar_core::agents::AgentView
#[derive(Clone, Debug, PartialEq)]
struct Given {
    step: u32,
    phase: Phase,
    blackout: bool,
    cell: CellIdx,
    dir: Dir,
    carrying: bool,
    obs: CompactObs,
    events: Vec<OwnEvent>,
    threat_rooms: Vec<AreaIdx>,
    messages: Vec<Message>,
    requests: Vec<Request>,
}

/// What agent `i` decided in one step: its input and its chat (addressees, text).
type Decision = (AgentInput, Vec<(Vec<u8>, String)>);

/// One world of a pair: a simulator, its team, and an observer that rebuilds
/// what each agent is given.
struct World {
    sim: GridSim,
    team: Team,
    observer: Observer,
}

impl World {
    fn new(sim: GridSim, params: [AgentParams; N_AGENTS]) -> World {
        World {
            team: Team::with_params(&sim, params),
            observer: Observer::new(&sim),
            sim,
        }
    }

    fn plain(sim: GridSim) -> World {
        World::new(sim, std::array::from_fn(|_| AgentParams::default()))
    }

    /// What agent `i` was given in this step (after `team.act`, which
    /// delivered the step's messages).
    fn given(&mut self, i: usize) -> Given {
        let mut obs = CompactObs::default();
        self.sim.compact_obs(i, &mut obs);
        self.observer.observe(&self.sim, i);
        let board = self.team.board();
        let v = self
            .observer
            .view(&self.sim, i, board.delivered(), board.requests());
        assert_eq!(v.obs, &obs, "the team's observer agrees with the simulator");
        Given {
            step: v.step,
            phase: v.phase,
            blackout: v.blackout,
            cell: v.cell,
            dir: v.dir,
            carrying: v.carrying,
            obs,
            events: v.events.to_vec(),
            threat_rooms: v.threat_rooms.to_vec(),
            messages: v.messages.to_vec(),
            requests: v.requests.to_vec(),
        }
    }

    /// What agent `i` said in this step.
    fn said(&self, i: usize) -> Vec<(Vec<u8>, String)> {
        self.team
            .chat()
            .iter()
            .filter(|c| c.from as usize == i)
            .map(|c| (c.to.clone(), c.text.clone()))
            .collect()
    }
}

/// When, for one agent, the two worlds first differed.
#[derive(Clone, Copy, Debug, Default)]
struct Divergence {
    /// The first step at which what the agent was given differed.
    given: Option<u32>,
    /// The first step at which its decision differed.
    decided: Option<u32>,
    /// The first step after whose decision the agent held another task (a
    /// state private to the agent).
    task: Option<u32>,
}

/// Plays both worlds to the end, step by step, and checks that every agent
/// not in `private` decides the same in both worlds at every step up to and
/// including the last one at which everything it was given so far is the
/// same. `private`: agents whose own state differs between the worlds (their
/// decisions may differ from the start).
fn play_pair(a: &mut World, b: &mut World, private: &[usize]) -> [Divergence; N_AGENTS] {
    let mut d = [Divergence::default(); N_AGENTS];
    while !a.sim.done() {
        let step = a.sim.step_count();
        assert_eq!(step, b.sim.step_count());
        a.observer.sync(&a.sim);
        b.observer.sync(&b.sim);
        let ia = a.team.act(&a.sim);
        let ib = b.team.act(&b.sim);
        for i in 0..N_AGENTS {
            if d[i].given.is_none() && a.given(i) != b.given(i) {
                d[i].given = Some(step);
            }
            let da: Decision = (ia[i], a.said(i));
            let db: Decision = (ib[i], b.said(i));
            if d[i].given.is_none() && !private.contains(&i) {
                assert_eq!(
                    da, db,
                    "step {step}, agent {i}: the same observations so far, another decision"
                );
            }
            if d[i].decided.is_none() && da != db {
                d[i].decided = Some(step);
            }
            if d[i].task.is_none() && a.team.task(i) != b.team.task(i) {
                d[i].task = Some(step);
            }
        }
        a.sim.step(&ia);
        b.sim.step(&ib);
    }
    assert!(b.sim.done());
    d
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn decisions_do_not_depend_on_hidden_state() {
    // Two worlds that differ only inside a sealed box nobody can see into:
    // a victim and a rubble pile sit elsewhere. Nobody ever observes a
    // difference, so the team acts identically throughout.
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
    let (mut a, mut b) = (World::plain(a), World::plain(b));
    let d = play_pair(&mut a, &mut b, &[]);
    for (i, d) in d.iter().enumerate() {
        assert!(d.given.is_none() && d.decided.is_none(), "agent {i}: {d:?}");
    }
    assert_eq!(a.sim.step_count(), 700);
    // The visible victim was handled the same way in both worlds.
    assert_eq!(a.sim.score(), b.sim.score());
    // And nobody ever saw into the box.
    for i in 0..N_AGENTS {
        for (r, c) in [(4, 4), (4, 6), (5, 4), (5, 6)] {
            assert_eq!(a.team.belief(i).seen[at(&a.sim, r, c) as usize], 0);
        }
    }
}

/// The Saturn B mission on the left part of the building: rooms the team
/// reaches at different times within the episode.
const MISSION: &str = "saturn-b";
const REGION: &str = "left";
const STEPS: u32 = 1200;
const SEED: u64 = 4;

fn saturn() -> Scenario {
    Catalog::shared().scenario(MISSION, REGION).unwrap()
}

fn saturn_sim(scenario: Scenario) -> GridSim {
    let config = GridConfig {
        mission: MISSION.to_string(),
        region: REGION.to_string(),
        planning: false,
        mission_steps: Some(STEPS),
        ..GridConfig::default()
    };
    GridSim::with_scenario(scenario, config, SEED).unwrap()
}

/// Cells of the room named `id` with nothing on them (no victim, rubble,
/// plate or zone), in index order.
fn empty_cells(s: &Scenario, id: &str) -> Vec<CellIdx> {
    let b = &s.building;
    let room = b.areas.iter().position(|a| a.id == id).unwrap();
    let m = &s.mission;
    (0..b.len() as CellIdx)
        .filter(|&c| {
            b.area_of(c) as usize == room
                && b.cell(c) == Cell::Floor
                && b.zone_of(c).is_none()
                && m.rubble[c as usize] == 0
                && !m.victims.iter().any(|v| v.cell == c)
                && !m.threat_plates.iter().any(|p| p.cell == c)
                && !m.signal_plates.iter().any(|p| p.cell == c)
        })
        .collect()
}

/// The index of the victim of type `t` in the room named `id`.
fn victim_in(s: &Scenario, id: &str, t: VictimType) -> usize {
    let b = &s.building;
    s.mission
        .victims
        .iter()
        .position(|v| v.victim_type == t && b.areas[b.area_of(v.cell) as usize].id == id)
        .unwrap()
}

/// Checks the divergences of a pair whose difference is out of everyone's
/// sight at the start: every agent observes it at some point (the test is
/// not vacuous), none at the start, and the worlds then play differently.
fn assert_seen_later(d: &[Divergence; N_AGENTS]) {
    for (i, d) in d.iter().enumerate() {
        assert!(
            d.given.is_some_and(|g| g > 0),
            "agent {i} observes the difference, later than at the start: {d:?}"
        );
    }
    assert!(
        d.iter().any(|d| d.decided.is_some()),
        "the difference changes what the team does: {d:?}"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn decisions_do_not_depend_on_victims_in_rooms_not_yet_seen() {
    // World B moves the A victim of room C6 to another cell of the room and
    // swaps its type with the B victim of room C3 (the briefing's counts of
    // each type stay the same). Nobody sees into C6 or C3 at the start. An
    // agent that read where the victims are, or their types, from the
    // simulator would decide differently before it saw them, and fail.
    let base = saturn();
    let mut varied = base.clone();
    let a = victim_in(&varied, "C6", VictimType::A);
    let b = victim_in(&varied, "C3", VictimType::B);
    let from = varied.building.row_col(varied.mission.victims[a].cell);
    let to = *empty_cells(&varied, "C6")
        .iter()
        .max_by_key(|&&c| {
            let (r, c) = varied.building.row_col(c);
            r.abs_diff(from.0) + c.abs_diff(from.1)
        })
        .unwrap();
    varied.mission.victims[a].cell = to;
    varied.mission.victims[a].victim_type = VictimType::B;
    varied.mission.victims[b].victim_type = VictimType::A;
    assert_eq!(varied.mission.victim_counts(), base.mission.victim_counts());
    let mut wa = World::plain(saturn_sim(base));
    let mut wb = World::plain(saturn_sim(varied));
    assert_eq!(wa.sim.agents(), wb.sim.agents(), "the same start");
    let d = play_pair(&mut wa, &mut wb, &[]);
    assert_seen_later(&d);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn decisions_do_not_depend_on_rubble_not_yet_seen() {
    // World B has a pile of three blocks on an empty cell of room C6 and one
    // pile fewer in room C5. An agent that planned its routes on the
    // simulator's rubble would fail here.
    let base = saturn();
    let mut varied = base.clone();
    let pile = empty_cells(&varied, "C6")[5]; // any empty cell of the room
    varied.mission.rubble[pile as usize] = 3;
    let b = &varied.building;
    let gone = (0..b.len() as CellIdx)
        .find(|&c| {
            varied.mission.rubble[c as usize] > 0 && b.areas[b.area_of(c) as usize].id == "C5"
        })
        .unwrap();
    varied.mission.rubble[gone as usize] = 0;
    let mut wa = World::plain(saturn_sim(base));
    let mut wb = World::plain(saturn_sim(varied));
    assert_eq!(wa.sim.agents(), wb.sim.agents(), "the same start");
    let d = play_pair(&mut wa, &mut wb, &[]);
    assert_seen_later(&d);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn decisions_do_not_depend_on_the_environments_random_stream() {
    // The same map and the same seeds in both worlds, so every agent has the
    // same generator; only the environment's generator is five draws ahead
    // in world B. The simulator draws from it for moves of fractional length
    // (each of the engineer's steps forward), so the same moves may cover
    // other distances later. An agent that drew from the environment's
    // generator, or predicted its moves from it, would fail here.
    let mut a = saturn_sim(saturn());
    let mut b = saturn_sim(saturn());
    let starts: [(CellIdx, Dir); N_AGENTS] =
        std::array::from_fn(|i| (a.agents()[i].cell, a.agents()[i].dir));
    // In world B the engineer walks into a wall five times (each try draws,
    // nothing else happens); in world A it stands still.
    let plan = PlanMap::new(&a);
    let n = plan.len() as CellIdx;
    let (cell, dir) = (0..n)
        .flat_map(|c| Dir::ALL.map(|d| (c, d)))
        .find(|&(c, d)| {
            a.enterable(c)
                && a.agent_at(c).is_none()
                && plan.step(c, d).is_none_or(|f| !plan.walk[f as usize])
        })
        .unwrap();
    const ENGINEER: usize = 1;
    for s in [&mut a, &mut b] {
        s.set_agent_pose(ENGINEER, cell, dir).unwrap();
    }
    let walk = AgentInput::from(Action::Forward1);
    for _ in 0..5 {
        a.step(&[AgentInput::default(); N_AGENTS]);
        b.step(&[AgentInput::default(), walk, AgentInput::default()]);
        assert!(b.events().is_empty());
    }
    for s in [&mut a, &mut b] {
        s.set_poses(starts).unwrap();
    }
    let dense = |s: &GridSim| {
        let mut out = vec![0; s.building().len() * CHANNELS];
        s.encode_state(&mut out);
        out
    };
    assert_eq!(dense(&a), dense(&b));
    assert_eq!(a.agents(), b.agents());
    assert_eq!(a.seeds(), b.seeds());
    assert_ne!(a.state_hash(), b.state_hash(), "the generators differ");
    let (mut wa, mut wb) = (World::plain(a), World::plain(b));
    let d = play_pair(&mut wa, &mut wb, &[]);
    assert_seen_later(&d);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn decisions_do_not_depend_on_a_teammates_private_state() {
    // The same world and seeds; in world B the transporter has other habits
    // (it samples tasks at a higher temperature, cares less for signal
    // plates and waits longer after a choice). The others cannot know until
    // they see it act differently or hear it say something else: an agent
    // that read a teammate's task, belief or parameters would fail here.
    // (What a teammate has seen is exercised by the tests above: the first to
    // see a difference knows what the others do not, and they are checked
    // until they observe it too.)
    const T: usize = 2;
    let quiet = AgentParams {
        // Not announcing its rooms in either world keeps its first choices private.
        chat: ChatHabits {
            announce_search: 0.0,
            ..Default::default()
        },
        ..AgentParams::default()
    };
    let other = AgentParams {
        temperature: 0.2,
        decision_latency: 3,
        scout_priority: 0.5,
        ..quiet.clone()
    };
    let p = AgentParams::default;
    let mut wa = World::new(saturn_sim(saturn()), [p(), p(), quiet]);
    let mut wb = World::new(saturn_sim(saturn()), [p(), p(), other]);
    let d = play_pair(&mut wa, &mut wb, &[T]);
    let t = d[T];
    assert!(
        t.decided.is_some_and(|s| t.given.is_none_or(|g| s < g)),
        "the transporter decides differently before it observes anything different: {t:?}"
    );
    // The others observe the difference only once the transporter has acted
    // on it; and its task differed while they had observed nothing different
    // yet (so an agent reading it would have been caught).
    for (i, d) in d.iter().enumerate().filter(|&(i, _)| i != T) {
        let g = d.given.unwrap_or(u32::MAX);
        assert!(
            g > t.decided.unwrap(),
            "agent {i}: {d:?}, transporter {t:?}"
        );
        assert!(
            t.task.is_some_and(|k| k < g),
            "agent {i}: {d:?}, transporter {t:?}"
        );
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

/// The planning agents still play the thesis's top-left configurations:
/// victims behind rubble (hard), opened (soft), and victims, rubble and
/// zones moved (the agents know where the moved zones are, not their types).
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn planning_agents_score_at_every_requirement_and_randomization_level() {
    use usar_core::grid::{Collaboration, Randomization};
    use usar_core::trial::{Players, Trial, TrialConfig, play};
    for (randomization, collaboration) in [
        (Randomization::Fixed, Collaboration::Hard),
        (Randomization::Fixed, Collaboration::Soft),
        (Randomization::Victims, Collaboration::Mission),
        (Randomization::All, Collaboration::Mission),
    ] {
        let config = GridConfig {
            region: "top-left".to_string(),
            randomization,
            collaboration,
            ..config(400)
        };
        let mut cleared_first = 0;
        let mut score = 0;
        for seed in 0..3 {
            let seats = Players::Planners.seats();
            let mut trial = Trial::new(TrialConfig::new(config.clone(), seed, seats)).unwrap();
            let (mut cleared, mut stabilized_before_clearing) = (false, false);
            while !trial.done() {
                trial.step(&[None; N_AGENTS], 0).unwrap();
                for e in trial.sim().events() {
                    match e.kind {
                        EventKind::RubbleCleared { .. } => cleared = true,
                        EventKind::VictimStabilized { .. } if !cleared => {
                            stabilized_before_clearing = true
                        }
                        _ => {}
                    }
                }
            }
            cleared_first += usize::from(!stabilized_before_clearing);
            score += play(&mut trial).unwrap().score;
        }
        assert!(score > 0, "{randomization:?} {collaboration:?}: M1 {score}");
        if collaboration == Collaboration::Hard {
            assert_eq!(
                cleared_first, 3,
                "under the hard requirement rubble is cleared first"
            );
        }
    }
}
