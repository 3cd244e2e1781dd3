//! What a line of a session log holds: the envelope, the payload of every
//! topic, the constants of the format and its time fields. The field order of
//! each struct is the key order written.

use super::reader::RawMessage;
use crate::grid::{
    Action, AgentInput, GridConfig, GridSim, HZ, MarkerKind, N_AGENTS, Phase, Refusal,
    SignalResult, VictimState,
};
use crate::map::VictimType;
use crate::role::Role;
use crate::seed::EpisodeSeeds;
use serde::{Deserialize, Serialize};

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
    /// `start`, `stop`, `state`, `Event:…`, `Chat:Message`, `Intervention:Chat`,
    /// `Intervention:Withheld`.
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
    /// A candidate intervention the advisor held back (`withheld` says why).
    Withheld(InterventionData),
    Seat(SeatData),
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
    Withheld,
    Seat,
    TrialStop,
}

impl Topic {
    pub const ALL: [Topic; 8] = [
        Topic::TrialStart,
        Topic::State,
        Topic::Event,
        Topic::Chat,
        Topic::Intervention,
        Topic::Withheld,
        Topic::Seat,
        Topic::TrialStop,
    ];

    pub fn message_type(self) -> &'static str {
        match self {
            Topic::TrialStart | Topic::TrialStop | Topic::Seat => "trial",
            Topic::State => "observation",
            Topic::Event => "event",
            Topic::Chat => "chat",
            Topic::Intervention | Topic::Withheld => "agent",
        }
    }

    /// The fixed sub-type (events have one per kind, see [`EventDetail::sub_type`]).
    pub fn sub_type(self) -> Option<&'static str> {
        match self {
            Topic::TrialStart => Some("start"),
            Topic::TrialStop => Some("stop"),
            Topic::Seat => Some("seat"),
            Topic::State => Some("state"),
            Topic::Event => None,
            Topic::Chat => Some("Chat:Message"),
            Topic::Intervention => Some("Intervention:Chat"),
            Topic::Withheld => Some("Intervention:Withheld"),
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
            Data::Withheld(_) => Topic::Withheld,
            Data::Seat(_) => Topic::Seat,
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
    /// The producer died during the trial (a server killed mid-mission); the
    /// line was written when it restarted, and the log ends at the last step
    /// written before.
    Interrupted,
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
    /// Inputs of this step that a participant made while shown an earlier
    /// step than the last one (they arrived late and were applied now).
    /// Omitted when empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub late: Vec<LateInput>,
}

/// An input applied later than the tick it was made on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LateInput {
    pub agent: u8,
    /// The step of the frame the participant was shown when they made it.
    pub made_on: u32,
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

impl ChatData {
    /// A message sent after `step` of a mission of `total_steps` steps.
    pub fn new(
        step: u32,
        total_steps: u32,
        sender: impl Into<String>,
        addressees: Vec<String>,
        text: impl Into<String>,
    ) -> ChatData {
        ChatData {
            step,
            mission_timer: mission_timer(total_steps, step),
            elapsed_milliseconds: elapsed_milliseconds(step),
            sender: sender.into(),
            addressees,
            text: text.into(),
        }
    }
}

/// Why a seat changed hands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeatReason {
    /// The participant's connection was lost; an AI teammate plays for them
    /// while their seat is kept.
    Disconnected,
    /// The participant came back and plays again.
    Returned,
    /// The participant did not come back in time, or left; the AI keeps the seat.
    Left,
}

/// `data` of a seat message (`trial` / `seat`): from the next step on, the
/// seat of `agent` is played by `played_by`. The seat keeps its participant
/// id, so the log names the person whose seat it is.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeatData {
    /// Steps taken when the seat changed hands.
    pub step: u32,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    pub agent: u8,
    pub participant_id: String,
    pub played_by: PlayerKind,
    pub reason: SeatReason,
}

impl SeatData {
    pub fn new(
        step: u32,
        total_steps: u32,
        agent: u8,
        participant_id: impl Into<String>,
        played_by: PlayerKind,
        reason: SeatReason,
    ) -> SeatData {
        SeatData {
            step,
            mission_timer: mission_timer(total_steps, step),
            elapsed_milliseconds: elapsed_milliseconds(step),
            agent,
            participant_id: participant_id.into(),
            played_by,
            reason,
        }
    }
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
    /// What kind of intervention it is (`critical_waiting`, …).
    pub kind: String,
    /// How long it is shown, in milliseconds.
    pub duration_ms: u32,
    /// Why the advisor intervened.
    pub explanation: String,
    /// Why the advisor held it back; `None` when it was delivered.
    pub withheld: Option<String>,
}

/// How long an intervention is shown when its producer does not say
/// (ToMCAT's Study 3 interventions used 10 s).
pub const INTERVENTION_DURATION_MS: u32 = 10_000;

fn default_start() -> i64 {
    -1
}

fn default_duration() -> u32 {
    INTERVENTION_DURATION_MS
}

fn default_kind() -> String {
    "chat".to_string()
}

/// `data` of an intervention message (`agent` / `Intervention:Chat`), and of
/// a held-back candidate (`agent` / `Intervention:Withheld`), in the fields
/// of the ASIST testbed's `Intervention:Chat`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterventionData {
    pub id: String,
    /// Steps taken when the intervention was created.
    pub created: u32,
    pub mission_timer: String,
    pub elapsed_milliseconds: u64,
    /// When it is shown, in the testbed's sense: -1 = at once.
    #[serde(default = "default_start")]
    pub start: i64,
    /// How long it is shown, in milliseconds.
    #[serde(default = "default_duration")]
    pub duration: u32,
    pub advisor: String,
    pub content: String,
    pub receivers: Vec<String>,
    /// The intervention's kind (`critical_waiting`, `projection`, …).
    #[serde(rename = "type", default = "default_kind")]
    pub kind: String,
    pub explanation: String,
    /// Why it was held back (only on `Intervention:Withheld` lines).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub withheld: Option<String>,
}

impl InterventionData {
    /// `intervention` created after `step` of a mission of `total_steps` steps.
    pub fn new(intervention: Intervention, step: u32, total_steps: u32) -> InterventionData {
        let Intervention {
            id,
            advisor,
            content,
            receivers,
            kind,
            duration_ms,
            explanation,
            withheld,
        } = intervention;
        InterventionData {
            id,
            created: step,
            mission_timer: mission_timer(total_steps, step),
            elapsed_milliseconds: elapsed_milliseconds(step),
            start: -1,
            duration: duration_ms,
            advisor,
            content,
            receivers,
            kind,
            explanation,
            withheld,
        }
    }

    /// The payload of its log line: held back or delivered.
    pub fn into_data(self) -> Data {
        if self.withheld.is_some() {
            Data::Withheld(self)
        } else {
            Data::Intervention(self)
        }
    }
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

// ----- a message as a line, messages as a log -----

impl Message {
    /// The message as one JSON line (no newline).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("log messages hold no maps with non-string keys")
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
            Data::Intervention(i) | Data::Withheld(i) => i.created,
            Data::Seat(s) => s.step,
            Data::TrialStop(t) => t.step,
        }
    }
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
