//! Session logs: the record of one trial, one JSON object per line.
//!
//! Every producer (the generator, the browser, the server) writes this format
//! through a [`Recorder`], and [`replay`] re-simulates a log and checks that it
//! reproduces what was recorded. The format is documented, with an example of
//! every line, in `docs/session-log.md`, and `docs/session-log.schema.json` is
//! a JSON Schema for one line.
//!
//! Each line is a [`Message`]: an envelope in the spirit of the ASIST testbed's
//! message bus (`header {timestamp, message_type, version}`,
//! `msg {trial_id, source, sub_type, version}`) around a topic's `data`.
//!
//! Nothing here reads the clock: producers pass every timestamp in, as unix
//! milliseconds, and [`format_timestamp`] turns it into ISO-8601 UTC text. With
//! a synthetic clock a log is byte-for-byte reproducible. No serialized type
//! holds a hash map, so field order is the declaration order everywhere.

use crate::grid::config::{GridConfig, Role};
use crate::grid::event::{
    Action, AgentInput, Event, EventKind, MarkerKind, Phase, Refusal, SignalResult,
};
use crate::grid::sim::{GridSim, HZ, N_AGENTS, VictimState};
use crate::map::VictimType;
use crate::seed::EpisodeSeeds;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// `data.format` of the trial-start message.
pub const FORMAT: &str = "usar-session-log/1";
/// `header.version` and `msg.version` of every message.
pub const VERSION: &str = "1.0";
/// Milliseconds of simulated time per step.
pub const MS_PER_STEP: u64 = 1000 / HZ as u64;

// ----- the envelope -----

/// `header`: when the message was produced and what kind it is.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// ISO-8601 UTC with milliseconds, `2024-02-29T13:05:00.250Z`.
    pub timestamp: String,
    /// `trial`, `observation`, `event`, `chat` or `agent`.
    pub message_type: String,
    pub version: String,
}

/// `msg`: which trial, who produced it, and the topic's sub-type.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Msg {
    pub trial_id: String,
    /// The producer, e.g. `usar-generate`, `usar-web`, `usar-server`.
    pub source: String,
    /// `start`, `stop`, `state`, `Event:…`, `Chat:Message`, `Intervention:Chat`.
    pub sub_type: String,
    pub version: String,
}

/// One line of a session log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawMessage")]
pub struct Message {
    pub header: Header,
    pub msg: Msg,
    pub data: Data,
}

/// The payload of a message; which variant is given by `msg.sub_type`.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Data {
    TrialStart(Box<TrialStart>),
    State(StateData),
    Event(EventData),
    Chat(ChatData),
    Intervention(InterventionData),
    TrialStop(TrialStop),
}

/// The topics of a session log, as (`header.message_type`, `msg.sub_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    TrialStart,
    State,
    Event,
    Chat,
    Intervention,
    TrialStop,
}

impl Topic {
    pub const ALL: [Topic; 6] = [
        Topic::TrialStart,
        Topic::State,
        Topic::Event,
        Topic::Chat,
        Topic::Intervention,
        Topic::TrialStop,
    ];

    pub fn message_type(self) -> &'static str {
        match self {
            Topic::TrialStart | Topic::TrialStop => "trial",
            Topic::State => "observation",
            Topic::Event => "event",
            Topic::Chat => "chat",
            Topic::Intervention => "agent",
        }
    }

    /// The fixed sub-type (events have one per kind, see [`EventDetail::sub_type`]).
    pub fn sub_type(self) -> Option<&'static str> {
        match self {
            Topic::TrialStart => Some("start"),
            Topic::TrialStop => Some("stop"),
            Topic::State => Some("state"),
            Topic::Event => None,
            Topic::Chat => Some("Chat:Message"),
            Topic::Intervention => Some("Intervention:Chat"),
        }
    }

    /// The topic of a (message_type, sub_type) pair.
    pub fn of(message_type: &str, sub_type: &str) -> Option<Topic> {
        let topic = if EventDetail::SUB_TYPES.contains(&sub_type) {
            Topic::Event
        } else {
            *Topic::ALL.iter().find(|t| t.sub_type() == Some(sub_type))?
        };
        (topic.message_type() == message_type).then_some(topic)
    }
}

impl Data {
    pub fn topic(&self) -> Topic {
        match self {
            Data::TrialStart(_) => Topic::TrialStart,
            Data::State(_) => Topic::State,
            Data::Event(_) => Topic::Event,
            Data::Chat(_) => Topic::Chat,
            Data::Intervention(_) => Topic::Intervention,
            Data::TrialStop(_) => Topic::TrialStop,
        }
    }

    /// The `msg.sub_type` this payload goes with.
    pub fn sub_type(&self) -> &'static str {
        match self {
            Data::Event(e) => e.detail.sub_type(),
            other => other.topic().sub_type().unwrap_or_default(),
        }
    }
}

// ----- trial start and stop -----

/// Human or software player.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlayerKind {
    Human,
    Ai,
}

/// A player as the producer describes it; the recorder adds the role.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlayerSpec {
    /// The id events name the player by (`participant_id`).
    pub participant_id: String,
    /// Display name.
    pub name: String,
    pub kind: PlayerKind,
}

impl PlayerSpec {
    /// A player whose participant id is its name.
    pub fn new(kind: PlayerKind, name: impl Into<String>) -> PlayerSpec {
        let name = name.into();
        PlayerSpec {
            participant_id: name.clone(),
            name,
            kind,
        }
    }

    /// Three software players named by role and index (`medic-0`, `engineer-1`, …).
    pub fn ai_team(config: &GridConfig) -> [PlayerSpec; N_AGENTS] {
        std::array::from_fn(|i| {
            PlayerSpec::new(PlayerKind::Ai, format!("{}-{i}", config.roles[i].name()))
        })
    }
}

/// A player as recorded in the trial-start message.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Player {
    /// Agent index in the simulator (0, 1, 2); also the index in every `players` array.
    pub agent: u8,
    pub participant_id: String,
    pub name: String,
    pub kind: PlayerKind,
    pub role: Role,
    /// `Medical_Specialist`, `Engineering_Specialist` or `Transport_Specialist`.
    pub testbed_role: String,
    /// Marker colour of the role (`red`, `blue`, `green`).
    pub colour: String,
}

/// `data` of the trial-start message (`trial` / `start`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialStart {
    /// [`FORMAT`].
    pub format: String,
    pub mission: String,
    pub region: String,
    /// Steps per second (4).
    pub step_hz: u32,
    /// Steps of the planning stage (0 without one).
    pub planning_steps: u32,
    /// Steps of the whole trial, planning included.
    pub total_steps: u32,
    pub config: GridConfig,
    pub seeds: EpisodeSeeds,
    pub players: [Player; N_AGENTS],
    /// Where the players stand before the first step.
    pub initial_players: [PlayerState; N_AGENTS],
}

/// Why a trial stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The mission clock ran out (the simulator is done).
    Completed,
    /// Stopped before the end (players left, a tool was interrupted).
    Aborted,
}

/// Victims per type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictimCounts {
    #[serde(rename = "A")]
    pub a: u32,
    #[serde(rename = "B")]
    pub b: u32,
    #[serde(rename = "C")]
    pub c: u32,
}

impl VictimCounts {
    /// Victims the simulator has evacuated (to the right zone), per type.
    pub fn evacuated(sim: &GridSim) -> VictimCounts {
        let mut n = VictimCounts::default();
        for v in sim.victims() {
            if v.state == VictimState::Evacuated {
                match v.victim_type {
                    VictimType::A => n.a += 1,
                    VictimType::B => n.b += 1,
                    VictimType::C => n.c += 1,
                }
            }
        }
        n
    }
}

/// `data` of the trial-stop message (`trial` / `stop`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialStop {
    /// Steps taken.
    pub step: u32,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    /// Team score M1.
    pub score: u32,
    pub evacuated: VictimCounts,
    /// [`GridSim::state_hash`] as 16 lowercase hex digits.
    pub state_hash: String,
    pub reason: StopReason,
}

// ----- per-step state -----

/// Where a player is, in Minecraft coordinates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlayerState {
    pub x: i32,
    pub z: i32,
    /// Minecraft yaw in degrees (0 south, 90 west, 180 north, 270 east).
    pub yaw: f32,
    /// Id of the carried victim (`v07`), or null.
    pub carrying: Option<String>,
}

/// `data` of a state message (`observation` / `state`): the inputs of one
/// step and the players after it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateData {
    /// Steps taken, this one included (the first step is 1).
    pub step: u32,
    /// Phase after the step.
    pub phase: Phase,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    pub players: [PlayerState; N_AGENTS],
    /// What each agent did in this step.
    pub inputs: [AgentInput; N_AGENTS],
    /// Team score M1 after the step.
    pub score: u32,
}

// ----- events -----

/// `data` of an event message (`event` / `Event:…`): the fields every event
/// has, and those of its kind.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EventData {
    /// The step whose state message precedes this event.
    pub step: u32,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    /// The acting player; null for what the environment does.
    pub participant_id: Option<String>,
    /// The acting agent's index; null for the environment.
    pub agent: Option<u8>,
    /// Minecraft x/z of the cell the event is about; null when it has none.
    pub x: Option<i32>,
    pub z: Option<i32>,
    #[serde(flatten)]
    pub detail: EventDetail,
}

/// The kind-specific fields of an event; `msg.sub_type` names the kind.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum EventDetail {
    /// `Event:MissionState`: planning ended (`phase` mission) or the mission ended.
    MissionState(MissionState),
    /// `Event:RubbleDestroyed`: the engineer removed one block.
    RubbleDestroyed(RubbleDestroyed),
    /// `Event:Triage`: a medic toggle on a victim.
    Triage(Triage),
    /// `Event:VictimPickedUp`.
    VictimPickedUp(VictimMoved),
    /// `Event:VictimPlaced`: a carried victim was put down.
    VictimPlaced(VictimMoved),
    /// `Event:VictimEvacuated`: success is false for a wrong zone.
    VictimEvacuated(VictimEvacuated),
    /// `Event:VictimHandedOver` (the `swap` action).
    VictimHandedOver(VictimHandedOver),
    /// `Event:MarkerPlaced`.
    MarkerPlaced(MarkerPlaced),
    /// `Event:MarkerRemoved`.
    MarkerRemoved(MarkerRemoved),
    /// `Event:RubbleCollapse`: a threat plate fired.
    RubbleCollapse(RubbleCollapse),
    /// `Event:Signal`: the transporter stepped on a signal plate.
    Signal(Signal),
    /// `Event:Perturbation`: scheduled rubble, blackout start and stop.
    Perturbation(Perturbation),
    /// `Event:ActionRefused`: an action that did nothing, and why.
    ActionRefused(ActionRefused),
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionState {
    /// The phase now begun: `mission` or `ended`.
    pub phase: Phase,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RubbleDestroyed {
    /// Blocks left on the cell.
    pub remaining: u8,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Triage {
    pub victim_id: String,
    /// `victim_a`, `victim_b`, `victim_c`.
    #[serde(rename = "type")]
    pub victim_type: String,
    /// `IN_PROGRESS` or `SUCCESSFUL`.
    pub triage_state: String,
    /// Consecutive toggles so far (the config's `triage_toggles` when successful).
    pub toggles: u32,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictimMoved {
    pub victim_id: String,
    /// `victim_a` … or `victim_saved_a` … once stabilized.
    #[serde(rename = "type")]
    pub victim_type: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictimEvacuated {
    pub victim_id: String,
    #[serde(rename = "type")]
    pub victim_type: String,
    /// Victim type of the zone faced.
    pub zone: VictimType,
    pub success: bool,
    /// Points added to the team score.
    pub points: u32,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictimHandedOver {
    pub victim_id: String,
    #[serde(rename = "type")]
    pub victim_type: String,
    pub receiver_agent: u8,
    pub receiver_participant_id: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerPlaced {
    /// The testbed's block name, `{colour}_{kind}` (`red_sos`).
    #[serde(rename = "type")]
    pub marker_type: String,
    pub marker: MarkerKind,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerRemoved {
    /// `{placer's colour}_{kind}`.
    #[serde(rename = "type")]
    pub marker_type: String,
    pub marker: MarkerKind,
    pub placer_agent: u8,
    pub placer_participant_id: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RubbleCollapse {
    /// Threat plate id from the mission file.
    pub plate_id: String,
    /// Cells that received rubble.
    pub cells: u16,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signal {
    /// Index of the signal plate in the mission.
    pub plate: u16,
    pub result: SignalResult,
    /// The testbed's text: `No Victim Detected`, `Regular Victim Detected`, `Critical Victim Detected`.
    pub message: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Perturbation {
    /// `rubble` or `blackout`.
    #[serde(rename = "type")]
    pub perturbation_type: String,
    /// `start` or `stop`.
    pub mission_state: String,
    /// Cells that received rubble (rubble only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells: Option<u16>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionRefused {
    pub action: Action,
    pub reason: Refusal,
}

impl EventDetail {
    /// Every event sub-type, in the order of the variants.
    pub const SUB_TYPES: [&'static str; 13] = [
        "Event:MissionState",
        "Event:RubbleDestroyed",
        "Event:Triage",
        "Event:VictimPickedUp",
        "Event:VictimPlaced",
        "Event:VictimEvacuated",
        "Event:VictimHandedOver",
        "Event:MarkerPlaced",
        "Event:MarkerRemoved",
        "Event:RubbleCollapse",
        "Event:Signal",
        "Event:Perturbation",
        "Event:ActionRefused",
    ];

    pub fn sub_type(&self) -> &'static str {
        let i = match self {
            EventDetail::MissionState(_) => 0,
            EventDetail::RubbleDestroyed(_) => 1,
            EventDetail::Triage(_) => 2,
            EventDetail::VictimPickedUp(_) => 3,
            EventDetail::VictimPlaced(_) => 4,
            EventDetail::VictimEvacuated(_) => 5,
            EventDetail::VictimHandedOver(_) => 6,
            EventDetail::MarkerPlaced(_) => 7,
            EventDetail::MarkerRemoved(_) => 8,
            EventDetail::RubbleCollapse(_) => 9,
            EventDetail::Signal(_) => 10,
            EventDetail::Perturbation(_) => 11,
            EventDetail::ActionRefused(_) => 12,
        };
        EventDetail::SUB_TYPES[i]
    }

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

// ----- chat and interventions -----

/// `data` of a chat message (`chat` / `Chat:Message`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChatData {
    /// Steps taken when the message was sent.
    pub step: u32,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    /// Participant id (or advisor id) of the sender.
    pub sender: String,
    /// Participant ids it is addressed to (empty: everyone).
    pub addressees: Vec<String>,
    pub text: String,
}

/// An advisor's chat intervention, as a producer hands it to the recorder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Intervention {
    pub id: String,
    /// The advisor (ASI) id, e.g. `ASI_USAR_advisor`.
    pub advisor: String,
    /// The text shown to the receivers.
    pub content: String,
    /// Participant ids that see it.
    pub receivers: Vec<String>,
    /// Why the advisor intervened.
    pub explanation: String,
}

/// `data` of an intervention message (`agent` / `Intervention:Chat`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterventionData {
    pub id: String,
    /// Steps taken when the intervention was created.
    pub created: u32,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    pub advisor: String,
    pub content: String,
    pub receivers: Vec<String>,
    pub explanation: String,
}

// ----- timestamps and clocks -----

/// Days since 1970-01-01 to a proleptic Gregorian (year, month, day).
pub fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097); // [0, 146096]
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // [0, 399]
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // [0, 365]
    let mp = (5 * doy + 2) / 153; // [0, 11], March = 0
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// Days since 1970-01-01 of a proleptic Gregorian date (the inverse of [`civil_from_days`]).
pub fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = i64::from((month + 9) % 12);
    let doy = (153 * mp + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn days_in_month(year: i64, month: u32) -> u32 {
    match month {
        2 if year % 4 == 0 && (year % 100 != 0 || year % 400 == 0) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Unix milliseconds as ISO-8601 UTC with millisecond precision:
/// `1970-01-01T00:00:00.000Z`. Years outside 0..=9999 use the expanded form
/// with a sign (`+010000-01-01T…`).
pub fn format_timestamp(unix_ms: i64) -> String {
    let days = unix_ms.div_euclid(86_400_000);
    let ms = unix_ms.rem_euclid(86_400_000);
    let (y, mo, d) = civil_from_days(days);
    let (h, mi, s, milli) = (ms / 3_600_000, ms / 60_000 % 60, ms / 1000 % 60, ms % 1000);
    if (0..=9999).contains(&y) {
        format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{milli:03}Z")
    } else {
        format!("{y:+07}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{milli:03}Z")
    }
}

/// Parses what [`format_timestamp`] writes (exactly that form) back to unix milliseconds.
pub fn parse_timestamp(text: &str) -> Option<i64> {
    if !text.is_ascii() {
        return None;
    }
    let b = text.as_bytes();
    // The year: four digits, or a sign and at least six.
    let year_len = match b.first()? {
        b'+' | b'-' => 1 + b[1..].iter().take_while(|c| c.is_ascii_digit()).count(),
        _ => 4,
    };
    if b.len() != year_len + 20 || (year_len != 4 && year_len < 7) {
        return None;
    }
    let (year_text, rest) = text.split_at(year_len);
    let digits = |s: &str| -> Option<i64> {
        (!s.is_empty() && s.bytes().all(|c| c.is_ascii_digit()))
            .then(|| s.parse().ok())
            .flatten()
    };
    let year = match year_text.as_bytes()[0] {
        b'+' => digits(&year_text[1..])?,
        b'-' => -digits(&year_text[1..])?,
        _ => digits(year_text)?,
    };
    if year_len != 4 && (0..=9999).contains(&year) {
        return None; // not the form format_timestamp writes
    }
    let r = rest.as_bytes();
    let seps = [
        (0, b'-'),
        (3, b'-'),
        (6, b'T'),
        (9, b':'),
        (12, b':'),
        (15, b'.'),
    ];
    if seps.iter().any(|&(i, c)| r[i] != c) || r[19] != b'Z' {
        return None;
    }
    let month = digits(&rest[1..3])? as u32;
    let day = digits(&rest[4..6])? as u32;
    let (h, mi, s, ms) = (
        digits(&rest[7..9])?,
        digits(&rest[10..12])?,
        digits(&rest[13..15])?,
        digits(&rest[16..19])?,
    );
    if !(1..=12).contains(&month)
        || day == 0
        || day > days_in_month(year, month)
        || h > 23
        || mi > 59
        || s > 59
    {
        return None;
    }
    let days = i128::from(days_from_civil(year, month, day));
    let total = days * 86_400_000 + i128::from(((h * 60 + mi) * 60 + s) * 1000 + ms);
    i64::try_from(total).ok()
}

/// The testbed's countdown `m : ss` after `step` of `total_steps` steps
/// (seconds left, rounded up: `17 : 00` at the start, `0 : 00` at the end).
pub fn mission_timer(total_steps: u32, step: u32) -> String {
    let left_ms = u64::from(total_steps.saturating_sub(step)) * MS_PER_STEP;
    let s = left_ms.div_ceil(1000);
    format!("{} : {:02}", s / 60, s % 60)
}

/// Simulated milliseconds since the trial started, after `step` steps.
pub fn elapsed_milliseconds(step: u32) -> u64 {
    u64::from(step) * MS_PER_STEP
}

/// A state hash as it is written in logs: 16 lowercase hex digits.
pub fn hash_hex(hash: u64) -> String {
    format!("{hash:016x}")
}

// ----- building messages from the simulator -----

fn victim_label(t: VictimType, saved: bool) -> String {
    let t = match t {
        VictimType::A => "a",
        VictimType::B => "b",
        VictimType::C => "c",
    };
    if saved {
        format!("victim_saved_{t}")
    } else {
        format!("victim_{t}")
    }
}

fn players_of(sim: &GridSim) -> [PlayerState; N_AGENTS] {
    let b = sim.building();
    std::array::from_fn(|i| {
        let a = &sim.agents()[i];
        let (x, z) = b.xz(a.cell);
        PlayerState {
            x,
            z,
            yaw: a.dir.yaw(),
            carrying: a.carrying.map(|v| sim.victims()[v as usize].id.clone()),
        }
    })
}

fn state_data(sim: &GridSim, inputs: &[AgentInput; N_AGENTS]) -> StateData {
    let step = sim.step_count();
    StateData {
        step,
        phase: sim.phase(),
        mission_timer: mission_timer(sim.total_steps(), step),
        elapsed_milliseconds: elapsed_milliseconds(step),
        players: players_of(sim),
        inputs: *inputs,
        score: sim.score(),
    }
}

/// The log's form of one simulator event of the step just taken.
fn event_data(sim: &GridSim, players: &[Player; N_AGENTS], e: &Event) -> EventData {
    let step = sim.step_count();
    let victim = |v: u16| &sim.victims()[v as usize];
    let saved = |v: u16| victim(v).state != VictimState::Unstabilized;
    let pid = |a: u8| players[a as usize].participant_id.clone();
    let colour = |a: u8| players[a as usize].role.colour();
    let mut located = true;
    let detail = match &e.kind {
        EventKind::PhaseChanged { phase } => {
            located = false;
            EventDetail::MissionState(MissionState { phase: *phase })
        }
        EventKind::RubbleCleared { remaining } => EventDetail::RubbleDestroyed(RubbleDestroyed {
            remaining: *remaining,
        }),
        EventKind::TriageProgress { victim: v, toggles } => EventDetail::Triage(Triage {
            victim_id: victim(*v).id.clone(),
            victim_type: victim_label(victim(*v).victim_type, false),
            triage_state: "IN_PROGRESS".to_string(),
            toggles: *toggles,
        }),
        EventKind::VictimStabilized {
            victim: v,
            victim_type,
        } => EventDetail::Triage(Triage {
            victim_id: victim(*v).id.clone(),
            victim_type: victim_label(*victim_type, false),
            triage_state: "SUCCESSFUL".to_string(),
            toggles: sim.config().triage_toggles,
        }),
        EventKind::VictimPickedUp {
            victim: v,
            victim_type,
            stabilized,
        } => EventDetail::VictimPickedUp(VictimMoved {
            victim_id: victim(*v).id.clone(),
            victim_type: victim_label(*victim_type, *stabilized),
        }),
        EventKind::VictimDropped {
            victim: v,
            victim_type,
            stabilized,
        } => EventDetail::VictimPlaced(VictimMoved {
            victim_id: victim(*v).id.clone(),
            victim_type: victim_label(*victim_type, *stabilized),
        }),
        EventKind::VictimEvacuated {
            victim: v,
            victim_type,
            zone,
            success,
            points,
        } => EventDetail::VictimEvacuated(VictimEvacuated {
            victim_id: victim(*v).id.clone(),
            victim_type: victim_label(*victim_type, saved(*v)),
            zone: VictimType::ALL[*zone as usize % 3],
            success: *success,
            points: *points,
        }),
        EventKind::VictimHandedOver { victim: v, to } => {
            EventDetail::VictimHandedOver(VictimHandedOver {
                victim_id: victim(*v).id.clone(),
                victim_type: victim_label(victim(*v).victim_type, saved(*v)),
                receiver_agent: *to,
                receiver_participant_id: pid(*to),
            })
        }
        EventKind::MarkerPlaced { marker } => EventDetail::MarkerPlaced(MarkerPlaced {
            marker_type: format!(
                "{}_{}",
                e.agent.map_or("none", colour),
                marker.testbed_name()
            ),
            marker: *marker,
        }),
        EventKind::MarkerRemoved { marker, placer } => EventDetail::MarkerRemoved(MarkerRemoved {
            marker_type: format!("{}_{}", colour(*placer), marker.testbed_name()),
            marker: *marker,
            placer_agent: *placer,
            placer_participant_id: pid(*placer),
        }),
        EventKind::Collapse { plate, cells } => EventDetail::RubbleCollapse(RubbleCollapse {
            plate_id: sim
                .mission()
                .threat_plates
                .get(*plate as usize)
                .map_or_else(|| plate.to_string(), |p| p.id.clone()),
            cells: *cells,
        }),
        EventKind::Signal { plate, result } => EventDetail::Signal(Signal {
            plate: *plate,
            result: *result,
            message: match result {
                SignalResult::NoVictim => "No Victim Detected",
                SignalResult::RegularVictim => "Regular Victim Detected",
                SignalResult::CriticalVictim => "Critical Victim Detected",
            }
            .to_string(),
        }),
        EventKind::RubbleFell { cells } => EventDetail::Perturbation(Perturbation {
            perturbation_type: "rubble".to_string(),
            mission_state: "start".to_string(),
            cells: Some(*cells),
        }),
        EventKind::BlackoutStarted | EventKind::BlackoutEnded => {
            located = false;
            EventDetail::Perturbation(Perturbation {
                perturbation_type: "blackout".to_string(),
                mission_state: if matches!(e.kind, EventKind::BlackoutStarted) {
                    "start"
                } else {
                    "stop"
                }
                .to_string(),
                cells: None,
            })
        }
        EventKind::Refused { action, reason } => EventDetail::ActionRefused(ActionRefused {
            action: *action,
            reason: *reason,
        }),
    };
    let (x, z) = if located {
        let (x, z) = sim.building().xz(e.cell);
        (Some(x), Some(z))
    } else {
        (None, None)
    };
    EventData {
        step,
        mission_timer: mission_timer(sim.total_steps(), step),
        elapsed_milliseconds: elapsed_milliseconds(step),
        participant_id: e.agent.map(pid),
        agent: e.agent,
        x,
        z,
        detail,
    }
}

fn message(trial_id: &str, source: &str, unix_ms: i64, data: Data) -> Message {
    Message {
        header: Header {
            timestamp: format_timestamp(unix_ms),
            message_type: data.topic().message_type().to_string(),
            version: VERSION.to_string(),
        },
        msg: Msg {
            trial_id: trial_id.to_string(),
            source: source.to_string(),
            sub_type: data.sub_type().to_string(),
            version: VERSION.to_string(),
        },
        data,
    }
}

// ----- the recorder -----

/// A producer used the recorder out of order.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    #[error("the simulator has already taken {step} steps; record from a fresh episode")]
    NotAtStart { step: u32 },
    #[error(
        "expected the simulator at step {expected}, found step {found}: call `step` once after every `GridSim::step`"
    )]
    StepMismatch { expected: u32, found: u32 },
    #[error("the episode has ended; nothing more to record but the stop")]
    EpisodeEnded,
    #[error("this is not the episode the recorder started with (seeds differ)")]
    OtherEpisode,
    #[error("reason `completed` but the episode is not over (step {step} of {total})")]
    NotCompleted { step: u32, total: u32 },
    #[error("the trial has been stopped")]
    Stopped,
}

/// Turns a running episode into log messages.
///
/// Create it on a fresh [`GridSim`] (from [`GridSim::new`] with the built-in
/// maps, not moved by hand), call [`Recorder::step`] right after every
/// `sim.step(&inputs)` with the same inputs, [`Recorder::chat`] and
/// [`Recorder::intervention`] whenever they happen, and [`Recorder::stop`]
/// once at the end. Each call returns the messages to append to the log.
#[derive(Clone, Debug)]
pub struct Recorder {
    trial_id: String,
    source: String,
    players: [Player; N_AGENTS],
    seeds: EpisodeSeeds,
    total_steps: u32,
    step: u32,
    stopped: bool,
}

impl Recorder {
    /// Starts recording `sim` (which must not have stepped yet); returns the
    /// recorder and the trial-start message.
    pub fn new(
        trial_id: impl Into<String>,
        source: impl Into<String>,
        sim: &GridSim,
        players: [PlayerSpec; N_AGENTS],
        start_unix_ms: i64,
    ) -> Result<(Recorder, Message), RecordError> {
        if sim.step_count() != 0 {
            return Err(RecordError::NotAtStart {
                step: sim.step_count(),
            });
        }
        let roles = sim.config().roles;
        let mut i = 0u8;
        let players = players.map(|p| {
            let role = roles[i as usize];
            let player = Player {
                agent: i,
                participant_id: p.participant_id,
                name: p.name,
                kind: p.kind,
                role,
                testbed_role: role.testbed_name().to_string(),
                colour: role.colour().to_string(),
            };
            i += 1;
            player
        });
        let config = sim.config().clone();
        let start = TrialStart {
            format: FORMAT.to_string(),
            mission: config.mission.clone(),
            region: config.region.clone(),
            step_hz: HZ,
            planning_steps: sim.planning_steps(),
            total_steps: sim.total_steps(),
            config,
            seeds: sim.seeds(),
            players: players.clone(),
            initial_players: players_of(sim),
        };
        let rec = Recorder {
            trial_id: trial_id.into(),
            source: source.into(),
            players,
            seeds: sim.seeds(),
            total_steps: sim.total_steps(),
            step: 0,
            stopped: false,
        };
        let m = rec.message(start_unix_ms, Data::TrialStart(Box::new(start)));
        Ok((rec, m))
    }

    pub fn trial_id(&self) -> &str {
        &self.trial_id
    }

    pub fn players(&self) -> &[Player; N_AGENTS] {
        &self.players
    }

    /// Steps recorded so far.
    pub fn steps(&self) -> u32 {
        self.step
    }

    fn message(&self, unix_ms: i64, data: Data) -> Message {
        message(&self.trial_id, &self.source, unix_ms, data)
    }

    fn check_open(&self) -> Result<(), RecordError> {
        if self.stopped {
            Err(RecordError::Stopped)
        } else {
            Ok(())
        }
    }

    /// Records the step just taken with `inputs`: its state message, then one
    /// message per event of [`GridSim::events`].
    pub fn step(
        &mut self,
        sim: &GridSim,
        inputs: &[AgentInput; N_AGENTS],
        unix_ms: i64,
    ) -> Result<Vec<Message>, RecordError> {
        self.check_open()?;
        if sim.seeds() != self.seeds {
            return Err(RecordError::OtherEpisode);
        }
        if sim.step_count() != self.step + 1 {
            if sim.done() && sim.step_count() == self.step {
                return Err(RecordError::EpisodeEnded);
            }
            return Err(RecordError::StepMismatch {
                expected: self.step + 1,
                found: sim.step_count(),
            });
        }
        self.step += 1;
        let mut out = Vec::with_capacity(1 + sim.events().len());
        out.push(self.message(unix_ms, Data::State(state_data(sim, inputs))));
        for e in sim.events() {
            let data = Data::Event(event_data(sim, &self.players, e));
            out.push(self.message(unix_ms, data));
        }
        Ok(out)
    }

    /// A chat message sent now (after the steps recorded so far).
    pub fn chat(
        &self,
        sender: impl Into<String>,
        addressees: Vec<String>,
        text: impl Into<String>,
        unix_ms: i64,
    ) -> Result<Message, RecordError> {
        self.check_open()?;
        let data = ChatData {
            step: self.step,
            mission_timer: mission_timer(self.total_steps, self.step),
            elapsed_milliseconds: elapsed_milliseconds(self.step),
            sender: sender.into(),
            addressees,
            text: text.into(),
        };
        Ok(self.message(unix_ms, Data::Chat(data)))
    }

    /// An advisor's chat intervention created now.
    pub fn intervention(
        &self,
        intervention: Intervention,
        unix_ms: i64,
    ) -> Result<Message, RecordError> {
        self.check_open()?;
        let Intervention {
            id,
            advisor,
            content,
            receivers,
            explanation,
        } = intervention;
        let data = InterventionData {
            id,
            created: self.step,
            mission_timer: mission_timer(self.total_steps, self.step),
            elapsed_milliseconds: elapsed_milliseconds(self.step),
            advisor,
            content,
            receivers,
            explanation,
        };
        Ok(self.message(unix_ms, Data::Intervention(data)))
    }

    /// The trial-stop message; nothing can be recorded after it.
    pub fn stop(
        &mut self,
        sim: &GridSim,
        reason: StopReason,
        unix_ms: i64,
    ) -> Result<Message, RecordError> {
        self.check_open()?;
        if sim.seeds() != self.seeds {
            return Err(RecordError::OtherEpisode);
        }
        if sim.step_count() != self.step {
            return Err(RecordError::StepMismatch {
                expected: self.step,
                found: sim.step_count(),
            });
        }
        if reason == StopReason::Completed && !sim.done() {
            return Err(RecordError::NotCompleted {
                step: sim.step_count(),
                total: sim.total_steps(),
            });
        }
        self.stopped = true;
        Ok(self.message(unix_ms, Data::TrialStop(stop_data(sim, reason))))
    }
}

fn stop_data(sim: &GridSim, reason: StopReason) -> TrialStop {
    let step = sim.step_count();
    TrialStop {
        step,
        mission_timer: mission_timer(sim.total_steps(), step),
        elapsed_milliseconds: elapsed_milliseconds(step),
        score: sim.score(),
        evacuated: VictimCounts::evacuated(sim),
        state_hash: hash_hex(sim.state_hash()),
        reason,
    }
}

// ----- reading -----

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
struct RawMessage {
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
            Topic::TrialStop => Data::TrialStop(de(data)?),
        };
        Ok(Message { header, msg, data })
    }
}

impl Message {
    /// The message as one JSON line (no newline).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("log messages hold no maps with non-string keys")
    }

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

    /// The producer's timestamp in unix milliseconds.
    pub fn unix_ms(&self) -> Option<i64> {
        parse_timestamp(&self.header.timestamp)
    }

    /// The step the message belongs to (0 for the trial start).
    pub fn step(&self) -> u32 {
        match &self.data {
            Data::TrialStart(_) => 0,
            Data::State(s) => s.step,
            Data::Event(e) => e.step,
            Data::Chat(c) => c.step,
            Data::Intervention(i) => i.created,
            Data::TrialStop(t) => t.step,
        }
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

/// Writes messages as a log: each line followed by a newline.
pub fn to_log(messages: &[Message]) -> String {
    let mut out = String::new();
    for m in messages {
        out.push_str(&m.to_line());
        out.push('\n');
    }
    out
}

// ----- replay -----

/// Why a log does not replay.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReplayError {
    /// The log is not a well-formed trial (order, missing messages, bad config).
    #[error("line {line}: {message}")]
    Malformed { line: usize, message: String },
    /// Re-simulating gives something other than what was recorded.
    #[error("line {line}: step {step}: divergence: {what}")]
    Divergence {
        line: usize,
        step: u32,
        what: String,
    },
}

impl ReplayError {
    pub fn is_divergence(&self) -> bool {
        matches!(self, ReplayError::Divergence { .. })
    }

    /// The line (message index + 1) the error is about.
    pub fn line(&self) -> usize {
        match self {
            ReplayError::Malformed { line, .. } | ReplayError::Divergence { line, .. } => *line,
        }
    }
}

/// The outcome of a successful replay.
#[derive(Clone, Debug)]
pub struct ReplayReport {
    pub trial_id: String,
    /// Steps re-simulated.
    pub steps: u32,
    pub score: u32,
    pub state_hash: u64,
    pub evacuated: VictimCounts,
    pub reason: StopReason,
    /// The chat messages of the log, untouched.
    pub chats: Vec<ChatData>,
    /// The interventions of the log, untouched.
    pub interventions: Vec<InterventionData>,
    /// The simulator in its final state.
    pub sim: GridSim,
}

impl ReplayReport {
    pub fn state_hash_hex(&self) -> String {
        hash_hex(self.state_hash)
    }
}

fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

/// The first difference between a recorded and a re-simulated state.
fn state_difference(sim: &GridSim, rec: &StateData, exp: &StateData) -> Option<String> {
    for (i, (r, e)) in rec.players.iter().zip(&exp.players).enumerate() {
        let who = format!("agent {i} ({})", sim.agents()[i].role.name());
        if (r.x, r.z) != (e.x, e.z) {
            return Some(format!(
                "{who} position: recorded x={} z={}, replayed x={} z={}",
                r.x, r.z, e.x, e.z
            ));
        }
        if r.yaw != e.yaw {
            return Some(format!("{who} yaw: recorded {}, replayed {}", r.yaw, e.yaw));
        }
        if r.carrying != e.carrying {
            return Some(format!(
                "{who} carrying: recorded {}, replayed {}",
                json(&r.carrying),
                json(&e.carrying)
            ));
        }
    }
    if rec.score != exp.score {
        return Some(format!(
            "score: recorded {}, replayed {}",
            rec.score, exp.score
        ));
    }
    if rec != exp {
        return Some(format!(
            "state: recorded {}, replayed {}",
            json(rec),
            json(exp)
        ));
    }
    None
}

/// Re-simulates a log and checks it step by step.
///
/// The simulator is rebuilt from the trial-start message (`GridSim::new(config,
/// seeds.parent)`, after checking the child seeds derive from the parent);
/// each state message's inputs are applied in order, and the recorded players,
/// score and events must equal the re-simulated ones; the stop message's step,
/// score, evacuations and state hash must equal the final state. Chat and
/// intervention messages are carried through untouched.
pub fn replay(messages: &[Message]) -> Result<ReplayReport, ReplayError> {
    let malformed = |line: usize, message: String| ReplayError::Malformed { line, message };
    let Some(first) = messages.first() else {
        return Err(malformed(1, "the log is empty".to_string()));
    };
    let Data::TrialStart(start) = &first.data else {
        return Err(malformed(
            1,
            format!(
                "the first message must be the trial start (trial/start), found {}/{}",
                first.header.message_type, first.msg.sub_type
            ),
        ));
    };
    let diverge =
        |line: usize, step: u32, what: String| ReplayError::Divergence { line, step, what };
    if start.format != FORMAT {
        return Err(malformed(
            1,
            format!("data.format: expected `{FORMAT}`, found `{}`", start.format),
        ));
    }
    if start.step_hz != HZ {
        return Err(malformed(
            1,
            format!("data.step_hz: expected {HZ}, found {}", start.step_hz),
        ));
    }
    if start.mission != start.config.mission || start.region != start.config.region {
        return Err(malformed(
            1,
            format!(
                "data.mission/region `{}`/`{}` differ from the config's `{}`/`{}`",
                start.mission, start.region, start.config.mission, start.config.region
            ),
        ));
    }
    let derived = EpisodeSeeds::from_parent(start.seeds.parent);
    if start.seeds != derived {
        return Err(diverge(
            1,
            0,
            format!(
                "child seeds: recorded {}, derived from parent {}: {}",
                json(&start.seeds),
                start.seeds.parent,
                json(&derived)
            ),
        ));
    }
    let mut sim = GridSim::new(start.config.clone(), start.seeds.parent)
        .map_err(|e| malformed(1, format!("data.config: {e}")))?;
    for (i, p) in start.players.iter().enumerate() {
        if p.agent as usize != i || p.role != start.config.roles[i] {
            return Err(malformed(
                1,
                format!(
                    "data.players[{i}]: agent {} with role {} does not match agent {i} of the config ({})",
                    p.agent,
                    p.role.name(),
                    start.config.roles[i].name()
                ),
            ));
        }
    }
    if (start.planning_steps, start.total_steps) != (sim.planning_steps(), sim.total_steps()) {
        return Err(diverge(
            1,
            0,
            format!(
                "trial length: recorded {} planning of {} steps, replayed {} of {}",
                start.planning_steps,
                start.total_steps,
                sim.planning_steps(),
                sim.total_steps()
            ),
        ));
    }
    let initial = players_of(&sim);
    for (i, (r, e)) in start.initial_players.iter().zip(&initial).enumerate() {
        if r != e {
            return Err(diverge(
                1,
                0,
                format!(
                    "agent {i} initial state: recorded {}, replayed {} (was the episode not started from its seed?)",
                    json(r),
                    json(e)
                ),
            ));
        }
    }

    let trial_id = &first.msg.trial_id;
    let mut pending: VecDeque<EventData> = VecDeque::new();
    let mut chats = Vec::new();
    let mut interventions = Vec::new();
    let mut stop: Option<&TrialStop> = None;
    for (k, m) in messages.iter().enumerate().skip(1) {
        let line = k + 1;
        if &m.msg.trial_id != trial_id {
            return Err(malformed(
                line,
                format!(
                    "msg.trial_id `{}` differs from the trial's `{trial_id}`",
                    m.msg.trial_id
                ),
            ));
        }
        if stop.is_some() {
            return Err(malformed(line, "message after the trial stop".to_string()));
        }
        let step = sim.step_count();
        if matches!(
            m.data,
            Data::State(_) | Data::TrialStop(_) | Data::TrialStart(_)
        ) && let Some(e) = pending.front()
        {
            return Err(diverge(
                line,
                step,
                format!(
                    "the replay produced {} {} that the log does not record",
                    e.detail.sub_type(),
                    json(e)
                ),
            ));
        }
        match &m.data {
            Data::TrialStart(_) => {
                return Err(malformed(line, "a second trial start".to_string()));
            }
            Data::State(s) => {
                if sim.done() {
                    return Err(diverge(
                        line,
                        s.step,
                        format!("the episode ended at step {step}, but the log goes on"),
                    ));
                }
                if s.step != step + 1 {
                    return Err(malformed(
                        line,
                        format!(
                            "data.step: expected step {} (steps are consecutive), found {}",
                            step + 1,
                            s.step
                        ),
                    ));
                }
                sim.step(&s.inputs);
                let exp = state_data(&sim, &s.inputs);
                if let Some(what) = state_difference(&sim, s, &exp) {
                    return Err(diverge(line, s.step, what));
                }
                pending.extend(
                    sim.events()
                        .iter()
                        .map(|e| event_data(&sim, &start.players, e)),
                );
            }
            Data::Event(e) => {
                let Some(exp) = pending.pop_front() else {
                    return Err(diverge(
                        line,
                        step,
                        format!(
                            "the log records {} {} that the replay did not produce",
                            e.detail.sub_type(),
                            json(e)
                        ),
                    ));
                };
                if *e != exp {
                    return Err(diverge(
                        line,
                        step,
                        format!(
                            "event: recorded {} {}, replayed {} {}",
                            e.detail.sub_type(),
                            json(e),
                            exp.detail.sub_type(),
                            json(&exp)
                        ),
                    ));
                }
            }
            Data::Chat(c) => chats.push(c.clone()),
            Data::Intervention(i) => interventions.push(i.clone()),
            Data::TrialStop(t) => {
                let exp = stop_data(&sim, t.reason);
                if t.step != exp.step {
                    return Err(malformed(
                        line,
                        format!(
                            "data.step: the stop is at step {}, but the log recorded {} steps",
                            t.step, exp.step
                        ),
                    ));
                }
                if t.reason == StopReason::Completed && !sim.done() {
                    return Err(diverge(
                        line,
                        step,
                        format!(
                            "reason `completed`, but the replayed episode is not over ({} of {} steps)",
                            step,
                            sim.total_steps()
                        ),
                    ));
                }
                let what = if t.score != exp.score {
                    Some(format!(
                        "final score: recorded {}, replayed {}",
                        t.score, exp.score
                    ))
                } else if t.state_hash != exp.state_hash {
                    Some(format!(
                        "final state_hash: recorded {}, replayed {}",
                        t.state_hash, exp.state_hash
                    ))
                } else if t.evacuated != exp.evacuated {
                    Some(format!(
                        "victims evacuated: recorded {}, replayed {}",
                        json(&t.evacuated),
                        json(&exp.evacuated)
                    ))
                } else if *t != exp {
                    Some(format!(
                        "stop: recorded {}, replayed {}",
                        json(t),
                        json(&exp)
                    ))
                } else {
                    None
                };
                if let Some(what) = what {
                    return Err(diverge(line, step, what));
                }
                stop = Some(t);
            }
        }
    }
    let last = messages.len();
    let Some(stop) = stop else {
        return Err(malformed(
            last,
            "the log ends without a trial stop message (truncated?)".to_string(),
        ));
    };
    debug_assert!(pending.is_empty(), "checked at the stop");
    Ok(ReplayReport {
        trial_id: trial_id.clone(),
        steps: sim.step_count(),
        score: sim.score(),
        state_hash: sim.state_hash(),
        evacuated: stop.evacuated,
        reason: stop.reason,
        chats,
        interventions,
        sim,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn timestamps_round_trip() {
        for ms in [
            0,
            1,
            -1,
            999,
            86_399_999,
            951_782_400_000,
            1_709_164_800_250,
            253_402_300_799_999,
            253_402_300_800_000,
            -62_167_219_200_000,
            -62_167_219_200_001,
            i64::MAX,
            i64::MIN,
        ] {
            let s = format_timestamp(ms);
            assert_eq!(parse_timestamp(&s), Some(ms), "{s}");
        }
        for d in -800_000..800_000i64 {
            let (y, m, dd) = civil_from_days(d);
            assert_eq!(days_from_civil(y, m, dd), d);
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn bad_timestamps_are_rejected() {
        for s in [
            "",
            "2024-02-30T00:00:00.000Z",
            "2023-02-29T00:00:00.000Z",
            "2024-13-01T00:00:00.000Z",
            "2024-01-01T24:00:00.000Z",
            "2024-01-01T00:00:00Z",
            "2024-01-01 00:00:00.000Z",
            "2024-01-01T00:00:00.000",
            "+2024-01-01T00:00:00.000Z",
            "+002024-01-01T00:00:00.000Z",
            "2024-01-01T00:00:00.00aZ",
        ] {
            assert_eq!(parse_timestamp(s), None, "{s}");
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn mission_timer_counts_down() {
        assert_eq!(mission_timer(4080, 0), "17 : 00");
        assert_eq!(mission_timer(4080, 1), "17 : 00");
        assert_eq!(mission_timer(4080, 4), "16 : 59");
        assert_eq!(mission_timer(4080, 480), "15 : 00");
        assert_eq!(mission_timer(4080, 4079), "0 : 01");
        assert_eq!(mission_timer(4080, 4080), "0 : 00");
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn topics_are_unambiguous() {
        for t in Topic::ALL {
            if let Some(s) = t.sub_type() {
                assert_eq!(Topic::of(t.message_type(), s), Some(t));
            }
        }
        for s in EventDetail::SUB_TYPES {
            assert_eq!(Topic::of("event", s), Some(Topic::Event));
            assert_eq!(Topic::of("trial", s), None);
        }
        assert_eq!(Topic::of("trial", "state"), None);
    }
}
