//! Session logs: record an episode, write it, read it back, replay it.

use rand::RngExt;
use usar_core::grid::{
    Action, AgentInput, Dir, GridConfig, GridSim, MarkerCommand, MarkerKind, N_AGENTS,
    Randomization,
};
use usar_core::log::{
    Data, EventDetail, Intervention, Message, PlayerKind, PlayerSpec, RecordError, Recorder,
    ReplayError, Replayer, StopReason, format_timestamp, parse_log, parse_timestamp, replay,
    to_log,
};
use usar_core::seed::{SimRng, rng};

const T0: i64 = 1_709_164_800_000; // 2024-02-29T00:00:00.000Z

fn random_inputs(r: &mut SimRng) -> [AgentInput; N_AGENTS] {
    std::array::from_fn(|_| {
        let action = Action::BASIC[r.random_range(0..Action::BASIC.len())];
        let marker = match r.random_range(0..60) {
            0 => Some(MarkerCommand::Place(
                MarkerKind::ALL[r.random_range(0..MarkerKind::ALL.len())],
            )),
            1 => Some(MarkerCommand::Remove),
            _ => None,
        };
        AgentInput { action, marker }
    })
}

/// Records an episode of random play (seeded), with one chat and one
/// intervention, until the end or `max_steps`.
fn record(config: GridConfig, seed: u64, max_steps: u32) -> (Vec<Message>, GridSim) {
    let mut sim = GridSim::new(config, seed).unwrap();
    let mut players = PlayerSpec::ai_team(sim.config());
    players[0] = PlayerSpec {
        participant_id: "P000101".to_string(),
        name: "Alice".to_string(),
        kind: PlayerKind::Human,
    };
    let (mut rec, start) = Recorder::new("trial-1", "test", &sim, players, T0).unwrap();
    let mut log = vec![start];
    let mut r = rng(sim.seeds().agents[0]);
    while !sim.done() && sim.step_count() < max_steps {
        let inputs = random_inputs(&mut r);
        sim.step(&inputs);
        let t = T0 + i64::from(sim.step_count()) * 250;
        log.extend(rec.step(&sim, &inputs, t).unwrap());
        if sim.step_count() == 10 {
            let to = vec!["engineer-1".to_string()];
            log.push(rec.chat("P000101", to, "rubble at the door", t).unwrap());
        }
        if sim.step_count() == 20 {
            let iv = Intervention {
                id: "iv-1".to_string(),
                advisor: "ASI_test".to_string(),
                content: "Medic, the engineer needs you.".to_string(),
                receivers: vec!["P000101".to_string()],
                kind: "critical_waiting".to_string(),
                duration_ms: 10_000,
                explanation: "test".to_string(),
                withheld: None,
            };
            log.push(rec.intervention(iv, t).unwrap());
        }
    }
    let reason = if sim.done() {
        StopReason::Completed
    } else {
        StopReason::Aborted
    };
    let t = T0 + i64::from(sim.step_count()) * 250 + 1;
    log.push(rec.stop(&sim, reason, t).unwrap());
    (log, sim)
}

#[test]
fn a_full_random_episode_replays_to_the_same_state() {
    let (log, sim) = record(GridConfig::default(), 7, u32::MAX);
    assert!(sim.done());
    assert_eq!(sim.step_count(), 480 + 3600);

    // Writing and reading are inverse, byte for byte.
    let text = to_log(&log);
    let parsed = parse_log(&text).unwrap();
    assert_eq!(parsed, log);
    assert_eq!(to_log(&parsed), text);

    // The same seed and clock give the same bytes.
    let (again, _) = record(GridConfig::default(), 7, u32::MAX);
    assert_eq!(to_log(&again), text);

    // Every kind of message that random play produces is there.
    let has = |sub: &str| parsed.iter().any(|m| m.msg.sub_type == sub);
    for sub in [
        "start",
        "state",
        "stop",
        "Chat:Message",
        "Intervention:Chat",
        "Event:MissionState",
        "Event:MarkerPlaced",
        "Event:MarkerRemoved",
        "Event:ActionRefused",
        "Event:RubbleDestroyed",
    ] {
        assert!(has(sub), "no {sub} message");
    }
    let states = parsed.iter().filter(|m| m.msg.sub_type == "state").count();
    assert_eq!(states, 4080);
    assert!(text.starts_with(r#"{"header":{"timestamp":"2024-02-29T00:00:00.000Z","message_type":"trial","version":"1.0"},"msg":{"trial_id":"trial-1","source":"test","sub_type":"start","version":"1.0"},"data":{"format":"usar-session-log/1""#));

    let report = replay(&parsed).unwrap();
    assert_eq!(report.steps, 4080);
    assert_eq!(report.score, sim.score());
    assert_eq!(report.state_hash, sim.state_hash());
    assert_eq!(report.state_hash_hex().len(), 16);
    assert_eq!(report.sim.state_hash(), sim.state_hash());
    assert_eq!(report.reason, StopReason::Completed);
    assert_eq!(report.chats.len(), 1);
    assert_eq!(report.chats[0].step, 10);
    assert_eq!(report.chats[0].text, "rubble at the door");
    assert_eq!(report.interventions.len(), 1);
    assert_eq!(report.interventions[0].created, 20);
}

#[test]
fn optional_actions_and_randomized_layouts_replay() {
    for (seed, randomization) in [(1, Randomization::All), (2, Randomization::Victims)] {
        let config = GridConfig {
            region: "top-left".to_string(),
            planning: false,
            mission_steps: Some(600),
            randomization,
            allow_swap: true,
            allow_forced_drop: true,
            triage_toggles: 3,
            ..GridConfig::default()
        };
        let (log, sim) = record(config, seed, u32::MAX);
        let report = replay(&parse_log(&to_log(&log)).unwrap()).unwrap();
        assert_eq!(report.state_hash, sim.state_hash());
        assert_eq!(report.steps, 600);
    }
}

#[test]
fn an_aborted_trial_replays() {
    let (log, sim) = record(GridConfig::default(), 3, 700);
    let report = replay(&log).unwrap();
    assert_eq!(report.reason, StopReason::Aborted);
    assert_eq!(report.steps, 700);
    assert_eq!(report.state_hash, sim.state_hash());
}

fn state_index(log: &[Message], step: u32) -> usize {
    log.iter()
        .position(|m| matches!(&m.data, Data::State(s) if s.step == step))
        .unwrap()
}

#[test]
fn a_tampered_input_is_a_divergence_at_that_step() {
    let (log, _) = record(GridConfig::default(), 11, 1200);
    // A step after planning where agent 0 turned right: turning left instead
    // changes its heading at once.
    let (k, step) = log
        .iter()
        .enumerate()
        .find_map(|(k, m)| match &m.data {
            Data::State(s) if s.step > 600 && s.inputs[0].action == Action::TurnRight => {
                Some((k, s.step))
            }
            _ => None,
        })
        .unwrap();
    let mut bad = log;
    let Data::State(s) = &mut bad[k].data else {
        unreachable!()
    };
    s.inputs[0].action = Action::TurnLeft;
    let text = to_log(&bad);
    let err = replay(&parse_log(&text).unwrap()).unwrap_err();
    match &err {
        ReplayError::Divergence {
            line,
            step: s,
            what,
        } => {
            assert_eq!(*s, step);
            assert_eq!(*line, k + 1);
            assert!(what.contains("agent 0 (medic) yaw"), "{what}");
        }
        other => panic!("expected a divergence, got {other}"),
    }
    assert!(err.is_divergence());
    assert!(err.to_string().contains(&format!("step {step}")), "{err}");
}

#[test]
fn a_tampered_position_score_event_or_hash_is_a_divergence() {
    let (log, _) = record(GridConfig::default(), 5, 900);

    let mut bad = log.clone();
    let k = state_index(&bad, 700);
    let Data::State(s) = &mut bad[k].data else {
        unreachable!()
    };
    s.players[2].x += 1;
    let err = replay(&bad).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Divergence { step: 700, what, .. } if what.contains("agent 2 (transporter) position")),
        "{err}"
    );

    let mut bad = log.clone();
    let Data::State(s) = &mut bad[k].data else {
        unreachable!()
    };
    s.score += 10;
    let err = replay(&bad).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Divergence { step: 700, what, .. } if what.contains("score")),
        "{err}"
    );

    // Drop an event: the replay produces one the log lacks.
    // (the last event of its step, so the next message is the next state)
    let is_event = |m: &Message| matches!(m.data, Data::Event(_));
    let e = (1..log.len() - 1)
        .find(|&k| is_event(&log[k]) && !is_event(&log[k + 1]) && log[k].step() > 600)
        .unwrap();
    let step = log[e].step();
    let mut bad = log.clone();
    bad.remove(e);
    let err = replay(&bad).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Divergence { step: s, what, .. } if *s == step && what.contains("does not record")),
        "{err}"
    );

    // Change an event's detail.
    let mut bad = log.clone();
    let Data::Event(ev) = &mut bad[e].data else {
        unreachable!()
    };
    ev.x = ev.x.map(|x| x + 1);
    let err = replay(&bad).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Divergence { what, .. } if what.starts_with("event: recorded")),
        "{err}"
    );

    // The final hash.
    let mut bad = log.clone();
    let Some(Data::TrialStop(t)) = bad.last_mut().map(|m| &mut m.data) else {
        unreachable!()
    };
    t.state_hash = "0000000000000000".to_string();
    let err = replay(&bad).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Divergence { step: 900, what, .. } if what.contains("state_hash")),
        "{err}"
    );

    // The seeds.
    let mut bad = log;
    let Data::TrialStart(s) = &mut bad[0].data else {
        unreachable!()
    };
    s.seeds.env ^= 1;
    let err = replay(&bad).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Divergence { step: 0, line: 1, what } if what.contains("child seeds")),
        "{err}"
    );
}

#[test]
fn malformed_logs_name_the_line() {
    let (log, _) = record(GridConfig::default(), 9, 50);
    let text = to_log(&log);
    let lines: Vec<&str> = text.lines().collect();

    // A truncated line.
    let mut cut: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    cut[2] = cut[2][..cut[2].len() / 2].to_string();
    let err = parse_log(&cut.join("\n")).unwrap_err();
    assert_eq!(err.line, 3);
    assert!(err.to_string().starts_with("line 3: invalid JSON"), "{err}");

    // Not JSON at all, an empty line, a wrong field type, an unknown topic.
    let with = |k: usize, line: &str| {
        let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        v[k] = line.to_string();
        v.join("\n") + "\n"
    };
    let err = parse_log(&with(4, "hello")).unwrap_err();
    assert_eq!(err.line, 5, "{err}");
    let err = parse_log(&with(4, "")).unwrap_err();
    assert_eq!((err.line, err.message.as_str()), (5, "empty line"));
    let state = lines[1].replacen(r#""step":1,"#, r#""step":"one","#, 1);
    let err = parse_log(&with(1, &state)).unwrap_err();
    assert_eq!(err.line, 2);
    assert!(err.message.starts_with("data.step: invalid type"), "{err}");
    let state = lines[1].replacen(r#""sub_type":"state""#, r#""sub_type":"Event:Nope""#, 1);
    let err = parse_log(&with(1, &state)).unwrap_err();
    assert!(err.message.contains("unknown topic"), "{err}");
    let state = lines[1].replacen(r#""score":"#, r#""scor":"#, 1);
    let err = parse_log(&with(1, &state)).unwrap_err();
    assert!(err.message.contains("unknown field `scor`"), "{err}");
    let start = lines[0].replacen("2024-02-29T00:00:00.000Z", "2024-02-30T00:00:00.000Z", 1);
    let err = parse_log(&with(0, &start)).unwrap_err();
    assert_eq!(err.line, 1);
    assert!(err.message.starts_with("header.timestamp"), "{err}");

    // A log cut at a line boundary reads but does not replay.
    let head = lines[..20].join("\n");
    let err = replay(&parse_log(&head).unwrap()).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Malformed { line: 20, message } if message.contains("without a trial stop")),
        "{err}"
    );
    // A log that does not start with the trial start.
    let err = replay(&parse_log(&lines[1..].join("\n")).unwrap()).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Malformed { line: 1, .. }),
        "{err}"
    );
    // A skipped step.
    let mut skip = parse_log(&text).unwrap();
    let k = state_index(&skip, 30);
    skip.remove(k);
    while matches!(skip[k].data, Data::Event(_)) {
        skip.remove(k);
    }
    let err = replay(&skip).unwrap_err();
    assert!(
        matches!(&err, ReplayError::Malformed { message, .. } if message.contains("expected step 30")),
        "{err}"
    );
    // Event data of the wrong kind for its sub_type.
    let mut ev = log
        .iter()
        .find(|m| matches!(&m.data, Data::Event(e) if matches!(e.detail, EventDetail::ActionRefused(_))))
        .unwrap()
        .clone();
    ev.msg.sub_type = "Event:Triage".to_string();
    let err = Message::from_line(&ev.to_line()).unwrap_err();
    assert!(err.contains("data"), "{err}");
}

#[test]
fn timestamps_have_known_values() {
    for (ms, s) in [
        (0, "1970-01-01T00:00:00.000Z"),
        (-1, "1969-12-31T23:59:59.999Z"),
        (951_782_400_000, "2000-02-29T00:00:00.000Z"),
        (1_234_567_890_123, "2009-02-13T23:31:30.123Z"),
        (T0, "2024-02-29T00:00:00.000Z"),
        (1_709_251_199_999, "2024-02-29T23:59:59.999Z"),
        (4_102_444_800_000, "2100-01-01T00:00:00.000Z"),
        (253_402_300_799_999, "9999-12-31T23:59:59.999Z"),
        (253_402_300_800_000, "+010000-01-01T00:00:00.000Z"),
        (-62_135_596_800_000, "0001-01-01T00:00:00.000Z"),
        (-62_167_219_200_000, "0000-01-01T00:00:00.000Z"),
        (-62_167_219_200_001, "-000001-12-31T23:59:59.999Z"),
    ] {
        assert_eq!(format_timestamp(ms), s);
        assert_eq!(parse_timestamp(s), Some(ms));
    }
}

#[test]
fn the_recorder_refuses_misuse() {
    let mut sim = GridSim::new(GridConfig::default(), 1).unwrap();
    let players = PlayerSpec::ai_team(sim.config());
    let (mut rec, _) = Recorder::new("t", "test", &sim, players.clone(), 0).unwrap();
    let inputs = [AgentInput::default(); 3];
    assert_eq!(
        rec.step(&sim, &inputs, 0).unwrap_err(),
        RecordError::StepMismatch {
            expected: 1,
            found: 0
        }
    );
    sim.step(&inputs);
    assert!(Recorder::new("t", "test", &sim, players, 0).is_err());
    rec.step(&sim, &inputs, 250).unwrap();
    assert!(matches!(
        rec.stop(&sim, StopReason::Completed, 300),
        Err(RecordError::NotCompleted { .. })
    ));
    let other = GridSim::new(GridConfig::default(), 2).unwrap();
    assert_eq!(
        rec.stop(&other, StopReason::Aborted, 300).unwrap_err(),
        RecordError::OtherEpisode
    );
    rec.stop(&sim, StopReason::Aborted, 300).unwrap();
    assert_eq!(
        rec.chat("a", vec![], "late", 400).unwrap_err(),
        RecordError::Stopped
    );
}

// ----- every event kind, in a scripted (not replayable) trial -----

use usar_core::map::{CellIdx, VictimType};

/// Puts agent `i` next to `target`, facing it, on a plain free cell.
fn face(sim: &mut GridSim, i: usize, target: CellIdx) -> bool {
    let b = sim.building().clone();
    let (r, c) = b.row_col(target);
    for d in Dir::ALL {
        let (dr, dc) = d.delta();
        let (nr, nc) = (r as i32 - dr, c as i32 - dc);
        if nr < 0 || nc < 0 || nr as usize >= b.height || nc as usize >= b.width {
            continue;
        }
        let n = b.idx(nr as usize, nc as usize);
        let own = sim.agents()[i].cell == n;
        if (own || sim.enterable(n))
            && sim.threat_plate_at(n).is_none()
            && sim.signal_plate_at(n).is_none()
            && sim.zone_type(n).is_none()
            && sim.set_agent_pose(i, n, d).is_ok()
        {
            return true;
        }
    }
    false
}

struct Script {
    sim: GridSim,
    rec: Recorder,
    log: Vec<Message>,
}

impl Script {
    fn new(config: GridConfig) -> Script {
        let sim = GridSim::new(config, 4).unwrap();
        let players = PlayerSpec::ai_team(sim.config());
        let (rec, start) = Recorder::new("scripted", "test", &sim, players, T0).unwrap();
        Script {
            sim,
            rec,
            log: vec![start],
        }
    }

    fn step(&mut self, inputs: [AgentInput; N_AGENTS]) -> usize {
        self.sim.step(&inputs);
        let t = T0 + i64::from(self.sim.step_count()) * 250;
        let m = self.rec.step(&self.sim, &inputs, t).unwrap();
        let n = m.len() - 1;
        self.log.extend(m);
        n
    }

    fn act(&mut self, i: usize, action: Action) -> usize {
        let mut inputs = [AgentInput::default(); N_AGENTS];
        inputs[i] = action.into();
        self.step(inputs)
    }

    fn victim(&self, t: VictimType) -> (u16, CellIdx) {
        self.sim
            .victims()
            .iter()
            .enumerate()
            .find_map(|(k, v)| {
                (v.victim_type == t && v.state == usar_core::grid::VictimState::Unstabilized)
                    .then_some((k as u16, v.cell?))
            })
            .unwrap()
    }

    fn zone(&self, t: VictimType) -> Vec<CellIdx> {
        (0..self.sim.building().len() as CellIdx)
            .filter(|&c| self.sim.zone_type(c) == Some(t))
            .collect()
    }

    fn finish(mut self) -> Vec<Message> {
        while !self.sim.done() {
            self.step([AgentInput::default(); N_AGENTS]);
        }
        let t = T0 + i64::from(self.sim.step_count()) * 250;
        self.log
            .push(self.rec.stop(&self.sim, StopReason::Completed, t).unwrap());
        self.log
    }
}

fn scripted_logs() -> Vec<Vec<Message>> {
    let mut s = Script::new(GridConfig {
        planning: false,
        mission_steps: Some(60),
        triage_toggles: 2,
        allow_swap: true,
        allow_hand_over: true,
        ..GridConfig::default()
    });
    let (medic, engineer, transporter) = (0, 1, 2);
    let (_, va) = s.victim(VictimType::A);
    assert!(face(&mut s.sim, medic, va));
    s.act(medic, Action::Toggle); // Triage IN_PROGRESS
    s.act(medic, Action::Toggle); // Triage SUCCESSFUL
    s.act(medic, Action::PickUp); // VictimPickedUp (saved)
    let zb = s.zone(VictimType::B);
    assert!(zb.iter().any(|&c| face(&mut s.sim, medic, c)));
    s.act(medic, Action::Toggle); // VictimEvacuated success false + refused
    // Hand the victim to the transporter standing in front of the medic.
    let mc = s.sim.agents()[medic].cell;
    assert!(face(&mut s.sim, transporter, mc));
    let tc = s.sim.agents()[transporter].cell;
    assert!(face(&mut s.sim, medic, tc));
    s.act(medic, Action::Swap); // VictimHandedOver
    let za = s.zone(VictimType::A);
    assert!(za.iter().any(|&c| face(&mut s.sim, transporter, c)));
    s.act(transporter, Action::Toggle); // VictimEvacuated success
    let (_, vb) = s.victim(VictimType::B);
    assert!(face(&mut s.sim, medic, vb));
    s.act(medic, Action::PickUp); // VictimPickedUp (relocated, unstabilized)
    s.act(medic, Action::PickUp); // VictimPlaced
    let (_, vc) = s.victim(VictimType::C);
    assert!(face(&mut s.sim, medic, vc));
    s.act(medic, Action::Toggle); // refused: needs a teammate
    let rubble: Vec<CellIdx> = (0..s.sim.building().len() as CellIdx)
        .filter(|&c| s.sim.rubble()[c as usize] > 0)
        .collect();
    assert!(rubble.iter().any(|&c| face(&mut s.sim, engineer, c)));
    s.act(engineer, Action::Toggle); // RubbleDestroyed
    let mut inputs = [AgentInput::default(); N_AGENTS];
    inputs[engineer].marker = Some(MarkerCommand::Place(MarkerKind::Rubble));
    s.step(inputs); // MarkerPlaced
    inputs[engineer].marker = Some(MarkerCommand::Remove);
    s.step(inputs); // MarkerRemoved
    let plate = s.sim.mission().threat_plates[0].cell;
    assert!(face(&mut s.sim, engineer, plate));
    while !s
        .log
        .iter()
        .any(|m| m.msg.sub_type == "Event:RubbleCollapse")
    {
        s.act(engineer, Action::Forward1);
    }
    let plates: Vec<CellIdx> = s
        .sim
        .mission()
        .signal_plates
        .iter()
        .map(|p| p.cell)
        .collect();
    assert!(plates.iter().any(|&c| face(&mut s.sim, transporter, c)));
    s.act(transporter, Action::Forward1); // Signal
    let t = T0 + i64::from(s.sim.step_count()) * 250 + 40;
    let to = vec!["medic-0".to_string()];
    let chat = s
        .rec
        .chat("transporter-2", to, "regular victim in A2", t)
        .unwrap();
    s.log.push(chat);
    let iv = Intervention {
        id: "iv-7".to_string(),
        advisor: "ASI_USAR_advisor".to_string(),
        content: "Engineer, the medic is trapped near A4.".to_string(),
        receivers: vec!["engineer-1".to_string()],
        kind: "trapped".to_string(),
        duration_ms: 10_000,
        explanation: "rubble collapse next to a teammate".to_string(),
        withheld: None,
    };
    let iv = s.rec.intervention(iv, t + 10).unwrap();
    s.log.push(iv);
    let held = Intervention {
        id: "iv-8".to_string(),
        advisor: "ASI_USAR_advisor".to_string(),
        content: "Transporter, two stabilized victims wait in A2.".to_string(),
        receivers: vec!["transporter-2".to_string()],
        kind: "left_behind".to_string(),
        duration_ms: 10_000,
        explanation: "stabilized victims left for 60 s".to_string(),
        withheld: Some("rate limit: the receiver was advised 5 s ago".to_string()),
    };
    let held = s.rec.intervention(held, t + 11).unwrap();
    assert_eq!(held.msg.sub_type, "Intervention:Withheld");
    s.log.push(held);
    let main = s.finish(); // MissionState ended

    // Planning ends; Saturn C rubble falls; Saturn D blackout.
    let mut logs = vec![main];
    for (mission, planning) in [("saturn-a", true), ("saturn-c", false), ("saturn-d", false)] {
        let s = Script::new(GridConfig {
            mission: mission.to_string(),
            planning,
            ..GridConfig::default()
        });
        logs.push(s.finish());
    }
    logs
}

#[test]
fn every_event_kind_is_recorded_and_reads_back() {
    let logs = scripted_logs();
    let topics = [
        "start",
        "state",
        "Chat:Message",
        "Intervention:Chat",
        "Intervention:Withheld",
        "stop",
    ];
    for sub in topics.into_iter().chain(EventDetail::SUB_TYPES) {
        let found = logs.iter().flatten().find(|m| m.msg.sub_type == sub);
        let Some(m) = found else {
            panic!("no {sub} message");
        };
        // Print one example of each (`cargo test -- --nocapture` shows them).
        println!("{}", m.to_line());
    }
    for log in &logs {
        let text = to_log(log);
        assert_eq!(&parse_log(&text).unwrap(), log);
    }
}

#[cfg(not(target_arch = "wasm32"))]
mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        /// Any seeded random play, on any region and randomization level,
        /// recorded and read back, replays to the recorded final state.
        #[test]
        fn any_recorded_episode_replays_to_its_final_state(
            seed in 0u64..10_000,
            region in 0usize..3,
            level in 0usize..3,
            steps in 1u32..500,
        ) {
            let config = GridConfig {
                region: ["top-left", "right", "full"][region].to_string(),
                randomization: [Randomization::Fixed, Randomization::Victims, Randomization::All][level],
                planning: false,
                allow_swap: true,
                allow_forced_drop: true,
                ..GridConfig::default()
            };
            let (log, sim) = record(config, seed, steps);
            let report = replay(&parse_log(&to_log(&log)).unwrap()).unwrap();
            prop_assert_eq!(report.state_hash, sim.state_hash());
            prop_assert_eq!(report.score, sim.score());
            prop_assert_eq!(report.steps, sim.step_count());
        }
    }
}

/// Fed one line at a time, a replay is at every step in the state the lines
/// so far describe, and a log cut after any line replays up to the cut.
#[test]
fn a_replayer_follows_a_log_line_by_line() {
    let (log, _) = record(GridConfig::default(), 13, 600);
    let mut r = Replayer::new(&log[0]).unwrap();
    let mut steps = 0;
    for m in &log[1..] {
        r.push(m).unwrap();
        if let Data::State(s) = &m.data {
            steps += 1;
            assert_eq!(r.step(), s.step);
            assert_eq!(r.step(), steps);
        }
    }
    assert!(r.stopped());
    assert_eq!(r.lines(), log.len());
    let whole = replay(&log).unwrap();
    let report = r.finish().unwrap();
    assert_eq!(
        (report.score, report.state_hash),
        (whole.score, whole.state_hash)
    );
    // A cut log is followed up to the cut, and says it is cut at the end.
    let cut = &log[..log.len() / 2];
    let mut r = Replayer::new(&cut[0]).unwrap();
    for m in &cut[1..] {
        r.push(m).unwrap();
    }
    assert!(!r.stopped());
    let e = r.finish().unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
}

/// A log cut short (its producer died) is closed with the stop line of the
/// state its lines reach, and then replays like any other.
#[test]
fn a_cut_log_is_closed_as_interrupted_and_replays() {
    let (log, sim) = record(GridConfig::default(), 17, 400);
    let cut = &log[..log.len() - 1];
    let mut r = Replayer::new(&cut[0]).unwrap();
    for m in &cut[1..] {
        r.push(m).unwrap();
    }
    let stop = r.stop_line(StopReason::Interrupted, T0 + 99_000).unwrap();
    r.push(&stop).unwrap();
    let report = r.finish().unwrap();
    assert_eq!(report.reason, StopReason::Interrupted);
    assert_eq!(
        (report.steps, report.state_hash),
        (sim.step_count(), sim.state_hash())
    );
    let mut closed = cut.to_vec();
    closed.push(stop);
    let again = replay(&parse_log(&to_log(&closed)).unwrap()).unwrap();
    assert_eq!(again.reason, StopReason::Interrupted);
}
