//! A participant's side of the trial server's protocol
//! (`usar_core::protocol`), without the socket: what the page holds (its
//! seat, the lobby, the latest [`PlayerFrame`], the round trip) and how each
//! server message changes it. Pure Rust, so the frame and delta path is
//! tested natively; the play page (`pages::play`) feeds it the socket's text
//! and draws what it holds with the same code as the solo page.
//!
//! Nothing here decides a rule: frames come whole or as
//! [`FrameDelta`](usar_core::protocol::FrameDelta)s applied with
//! `FrameDelta::apply`, and a delta that does not fit is an error the page
//! answers by reconnecting (the server then sends a new whole frame).

use usar_core::grid::{AgentInput, N_AGENTS, Phase};
use usar_core::log::{Message, StopReason, VictimCounts};
use usar_core::map::CellIdx;
use usar_core::protocol::{
    ClientMsg, ErrorCode, PROTOCOL_VERSION, QuickChatOption, SeatInfo, ServerMsg, TeamOptions,
};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// Who the page is: what every connection's hello says.
#[derive(Clone, Debug, PartialEq)]
pub struct Join {
    pub team: String,
    /// The seat asked for (`None`: any free seat).
    pub role: Option<Role>,
    pub name: String,
    pub options: Option<TeamOptions>,
    /// The protocol version the page claims (its own, [`PROTOCOL_VERSION`],
    /// except in a test of a version mismatch).
    pub protocol: u32,
}

impl Join {
    /// The first message of a connection, taking the seat back with `resume`.
    pub fn hello(&self, resume: Option<&str>) -> ClientMsg {
        ClientMsg::Hello {
            protocol: self.protocol,
            team: self.team.clone(),
            role: self.role,
            name: self.name.clone(),
            resume: resume.map(str::to_string),
            options: self.options.clone(),
        }
    }
}

/// The seat the server gave the page (`ServerMsg::Welcome`).
#[derive(Clone, Debug, PartialEq)]
pub struct Welcome {
    pub team: String,
    pub seat: u8,
    pub role: Role,
    /// Takes the seat back after a lost connection.
    pub resume: String,
    /// The mission whose public plan the page draws.
    pub mission: String,
    /// The team's ticks per 250 ms.
    pub speed: u32,
    pub quick_chat: Vec<QuickChatOption>,
    /// The region and rules the team plays (`None` from an older server:
    /// the mission's whole building with the default rules).
    pub config: Option<usar_core::grid::GridConfig>,
}

/// How the mission ended (`ServerMsg::Ended`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ended {
    pub score: u32,
    pub evacuated: VictimCounts,
    pub reason: StopReason,
}

/// The last round trip: milliseconds, and how many ticks the frame the page
/// held was behind the server's tick when the answer came.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lag {
    pub rtt_ms: f64,
    pub behind: u32,
}

impl Lag {
    /// The lag indicator's text.
    pub fn text(&self) -> String {
        let ticks = if self.behind == 1 { "tick" } else { "ticks" };
        format!("{:.0} ms, {} {ticks} behind", self.rtt_ms, self.behind)
    }
}

/// What the page does after a refusal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Then {
    /// Nothing changes: show the text and carry on.
    Continue,
    /// The connection cannot work: show the text, never reconnect.
    Stop,
    /// The stored resume token is no good: forget it and join afresh.
    JoinAfresh,
    /// Connect again (with the resume token).
    Reconnect,
}

/// A refusal as the page shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    pub code: ErrorCode,
    pub text: String,
    pub then: Then,
}

/// What a server message changed.
#[derive(Clone, Debug, PartialEq)]
pub enum Update {
    /// [`Remote::welcome`] is set: keep its resume token, build the view.
    Welcome,
    /// [`Remote::seats`] changed.
    Lobby,
    /// What the participant had seen before a resume (restore the memory).
    Recall(Vec<(CellIdx, [u8; 2])>),
    /// [`Remote::frame`] is a new frame: take it in.
    Frame,
    /// Session-log lines (spectators).
    Log(Vec<Message>),
    /// [`Remote::lag`] was measured.
    Pong,
    /// [`Remote::ended`] is set.
    Ended,
    Refused(Refusal),
    /// The server's messages no longer make sense (a delta that does not fit
    /// the frame held, a message that does not parse): show it and
    /// reconnect, which brings a whole frame.
    Broken(String),
}

/// A participant's view of the server: everything the page knows about the
/// trial, all of it from server messages.
#[derive(Clone, Debug)]
pub struct Remote {
    /// The protocol version the page claims (named in a mismatch's text).
    pub protocol: u32,
    pub welcome: Option<Welcome>,
    /// The lobby: who holds which seat, in seat order.
    pub seats: Vec<SeatInfo>,
    /// The latest frame (none before the first, or after a broken delta).
    pub frame: Option<PlayerFrame>,
    pub ended: Option<Ended>,
    pub lag: Option<Lag>,
    nonce: u32,
}

impl Default for Remote {
    fn default() -> Remote {
        Remote::claiming(PROTOCOL_VERSION)
    }
}

impl Remote {
    pub fn new() -> Remote {
        Remote::default()
    }

    /// A page that claims protocol version `protocol` (its own,
    /// [`PROTOCOL_VERSION`], except in a test of a version mismatch).
    pub fn claiming(protocol: u32) -> Remote {
        Remote {
            protocol,
            welcome: None,
            seats: Vec::new(),
            frame: None,
            ended: None,
            lag: None,
            nonce: 0,
        }
    }

    /// Takes in one text message from the server, received at page time
    /// `now_ms` (the clock [`Remote::ping`] was given).
    pub fn receive(&mut self, text: &str, now_ms: f64) -> Update {
        match ServerMsg::decode(text) {
            Ok(m) => self.take(m, now_ms),
            Err(e) => Update::Broken(format!("unreadable message from the server: {e}")),
        }
    }

    /// Takes in one server message.
    pub fn take(&mut self, msg: ServerMsg, now_ms: f64) -> Update {
        match msg {
            ServerMsg::Welcome {
                protocol: _,
                team,
                seat,
                role,
                resume,
                mission,
                speed,
                quick_chat,
                config,
            } => {
                self.welcome = Some(Welcome {
                    team,
                    seat,
                    role,
                    resume,
                    mission,
                    speed: speed.max(1),
                    quick_chat,
                    config: config.map(|c| *c),
                });
                Update::Welcome
            }
            ServerMsg::Lobby { seats } => {
                self.seats = seats;
                Update::Lobby
            }
            ServerMsg::Recall { cells } => Update::Recall(cells),
            ServerMsg::Frame { frame } => {
                self.frame = Some(*frame);
                Update::Frame
            }
            ServerMsg::Delta { delta } => {
                let Some(held) = self.frame.as_mut() else {
                    return Update::Broken(format!(
                        "a change to the frame of step {} came before any whole frame",
                        delta.base
                    ));
                };
                match delta.apply(held) {
                    Ok(()) => Update::Frame,
                    Err(e) => {
                        self.frame = None;
                        Update::Broken(e.to_string())
                    }
                }
            }
            ServerMsg::Log { lines } => Update::Log(lines),
            ServerMsg::Pong {
                nonce: _,
                client_ms,
                tick,
            } => {
                let held = self.frame.as_ref().map_or(tick, |f| f.step);
                self.lag = Some(Lag {
                    rtt_ms: (now_ms - client_ms as f64).max(0.0),
                    behind: tick.saturating_sub(held),
                });
                Update::Pong
            }
            ServerMsg::Ended {
                score,
                evacuated,
                reason,
            } => {
                self.ended = Some(Ended {
                    score,
                    evacuated,
                    reason,
                });
                Update::Ended
            }
            ServerMsg::Error { code, message } => {
                let team = self.welcome.as_ref().map_or("", |w| w.team.as_str());
                Update::Refused(refusal(
                    code,
                    &message,
                    self.welcome.is_some(),
                    team,
                    self.protocol,
                ))
            }
        }
    }

    /// A round-trip measurement at page time `now_ms`.
    pub fn ping(&mut self, now_ms: f64) -> ClientMsg {
        self.nonce = self.nonce.wrapping_add(1);
        ClientMsg::Ping {
            nonce: self.nonce,
            client_ms: now_ms.max(0.0) as u64,
        }
    }

    /// What the page tells the experimenter's console: the last measured
    /// round trip and lag, and whether the page is `hidden` now.
    pub fn report(&self, hidden: bool) -> ClientMsg {
        let cap = |x: f64| (x.max(0.0) as u32).min(usar_core::protocol::MAX_REPORTED);
        ClientMsg::Report {
            rtt_ms: self.lag.map(|l| cap(l.rtt_ms)),
            behind: self
                .lag
                .map(|l| l.behind.min(usar_core::protocol::MAX_REPORTED)),
            hidden,
        }
    }

    /// The mission has started (the page holds a frame, or it ended).
    pub fn started(&self) -> bool {
        self.frame.is_some() || self.ended.is_some()
    }

    /// The mission is running: inputs and chat make sense.
    pub fn playing(&self) -> bool {
        self.ended.is_none() && self.frame.as_ref().is_some_and(|f| f.phase != Phase::Ended)
    }

    /// Every seat's role, in seat order (from the lobby; the catalogue's
    /// order until the lobby names them).
    pub fn roles(&self) -> [Role; N_AGENTS] {
        let mut roles = Role::ALL;
        if self.seats.len() == N_AGENTS {
            for (r, s) in roles.iter_mut().zip(&self.seats) {
                *r = s.role;
            }
        }
        let distinct = roles
            .iter()
            .enumerate()
            .all(|(i, r)| !roles[..i].contains(r));
        if distinct { roles } else { Role::ALL }
    }
}

/// The page's text for a refusal, and what to do about it. `joined`: the
/// page holds a seat (a refused seat change leaves it in place); `team` is
/// named in the text; `ours` is the page's protocol version.
pub fn refusal(code: ErrorCode, message: &str, joined: bool, team: &str, ours: u32) -> Refusal {
    let team = if team.is_empty() {
        "This team".to_string()
    } else {
        format!("Team \u{201c}{team}\u{201d}")
    };
    let (text, then) = match code {
        ErrorCode::VersionMismatch => {
            // The server's version is in its message (it speaks the same
            // protocol module); name it when it can be found.
            let theirs = message
                .split(|c: char| !c.is_ascii_digit())
                .filter_map(|n| n.parse::<u32>().ok())
                .rfind(|&n| n != ours);
            let theirs = theirs.map_or_else(
                || format!("another version ({message})"),
                |v| format!("version {v}"),
            );
            (
                format!(
                    "This page speaks protocol version {ours}; the server speaks {theirs}. \
                     Reload the page to get the current version."
                ),
                Then::Stop,
            )
        }
        ErrorCode::TeamFull => (
            format!(
                "Sorry, {} is full: all three seats are taken.",
                lower(&team)
            ),
            Then::Stop,
        ),
        ErrorCode::RoleTaken if joined => {
            (format!("That seat is taken ({message})."), Then::Continue)
        }
        ErrorCode::RoleTaken => (format!("That seat is taken: {message}."), Then::Stop),
        ErrorCode::Ended => (format!("{team}'s mission is over."), Then::Stop),
        ErrorCode::UnknownTeam => (format!("There is no such team ({message})."), Then::Stop),
        ErrorCode::UnknownSession => (
            format!("That session is not running ({message})."),
            Then::Stop,
        ),
        ErrorCode::BadResume => (
            format!("Your saved seat could not be taken back ({message}); joining afresh."),
            Then::JoinAfresh,
        ),
        ErrorCode::NotJoined => (
            format!("The server lost this page's seat ({message}); reconnecting."),
            Then::Reconnect,
        ),
        ErrorCode::Flooding => (
            format!("Too many messages: the server dropped some ({message})."),
            Then::Continue,
        ),
        ErrorCode::BadMessage | ErrorCode::TooLarge => (
            format!("The server refused a message: {message}"),
            Then::Continue,
        ),
    };
    Refusal { code, text, then }
}

fn lower(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_lowercase().chain(c).collect())
        .unwrap_or_default()
}

/// The participant's inputs on their way to the server: at most one per
/// tick, each stamped with the step of the frame it was made on.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Inputs {
    /// The step of the frame the last input sent was made on.
    sent_for: Option<u32>,
    queued: Option<AgentInput>,
}

impl Inputs {
    /// A key pressed while the frame of step `held` is shown: sent now,
    /// unless an input was already sent on that frame (then it is merged into
    /// the next one, sent with the next frame).
    pub fn press(&mut self, held: u32, input: AgentInput) -> Option<ClientMsg> {
        if self.sent_for == Some(held) {
            let q = self.queued.unwrap_or_default();
            self.queued = Some(crate::keys::merge(q, input));
            return None;
        }
        self.sent_for = Some(held);
        Some(ClientMsg::Input { tick: held, input })
    }

    /// A new frame of step `step` arrived: the input queued since the last one
    /// was sent goes now, made on this frame.
    pub fn frame(&mut self, step: u32) -> Option<ClientMsg> {
        let input = self.queued.take()?;
        self.sent_for = Some(step);
        Some(ClientMsg::Input { tick: step, input })
    }

    /// Forgets what was queued (a lost connection: the keys were for a view
    /// that is gone).
    pub fn clear(&mut self) {
        *self = Inputs::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{self, Memory};
    use usar_core::catalog::Catalog;
    use usar_core::grid::layout::{OBJECT, STATE};
    use usar_core::grid::{Action, GridConfig, MarkerCommand, MarkerKind};
    use usar_core::protocol::{DeltaError, FrameDelta};
    use usar_core::trial::{Seat, Trial, TrialConfig};

    fn trial(steps: u32) -> Trial {
        let config = GridConfig {
            mission_steps: Some(steps),
            planning: false,
            ..GridConfig::default()
        };
        let seats = [Seat::human("Ada"), Seat::Planner, Seat::Planner];
        Trial::new(TrialConfig::new(config, 4, seats)).unwrap()
    }

    fn welcome() -> ServerMsg {
        ServerMsg::Welcome {
            protocol: PROTOCOL_VERSION,
            team: "E2E".into(),
            seat: 0,
            role: Role::Medic,
            resume: "tok".into(),
            mission: "saturn-a".into(),
            speed: 0,
            quick_chat: vec![QuickChatOption {
                command: "/help".into(),
                label: "Need help".into(),
            }],
            config: None,
        }
    }

    /// What a server sends seat 0 of a running trial, as text: a whole frame,
    /// then a delta per tick; the page's frames and memory follow exactly,
    /// and its memory is what a memory fed the true frames holds.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn frames_and_deltas_from_the_wire_rebuild_every_frame() {
        let mut t = trial(120);
        let plan = Catalog::shared().plan("saturn-a", "full").unwrap().building;
        let roles = t.sim().config().roles;
        let mut remote = Remote::new();
        assert_eq!(remote.receive(&welcome().encode(), 0.0), Update::Welcome);
        assert_eq!(remote.welcome.as_ref().unwrap().speed, 1, "speed 0 is 1");
        let mut page_mem = Memory::new(&plan, roles);
        let mut true_mem = Memory::new(&plan, roles);
        let mut sent = t.frame(0).unwrap();
        let first = ServerMsg::Frame {
            frame: Box::new(sent.clone()),
        };
        assert_eq!(remote.receive(&first.encode(), 0.0), Update::Frame);
        page_mem.update(remote.frame.as_ref().unwrap());
        true_mem.update(&sent);
        let mut k = 0;
        while !t.done() {
            let input = AgentInput {
                action: [Action::Forward1, Action::TurnRight, Action::Forward1][k % 3],
                marker: (k == 5).then_some(MarkerCommand::Place(MarkerKind::Sos)),
            };
            if k == 7 {
                t.chat(0, &[], "rubble at the door", 0).unwrap();
            }
            k += 1;
            t.step(&[Some(input), None, None], 0).unwrap();
            let next = t.frame(0).unwrap();
            let msg = ServerMsg::Delta {
                delta: Box::new(FrameDelta::between(&sent, &next)),
            };
            assert_eq!(remote.receive(&msg.encode(), 0.0), Update::Frame);
            let held = remote.frame.as_ref().unwrap();
            assert_eq!(held, &next, "step {}", next.step);
            page_mem.update(held);
            true_mem.update(&next);
            sent = next;
        }
        assert_eq!(page_mem.last, true_mem.last);
        assert_eq!(remote.frame.as_ref().unwrap().phase, Phase::Ended);
        assert!(!remote.playing());
        // The drawing code takes the rebuilt frame like a local one.
        let (mut a, mut b) = (Vec::new(), Vec::new());
        scene::map(&plan, &page_mem, remote.frame.as_ref().unwrap(), &mut a);
        scene::map(&plan, &true_mem, &sent, &mut b);
        assert_eq!(a, b);
    }

    /// A delta that does not fit is an error the page can show; the frame is
    /// dropped (a reconnection brings a whole one) rather than left wrong.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_delta_that_does_not_fit_breaks_the_view() {
        let mut t = trial(20);
        let f0 = t.frame(0).unwrap();
        t.step(&[None; 3], 0).unwrap();
        let f1 = t.frame(0).unwrap();
        t.step(&[None; 3], 0).unwrap();
        let f2 = t.frame(0).unwrap();
        let mut r = Remote::new();
        let d12 = ServerMsg::Delta {
            delta: Box::new(FrameDelta::between(&f1, &f2)),
        };
        assert!(
            matches!(r.receive(&d12.encode(), 0.0), Update::Broken(m) if m.contains("before any whole frame"))
        );
        r.take(
            ServerMsg::Frame {
                frame: Box::new(f0),
            },
            0.0,
        );
        let want = DeltaError::WrongBase { base: 1, held: 0 }.to_string();
        assert_eq!(r.receive(&d12.encode(), 0.0), Update::Broken(want));
        assert_eq!(r.frame, None);
        assert!(
            matches!(r.receive("{\"type\":\"warp\"}", 0.0), Update::Broken(m) if m.contains("warp"))
        );
    }

    /// After a resume the recalled cells restore the memory: the map shows
    /// what was seen before the reload.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_recall_restores_the_memory_of_a_reloaded_page() {
        let mut t = trial(40);
        let plan = Catalog::shared().plan("saturn-a", "full").unwrap().building;
        let roles = t.sim().config().roles;
        let mut before = Memory::new(&plan, roles);
        for _ in 0..10 {
            t.step(&[Some(Action::TurnRight.into()), None, None], 0)
                .unwrap();
            before.update(&t.frame(0).unwrap());
        }
        // What a server keeps: object and state channels of every cell seen.
        let cells: Vec<(CellIdx, [u8; 2])> = (0..plan.len())
            .filter(|&k| before.last[k][0] != 0)
            .map(|k| (k as CellIdx, before.last[k]))
            .collect();
        let mut r = Remote::new();
        r.take(welcome(), 0.0);
        let msg = ServerMsg::Recall { cells };
        let Update::Recall(got) = r.receive(&msg.encode(), 0.0) else {
            panic!("not a recall")
        };
        let mut after = Memory::new(&plan, roles);
        after.recall(&got);
        let f = t.frame(0).unwrap();
        r.take(
            ServerMsg::Frame {
                frame: Box::new(f.clone()),
            },
            0.0,
        );
        after.update(r.frame.as_ref().unwrap());
        before.update(&f);
        assert_eq!(after.last, before.last);
        let seen = f.obs.cells[0] as usize;
        assert_eq!(
            after.last[seen],
            [f.obs.contents[0][OBJECT], f.obs.contents[0][STATE]]
        );
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn lobby_roles_pong_and_end() {
        let mut r = Remote::new();
        assert_eq!(r.roles(), Role::ALL);
        let seat = |role, name: Option<&str>| SeatInfo {
            role,
            name: name.map(str::to_string),
            ai: name.is_none(),
            connected: name.is_some(),
            ready: false,
        };
        let lobby = ServerMsg::Lobby {
            seats: vec![
                seat(Role::Engineer, Some("Bo")),
                seat(Role::Medic, None),
                seat(Role::Transporter, Some("Cy")),
            ],
        };
        assert_eq!(r.receive(&lobby.encode(), 0.0), Update::Lobby);
        assert_eq!(r.roles(), [Role::Engineer, Role::Medic, Role::Transporter]);
        assert!(!r.started());
        let ClientMsg::Ping { nonce, client_ms } = r.ping(1000.4) else {
            panic!()
        };
        assert_eq!(client_ms, 1000);
        let ClientMsg::Ping { nonce: n2, .. } = r.ping(1001.0) else {
            panic!()
        };
        assert_ne!(nonce, n2);
        let mut f = PlayerFrame {
            step: 40,
            ..PlayerFrame::default()
        };
        f.phase = Phase::Mission;
        r.take(ServerMsg::Frame { frame: Box::new(f) }, 0.0);
        assert!(r.started() && r.playing());
        let pong = ServerMsg::Pong {
            nonce,
            client_ms,
            tick: 43,
        };
        assert_eq!(r.receive(&pong.encode(), 1042.0), Update::Pong);
        let lag = r.lag.unwrap();
        assert_eq!((lag.rtt_ms, lag.behind), (42.0, 3));
        assert_eq!(lag.text(), "42 ms, 3 ticks behind");
        let end = ServerMsg::Ended {
            score: 60,
            evacuated: VictimCounts { a: 1, b: 0, c: 1 },
            reason: StopReason::Completed,
        };
        assert_eq!(r.receive(&end.encode(), 0.0), Update::Ended);
        assert_eq!(r.ended.unwrap().score, 60);
        assert!(!r.playing());
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn refusals_say_what_happened_and_what_next() {
        let r = refusal(
            ErrorCode::VersionMismatch,
            "client speaks protocol 1, server 2",
            false,
            "",
            1,
        );
        assert_eq!(r.then, Then::Stop);
        assert!(
            r.text.contains("version 1") && r.text.contains("version 2"),
            "{}",
            r.text
        );
        assert!(r.text.contains("Reload"), "{}", r.text);
        let r = refusal(ErrorCode::VersionMismatch, "nope", false, "", 1);
        assert!(r.text.contains("another version (nope)"), "{}", r.text);
        let r = refusal(ErrorCode::TeamFull, "full", false, "E2E", 2);
        assert_eq!(
            r.text,
            "Sorry, team \u{201c}E2E\u{201d} is full: all three seats are taken."
        );
        assert_eq!(r.then, Then::Stop);
        assert_eq!(
            refusal(ErrorCode::RoleTaken, "x", true, "", 2).then,
            Then::Continue
        );
        assert_eq!(
            refusal(ErrorCode::RoleTaken, "x", false, "", 2).then,
            Then::Stop
        );
        assert_eq!(
            refusal(ErrorCode::BadResume, "x", false, "", 2).then,
            Then::JoinAfresh
        );
        assert_eq!(
            refusal(ErrorCode::Ended, "x", true, "T", 2).then,
            Then::Stop
        );
        assert_eq!(
            refusal(ErrorCode::NotJoined, "x", true, "T", 2).then,
            Then::Reconnect
        );
        // The version named is the one the page claims.
        let mut old = Remote::claiming(1);
        let e = ServerMsg::Error {
            code: ErrorCode::VersionMismatch,
            message: "this page speaks protocol 1 and the server 2: reload the page".into(),
        };
        let Update::Refused(r) = old.receive(&e.encode(), 0.0) else {
            panic!()
        };
        assert!(
            r.text
                .starts_with("This page speaks protocol version 1; the server speaks version 2."),
            "{}",
            r.text
        );
        // Through the wire, the team named is the one the page joined.
        let mut remote = Remote::new();
        remote.take(welcome(), 0.0);
        let e = ServerMsg::Error {
            code: ErrorCode::Ended,
            message: "over".into(),
        };
        let Update::Refused(r) = remote.receive(&e.encode(), 0.0) else {
            panic!()
        };
        assert_eq!(r.text, "Team \u{201c}E2E\u{201d}'s mission is over.");
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn one_input_per_tick_stamped_with_its_frame() {
        let mut i = Inputs::default();
        let fwd: AgentInput = Action::Forward1.into();
        let mark = AgentInput {
            action: Action::Still,
            marker: Some(MarkerCommand::Place(MarkerKind::Sos)),
        };
        assert_eq!(
            i.press(10, fwd),
            Some(ClientMsg::Input {
                tick: 10,
                input: fwd
            })
        );
        assert_eq!(i.press(10, mark), None, "a second input on frame 10 waits");
        assert_eq!(i.press(10, Action::TurnLeft.into()), None);
        assert_eq!(
            i.frame(11),
            Some(ClientMsg::Input {
                tick: 11,
                input: AgentInput {
                    action: Action::TurnLeft,
                    marker: mark.marker
                }
            })
        );
        assert_eq!(i.frame(12), None, "nothing queued");
        assert_eq!(i.press(11, fwd), None, "already sent on frame 11");
        i.clear();
        assert!(i.press(11, fwd).is_some());
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn the_hello_names_the_team_the_seat_and_the_token() {
        let j = Join {
            team: "E2E".into(),
            role: Some(Role::Engineer),
            name: "Bo".into(),
            options: Some(TeamOptions {
                speed: Some(20),
                ..TeamOptions::default()
            }),
            protocol: PROTOCOL_VERSION,
        };
        let text = j.hello(Some("tok")).encode();
        let ClientMsg::Hello {
            protocol,
            team,
            role,
            name,
            resume,
            options,
        } = ClientMsg::decode(&text).unwrap()
        else {
            panic!("{text}")
        };
        assert_eq!(
            (protocol, team.as_str(), role, name.as_str()),
            (PROTOCOL_VERSION, "E2E", Some(Role::Engineer), "Bo")
        );
        assert_eq!(resume.as_deref(), Some("tok"));
        assert_eq!(options.unwrap().speed, Some(20));
        assert!(matches!(
            ClientMsg::decode(&j.hello(None).encode()).unwrap(),
            ClientMsg::Hello { resume: None, .. }
        ));
    }
}
