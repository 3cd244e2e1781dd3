//! Reading a log: one [`Message`] per line, with errors that name the line
//! and the field.

use super::schema::{
    Data, EventData, EventDetail, Header, Message, Msg, Topic, VERSION, parse_timestamp,
};
use serde::Deserialize;
use serde::de::DeserializeOwned;

/// A line of a log that cannot be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct LogError {
    /// 1-based line number.
    pub line: usize,
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMessage {
    header: Header,
    msg: Msg,
    data: serde_json::Value,
}

#[derive(Deserialize)]
struct RawEventData {
    step: u32,
    mission_timer: String,
    elapsed_milliseconds: u64,
    participant_id: Option<String>,
    agent: Option<u8>,
    x: Option<i32>,
    z: Option<i32>,
    #[serde(flatten)]
    rest: serde_json::Map<String, serde_json::Value>,
}

/// Deserializes `data` (or a part of it), naming the offending field.
fn de<T: DeserializeOwned>(v: serde_json::Value) -> Result<T, String> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        if path == "." {
            format!("data: {}", e.inner())
        } else {
            format!("data.{path}: {}", e.inner())
        }
    })
}

impl TryFrom<RawMessage> for Message {
    type Error = String;

    fn try_from(raw: RawMessage) -> Result<Message, String> {
        let RawMessage { header, msg, data } = raw;
        if header.version != VERSION {
            return Err(format!(
                "header.version: expected `{VERSION}`, found `{}`",
                header.version
            ));
        }
        if msg.version != VERSION {
            return Err(format!(
                "msg.version: expected `{VERSION}`, found `{}`",
                msg.version
            ));
        }
        if parse_timestamp(&header.timestamp).is_none() {
            return Err(format!(
                "header.timestamp: `{}` is not an ISO-8601 UTC time like 2024-02-29T13:05:00.250Z",
                header.timestamp
            ));
        }
        let Some(topic) = Topic::of(&header.message_type, &msg.sub_type) else {
            return Err(format!(
                "unknown topic: message_type `{}` with sub_type `{}`",
                header.message_type, msg.sub_type
            ));
        };
        let data = match topic {
            Topic::TrialStart => Data::TrialStart(Box::new(de(data)?)),
            Topic::State => Data::State(de(data)?),
            Topic::Event => {
                let r: RawEventData = de(data)?;
                Data::Event(EventData {
                    step: r.step,
                    mission_timer: r.mission_timer,
                    elapsed_milliseconds: r.elapsed_milliseconds,
                    participant_id: r.participant_id,
                    agent: r.agent,
                    x: r.x,
                    z: r.z,
                    detail: EventDetail::decode(&msg.sub_type, serde_json::Value::Object(r.rest))?,
                })
            }
            Topic::Chat => Data::Chat(de(data)?),
            Topic::Intervention => Data::Intervention(de(data)?),
            Topic::Withheld => Data::Withheld(de(data)?),
            Topic::Seat => Data::Seat(de(data)?),
            Topic::TrialStop => Data::TrialStop(de(data)?),
        };
        Ok(Message { header, msg, data })
    }
}

impl EventDetail {
    /// Reads the kind-specific fields of the event `sub_type`.
    fn decode(sub_type: &str, v: serde_json::Value) -> Result<EventDetail, String> {
        Ok(match sub_type {
            "Event:MissionState" => EventDetail::MissionState(de(v)?),
            "Event:RubbleDestroyed" => EventDetail::RubbleDestroyed(de(v)?),
            "Event:Triage" => EventDetail::Triage(de(v)?),
            "Event:VictimPickedUp" => EventDetail::VictimPickedUp(de(v)?),
            "Event:VictimPlaced" => EventDetail::VictimPlaced(de(v)?),
            "Event:VictimEvacuated" => EventDetail::VictimEvacuated(de(v)?),
            "Event:VictimHandedOver" => EventDetail::VictimHandedOver(de(v)?),
            "Event:MarkerPlaced" => EventDetail::MarkerPlaced(de(v)?),
            "Event:MarkerRemoved" => EventDetail::MarkerRemoved(de(v)?),
            "Event:RubbleCollapse" => EventDetail::RubbleCollapse(de(v)?),
            "Event:Signal" => EventDetail::Signal(de(v)?),
            "Event:Perturbation" => EventDetail::Perturbation(de(v)?),
            "Event:ActionRefused" => EventDetail::ActionRefused(de(v)?),
            other => return Err(format!("msg.sub_type: unknown event `{other}`")),
        })
    }
}

impl Message {
    /// Reads one line; the error names the field.
    pub fn from_line(line: &str) -> Result<Message, String> {
        let de = &mut serde_json::Deserializer::from_str(line);
        let raw: RawMessage = serde_path_to_error::deserialize(de).map_err(|e| {
            let inner = e.inner();
            let text = inner.to_string();
            // serde_json appends " at line 1 column N"; keep only the column.
            let text = match text.rfind(" at line ") {
                Some(k) => text[..k].to_string(),
                None => text,
            };
            let path = e.path().to_string();
            if path == "." || inner.is_syntax() || inner.is_eof() {
                format!("invalid JSON at column {}: {text}", inner.column())
            } else {
                format!("{path}: {text}")
            }
        })?;
        Message::try_from(raw)
    }
}

/// Reads a log: one message per line. A final newline is allowed; any other
/// empty line is an error, so message `i` is on line `i + 1`.
pub fn parse_log(text: &str) -> Result<Vec<Message>, LogError> {
    let body = text.strip_suffix('\n').unwrap_or(text);
    if body.is_empty() {
        return Ok(Vec::new());
    }
    body.split('\n')
        .enumerate()
        .map(|(i, line)| {
            let line = line.strip_suffix('\r').unwrap_or(line);
            let err = |message: String| LogError {
                line: i + 1,
                message,
            };
            if line.trim().is_empty() {
                return Err(err("empty line".to_string()));
            }
            Message::from_line(line).map_err(err)
        })
        .collect()
}
