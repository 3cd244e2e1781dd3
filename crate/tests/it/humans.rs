//! Human and AI teammates together: a scripted person plays a seat of a
//! real Saturn mission (`usar_core::catalog`) through `Trial`, marks and quick-chats, and the
//! planning agents in the other seats answer and act.

use usar_core::grid::{
    Action, AgentInput, Dir, EventKind, GridConfig, GridSim, MarkerCommand, MarkerKind, N_AGENTS,
};
use usar_core::map::{CellIdx, VictimType};
use usar_core::trial::{Seat, Trial, TrialConfig};

const MEDIC: usize = 0;

fn neighbours(sim: &GridSim, c: CellIdx) -> impl Iterator<Item = (Dir, CellIdx)> + '_ {
    let b = sim.building();
    let (r, col) = b.row_col(c);
    Dir::ALL.into_iter().filter_map(move |d| {
        let (dr, dc) = match d {
            Dir::North => (-1i64, 0i64),
            Dir::South => (1, 0),
            Dir::West => (0, -1),
            Dir::East => (0, 1),
        };
        let (nr, nc) = (r as i64 + dr, col as i64 + dc);
        (nr >= 0 && nc >= 0 && (nr as usize) < b.height && (nc as usize) < b.width)
            .then(|| (d, b.idx(nr as usize, nc as usize)))
    })
}

/// Breadth-first route (cells) from `from` to a cell next to `target`,
/// through cells one can enter now (the test may read the true state: it
/// plays the person, who sees where they walk).
fn route(sim: &GridSim, from: CellIdx, target: CellIdx) -> Option<Vec<CellIdx>> {
    let n = sim.building().len();
    let mut prev = vec![u32::MAX; n];
    prev[from as usize] = from;
    let mut queue = std::collections::VecDeque::from([from]);
    while let Some(c) = queue.pop_front() {
        if neighbours(sim, c).any(|(_, x)| x == target) {
            let mut path = vec![c];
            let mut k = c;
            while k != from {
                k = prev[k as usize];
                path.push(k);
            }
            path.reverse();
            return Some(path);
        }
        for (_, x) in neighbours(sim, c) {
            let free = sim.enterable(x) || sim.agent_at(x).is_some();
            if prev[x as usize] == u32::MAX && free {
                prev[x as usize] = c;
                queue.push_back(x);
            }
        }
    }
    None
}

/// The input that turns toward, or walks to, the neighbour `next` of the medic's cell.
fn toward(sim: &GridSim, next: CellIdx) -> Action {
    let a = &sim.agents()[MEDIC];
    let d = neighbours(sim, a.cell)
        .find(|&(_, x)| x == next)
        .map(|(d, _)| d)
        .unwrap();
    if d == a.dir {
        Action::Forward1
    } else if d == a.dir.left() {
        Action::TurnLeft
    } else {
        Action::TurnRight
    }
}

/// What a scripted medic's critical triage came to.
struct Outcome {
    trial: Trial,
    /// The AI teammate within the radius when the victim was stabilized.
    helper: Option<usize>,
    /// (sender, text) of every chat line.
    chat: Vec<(String, String)>,
    /// The task of the first teammate within the radius when it got there.
    came_for: Option<&'static str>,
}

/// A person plays the medic of Saturn A: walks to the nearest critical
/// victim it can reach, marks it as critical, sends the quick chat `ask`
/// (if any), waits for a teammate within the critical radius and triages.
fn human_medic_at_a_critical_victim(ask: Option<&str>) -> Outcome {
    let grid = GridConfig {
        mission: "saturn-a".to_string(),
        planning: false,
        mission_steps: Some(1500),
        ..GridConfig::default()
    };
    let seats = [Seat::human("ada"), Seat::Planner, Seat::Planner];
    let mut trial = Trial::new(TrialConfig::new(grid, 3, seats)).unwrap();
    let sim = trial.sim();
    // The critical victim nearest to the medic's start that it can walk to,
    // in a room without threat plates (a collapse would shut the helper out;
    // with the engineer busy elsewhere that is another test).
    let plates: Vec<u16> = sim.mission().threat_plates.iter().map(|t| t.area).collect();
    let start = sim.agents()[MEDIC].cell;
    let (victim, _) = sim
        .victims()
        .iter()
        .filter(|v| v.victim_type == VictimType::C)
        .filter_map(|v| v.cell)
        .filter(|&c| !plates.contains(&sim.building().area_of(c)))
        .filter_map(|c| route(sim, start, c).map(|p| (c, p.len())))
        .min_by_key(|&(c, len)| (len, c))
        .expect("a critical victim the medic can walk to");
    let room = {
        let b = sim.building();
        b.areas[b.area_of(victim) as usize].id.clone()
    };
    let r2 = sim.config().critical_radius.pow(2);
    let dist2 = |sim: &GridSim, a: CellIdx, b: CellIdx| {
        let (ar, ac) = sim.building().row_col(a);
        let (br, bc) = sim.building().row_col(b);
        (ar.abs_diff(br).pow(2) + ac.abs_diff(bc).pow(2)) as u32
    };

    #[derive(PartialEq, Debug)]
    enum Stage {
        Walk,
        Mark,
        Ask,
        Wait,
        Triage,
    }
    let mut stage = Stage::Walk;
    let mut chat: Vec<(String, String)> = Vec::new();
    let mut stabilized_with = None;
    let mut helper_arrived = None;
    let mut came_for = None;
    let mut now = 0i64;
    while !trial.done() && stabilized_with.is_none() {
        let sim = trial.sim();
        let me = sim.agents()[MEDIC].clone();
        let facing = neighbours(sim, me.cell)
            .find(|&(d, _)| d == me.dir)
            .map(|(_, c)| c);
        let mut input = AgentInput::default();
        match stage {
            Stage::Walk => {
                if facing == Some(victim) {
                    stage = Stage::Mark;
                } else if neighbours(sim, me.cell).any(|(_, c)| c == victim) {
                    // Next to it: turn to face it.
                    input.action = toward(sim, victim);
                } else {
                    let path = route(sim, me.cell, victim).expect("a way to the victim");
                    input.action = toward(sim, path[1]);
                }
            }
            Stage::Mark => {
                input.marker = Some(MarkerCommand::Place(MarkerKind::CriticalVictim));
                stage = Stage::Ask;
            }
            Stage::Ask => {
                if let Some(text) = ask {
                    trial.chat(MEDIC, &[], text, now).unwrap();
                }
                stage = Stage::Wait;
            }
            Stage::Wait => {
                let near = (0..N_AGENTS)
                    .filter(|&j| j != MEDIC)
                    .find(|&j| dist2(sim, sim.agents()[j].cell, victim) <= r2);
                if let Some(j) = near {
                    helper_arrived.get_or_insert(sim.step_count());
                    came_for = trial.team().map(|t| t.task_name(j));
                    stage = Stage::Triage;
                }
            }
            Stage::Triage => input.action = Action::Toggle,
        }
        let mut human = [None; N_AGENTS];
        human[MEDIC] = Some(input);
        now += 250;
        let report = trial.step(&human, now).unwrap();
        for c in &report.chat {
            chat.push((c.sender.clone(), c.text.clone()));
        }
        for e in &report.events {
            if matches!(e.kind, EventKind::VictimStabilized { .. }) && e.cell == victim {
                let sim = trial.sim();
                stabilized_with = (0..N_AGENTS)
                    .filter(|&j| j != MEDIC)
                    .find(|&j| dist2(sim, sim.agents()[j].cell, victim) <= r2);
            }
        }
    }
    let said: Vec<String> = chat.iter().map(|(s, t)| format!("{s}: {t}")).collect();
    if std::env::var("SHOW").is_ok() {
        eprintln!("{room}, helper within the radius at step {helper_arrived:?}: {said:#?}");
    }
    assert!(
        stabilized_with.is_some(),
        "the victim in {room} is stabilized with an AI teammate within the radius \
         (stage {stage:?}, helper arrived at {helper_arrived:?}); chat: {said:#?}"
    );
    Outcome {
        trial,
        helper: stabilized_with,
        chat,
        came_for,
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_human_medic_marks_a_critical_victim_asks_for_help_and_an_ai_teammate_comes() {
    let Outcome {
        trial,
        helper,
        chat,
        came_for,
    } = human_medic_at_a_critical_victim(Some("/critical"));
    assert_eq!(came_for, Some("assist"));
    let said: Vec<String> = chat.iter().map(|(s, t)| format!("{s}: {t}")).collect();
    // The log shows the canonical text, not the command.
    assert!(
        chat.iter()
            .any(|(s, t)| s == "ada" && t == "critical victim at my marker, need help"),
        "{said:#?}"
    );
    assert!(!chat.iter().any(|(_, t)| t.starts_with('/')));
    // The helper answered in chat.
    let helper = &trial.players()[helper.unwrap()].participant_id;
    assert!(
        chat.iter().any(|(s, t)| s == helper
            && (t == "on my way" || t.starts_with("I'm at the critical victim"))),
        "{said:#?}"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_critical_victim_marker_from_the_medic_is_a_call_for_help() {
    // The same, without a word: the marker alone brings a teammate.
    let Outcome {
        helper,
        chat,
        came_for,
        ..
    } = human_medic_at_a_critical_victim(None);
    assert!(helper.is_some());
    assert_eq!(came_for, Some("assist"), "it came for the victim");
    assert!(
        !chat.iter().any(|(s, _)| s == "ada"),
        "the person said nothing"
    );
}

/// What an episode with an idle engineer showed.
struct Watched {
    trial: Trial,
    /// (step, sender seat, text) of every chat line.
    chat: Vec<(u32, usize, String)>,
    /// (step, agent, area of the plate) of every collapse.
    collapses: Vec<(u32, usize, u16)>,
    /// The area every agent stood in after every step.
    areas: Vec<[u16; N_AGENTS]>,
}

/// Plays `mission` from `seed` with an idle person as the engineer.
fn idle_engineer(mission: &str, seed: u64, steps: u32) -> Watched {
    let grid = GridConfig {
        mission: mission.to_string(),
        mission_steps: Some(steps),
        ..GridConfig::default()
    };
    let seats = [Seat::Planner, Seat::human("idle"), Seat::Planner];
    let mut trial = Trial::new(TrialConfig::new(grid, seed, seats)).unwrap();
    let ids: Vec<String> = trial
        .players()
        .iter()
        .map(|p| p.participant_id.clone())
        .collect();
    let (mut chat, mut collapses, mut areas) = (Vec::new(), Vec::new(), Vec::new());
    while !trial.done() {
        let report = trial.step(&[None; N_AGENTS], 0).unwrap();
        let sim = trial.sim();
        for c in &report.chat {
            let from = ids.iter().position(|id| *id == c.sender).unwrap();
            chat.push((report.step, from, c.text.clone()));
        }
        for e in &report.events {
            if let (EventKind::Collapse { .. }, Some(a)) = (&e.kind, e.agent) {
                collapses.push((report.step, a as usize, sim.building().area_of(e.cell)));
            }
        }
        areas.push(std::array::from_fn(|i| {
            sim.building().area_of(sim.agents()[i].cell)
        }));
    }
    Watched {
        trial,
        chat,
        collapses,
        areas,
    }
}

#[test]
fn without_an_engineer_a_teammate_holds_the_door_and_a_collapse_traps_nobody() {
    // Every threat room of the Saturn missions holds a critical victim, and
    // a collapse there traps for good without an engineer. With the
    // engineer idle, the two AI teammates go into rooms with a door holder:
    // somewhere in these episodes a plate fires while the door is held,
    // and whoever stepped on it is not trapped.
    let mut held_collapses = 0;
    for seed in 0..4 {
        let w = idle_engineer("saturn-d", seed, 2000);
        let team = w.trial.team().unwrap();
        assert!(team.diagnostics(0).contains_key("not counted on: engineer"));
        // Holding intervals: from the holder's "I'm holding the door" to the
        // next "done" of the one it holds for.
        let chat = &w.chat;
        let mut intervals = Vec::new();
        for (k, (at, from, text)) in chat.iter().enumerate() {
            if text == "I'm holding the door" {
                let inside = 2 - from; // the medic (0) or the transporter (2)
                let end = chat[k..]
                    .iter()
                    .find(|(_, f, t)| *f == inside && t == "done")
                    .map_or(u32::MAX, |(s, _, _)| *s);
                intervals.push((*at, end, inside));
            }
        }
        for &(at, who, room) in &w.collapses {
            let held = intervals
                .iter()
                .any(|&(a, b, inside)| inside == who && a <= at && at <= b);
            if !held || at as usize + 600 > w.areas.len() {
                continue;
            }
            held_collapses += 1;
            // It gets out of the room later.
            let out = w.areas[at as usize..]
                .iter()
                .take(600)
                .any(|a| a[who] != room);
            assert!(
                out,
                "seed {seed}: agent {who} trapped by the collapse at {at} behind a held door"
            );
        }
        assert!(
            chat.iter().any(|(_, _, t)| t == "I'm holding the door"),
            "seed {seed}: doors are held"
        );
    }
    assert!(held_collapses > 0, "a plate fired behind a held door");
}
