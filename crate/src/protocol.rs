//! The messages between a participant's page and a trial server.
//!
//! One JSON object per WebSocket text message, tagged by `"type"`. The
//! browser client and the server both compile this module, so they cannot
//! disagree about a field; the payloads reuse the session log's types
//! ([`ChatData`](crate::log::ChatData) inside frames, [`VictimCounts`],
//! [`StopReason`]) and the trial's [`PlayerFrame`], so what a participant is
//! sent is exactly what the information boundary allows them to know.
//!
//! Versioning: [`PROTOCOL_VERSION`] changes whenever a message changes
//! shape. A client's first message is [`ClientMsg::Hello`] (or
//! [`ClientMsg::Watch`]), whose `protocol` field keeps its name and meaning in every version, so a server
//! can always read it (with [`peek_protocol`] even when the rest of the
//! message does not parse) and answer a mismatch with
//! [`ErrorCode::VersionMismatch`] instead of hanging.
//!
//! Decoding never panics and never trusts its input: [`ClientMsg::decode`]
//! and [`ServerMsg::decode`] refuse messages over [`MAX_MESSAGE_BYTES`] and
//! name the field that is wrong.

use crate::grid::layout::CHANNELS;
use crate::grid::{AgentInput, CompactObs, Dir, GridConfig, OwnEvent, Phase};
use crate::log::{ChatData, InterventionData, Message, StopReason, VictimCounts};
use crate::map::CellIdx;
use crate::role::Role;
use crate::trial::PlayerFrame;
use serde::{Deserialize, Serialize};

/// Changes whenever a message changes shape.
pub const PROTOCOL_VERSION: u32 = 2;

/// The largest message either side accepts, in bytes. A full frame of the
/// Saturn map is a few kilobytes; chat is limited far below this.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// The longest chat line a participant may send, in characters.
pub const MAX_CHAT_CHARS: usize = 500;

/// What a participant's page sends.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMsg {
    /// The first message of a connection: join `team` (a session code) in
    /// `role` (any free seat when `None`), or take a seat back with the
    /// `resume` token of an earlier [`ServerMsg::Welcome`].
    Hello {
        protocol: u32,
        team: String,
        #[serde(default)]
        role: Option<Role>,
        name: String,
        #[serde(default)]
        resume: Option<String>,
        /// How the team plays, if this participant is the one who creates it
        /// (ignored when joining a team that exists).
        #[serde(default)]
        options: Option<TeamOptions>,
    },
    /// The first message of a spectator's connection: follow session
    /// `session` (its id, not its team code) with the watch view.
    Watch { protocol: u32, session: String },
    /// Before the start: move to the free seat of `role`.
    Role { role: Role },
    /// Start the mission now, with AI teammates in the free seats (it also
    /// starts by itself when the third person joins).
    Start,
    /// The participant's input, made while they were shown frame `tick`.
    Input { tick: u32, input: AgentInput },
    /// A chat line to the seats `to` (empty: everyone).
    Chat {
        text: String,
        #[serde(default)]
        to: Vec<Role>,
    },
    /// Round-trip measurement; the server answers with [`ServerMsg::Pong`].
    Ping { nonce: u32, client_ms: u64 },
    /// The participant leaves for good (an AI teammate may take the seat).
    Leave,
    /// How the page is doing, for the experimenter's console: the last
    /// measured round trip (`rtt_ms`, from [`ClientMsg::Ping`]), how many
    /// ticks the shown frame is behind the server (`behind`, from
    /// [`ServerMsg::Pong`]) and whether the page is hidden now (another tab,
    /// a minimized window: the page's `visibilitychange`). Sent after every
    /// pong and on every visibility change; the server counts the changes
    /// to hidden as focus losses.
    Report {
        #[serde(default)]
        rtt_ms: Option<u32>,
        #[serde(default)]
        behind: Option<u32>,
        hidden: bool,
    },
}

/// The largest round trip or lag a [`ClientMsg::Report`] may claim (ten
/// minutes, in ms or ticks); larger values are refused as malformed.
pub const MAX_REPORTED: u32 = 600_000;

/// What the first participant of an ad-hoc team may choose. Every field is
/// public knowledge (the mission is named in the page's URL); a server may
/// cap them (`speed`) or refuse them.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeamOptions {
    /// Mission id from the catalog (`saturn-a`, …).
    #[serde(default)]
    pub mission: Option<String>,
    /// Parent seed of the trial.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Ticks per 250 ms of wall-clock time (1: real time).
    #[serde(default)]
    pub speed: Option<u32>,
    /// Whether the trial starts with the planning stage.
    #[serde(default)]
    pub planning: Option<bool>,
    /// Length of the mission in steps (short missions for tests and
    /// tutorials; the mission's own length when `None`).
    #[serde(default)]
    pub mission_steps: Option<u32>,
    /// Who plays the seats no person holds (the planning agents when `None`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teammates: Option<Teammates>,
}

/// The AI teammates of a hosted team.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Teammates {
    /// The faux-human planning agents.
    Agents,
    /// The server's learned teammate (`crate::agents::learned`): the trial
    /// is the environment the model was trained in (its card's config), so
    /// `mission` and `mission_steps` must be left out.
    Learned,
}

impl Teammates {
    /// The name in options, study files and the console.
    pub fn name(self) -> &'static str {
        match self {
            Teammates::Agents => "agents",
            Teammates::Learned => "learned",
        }
    }
}

/// One quick-chat request a page offers: a button labelled `label` that
/// sends `command` (a slash command) as chat.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickChatOption {
    pub command: String,
    pub label: String,
}

/// Who holds a seat, as the lobby shows it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeatInfo {
    pub role: Role,
    /// The display name of the person in it (`None`: free, or an AI teammate).
    pub name: Option<String>,
    /// An AI teammate plays it.
    pub ai: bool,
    /// The person in it is connected now.
    pub connected: bool,
    /// The person in it has sent [`ClientMsg::Start`].
    pub ready: bool,
}

/// Why the server refused something.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// The client speaks another [`PROTOCOL_VERSION`]; the connection closes.
    VersionMismatch,
    /// The message is not valid JSON of this protocol, or breaks a limit.
    BadMessage,
    /// The message is larger than [`MAX_MESSAGE_BYTES`].
    TooLarge,
    /// No session has this team code.
    UnknownTeam,
    /// The requested role is held by someone else.
    RoleTaken,
    /// Every seat is taken.
    TeamFull,
    /// The resume token is not valid for this team.
    BadResume,
    /// The message needs a seat: send [`ClientMsg::Hello`] first.
    NotJoined,
    /// The trial is over.
    Ended,
    /// The session is not running (interrupted, or never existed).
    UnknownSession,
    /// The client sends faster than a person can; messages were dropped.
    Flooding,
}

/// What the server sends one participant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ServerMsg {
    /// The participant holds `role` in `team`; `resume` takes the seat back
    /// after a lost connection. `mission` names the public plan to draw;
    /// `speed` is the team's ticks per 250 ms.
    Welcome {
        protocol: u32,
        team: String,
        seat: u8,
        role: Role,
        resume: String,
        mission: String,
        speed: u32,
        /// The quick-chat requests the AI teammates understand, as buttons.
        #[serde(default)]
        quick_chat: Vec<QuickChatOption>,
        /// The environment the team plays: the region of the mission whose
        /// plan the page draws, and the rules (how close a second player
        /// must be to a critical victim, which features are on). Public:
        /// the same for every player of the team, and no seeds.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        config: Option<Box<GridConfig>>,
    },
    /// Who holds which seat (sent on every change before the start).
    Lobby { seats: Vec<SeatInfo> },
    /// What the participant may know after a tick, whole (the first frame,
    /// and the first after a resume).
    Frame { frame: Box<PlayerFrame> },
    /// What the participant may know after a tick, as the change from the
    /// frame of step `delta.base` (the last one sent to them).
    Delta { delta: Box<FrameDelta> },
    /// What the participant had seen before they reconnected: the object
    /// and state channels (`grid::layout::OBJECT`, `STATE`) of each cell when
    /// last seen, for the cells ever seen (sent after a resume, before its
    /// frame; a long memory comes in several messages).
    Recall { cells: Vec<(CellIdx, [u8; 2])> },
    /// Session-log lines, in order (spectators only: the watch view is the
    /// trusted one and re-simulates the trial from them).
    Log { lines: Vec<Message> },
    /// The answer to [`ClientMsg::Ping`], with the tick the server is at.
    Pong {
        nonce: u32,
        client_ms: u64,
        tick: u32,
    },
    /// The trial is over.
    Ended {
        score: u32,
        evacuated: VictimCounts,
        reason: StopReason,
    },
    /// Something was refused; the connection stays open unless the code is
    /// [`ErrorCode::VersionMismatch`].
    Error { code: ErrorCode, message: String },
}

/// A message that could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    #[error("message of {bytes} bytes is larger than the limit of {MAX_MESSAGE_BYTES}")]
    TooLarge { bytes: usize },
    #[error("bad message at `{path}`: {message}")]
    Json { path: String, message: String },
    #[error("chat line of {chars} characters is longer than the limit of {MAX_CHAT_CHARS}")]
    ChatTooLong { chars: usize },
}

impl ProtocolError {
    /// The code a server answers this error with.
    pub fn code(&self) -> ErrorCode {
        match self {
            ProtocolError::TooLarge { .. } => ErrorCode::TooLarge,
            ProtocolError::Json { .. } | ProtocolError::ChatTooLong { .. } => ErrorCode::BadMessage,
        }
    }
}

fn decode<T: for<'de> Deserialize<'de>>(text: &str) -> Result<T, ProtocolError> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(ProtocolError::TooLarge { bytes: text.len() });
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        // Inside a tagged message serde reports no path; name the message
        // type instead, so the error still says where to look.
        let path = match e.path().to_string() {
            p if p != "." => p,
            _ => serde_json::from_str::<serde_json::Value>(text)
                .ok()
                .and_then(|v| v.get("type")?.as_str().map(|t| format!("{t} message")))
                .unwrap_or_else(|| ".".to_string()),
        };
        ProtocolError::Json {
            path,
            message: e.inner().to_string(),
        }
    })
}

impl ClientMsg {
    /// Reads one message from a participant (size and chat limits included).
    pub fn decode(text: &str) -> Result<ClientMsg, ProtocolError> {
        let msg: ClientMsg = decode(text)?;
        if let ClientMsg::Chat { text, .. } = &msg {
            let chars = text.chars().count();
            if chars > MAX_CHAT_CHARS {
                return Err(ProtocolError::ChatTooLong { chars });
            }
        }
        if let ClientMsg::Report { rtt_ms, behind, .. } = &msg {
            for (field, v) in [("rtt_ms", rtt_ms), ("behind", behind)] {
                if v.is_some_and(|v| v > MAX_REPORTED) {
                    return Err(ProtocolError::Json {
                        path: field.to_string(),
                        message: format!("at most {MAX_REPORTED}"),
                    });
                }
            }
        }
        Ok(msg)
    }

    pub fn encode(&self) -> String {
        serde_json::to_string(self).expect("protocol messages serialize")
    }
}

impl ServerMsg {
    /// Reads one message from the server.
    pub fn decode(text: &str) -> Result<ServerMsg, ProtocolError> {
        decode(text)
    }

    pub fn encode(&self) -> String {
        serde_json::to_string(self).expect("protocol messages serialize")
    }

    /// The answer to a message that could not be read.
    pub fn refusal(e: &ProtocolError) -> ServerMsg {
        ServerMsg::Error {
            code: e.code(),
            message: e.to_string(),
        }
    }
}

/// One frame as the change from the previous frame sent to the same
/// participant: the pose, clock and score in full (a few bytes), the visible
/// cells only when they changed, and only the cell contents the participant
/// did not already have in the base frame. Over a WebSocket, which delivers
/// in order, the client always holds the base; [`FrameDelta::apply`] still
/// checks it, so a lost or reordered message is an error, not a wrong view.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameDelta {
    /// The step of the frame this applies to.
    pub base: u32,
    pub step: u32,
    pub phase: Phase,
    pub score: u32,
    pub evacuated: VictimCounts,
    pub blackout: bool,
    pub cell: CellIdx,
    pub dir: Dir,
    pub carrying: Option<u8>,
    /// The visible cells, in order, when they differ from the base frame's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells: Option<Vec<CellIdx>>,
    /// (index into the visible cells, contents) for every visible cell whose
    /// contents differ from the base frame's, or that the base did not show.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contents: Vec<(u32, [u8; CHANNELS])>,
    /// The whole marker map, when it changed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub markers: Option<Vec<(CellIdx, u8)>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<OwnEvent>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub chat: Vec<ChatData>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub interventions: Vec<InterventionData>,
}

/// (cell, contents) of an observation sorted by cell: visible sets are a few
/// hundred cells, and a sorted index keeps a delta linear-logarithmic
/// rather than quadratic.
fn sorted_contents(obs: &CompactObs) -> Vec<(CellIdx, [u8; CHANNELS])> {
    let mut index: Vec<(CellIdx, [u8; CHANNELS])> = obs
        .cells
        .iter()
        .copied()
        .zip(obs.contents.iter().copied())
        .collect();
    index.sort_unstable_by_key(|&(c, _)| c);
    index
}

/// A delta that does not fit the frame the client holds.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DeltaError {
    #[error("delta from step {base} does not apply to the frame of step {held}")]
    WrongBase { base: u32, held: u32 },
    #[error("delta leaves visible cell {cell} without contents")]
    MissingContents { cell: CellIdx },
    #[error("delta names cell index {index} of {len} visible cells")]
    BadIndex { index: u32, len: usize },
}

impl FrameDelta {
    /// The change from `base` to `next` (frames of the same participant).
    pub fn between(base: &PlayerFrame, next: &PlayerFrame) -> FrameDelta {
        let (old, new) = (&base.obs, &next.obs);
        let index = sorted_contents(old);
        let contents = new
            .cells
            .iter()
            .zip(&new.contents)
            .enumerate()
            .filter(|&(_, (c, e))| {
                index
                    .binary_search_by_key(c, |&(k, _)| k)
                    .map_or(true, |i| index[i].1 != *e)
            })
            .map(|(i, (_, e))| (i as u32, *e))
            .collect();
        FrameDelta {
            base: base.step,
            step: next.step,
            phase: next.phase,
            score: next.score,
            evacuated: next.evacuated,
            blackout: next.blackout,
            cell: next.cell,
            dir: next.dir,
            carrying: next.carrying,
            cells: (old.cells != new.cells).then(|| new.cells.clone()),
            contents,
            markers: (old.markers != new.markers).then(|| new.markers.clone()),
            events: next.events.clone(),
            chat: next.chat.clone(),
            interventions: next.interventions.clone(),
        }
    }

    /// Turns `frame` (the base) into the frame this delta describes (seat,
    /// role and the stage lengths never change); on an error `frame` is left
    /// as it was.
    pub fn apply(&self, frame: &mut PlayerFrame) -> Result<(), DeltaError> {
        if frame.step != self.base {
            return Err(DeltaError::WrongBase {
                base: self.base,
                held: frame.step,
            });
        }
        let cells = self.cells.as_ref().unwrap_or(&frame.obs.cells);
        let index = sorted_contents(&frame.obs);
        let mut contents: Vec<Option<[u8; CHANNELS]>> = cells
            .iter()
            .map(|c| {
                index
                    .binary_search_by_key(c, |&(k, _)| k)
                    .ok()
                    .map(|i| index[i].1)
            })
            .collect();
        for &(i, e) in &self.contents {
            let slot = contents.get_mut(i as usize).ok_or(DeltaError::BadIndex {
                index: i,
                len: cells.len(),
            })?;
            *slot = Some(e);
        }
        let contents = contents
            .iter()
            .zip(cells)
            .map(|(e, &cell)| e.ok_or(DeltaError::MissingContents { cell }))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(cells) = &self.cells {
            frame.obs.cells.clone_from(cells);
        }
        frame.obs.contents = contents;
        if let Some(markers) = &self.markers {
            frame.obs.markers.clone_from(markers);
        }
        frame.step = self.step;
        frame.phase = self.phase;
        frame.score = self.score;
        frame.evacuated = self.evacuated;
        frame.blackout = self.blackout;
        frame.cell = self.cell;
        frame.dir = self.dir;
        frame.carrying = self.carrying;
        frame.events.clone_from(&self.events);
        frame.chat.clone_from(&self.chat);
        frame.interventions.clone_from(&self.interventions);
        Ok(())
    }
}

/// The `protocol` of a first message (hello or watch), read even when the
/// rest of it does not parse in this version (`None`: not a first message).
pub fn peek_protocol(text: &str) -> Option<u32> {
    #[derive(Deserialize)]
    struct Peek {
        #[serde(rename = "type")]
        kind: String,
        protocol: u32,
    }
    if text.len() > MAX_MESSAGE_BYTES {
        return None;
    }
    let p: Peek = serde_json::from_str(text).ok()?;
    (p.kind == "hello" || p.kind == "watch").then_some(p.protocol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Action, MarkerCommand, MarkerKind, N_AGENTS};
    use crate::trial::{Seat, Trial, TrialConfig};

    fn client_examples() -> Vec<ClientMsg> {
        vec![
            ClientMsg::Hello {
                protocol: PROTOCOL_VERSION,
                team: "ABCD".into(),
                role: Some(Role::Engineer),
                name: "Ada".into(),
                resume: None,
                options: Some(TeamOptions {
                    mission: Some("saturn-b".into()),
                    seed: Some(9),
                    speed: Some(4),
                    planning: Some(false),
                    mission_steps: Some(400),
                    teammates: Some(Teammates::Learned),
                }),
            },
            ClientMsg::Hello {
                protocol: PROTOCOL_VERSION,
                team: "ABCD".into(),
                role: None,
                name: "Bo".into(),
                resume: Some("token".into()),
                options: None,
            },
            ClientMsg::Watch {
                protocol: PROTOCOL_VERSION,
                session: "0123abcd".into(),
            },
            ClientMsg::Role {
                role: Role::Transporter,
            },
            ClientMsg::Start,
            ClientMsg::Input {
                tick: 42,
                input: AgentInput {
                    action: Action::Forward1,
                    marker: Some(MarkerCommand::Place(MarkerKind::RegularVictim)),
                },
            },
            ClientMsg::Chat {
                text: "rubble at the door".into(),
                to: vec![Role::Medic],
            },
            ClientMsg::Ping {
                nonce: 7,
                client_ms: 123_456,
            },
            ClientMsg::Leave,
            ClientMsg::Report {
                rtt_ms: Some(42),
                behind: Some(1),
                hidden: false,
            },
        ]
    }

    fn a_frame() -> PlayerFrame {
        let config = GridConfig {
            mission_steps: Some(20),
            ..GridConfig::default()
        };
        let seats: [Seat; N_AGENTS] = [Seat::human("p"), Seat::Planner, Seat::Planner];
        let mut trial = Trial::new(TrialConfig::new(config, 3, seats)).unwrap();
        for t in 0..5 {
            trial.step(&[None; N_AGENTS], t).unwrap();
        }
        trial.chat(0, &[], "hello", 5).unwrap();
        trial.step(&[None; N_AGENTS], 6).unwrap();
        trial.frame(0).unwrap()
    }

    /// The first lines of a short logged trial.
    fn a_log() -> String {
        let config = GridConfig {
            mission_steps: Some(3),
            planning: false,
            ..GridConfig::default()
        };
        let seats: [Seat; N_AGENTS] = [Seat::Planner, Seat::Planner, Seat::Planner];
        let spec = crate::trial::LogSpec {
            trial_id: "t".into(),
            source: "test".into(),
            start_unix_ms: 0,
        };
        let mut trial = Trial::new(TrialConfig::new(config, 3, seats).logged(spec)).unwrap();
        let mut lines = trial.take_lines();
        for t in 0..2 {
            lines.extend(trial.step(&[None; N_AGENTS], t).unwrap().lines);
        }
        crate::log::to_log(&lines)
    }

    /// Every frame of a whole trial, rebuilt on the client from deltas, is
    /// the frame the server meant; and standing still costs little.
    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn deltas_rebuild_every_frame() {
        let config = GridConfig {
            mission_steps: Some(200),
            ..GridConfig::default()
        };
        let seats: [Seat; N_AGENTS] = [Seat::Planner, Seat::Planner, Seat::Planner];
        let mut trial = Trial::new(TrialConfig::new(config, 5, seats)).unwrap();
        let mut held: Vec<PlayerFrame> = (0..N_AGENTS).map(|i| trial.frame(i).unwrap()).collect();
        let (mut whole, mut sent) = (0usize, 0usize);
        for t in 0..210 {
            trial.step(&[None; N_AGENTS], t).unwrap();
            for (i, h) in held.iter_mut().enumerate() {
                let next = trial.frame(i).unwrap();
                let msg = ServerMsg::Delta {
                    delta: Box::new(FrameDelta::between(h, &next)),
                };
                let text = msg.encode();
                whole += ServerMsg::Frame {
                    frame: Box::new(next.clone()),
                }
                .encode()
                .len();
                sent += text.len();
                let ServerMsg::Delta { delta } = ServerMsg::decode(&text).unwrap() else {
                    unreachable!()
                };
                delta.apply(h).unwrap();
                assert_eq!(*h, next, "seat {i} step {t}");
            }
        }
        assert!(
            sent * 2 < whole,
            "deltas {sent} bytes, whole frames {whole}"
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_delta_refuses_the_wrong_base() {
        let f = a_frame();
        let mut next = f.clone();
        next.step += 1;
        next.obs.cells.push(CellIdx::MAX);
        next.obs.contents.push([1; CHANNELS]);
        let d = FrameDelta::between(&f, &next);
        let mut other = f.clone();
        other.step += 5;
        let before = other.clone();
        assert_eq!(
            d.apply(&mut other),
            Err(DeltaError::WrongBase {
                base: f.step,
                held: f.step + 5
            })
        );
        assert_eq!(other, before);
        let mut bad = d.clone();
        bad.contents.retain(|&(_, e)| e != [1; CHANNELS]);
        let mut held = f.clone();
        assert_eq!(
            bad.apply(&mut held),
            Err(DeltaError::MissingContents { cell: CellIdx::MAX })
        );
        assert_eq!(held, f);
        bad.contents.push((1_000_000, [0; CHANNELS]));
        assert!(matches!(
            bad.apply(&mut held),
            Err(DeltaError::BadIndex { .. })
        ));
        let mut ok = f;
        d.apply(&mut ok).unwrap();
        assert_eq!(ok, next);
    }

    fn server_examples() -> Vec<ServerMsg> {
        vec![
            ServerMsg::Welcome {
                protocol: PROTOCOL_VERSION,
                team: "ABCD".into(),
                seat: 1,
                role: Role::Engineer,
                resume: "token".into(),
                mission: "saturn-a".into(),
                speed: 1,
                quick_chat: vec![QuickChatOption {
                    command: "/medic".into(),
                    label: "Need medic".into(),
                }],
                config: Some(Box::new(GridConfig {
                    region: "top-left".into(),
                    critical_radius: 2,
                    ..GridConfig::default()
                })),
            },
            ServerMsg::Recall {
                cells: vec![(12, [1, 0]), (13, [2, 1])],
            },
            ServerMsg::Lobby {
                seats: vec![
                    SeatInfo {
                        role: Role::Medic,
                        name: Some("Ada".into()),
                        ai: false,
                        connected: true,
                        ready: true,
                    },
                    SeatInfo {
                        role: Role::Engineer,
                        name: None,
                        ai: true,
                        connected: false,
                        ready: false,
                    },
                ],
            },
            ServerMsg::Frame {
                frame: Box::new(a_frame()),
            },
            ServerMsg::Delta {
                delta: Box::new(FrameDelta::between(&PlayerFrame::default(), &a_frame())),
            },
            ServerMsg::Log {
                lines: crate::log::parse_log(&a_log()).unwrap(),
            },
            ServerMsg::Pong {
                nonce: 7,
                client_ms: 123_456,
                tick: 99,
            },
            ServerMsg::Ended {
                score: 120,
                evacuated: VictimCounts { a: 3, b: 2, c: 1 },
                reason: StopReason::Completed,
            },
            ServerMsg::Error {
                code: ErrorCode::RoleTaken,
                message: "the engineer's seat is taken".into(),
            },
        ]
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn every_client_message_round_trips() {
        for m in client_examples() {
            let text = m.encode();
            assert_eq!(ClientMsg::decode(&text).unwrap(), m, "{text}");
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn every_server_message_round_trips() {
        for m in server_examples() {
            let text = m.encode();
            assert_eq!(ServerMsg::decode(&text).unwrap(), m, "{text}");
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_frame_carries_the_chat_and_fits_the_limit() {
        let f = a_frame();
        assert!(f.chat.iter().any(|c| c.sender == "p" && c.text == "hello"));
        let text = ServerMsg::Frame { frame: Box::new(f) }.encode();
        assert!(text.len() < MAX_MESSAGE_BYTES, "{} bytes", text.len());
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn messages_are_tagged_by_type() {
        assert_eq!(ClientMsg::Start.encode(), r#"{"type":"start"}"#);
        assert_eq!(
            ClientMsg::Ping {
                nonce: 1,
                client_ms: 2
            }
            .encode(),
            r#"{"type":"ping","nonce":1,"client_ms":2}"#
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn bad_messages_name_what_is_wrong() {
        let e = ClientMsg::decode(r#"{"type":"input","tick":"soon"}"#).unwrap_err();
        assert_eq!(e.code(), ErrorCode::BadMessage);
        assert!(e.to_string().contains("input message"), "{e}");
        assert!(e.to_string().contains("\"soon\""), "{e}");
        let e = ClientMsg::decode(r#"{"type":"input","input":{"action":"still"}}"#).unwrap_err();
        assert!(e.to_string().contains("missing field `tick`"), "{e}");
        let e = ClientMsg::decode(r#"{"type":"fly"}"#).unwrap_err();
        assert!(e.to_string().contains("fly"), "{e}");
        let e =
            ClientMsg::decode(r#"{"type":"ping","nonce":1,"client_ms":2,"extra":1}"#).unwrap_err();
        assert!(e.to_string().contains("extra"), "{e}");
        assert!(ClientMsg::decode("not json").is_err());
        assert!(ClientMsg::decode("").is_err());
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn limits_are_enforced() {
        let big = format!(
            r#"{{"type":"chat","text":"{}"}}"#,
            "x".repeat(MAX_MESSAGE_BYTES)
        );
        let e = ClientMsg::decode(&big).unwrap_err();
        assert_eq!(e.code(), ErrorCode::TooLarge);
        let long = format!(
            r#"{{"type":"chat","text":"{}"}}"#,
            "é".repeat(MAX_CHAT_CHARS + 1)
        );
        let e = ClientMsg::decode(&long).unwrap_err();
        assert_eq!(
            e,
            ProtocolError::ChatTooLong {
                chars: MAX_CHAT_CHARS + 1
            }
        );
        assert!(matches!(
            ServerMsg::refusal(&e),
            ServerMsg::Error {
                code: ErrorCode::BadMessage,
                ..
            }
        ));
        let ok = format!(
            r#"{{"type":"chat","text":"{}"}}"#,
            "é".repeat(MAX_CHAT_CHARS)
        );
        assert!(ClientMsg::decode(&ok).is_ok());
        // A page's report: bounded numbers, no unknown fields.
        let report = |rtt: u64| format!(r#"{{"type":"report","rtt_ms":{rtt},"hidden":true}}"#);
        assert!(ClientMsg::decode(&report(u64::from(MAX_REPORTED))).is_ok());
        let e = ClientMsg::decode(&report(u64::from(MAX_REPORTED) + 1)).unwrap_err();
        assert_eq!(e.code(), ErrorCode::BadMessage);
        assert!(e.to_string().contains("rtt_ms"), "{e}");
        assert!(ClientMsg::decode(r#"{"type":"report","rtt_ms":-1,"hidden":false}"#).is_err());
        assert!(ClientMsg::decode(r#"{"type":"report","rtt_ms":5}"#).is_err());
        assert!(ClientMsg::decode(r#"{"type":"report","hidden":false,"x":1}"#).is_err());
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn the_version_of_a_hello_is_read_whatever_its_shape() {
        // A later version may add fields this one refuses; its version is
        // still read, so the server can say why it refuses.
        let future = r#"{"type":"hello","protocol":99,"team":"A","name":"x","colour":"red"}"#;
        assert!(ClientMsg::decode(future).is_err());
        assert_eq!(peek_protocol(future), Some(99));
        let now = ClientMsg::Hello {
            protocol: PROTOCOL_VERSION,
            team: "A".into(),
            role: None,
            name: "x".into(),
            resume: None,
            options: None,
        }
        .encode();
        assert_eq!(peek_protocol(&now), Some(PROTOCOL_VERSION));
        assert_eq!(peek_protocol(r#"{"type":"start"}"#), None);
        assert_eq!(
            peek_protocol(r#"{"type":"watch","protocol":1,"session":7}"#),
            Some(1)
        );
        assert_eq!(peek_protocol("[]"), None);
    }

    /// Decoding untrusted text never panics: random bytes, and every valid
    /// message cut, spliced and with characters replaced, either decode to a
    /// message that re-encodes to itself or give an error with a code.
    #[cfg(not(target_arch = "wasm32"))]
    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        fn check(text: &str) {
            match ClientMsg::decode(text) {
                Ok(m) => assert_eq!(ClientMsg::decode(&m.encode()).unwrap(), m),
                Err(e) => assert!(!e.to_string().is_empty()),
            }
            match ServerMsg::decode(text) {
                Ok(m) => assert_eq!(ServerMsg::decode(&m.encode()).unwrap(), m),
                Err(e) => {
                    let _ = ServerMsg::refusal(&e).encode();
                }
            }
            let _ = peek_protocol(text);
        }

        /// One encoding of every example message (built once: a frame takes a
        /// short trial to make).
        fn valid() -> &'static [String] {
            static VALID: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
            VALID.get_or_init(|| {
                let mut v: Vec<String> = client_examples().iter().map(ClientMsg::encode).collect();
                v.extend(server_examples().iter().map(ServerMsg::encode));
                v
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(3000))]
            #[test]
            fn arbitrary_text_is_refused_cleanly(text in ".{0,200}") {
                check(&text);
            }

            #[test]
            fn damaged_messages_are_refused_cleanly(
                which in 0usize..19,
                cut in 0usize..4000,
                at in 0usize..4000,
                with in "[\\{}\\[\\]\",:0-9a-z_ -]{0,6}",
            ) {
                let all = valid();
                let m = &all[which % all.len()];
                let bytes: Vec<char> = m.chars().collect();
                let cut = cut % (bytes.len() + 1);
                let at = at % (bytes.len() + 1);
                let truncated: String = bytes[..cut].iter().collect();
                check(&truncated);
                let mut spliced: String = bytes[..at].iter().collect();
                spliced.push_str(&with);
                spliced.extend(&bytes[(at + with.len()).min(bytes.len())..]);
                check(&spliced);
            }
        }
    }
}
