//! The server in-process, driven by protocol clients over loopback.

use std::net::SocketAddr;
use std::time::Duration;
use usar_core::grid::{Action, AgentInput, MarkerCommand, MarkerKind, N_AGENTS};
use usar_core::log::{
    Data, Message, PlayerKind, Replayer, SeatReason, StopReason, parse_log, replay,
};
use usar_core::protocol::{ClientMsg, ErrorCode, PROTOCOL_VERSION, ServerMsg, TeamOptions};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;
use usar_server::client::{Client, Follower};
use usar_server::{AdvisorSource, Config, Running, start};

async fn server(grace: Duration) -> (Running, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
    config.grace = grace;
    config.linger = Duration::from_secs(5);
    (start(config).await.unwrap(), dir)
}

fn short(steps: u32, speed: u32) -> TeamOptions {
    TeamOptions {
        mission: Some("saturn-a".into()),
        seed: Some(11),
        speed: Some(speed),
        planning: Some(false),
        mission_steps: Some(steps),
        ..TeamOptions::default()
    }
}

/// Joins `team` in `role`; returns the client and its resume token.
async fn join(addr: SocketAddr, team: &str, role: Role, o: &TeamOptions) -> (Client, String) {
    let mut c = Client::connect(addr).await.unwrap();
    c.hello(team, Some(role), role.name(), None, Some(o.clone()))
        .await
        .unwrap();
    let token = c
        .until(|m| match m {
            ServerMsg::Welcome {
                resume, role: r, ..
            } => {
                assert_eq!(*r, role);
                Some(resume.clone())
            }
            ServerMsg::Error { message, .. } => panic!("refused: {message}"),
            _ => None,
        })
        .await
        .unwrap();
    (c, token)
}

fn error_code(m: &ServerMsg) -> Option<ErrorCode> {
    match m {
        ServerMsg::Error { code, .. } => Some(*code),
        _ => None,
    }
}

fn forward() -> AgentInput {
    AgentInput {
        action: Action::Forward1,
        marker: None,
    }
}

/// Plays until the end: answers every frame with `input(frame)`; returns
/// every message received, the final score and the frames rebuilt.
async fn play_out(
    c: &mut Client,
    mut input: impl FnMut(&PlayerFrame) -> Option<ClientMsg>,
) -> (Vec<ServerMsg>, u32, Vec<PlayerFrame>) {
    let mut all = Vec::new();
    let mut f = Follower::default();
    let mut frames = Vec::new();
    loop {
        let m = c
            .recv_within(Duration::from_secs(20))
            .await
            .unwrap()
            .expect("the server closed before the end");
        let is_frame = f.take(&m).unwrap();
        all.push(m.clone());
        if let ServerMsg::Ended { score, .. } = m {
            return (all, score, frames);
        }
        if is_frame {
            let frame = f.frame.clone().unwrap();
            if let Some(msg) = input(&frame) {
                c.send(&msg).await.unwrap();
            }
            frames.push(frame);
        }
    }
}

/// Three people play a short mission: each gets only their own frames
/// (whole, then deltas), the log names all three and replays to the score
/// they were told.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_people_play_and_each_sees_only_their_frames() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    let o = short(120, 20);
    let mut people = Vec::new();
    for role in Role::ALL {
        people.push(join(srv.addr, "T1", role, &o).await.0);
    }
    let mut tasks = Vec::new();
    for (seat, mut c) in people.into_iter().enumerate() {
        tasks.push(tokio::spawn(async move {
            let mut sent_chat = false;
            let (all, score, frames) = play_out(&mut c, |f| {
                if seat == 0 && f.step == 10 && !sent_chat {
                    sent_chat = true;
                    return Some(ClientMsg::Chat {
                        text: "<b>medic here</b>".into(),
                        to: vec![],
                    });
                }
                // The engineer marks rubble in front of it (turning until
                // the cell in front can hold a marker).
                if seat == 1 && f.step >= 12 && f.marker_counts().1 == 0 {
                    return Some(ClientMsg::Input {
                        tick: f.step,
                        input: AgentInput {
                            action: Action::TurnLeft,
                            marker: Some(MarkerCommand::Place(MarkerKind::Rubble)),
                        },
                    });
                }
                Some(ClientMsg::Input {
                    tick: f.step,
                    input: forward(),
                })
            })
            .await;
            (seat, all, score, frames)
        }));
    }
    let mut results = Vec::new();
    for t in tasks {
        results.push(t.await.unwrap());
    }
    let id = srv.sessions().first().map(|s| s.session.clone());
    let id = id.unwrap_or_else(|| panic!("the session lingers after the end"));
    let text = std::fs::read_to_string(srv.log_path(&id)).unwrap();
    let log = parse_log(&text).unwrap();
    let report = replay(&log).unwrap();
    let Data::TrialStart(start) = &log[0].data else {
        panic!("the first line is the start")
    };
    assert!(start.players.iter().all(|p| p.kind == PlayerKind::Human));
    // Re-simulate, and check every frame each person was sent against what
    // their seat saw at that step.
    let mut r = Replayer::new(&log[0]).unwrap();
    let mut obs = [(); N_AGENTS].map(|_| Vec::new());
    let mut sim0 = r.sim().clone();
    for (i, o) in obs.iter_mut().enumerate() {
        let mut c = Default::default();
        sim0.compact_obs(i, &mut c);
        o.push((0, sim0.agents()[i].cell, c));
    }
    for m in &log[1..] {
        r.push(m).unwrap();
        if let Data::State(s) = &m.data {
            let mut sim = r.sim().clone();
            for (i, o) in obs.iter_mut().enumerate() {
                let mut c = Default::default();
                sim.compact_obs(i, &mut c);
                o.push((s.step, sim.agents()[i].cell, c));
            }
        }
    }
    for (seat, all, score, frames) in &results {
        assert_eq!(
            *score, report.score,
            "seat {seat} was told the replayed score"
        );
        assert!(frames.len() >= 120, "seat {seat}: {} frames", frames.len());
        let mut whole = 0;
        for m in all {
            match m {
                ServerMsg::Frame { .. } => whole += 1,
                ServerMsg::Delta { .. }
                | ServerMsg::Lobby { .. }
                | ServerMsg::Welcome { .. }
                | ServerMsg::Ended { .. } => {}
                other => panic!("seat {seat} was sent {other:?}"),
            }
        }
        assert_eq!(whole, 1, "one whole frame, then deltas");
        for f in frames {
            assert_eq!(usize::from(f.seat), *seat);
            let (step, cell, o) = &obs[*seat][f.step as usize];
            assert_eq!((f.step, f.cell), (*step, *cell), "seat {seat}");
            assert_eq!(
                &f.obs, o,
                "seat {seat} step {}: frame = own observation",
                f.step
            );
        }
        // The medic's chat reached everyone as text.
        assert!(
            frames
                .iter()
                .any(|f| f.chat.iter().any(|c| c.text == "<b>medic here</b>")),
            "seat {seat} saw the chat"
        );
        // The engineer's marker is on everyone's map.
        assert!(
            frames
                .last()
                .unwrap()
                .obs
                .markers
                .iter()
                .any(|&(_, code)| code >> 4 == 2),
            "seat {seat} sees the engineer's marker"
        );
    }
    srv.abort();
}

/// Refusals: a fourth person, a second hello, a wrong token, a second tab
/// on one seat, another protocol version, bad and oversized messages,
/// flooding; the team's mission goes on through all of it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_clients_are_refused_and_the_mission_goes_on() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    // Real time: the medic reads nothing until the end of the test, and
    // its outbox holds eight seconds of frames.
    let o = short(400, 1);
    let (mut medic, token) = join(srv.addr, "T2", Role::Medic, &o).await;
    let (mut eng, _) = join(srv.addr, "T2", Role::Engineer, &o).await;

    // The medic's seat is taken, and its token is in use.
    let mut c = Client::connect(srv.addr).await.unwrap();
    c.hello("T2", Some(Role::Medic), "x", None, None)
        .await
        .unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::RoleTaken);
    c.hello("T2", None, "x", Some(token.clone()), None)
        .await
        .unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::RoleTaken);
    c.hello("T2", None, "x", Some("nope".into()), None)
        .await
        .unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::BadResume);
    // Before a hello, nothing acts.
    c.send(&ClientMsg::Start).await.unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::NotJoined);
    // Bad team codes and options are refused with a reason.
    c.hello("../etc", None, "x", None, None).await.unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::UnknownTeam);
    let mut bad = short(10, 4);
    bad.mission = Some("saturn-z".into());
    c.hello("T3", None, "x", None, Some(bad)).await.unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::BadMessage);

    // The transporter joins: three people, the mission starts.
    let (mut tr, _) = join(srv.addr, "T2", Role::Transporter, &o).await;
    let mut fourth = Client::connect(srv.addr).await.unwrap();
    fourth.hello("T2", None, "late", None, None).await.unwrap();
    let full = fourth.until(|m| match m {
        ServerMsg::Error { code, message } => Some((*code, message.clone())),
        _ => None,
    });
    let (code, message) = full.await.unwrap();
    assert_eq!(code, ErrorCode::TeamFull);
    assert!(message.contains("started"), "{message}");

    // A second hello on a seated connection.
    eng.hello("T2", None, "again", None, None).await.unwrap();
    assert_eq!(eng.until(error_code).await.unwrap(), ErrorCode::BadMessage);
    // Malformed, binary, oversized, from the future.
    eng.send_text("{not json").await.unwrap();
    assert_eq!(eng.until(error_code).await.unwrap(), ErrorCode::BadMessage);
    eng.send_binary(vec![1, 2, 3]).await.unwrap();
    assert_eq!(eng.until(error_code).await.unwrap(), ErrorCode::BadMessage);
    let big = format!(r#"{{"type":"chat","text":"{}"}}"#, "x".repeat(100_000));
    eng.send_text(&big).await.unwrap();
    assert_eq!(eng.until(error_code).await.unwrap(), ErrorCode::TooLarge);
    let future = ClientMsg::Input {
        tick: 10_000,
        input: forward(),
    };
    eng.send(&future).await.unwrap();
    assert_eq!(eng.until(error_code).await.unwrap(), ErrorCode::BadMessage);

    // Flooding: the transporter sends far faster than a person can. Enough
    // messages that even a slow, loaded test machine outruns the bucket's
    // refill (sending stops at the first failure, when the server closes).
    for _ in 0..2000 {
        if tr
            .send(&ClientMsg::Ping {
                nonce: 1,
                client_ms: 0,
            })
            .await
            .is_err()
        {
            break;
        }
    }
    let flooded = tr
        .until(|m| (error_code(m) == Some(ErrorCode::Flooding)).then_some(()))
        .await;
    assert!(flooded.is_ok());

    // Another protocol version is told so, and closed.
    let mut old = Client::connect(srv.addr).await.unwrap();
    old.send_text(r#"{"type":"hello","protocol":1,"team":"T2","name":"x"}"#)
        .await
        .unwrap();
    match old.recv().await.unwrap() {
        Some(ServerMsg::Error { code, message }) => {
            assert_eq!(code, ErrorCode::VersionMismatch);
            assert!(message.contains(&PROTOCOL_VERSION.to_string()), "{message}");
        }
        other => panic!("{other:?}"),
    }
    assert!(
        old.recv().await.unwrap().is_none(),
        "closed after a mismatch"
    );

    // Through all of it the mission ticked for the medic.
    let mut f = Follower::default();
    let mut steps = Vec::new();
    while steps.len() < 8 {
        let m = medic
            .recv_within(Duration::from_secs(5))
            .await
            .unwrap()
            .unwrap();
        if f.take(&m).unwrap() {
            steps.push(f.frame.as_ref().unwrap().step);
        }
    }
    assert!(steps.windows(2).all(|w| w[1] == w[0] + 1), "{steps:?}");
    srv.abort();
}

/// A person who drops out keeps their seat while a planning agent plays it,
/// and takes it back with their token: what they had seen, then a whole
/// frame. After the grace period the agent keeps it. The log says all of it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dropped_seat_is_played_by_an_ai_and_taken_back() {
    let (srv, _dir) = server(Duration::from_secs(2)).await;
    let o = short(2000, 8);
    let (mut medic, _) = join(srv.addr, "T4", Role::Medic, &o).await;
    let (mut eng, eng_token) = join(srv.addr, "T4", Role::Engineer, &o).await;
    let (tr, tr_token) = join(srv.addr, "T4", Role::Transporter, &o).await;
    // The engineer looks around for twenty steps.
    let mut f = Follower::default();
    let mut seen = std::collections::BTreeSet::new();
    while f.frame.as_ref().is_none_or(|f| f.step < 20) {
        let m = eng.recv().await.unwrap().unwrap();
        if f.take(&m).unwrap() {
            let frame = f.frame.as_ref().unwrap();
            seen.extend(frame.obs.cells.iter().copied());
            let turn = AgentInput {
                action: Action::TurnLeft,
                marker: None,
            };
            eng.send(&ClientMsg::Input {
                tick: frame.step,
                input: turn,
            })
            .await
            .unwrap();
        }
    }
    eng.close().await;
    tr.close().await;
    // The medic's lobby shows the engineer's seat played by an AI.
    medic
        .until(|m| match m {
            ServerMsg::Lobby { seats } if seats[1].ai && !seats[1].connected => Some(()),
            _ => None,
        })
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    // Back within the grace period.
    let mut eng = Client::connect(srv.addr).await.unwrap();
    eng.hello("T4", None, "engineer", Some(eng_token), None)
        .await
        .unwrap();
    let mut recalled = std::collections::BTreeSet::new();
    let mut back = Follower::default();
    loop {
        let m = eng
            .recv_within(Duration::from_secs(5))
            .await
            .unwrap()
            .unwrap();
        match &m {
            ServerMsg::Recall { cells } => recalled.extend(cells.iter().map(|&(c, _)| c)),
            ServerMsg::Frame { frame } => {
                assert_eq!(frame.seat, 1);
                back.take(&m).unwrap();
                break;
            }
            ServerMsg::Delta { .. } => panic!("a delta before the whole frame"),
            ServerMsg::Error { message, .. } => panic!("{message}"),
            _ => {}
        }
    }
    assert!(seen.len() > 20, "{} cells seen", seen.len());
    assert!(
        recalled.is_superset(&seen),
        "the engineer gets back what they had seen ({} of {} cells)",
        recalled.len(),
        seen.len()
    );
    for _ in 0..5 {
        let m = eng
            .recv_within(Duration::from_secs(5))
            .await
            .unwrap()
            .unwrap();
        back.take(&m).unwrap();
    }
    // The transporter stays away past the grace period.
    tokio::time::sleep(Duration::from_secs(3)).await;
    let mut tr = Client::connect(srv.addr).await.unwrap();
    tr.hello("T4", None, "transporter", Some(tr_token), None)
        .await
        .unwrap();
    assert_eq!(tr.until(error_code).await.unwrap(), ErrorCode::BadResume);

    let id = srv.sessions()[0].session.clone();
    let log = parse_log(&std::fs::read_to_string(srv.log_path(&id)).unwrap()).unwrap();
    let seat_lines: Vec<(u8, PlayerKind, SeatReason)> = log
        .iter()
        .filter_map(|m| match &m.data {
            Data::Seat(s) => Some((s.agent, s.played_by, s.reason)),
            _ => None,
        })
        .collect();
    assert!(seat_lines.contains(&(1, PlayerKind::Ai, SeatReason::Disconnected)));
    assert!(seat_lines.contains(&(1, PlayerKind::Human, SeatReason::Returned)));
    assert!(seat_lines.contains(&(2, PlayerKind::Ai, SeatReason::Disconnected)));
    assert!(seat_lines.contains(&(2, PlayerKind::Ai, SeatReason::Left)));
    // Every line so far replays.
    let mut r = Replayer::new(&log[0]).unwrap();
    for m in &log[1..] {
        r.push(m).unwrap();
    }
    srv.abort();
}

/// A medic alone (AI teammates) plays a mission of `steps` at speed 8 to
/// step `until`, and a spectator starts watching; returns both and the
/// session id.
async fn medic_watched(
    srv: &Running,
    team: &str,
    steps: u32,
    until: u32,
) -> (Client, Client, String) {
    let (mut medic, _) = join(srv.addr, team, Role::Medic, &short(steps, 8)).await;
    medic.send(&ClientMsg::Start).await.unwrap();
    medic
        .until(|m| matches!(m, ServerMsg::Delta { delta } if delta.step >= until).then_some(()))
        .await
        .unwrap();
    let id = srv.sessions()[0].session.clone();
    let mut watcher = Client::connect(srv.addr).await.unwrap();
    watcher
        .send(&ClientMsg::Watch {
            protocol: PROTOCOL_VERSION,
            session: id.clone(),
        })
        .await
        .unwrap();
    (medic, watcher, id)
}

/// When everyone has left mid-mission the session ends as aborted: its
/// spectators are told so, and nothing ticks after it (a tick after the end
/// used to break the session with an error instead).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_everyone_left_ends_as_aborted() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    let (mut medic, mut watcher, id) = medic_watched(&srv, "T10", 2000, 10).await;
    medic.send(&ClientMsg::Leave).await.unwrap();
    let reason = watcher
        .until(|m| match m {
            ServerMsg::Ended { reason, .. } => Some(*reason),
            ServerMsg::Error { message, .. } => {
                panic!("the spectator was sent an error: {message}")
            }
            _ => None,
        })
        .await
        .unwrap();
    assert_eq!(reason, StopReason::Aborted);
    // A second of ticks would have come by now: nothing but silence.
    match watcher.recv_within(Duration::from_secs(1)).await {
        Err(_) | Ok(None) => {}
        Ok(Some(m)) => panic!("after the end the spectator was sent {m:?}"),
    }
    let log = parse_log(&std::fs::read_to_string(srv.log_path(&id)).unwrap()).unwrap();
    let mut r = Replayer::new(&log[0]).unwrap();
    for m in &log[1..] {
        r.push(m).unwrap();
    }
    assert!(r.stopped());
    srv.abort();
}

/// An input made on an earlier frame than the last is applied at the next
/// tick and logged as late.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn late_inputs_are_logged_as_late() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    let o = short(60, 4);
    let (mut medic, _) = join(srv.addr, "T5", Role::Medic, &o).await;
    medic.send(&ClientMsg::Start).await.unwrap();
    let mut f = Follower::default();
    let mut sent = None;
    loop {
        let m = medic
            .recv_within(Duration::from_secs(5))
            .await
            .unwrap()
            .unwrap();
        if matches!(m, ServerMsg::Ended { .. }) {
            break;
        }
        if f.take(&m).unwrap() {
            let step = f.frame.as_ref().unwrap().step;
            if step == 10 {
                medic
                    .send(&ClientMsg::Input {
                        tick: 7,
                        input: forward(),
                    })
                    .await
                    .unwrap();
                sent = Some(step);
            }
        }
    }
    assert_eq!(sent, Some(10));
    let id = srv.sessions()[0].session.clone();
    let log = parse_log(&std::fs::read_to_string(srv.log_path(&id)).unwrap()).unwrap();
    let late: Vec<_> = log
        .iter()
        .filter_map(|m| match &m.data {
            Data::State(s) if !s.late.is_empty() => Some((s.step, s.late.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(late.len(), 1, "{late:?}");
    assert_eq!((late[0].1[0].agent, late[0].1[0].made_on), (0, 7));
    assert!(late[0].0 >= 11);
    replay(&log).unwrap();
    srv.abort();
}

/// A spectator gets the session's log from its start and then as it is
/// written, and re-simulates the live trial from it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spectator_follows_the_log_and_cannot_act() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    let (_medic, mut watcher, _) = medic_watched(&srv, "T6", 80, 20).await;
    let mut replayer: Option<Replayer> = None;
    let end_score = loop {
        match watcher
            .recv_within(Duration::from_secs(10))
            .await
            .unwrap()
            .unwrap()
        {
            ServerMsg::Log { lines } => {
                for l in &lines {
                    match replayer.as_mut() {
                        None => replayer = Some(Replayer::new(l).unwrap()),
                        Some(r) => r.push(l).unwrap(),
                    }
                }
            }
            ServerMsg::Ended { score, .. } => break score,
            other => panic!("a spectator was sent {other:?}"),
        }
    };
    let r = replayer.unwrap();
    assert!(r.stopped());
    assert_eq!(r.sim().score(), end_score);
    assert_eq!(r.step(), 80);
    watcher
        .send(&ClientMsg::Input {
            tick: 1,
            input: forward(),
        })
        .await
        .unwrap();
    assert_eq!(
        watcher.until(error_code).await.unwrap(),
        ErrorCode::BadMessage
    );
    let mut nobody = Client::connect(srv.addr).await.unwrap();
    nobody
        .send(&ClientMsg::Watch {
            protocol: PROTOCOL_VERSION,
            session: "0000".into(),
        })
        .await
        .unwrap();
    assert_eq!(
        nobody.until(error_code).await.unwrap(),
        ErrorCode::UnknownSession
    );
    // After the end, nobody joins.
    let mut c = Client::connect(srv.addr).await.unwrap();
    c.hello("T6", None, "x", None, None).await.unwrap();
    assert_eq!(c.until(error_code).await.unwrap(), ErrorCode::Ended);
    srv.abort();
}

/// Thousands of damaged messages (valid ones cut, spliced and with bytes
/// replaced, deterministically) over live connections: each gets an answer
/// or is dropped, nothing panics, and both teams' missions tick on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn damaged_messages_over_the_wire_leave_the_server_serving() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    let o = short(3000, 1);
    let (mut victim, _) = join(srv.addr, "F1", Role::Medic, &o).await;
    victim.send(&ClientMsg::Start).await.unwrap();
    let (mut other, _) = join(srv.addr, "F2", Role::Medic, &o).await;
    other.send(&ClientMsg::Start).await.unwrap();
    let valid: Vec<String> = vec![
        ClientMsg::Input {
            tick: 3,
            input: forward(),
        }
        .encode(),
        ClientMsg::Chat {
            text: "need medic".into(),
            to: vec![Role::Engineer],
        }
        .encode(),
        ClientMsg::Role {
            role: Role::Transporter,
        }
        .encode(),
        ClientMsg::Ping {
            nonce: 9,
            client_ms: 1,
        }
        .encode(),
        r#"{"type":"hello","protocol":2,"team":"F1","name":"x"}"#.to_string(),
    ];
    let mut h: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = || {
        h ^= h << 13;
        h ^= h >> 7;
        h ^= h << 17;
        h
    };
    let junk = b"{}[]\",:0123456789abcdefxyz_ -\\\x00\xff";
    let mut sent = 0;
    for round in 0..20 {
        // A fresh attacker per round, seated in a lobby of its own every
        // other round (the flood limit closes them).
        let mut c = Client::connect(srv.addr).await.unwrap();
        if round % 2 == 0 {
            let team = format!("FZ{round}");
            c.hello(&team, None, "fuzz", None, Some(o.clone()))
                .await
                .unwrap();
        }
        for _ in 0..30 {
            let m = valid[(next() % valid.len() as u64) as usize].as_bytes();
            let mut b = m.to_vec();
            match next() % 3 {
                0 => b.truncate((next() % (b.len() as u64 + 1)) as usize),
                1 => {
                    let at = (next() % (b.len() as u64 + 1)) as usize;
                    let j = junk[(next() % junk.len() as u64) as usize];
                    b.insert(at, j);
                }
                _ => {
                    let at = (next() % b.len() as u64) as usize;
                    b[at] = junk[(next() % junk.len() as u64) as usize];
                }
            }
            let t = String::from_utf8_lossy(&b).into_owned();
            if c.send_text(&t).await.is_err() {
                break;
            }
            sent += 1;
        }
        c.close().await;
        tokio::time::sleep(Duration::from_millis(30)).await;
    }
    assert!(sent >= 500, "{sent} damaged messages sent");
    // Both missions are still ticking, one step at a time.
    for c in [&mut victim, &mut other] {
        let mut f = Follower::default();
        let mut steps = Vec::new();
        while steps.len() < 3 {
            let m = c
                .recv_within(Duration::from_secs(5))
                .await
                .unwrap()
                .unwrap();
            if f.take(&m).unwrap() {
                steps.push(f.frame.as_ref().unwrap().step);
            }
        }
    }
    assert!(srv.stats().snapshot().refused > 100);
    srv.abort();
}

/// The welcome lists the quick-chat requests the AI teammates understand;
/// one sent as a slash command reaches the team in its canonical text.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn quick_chat_is_offered_and_expanded() {
    let (srv, _dir) = server(Duration::from_secs(60)).await;
    let mut c = Client::connect(srv.addr).await.unwrap();
    c.hello("Q1", Some(Role::Engineer), "eng", None, Some(short(200, 4)))
        .await
        .unwrap();
    let buttons = c
        .until(|m| match m {
            ServerMsg::Welcome { quick_chat, .. } => Some(quick_chat.clone()),
            _ => None,
        })
        .await
        .unwrap();
    assert!(buttons.iter().any(|b| b.command == "/medic"), "{buttons:?}");
    c.send(&ClientMsg::Start).await.unwrap();
    let mut f = Follower::default();
    let mut said = false;
    let canonical = usar_core::agents::QuickChat::parse("/medic")
        .unwrap()
        .text();
    let heard = loop {
        let m = c
            .recv_within(Duration::from_secs(10))
            .await
            .unwrap()
            .unwrap();
        if !f.take(&m).unwrap() {
            continue;
        }
        let frame = f.frame.as_ref().unwrap();
        if !said && frame.step >= 3 {
            c.send(&ClientMsg::Chat {
                text: "/medic".into(),
                to: vec![],
            })
            .await
            .unwrap();
            said = true;
        }
        if let Some(line) = frame.chat.iter().find(|l| l.sender == "eng") {
            break line.text.clone();
        }
    };
    assert_eq!(heard, canonical);
    srv.abort();
}

/// Runs saturn-b, seed 3, without planning, for 200 steps, with one person
/// in the engineer's seat who does nothing, on a server whose sessions run
/// `advisor`; returns the engineer's frames and the session log.
async fn idle_engineer(advisor: AdvisorSource) -> (Vec<PlayerFrame>, Vec<Message>) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
    config.advisor = advisor;
    let srv = start(config).await.unwrap();
    let o = TeamOptions {
        mission: Some("saturn-b".into()),
        seed: Some(3),
        ..short(200, 20)
    };
    let (mut eng, _) = join(srv.addr, "ADV", Role::Engineer, &o).await;
    eng.send(&ClientMsg::Start).await.unwrap();
    let (_, _, frames) = play_out(&mut eng, |_| None).await;
    let id = srv.sessions()[0].session.clone();
    let log = parse_log(&std::fs::read_to_string(srv.log_path(&id)).unwrap()).unwrap();
    replay(&log).unwrap();
    srv.abort();
    (frames, log)
}

/// Hosted sessions run the advisor's rules: on saturn-b, seed 3, the AI
/// medic soon waits alone at a critical victim (step 115 with an idle
/// engineer, found by running the trial natively), and the critical-waiting
/// rule asks the engineer to come. The intervention is in the log and in
/// the engineer's frames; with the advisor off there is none.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hosted_sessions_run_the_advisor_and_its_interventions_reach_frames_and_log() {
    let (frames, log) = idle_engineer(AdvisorSource::rules()).await;
    let given: Vec<_> = log
        .iter()
        .filter_map(|m| match &m.data {
            Data::Intervention(i) => Some(i),
            _ => None,
        })
        .collect();
    assert!(!given.is_empty(), "no intervention in the log");
    let to_engineer: Vec<_> = given
        .iter()
        .filter(|i| i.receivers.iter().any(|r| r == "engineer"))
        .copied()
        .collect();
    assert!(
        to_engineer.iter().any(|i| i.kind == "critical_waiting"),
        "{given:?}"
    );
    assert!(
        log.iter()
            .filter(|m| matches!(m.data, Data::Intervention(_)))
            .all(|m| m.msg.sub_type == "Intervention:Chat")
    );
    // Exactly those addressed to the engineer reached the engineer's frames.
    let shown: Vec<_> = frames.iter().flat_map(|f| f.interventions.iter()).collect();
    assert_eq!(shown, to_engineer, "the engineer's frames");

    let (frames, log) = idle_engineer(AdvisorSource::off()).await;
    assert!(
        log.iter()
            .all(|m| !matches!(m.data, Data::Intervention(_) | Data::Withheld(_))),
        "an advisor spoke with --advisor off"
    );
    assert!(frames.iter().all(|f| f.interventions.is_empty()));
}

/// A gate that expects every candidate to cost a point.
#[derive(Debug)]
struct HoldAll;

impl usar_core::advisor::Gate for HoldAll {
    fn expected_gain(&mut self, _: &[f32; usar_core::advisor::GATE_INPUTS]) -> Result<f32, String> {
        Ok(-1.0)
    }
}

/// A gated advisor (`usar serve --advisor on` makes one with the shipped
/// gate): what its gate holds back is logged as withheld, with the reason,
/// and reaches nobody's frames.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hosted_sessions_honour_the_advisors_gate() {
    use usar_core::advisor::{AdvisorMode, Engine};
    let gated = AdvisorSource::new(AdvisorMode::On, || {
        Engine::with_all_rules(None).gated(Box::new(HoldAll))
    });
    let (frames, log) = idle_engineer(gated).await;
    let held: Vec<_> = log
        .iter()
        .filter_map(|m| match &m.data {
            Data::Withheld(i) => Some(i),
            _ => None,
        })
        .collect();
    assert!(
        held.iter().any(|i| i.kind == "critical_waiting"),
        "{held:?}"
    );
    assert!(held.iter().all(|i| i.withheld.is_some()));
    assert!(!log.iter().any(|m| matches!(m.data, Data::Intervention(_))));
    assert!(frames.iter().all(|f| f.interventions.is_empty()));
}
