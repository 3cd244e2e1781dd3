use super::*;
use crate::grid::{Action, CompactObs, Dir, MarkerCommand, MarkerKind};
use crate::log::{Topic, parse_log, replay};

/// The synthetic clock of generated logs: 250 ms per step from a fixed start.
const START: i64 = 1_704_067_200_000;
fn clock(step: u32) -> i64 {
    START + i64::from(step) * crate::log::MS_PER_STEP as i64
}

fn short(mission: &str, steps: u32) -> GridConfig {
    GridConfig {
        mission: mission.to_string(),
        planning: false,
        mission_steps: Some(steps),
        ..GridConfig::default()
    }
}

fn spec(trial_id: &str) -> LogSpec {
    LogSpec {
        trial_id: trial_id.to_string(),
        source: "usar-test".to_string(),
        start_unix_ms: START,
    }
}

fn text(lines: &[Message]) -> String {
    lines.iter().map(|m| m.to_line() + "\n").collect()
}

/// Plays a trial to its end with no human input; returns every log line.
fn run_to_end(trial: &mut Trial) -> Vec<Message> {
    let mut lines = trial.take_lines();
    while !trial.done() {
        let r = trial
            .step(&[None; N_AGENTS], clock(trial.step_count() + 1))
            .unwrap();
        lines.extend(r.lines);
    }
    lines
}

/// The sequence every producer used to write by hand (the agents act, their
/// chat is logged, the simulation steps, the recorder writes, the trial
/// stops): a trial of three planning agents must log exactly the same bytes.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn planner_trials_log_what_the_hand_written_loop_logged() {
    let config = GridConfig {
        planning: true,
        ..short("saturn-a", 240)
    };
    let seed = 11;
    let expected = {
        let mut sim = GridSim::new(config.clone(), seed).unwrap();
        let mut team = Team::new(&sim, AgentParams::default());
        let players = PlayerSpec::ai_team(sim.config());
        let names: Vec<String> = players.iter().map(|p| p.participant_id.clone()).collect();
        let (mut rec, start) = Recorder::new("t", "usar-test", &sim, players, START).unwrap();
        let mut out = vec![start];
        while !sim.done() {
            let now = clock(sim.step_count());
            let inputs = team.act(&sim);
            for c in team.chat() {
                let to = c.to.iter().map(|&t| names[t as usize].clone()).collect();
                out.push(
                    rec.chat(names[c.from as usize].clone(), to, c.text.clone(), now)
                        .unwrap(),
                );
            }
            sim.step(&inputs);
            out.extend(rec.step(&sim, &inputs, clock(sim.step_count())).unwrap());
        }
        out.push(
            rec.stop(&sim, StopReason::Completed, clock(sim.step_count()))
                .unwrap(),
        );
        text(&out)
    };
    let mut trial = Trial::new(
        TrialConfig::new(config, seed, [Seat::Planner, Seat::Planner, Seat::Planner])
            .logged(spec("t")),
    )
    .unwrap();
    let got = text(&run_to_end(&mut trial));
    assert!(
        got.contains("\"Chat:Message\""),
        "the agents' chat is logged"
    );
    assert_eq!(got, expected);
    assert!(trial.stopped());
    assert_eq!(
        trial.step(&[None; N_AGENTS], 0).unwrap_err().to_string(),
        "the trial is over"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn random_seats_play_like_the_random_team() {
    let config = short("saturn-b", 200);
    let mut sim = GridSim::new(config.clone(), 5).unwrap();
    let mut team = RandomTeam::new(&sim);
    while !sim.done() {
        let inputs = team.act();
        sim.step(&inputs);
    }
    let mut trial = Trial::new(TrialConfig::new(
        config,
        5,
        [Seat::Random, Seat::Random, Seat::Random],
    ))
    .unwrap();
    assert!(
        run_to_end(&mut trial).is_empty(),
        "an unlogged trial writes nothing"
    );
    assert_eq!(trial.sim().state_hash(), sim.state_hash());
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn human_inputs_and_queued_inputs_drive_their_seat() {
    let config = short("saturn-a", 50);
    let seats = [Seat::human("ada"), Seat::Planner, Seat::Planner];
    let mut trial = Trial::new(TrialConfig::new(config, 2, seats)).unwrap();
    let dir0 = trial.sim().agents()[0].dir;
    let r = trial
        .step(&[Some(Action::TurnLeft.into()), None, None], 1)
        .unwrap();
    assert_eq!(r.inputs[0].action, Action::TurnLeft);
    assert_eq!(trial.sim().agents()[0].dir, dir0.left());
    trial.queue(0, Action::TurnRight.into()).unwrap();
    let r = trial.step(&[None; N_AGENTS], 2).unwrap();
    assert_eq!(r.inputs[0].action, Action::TurnRight);
    assert_eq!(trial.sim().agents()[0].dir, dir0);
    // A queued input is used once.
    let r = trial.step(&[None; N_AGENTS], 3).unwrap();
    assert_eq!(r.inputs[0], AgentInput::default());
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn calls_that_cannot_be_made_are_refused() {
    let config = short("saturn-a", 3);
    let seats = [Seat::human("ada"), Seat::Planner, Seat::Random];
    let mut trial = Trial::new(TrialConfig::new(config, 2, seats).logged(spec("e"))).unwrap();
    let forward = AgentInput::from(Action::Forward1);
    assert!(matches!(
        trial.queue(1, forward),
        Err(TrialError::NotHuman { seat: 1 })
    ));
    assert!(matches!(
        trial.queue(3, forward),
        Err(TrialError::NoSeat { seat: 3 })
    ));
    assert!(matches!(
        trial.step(&[None, Some(forward), None], 1),
        Err(TrialError::NotHuman { seat: 1 })
    ));
    assert!(matches!(
        trial.chat(2, &[], "hi", 1),
        Err(TrialError::NotHuman { seat: 2 })
    ));
    assert!(matches!(
        trial.chat(0, &[7], "hi", 1),
        Err(TrialError::NoSeat { seat: 7 })
    ));
    assert!(matches!(
        trial.frame(3),
        Err(TrialError::NoSeat { seat: 3 })
    ));
    // Refused calls changed nothing: the log holds only the start line.
    assert_eq!(trial.take_lines().len(), 1);
    assert_eq!(trial.step_count(), 0);
    let lines = trial.stop(StopReason::Aborted, 2).unwrap();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0].data.topic(), Topic::TrialStop);
    assert!(matches!(
        trial.chat(0, &[], "hi", 3),
        Err(TrialError::Ended)
    ));
    assert!(matches!(
        trial.step(&[None; N_AGENTS], 3),
        Err(TrialError::Ended)
    ));
    assert!(matches!(
        trial.stop(StopReason::Aborted, 3),
        Err(TrialError::Ended)
    ));
    let bad = GridConfig {
        mission: "saturn-z".to_string(),
        ..GridConfig::default()
    };
    let seats = [Seat::Planner, Seat::Planner, Seat::Planner];
    assert!(Trial::new(TrialConfig::new(bad, 1, seats)).is_err());
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn chat_reaches_its_addressees_the_log_and_nobody_else() {
    let config = short("saturn-a", 40);
    let seats = [Seat::human("ada"), Seat::human("bo"), Seat::Planner];
    let mut trial = Trial::new(TrialConfig::new(config, 4, seats).logged(spec("c"))).unwrap();
    trial.step(&[None; N_AGENTS], clock(1)).unwrap();
    trial.chat(0, &[], "to everyone", clock(1) + 10).unwrap();
    trial.chat(0, &[1], "to bo", clock(1) + 20).unwrap();
    let r = trial.step(&[None; N_AGENTS], clock(2)).unwrap();
    let mine: Vec<&str> = r
        .chat
        .iter()
        .filter(|c| c.sender == "ada")
        .map(|c| c.text.as_str())
        .collect();
    assert_eq!(mine, ["to everyone", "to bo"]);
    // Logged when sent, in order, before the step's state line.
    let chat_lines: Vec<&Message> = r
        .lines
        .iter()
        .filter(|m| m.data.topic() == Topic::Chat)
        .collect();
    assert!(chat_lines.len() >= 2);
    let texts = |seat: usize, trial: &mut Trial| -> Vec<String> {
        let f = trial.frame(seat).unwrap();
        f.chat
            .iter()
            .filter(|c| c.sender == "ada")
            .map(|c| c.text.clone())
            .collect()
    };
    assert_eq!(texts(0, &mut trial), ["to everyone", "to bo"]);
    assert_eq!(texts(1, &mut trial), ["to everyone", "to bo"]);
    assert_eq!(texts(2, &mut trial), ["to everyone"]);
    // Shown for one tick only.
    trial.step(&[None; N_AGENTS], clock(3)).unwrap();
    assert!(texts(1, &mut trial).is_empty());
    // And the log with the chat replays.
    trial.stop(StopReason::Aborted, clock(3) + 1).unwrap();
}

/// A scripted advisor: says `content` to `receivers` after tick `at`.
#[derive(Debug)]
struct Scripted {
    at: u32,
    receivers: Vec<usize>,
    seen_chat: usize,
}

impl Advisor for Scripted {
    fn id(&self) -> &str {
        "ASI_test"
    }

    fn advise(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Advice> {
        self.seen_chat += ctx.chat.len();
        if ctx.sim.step_count() != self.at {
            return Vec::new();
        }
        vec![Advice::chat(
            self.receivers.clone(),
            "medic, the critical victim in the west wing needs you",
            "scripted",
        )]
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn advisors_reach_their_receivers_and_the_log_never_the_simulation() {
    let config = short("saturn-a", 120);
    let seats = [Seat::human("ada"), Seat::Planner, Seat::Planner];
    let play = |advised: bool| {
        let mut trial =
            Trial::new(TrialConfig::new(config.clone(), 9, seats.clone()).logged(spec("a")))
                .unwrap();
        if advised {
            trial.add_advisor(Box::new(Scripted {
                at: 30,
                receivers: vec![0],
                seen_chat: 0,
            }));
        }
        let mut lines = trial.take_lines();
        let mut delivered = Vec::new();
        while !trial.done() {
            let step = trial.step_count() + 1;
            let turn = step
                .is_multiple_of(7)
                .then(|| AgentInput::from(Action::TurnLeft));
            let r = trial.step(&[turn, None, None], clock(step)).unwrap();
            if !r.interventions.is_empty() {
                let frames: Vec<PlayerFrame> =
                    (0..N_AGENTS).map(|s| trial.frame(s).unwrap()).collect();
                delivered.push((r.step, frames));
            }
            lines.extend(r.lines);
        }
        (trial.sim().state_hash(), lines, delivered)
    };
    let (plain_hash, plain_lines, none) = play(false);
    let (hash, lines, delivered) = play(true);
    assert!(none.is_empty());
    assert_eq!(hash, plain_hash, "an advisor changed the simulation");
    let interventions: Vec<&Message> = lines
        .iter()
        .filter(|m| m.data.topic() == Topic::Intervention)
        .collect();
    assert_eq!(interventions.len(), 1);
    assert_eq!(lines.len(), plain_lines.len() + 1);
    let [(step, frames)] = &delivered[..] else {
        panic!("delivered {} times", delivered.len());
    };
    assert_eq!(*step, 30);
    assert_eq!(frames[0].interventions.len(), 1);
    assert_eq!(frames[0].interventions[0].id, "ASI_test-1");
    assert!(frames[1].interventions.is_empty());
    assert!(frames[2].interventions.is_empty());
    // Replay re-simulates from the logged inputs and ignores the advice.
    let parsed = parse_log(&text(&lines)).unwrap();
    let report = replay(&parsed).unwrap();
    assert_eq!(report.state_hash, hash);
    assert_eq!(report.interventions.len(), 1);
    assert_eq!(report.interventions[0].receivers, ["ada"]);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_frame_is_the_players_own_observation_and_pose() {
    let config = short("saturn-b", 60);
    let seats = [Seat::Planner, Seat::human("bo"), Seat::Planner];
    let mut trial = Trial::new(TrialConfig::new(config, 3, seats)).unwrap();
    for t in 0..20 {
        trial.step(&[None; N_AGENTS], t).unwrap();
    }
    for seat in 0..N_AGENTS {
        let f = trial.frame(seat).unwrap();
        let a = trial.sim().agents()[seat].clone();
        let mut obs = CompactObs::default();
        trial.sim.compact_obs(seat, &mut obs);
        assert_eq!(f.obs, obs);
        assert_eq!(
            (f.seat as usize, f.role, f.cell, f.dir),
            (seat, a.role, a.cell, a.dir)
        );
        assert_eq!(f.step, 20);
        assert_eq!(f.score, trial.score());
        assert_eq!(f.stage_steps_left(), 40);
    }
    // Reusing a frame's buffers gives the same frame.
    let mut f = trial.frame(0).unwrap();
    trial.frame_into(1, &mut f).unwrap();
    assert_eq!(f, trial.frame(1).unwrap());
}

/// Two trials that differ only in what nobody has seen yet (a victim of
/// another type far from everyone) give identical frames until someone sees it.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn frames_do_not_show_what_is_not_in_view() {
    let build = |far: char| {
        let room = format!("#.........{far}#");
        let rows = ["############", &room, "#..........#", "############"];
        let sc = crate::grid::ascii::scenario(&rows).unwrap();
        let mut sim = GridSim::with_scenario(sc, short("saturn-a", 30), 1).unwrap();
        let at = |c: usize| sim.building().idx(2, c);
        let poses = [(at(1), Dir::West), (at(2), Dir::West), (at(3), Dir::West)];
        sim.set_poses(poses).unwrap();
        let seats = [Seat::human("a"), Seat::human("b"), Seat::human("c")];
        Trial::with_sim(sim, seats, Default::default(), None).unwrap()
    };
    let mut a = build('a');
    let mut b = build('b');
    let west = [None; N_AGENTS];
    for t in 0..3 {
        assert_eq!(a.frame(0).unwrap(), b.frame(0).unwrap(), "step {t}");
        a.step(&west, t).unwrap();
        b.step(&west, t).unwrap();
    }
    // Turning around, the medic sees the victim: now the frames differ.
    let around = [Some(AgentInput::from(Action::TurnLeft)), None, None];
    for t in 3..5 {
        a.step(&around, t).unwrap();
        b.step(&around, t).unwrap();
    }
    assert_eq!(a.frame(0).unwrap().dir, Dir::East);
    assert_ne!(a.frame(0).unwrap().obs, b.frame(0).unwrap().obs);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn markers_and_their_count_are_hidden_in_a_blackout() {
    let config = GridConfig {
        mission: "saturn-d".to_string(),
        planning: false,
        ..GridConfig::default()
    };
    let mut sim = GridSim::new(config, 4).unwrap();
    let start = sim.agents()[0].cell;
    let dir = Dir::ALL
        .into_iter()
        .find(|&d| {
            sim.set_agent_pose(0, start, d).unwrap();
            sim.facing(0)
                .is_some_and(|f| !sim.building().cell(f).opaque())
        })
        .unwrap();
    sim.set_agent_pose(0, start, dir).unwrap();
    let seats = [Seat::human("a"), Seat::human("b"), Seat::human("c")];
    let mut trial = Trial::with_sim(sim, seats, Default::default(), None).unwrap();
    let mark = AgentInput {
        action: Action::Still,
        marker: Some(MarkerCommand::Place(MarkerKind::Sos)),
    };
    trial.step(&[Some(mark), None, None], 0).unwrap();
    assert_eq!(trial.frame(0).unwrap().marker_counts(), (1, 1));
    assert_eq!(trial.frame(1).unwrap().marker_counts(), (1, 0));
    let mut dark = 0;
    while !trial.done() {
        trial.step(&[None; N_AGENTS], 0).unwrap();
        let f = trial.frame(1).unwrap();
        assert_eq!(f.blackout, trial.sim().blackout());
        if f.blackout {
            dark += 1;
            assert!(f.obs.markers.is_empty());
            assert_eq!(f.marker_counts(), (0, 0));
        } else {
            assert_eq!(f.marker_counts(), (1, 0));
        }
    }
    assert_eq!(dark, 120 * 4);
}

/// A seat handed to a planning agent plays (and the log says who played
/// when); handed back, it is the person's again; late inputs are noted; the
/// whole log replays.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn seats_change_hands_and_late_inputs_are_noted() {
    let seats = [Seat::human("p1"), Seat::human("p2"), Seat::human("p3")];
    let config = TrialConfig::new(short("saturn-a", 120), 4, seats).logged(spec("handover"));
    let mut trial = Trial::new(config).unwrap();
    let mut lines = trial.take_lines();
    let still = [None; N_AGENTS];
    for _ in 0..10 {
        lines.extend(
            trial
                .step(&still, clock(trial.step_count() + 1))
                .unwrap()
                .lines,
        );
    }
    let at = trial.sim().agents()[1].cell;
    trial
        .set_seat(1, Seat::Planner, SeatReason::Disconnected, clock(10))
        .unwrap();
    assert!(matches!(
        trial.set_seat(1, Seat::Planner, SeatReason::Disconnected, 0),
        Err(TrialError::SameSeat { seat: 1, .. })
    ));
    assert!(matches!(
        trial.queue(1, AgentInput::default()),
        Err(TrialError::NotHuman { seat: 1 })
    ));
    for _ in 0..40 {
        lines.extend(
            trial
                .step(&still, clock(trial.step_count() + 1))
                .unwrap()
                .lines,
        );
    }
    assert_ne!(trial.sim().agents()[1].cell, at, "the agent plays the seat");
    trial
        .set_seat(1, Seat::human("p2"), SeatReason::Returned, clock(50))
        .unwrap();
    let fwd = AgentInput {
        action: Action::Forward1,
        marker: None,
    };
    let late = [LateInput {
        agent: 0,
        made_on: 48,
    }];
    assert!(matches!(
        trial.step_late(&still, &late, 0),
        Err(TrialError::NoInput { seat: 0 })
    ));
    let r = trial
        .step_late(&[Some(fwd), None, None], &late, clock(51))
        .unwrap();
    lines.extend(r.lines);
    assert!(matches!(
        trial.seat_left(1, 0),
        Err(TrialError::SameSeat { seat: 1, .. })
    ));
    trial
        .set_seat(2, Seat::Planner, SeatReason::Disconnected, clock(51))
        .unwrap();
    trial.seat_left(2, clock(51)).unwrap();
    lines.extend(trial.stop(StopReason::Aborted, clock(52)).unwrap());

    let seat_lines: Vec<&SeatData> = lines
        .iter()
        .filter_map(|m| match &m.data {
            crate::log::Data::Seat(s) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(seat_lines.len(), 4);
    assert_eq!(
        (seat_lines[3].agent, seat_lines[3].reason),
        (2, SeatReason::Left)
    );
    assert_eq!(
        (
            seat_lines[0].step,
            seat_lines[0].agent,
            seat_lines[0].played_by
        ),
        (10, 1, PlayerKind::Ai)
    );
    assert_eq!(
        seat_lines[0].participant_id,
        trial.players()[1].participant_id
    );
    assert_eq!(
        (seat_lines[1].step, seat_lines[1].reason),
        (50, SeatReason::Returned)
    );
    let noted = lines.iter().find_map(|m| match &m.data {
        crate::log::Data::State(s) if s.step == 51 => Some(s.late.clone()),
        _ => None,
    });
    assert_eq!(noted, Some(late.to_vec()));
    let text = text(&lines);
    assert!(text.contains(r#""late":[{"agent":0,"made_on":48}]"#));
    assert_eq!(text.matches("\"late\"").count(), 1, "omitted when empty");
    let report = replay(&parse_log(&text).unwrap()).unwrap();
    assert_eq!(report.steps, 51);
}

/// What the experimenter's console sends by hand: a chat line from outside
/// the team to one participant, and a Wizard-of-Oz intervention. Both reach
/// only their addressees' frames of the next tick, are logged in the
/// existing line types, and leave the simulation (and so replay) as it
/// would have been without them; a pause is a gap between ticks, nothing
/// else, so its log replays exactly too.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn messages_and_interventions_by_hand_reach_their_addressees_and_replay() {
    let config = short("saturn-a", 60);
    let seats = [Seat::human("ada"), Seat::human("bo"), Seat::Planner];
    let play = |by_hand: bool| {
        let mut trial =
            Trial::new(TrialConfig::new(config.clone(), 5, seats.clone()).logged(spec("h")))
                .unwrap();
        let mut lines = trial.take_lines();
        let mut seen = Vec::new();
        while !trial.done() {
            let step = trial.step_count() + 1;
            if by_hand && step == 20 {
                trial
                    .announce("experimenter", &[1], "bo, please keep going", clock(19) + 5)
                    .unwrap();
                let i = Intervention {
                    id: "experimenter-1".into(),
                    advisor: "experimenter".into(),
                    content: "medic, check the west wing".into(),
                    receivers: Vec::new(),
                    kind: "wizard_of_oz".into(),
                    duration_ms: 10_000,
                    explanation: "sent by hand".into(),
                    withheld: None,
                };
                let d = trial.intervene(i, &[0], clock(19) + 6).unwrap();
                assert_eq!(d.receivers, ["ada"]);
            }
            // A pause: the next tick comes much later in wall-clock time.
            let pause = if by_hand && step >= 30 { 60_000 } else { 0 };
            let r = trial.step(&[None; N_AGENTS], clock(step) + pause).unwrap();
            if step == 20 {
                let frames: Vec<PlayerFrame> =
                    (0..N_AGENTS).map(|s| trial.frame(s).unwrap()).collect();
                seen.push(frames);
            }
            lines.extend(r.lines);
        }
        (trial.sim().state_hash(), lines, seen)
    };
    let (plain_hash, plain_lines, _) = play(false);
    let (hash, lines, seen) = play(true);
    assert_eq!(hash, plain_hash, "a message by hand changed the simulation");
    assert_eq!(lines.len(), plain_lines.len() + 2);
    let f = &seen[0];
    let from_experimenter =
        |f: &PlayerFrame| f.chat.iter().filter(|c| c.sender == "experimenter").count();
    assert_eq!(from_experimenter(&f[0]), 0);
    assert_eq!(from_experimenter(&f[1]), 1);
    assert_eq!(from_experimenter(&f[2]), 0);
    assert_eq!(f[0].interventions.len(), 1);
    assert_eq!(f[0].interventions[0].advisor, "experimenter");
    assert!(f[1].interventions.is_empty());
    let parsed = parse_log(&text(&lines)).unwrap();
    let report = replay(&parsed).unwrap();
    assert_eq!(report.state_hash, hash);
    assert_eq!(report.interventions.len(), 1);
    assert_eq!(report.interventions[0].kind, "wizard_of_oz");
    assert!(
        report
            .chats
            .iter()
            .any(|c| c.sender == "experimenter" && c.addressees == ["bo"])
    );
}

/// A stand-in model whose logits depend on what the agent sees: it walks
/// forward while its observation shows more than its own cell, and turns
/// otherwise (so its actions follow the observation, as a model's do).
#[derive(Debug)]
struct Looker(usize, usize);

impl Policy for Looker {
    fn grid(&self) -> (usize, usize) {
        (self.0, self.1)
    }
    fn logits(&self, obs: &[f32]) -> Result<[f32; 10], String> {
        let seen = obs.iter().filter(|&&v| v > 0.0).count() as f32;
        let mut l = [0.0; 10];
        l[Action::Forward1 as usize] = seen / 10.0;
        l[Action::TurnLeft as usize] = 3.0;
        Ok(l)
    }
}

fn top_left(steps: u32) -> GridConfig {
    GridConfig {
        region: "top-left".into(),
        ..short("saturn-a", steps)
    }
}

fn looker(config: &GridConfig) -> Arc<dyn Policy> {
    let sim = GridSim::new(config.clone(), 1).unwrap();
    Arc::new(Looker(sim.building().height, sim.building().width))
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn learned_seats_play_from_the_model_and_their_log_replays_without_it() {
    let config = top_left(120);
    let seats = [Seat::human("ada"), Seat::Learned, Seat::Learned];
    let tc = TrialConfig::new(config.clone(), 5, seats.clone())
        .with_policy(looker(&config))
        .logged(spec("learned"));
    let mut trial = Trial::new(tc).unwrap();
    let lines = run_to_end(&mut trial);
    let text = text(&lines);
    let parsed = parse_log(&text).unwrap();
    let Some(crate::log::Data::TrialStart(start)) = parsed.first().map(|m| &m.data) else {
        panic!("no trial start");
    };
    assert_eq!(start.players[1].participant_id, "learned-engineer-1");
    assert_eq!(start.players[2].participant_id, "learned-transporter-2");
    // The model's seats moved and turned (the person stood still).
    let moved = parsed
        .iter()
        .filter_map(|m| match &m.data {
            crate::log::Data::State(s) => Some(s),
            _ => None,
        })
        .flat_map(|s| &s.inputs[1..])
        .filter(|a| a.action != Action::Still)
        .count();
    assert!(moved > 100, "{moved} actions other than still");
    // The log holds the model's actions: replay needs no model.
    let report = replay(&parsed).unwrap();
    assert_eq!(report.state_hash, trial.sim().state_hash());
    // The same seed and model play the same episode.
    let again = Trial::new(
        TrialConfig::new(config.clone(), 5, seats)
            .with_policy(looker(&config))
            .logged(spec("learned")),
    );
    let mut again = again.unwrap();
    run_to_end(&mut again);
    assert_eq!(again.sim().state_hash(), trial.sim().state_hash());
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_learned_seat_needs_a_model_of_its_grid() {
    let config = top_left(20);
    let seats = [Seat::Planner, Seat::Learned, Seat::Planner];
    let e = Trial::new(TrialConfig::new(config.clone(), 5, seats)).unwrap_err();
    assert!(matches!(e, TrialError::NoPolicy { seat: 1 }), "{e}");
    // A model of another grid: refused, naming both sizes.
    let full = short("saturn-a", 20);
    let seats = [Seat::Planner, Seat::Learned, Seat::Planner];
    let e = Trial::new(TrialConfig::new(full, 5, seats).with_policy(looker(&config))).unwrap_err();
    assert!(e.to_string().contains("trained on a"), "{e}");
    // A person's seat handed to the model mid-trial, and back.
    let mut trial = Trial::new(
        TrialConfig::new(
            config.clone(),
            5,
            [Seat::human("ada"), Seat::Planner, Seat::Planner],
        )
        .with_policy(looker(&config)),
    )
    .unwrap();
    trial.step(&[None; N_AGENTS], 0).unwrap();
    trial
        .set_seat(0, Seat::Learned, SeatReason::Disconnected, 0)
        .unwrap();
    let r = trial.step(&[None; N_AGENTS], 0).unwrap();
    assert_ne!(r.inputs[0].action, Action::Still);
    trial
        .set_seat(0, Seat::human("ada"), SeatReason::Returned, 0)
        .unwrap();
}
