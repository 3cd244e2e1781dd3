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
//! shape. A client's first message is [`ClientMsg::Hello`], whose
//! `protocol` field keeps its name and meaning in every version, so a server
//! can always read it (with [`peek_protocol`] even when the rest of the
//! message does not parse) and answer a mismatch with
//! [`ErrorCode::VersionMismatch`] instead of hanging.
//!
//! Decoding never panics and never trusts its input: [`ClientMsg::decode`]
//! and [`ServerMsg::decode`] refuse messages over [`MAX_MESSAGE_BYTES`] and
//! name the field that is wrong.

use crate::grid::AgentInput;
use crate::log::{StopReason, VictimCounts};
use crate::role::Role;
use crate::trial::PlayerFrame;
use serde::{Deserialize, Serialize};

/// Changes whenever a message changes shape.
pub const PROTOCOL_VERSION: u32 = 1;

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
    },
    /// Ready to start (the trial starts when every human seat is ready).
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
}

/// What the server sends one participant.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ServerMsg {
    /// The participant holds `role` in `team`; `resume` takes the seat back
    /// after a lost connection.
    Welcome {
        protocol: u32,
        team: String,
        seat: u8,
        role: Role,
        resume: String,
    },
    /// Who holds which seat (sent on every change before the start).
    Lobby { seats: Vec<SeatInfo> },
    /// What the participant may know after a tick.
    Frame { frame: Box<PlayerFrame> },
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

/// The `protocol` of a hello message, read even when the rest of it does not
/// parse in this version (`None`: not a hello message at all).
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
    (p.kind == "hello").then_some(p.protocol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Action, GridConfig, MarkerCommand, MarkerKind, N_AGENTS};
    use crate::trial::{Seat, Trial, TrialConfig};

    fn client_examples() -> Vec<ClientMsg> {
        vec![
            ClientMsg::Hello {
                protocol: PROTOCOL_VERSION,
                team: "ABCD".into(),
                role: Some(Role::Engineer),
                name: "Ada".into(),
                resume: None,
            },
            ClientMsg::Hello {
                protocol: PROTOCOL_VERSION,
                team: "ABCD".into(),
                role: None,
                name: "Bo".into(),
                resume: Some("token".into()),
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

    fn server_examples() -> Vec<ServerMsg> {
        vec![
            ServerMsg::Welcome {
                protocol: PROTOCOL_VERSION,
                team: "ABCD".into(),
                seat: 1,
                role: Role::Engineer,
                resume: "token".into(),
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
        }
        .encode();
        assert_eq!(peek_protocol(&now), Some(PROTOCOL_VERSION));
        assert_eq!(peek_protocol(r#"{"type":"start"}"#), None);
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
                which in 0usize..13,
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
