//! Session logs: the record of one trial, one JSON object per line.
//!
//! Every producer (the generator, the browser, the server) writes this format
//! through a [`Recorder`], and [`replay()`] re-simulates a log and checks that it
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
//!
//! The module is split by what each part does:
//!
//! - `schema`: the envelope, the payload of every topic, the constants and the
//!   time fields (timestamps, the mission timer); what a line holds and how it
//!   is serialized.
//! - `recorder`: [`Recorder`], which turns a running [`GridSim`](crate::grid::GridSim)
//!   into messages.
//! - `reader`: [`parse_log`] and [`Message::from_line`], with errors naming
//!   the line and the field.
//! - `replay`: [`replay()`], its [`ReplayReport`] and [`ReplayError`]; [`Replayer`], the
//!   same checks fed one line at a time (spectators, seekable replays, recovery).
//!
//! Every public item is re-exported here, so `usar_core::log::X` is the path
//! to use.

mod reader;
mod recorder;
mod replay;
mod schema;

pub use reader::{LogError, parse_log};
pub use recorder::{RecordError, Recorder};
pub use replay::{ReplayError, ReplayReport, Replayer, replay};
pub use schema::{
    ActionRefused, ChatData, Data, EventData, EventDetail, FORMAT, Header,
    INTERVENTION_DURATION_MS, Intervention, InterventionData, LateInput, MS_PER_STEP, MarkerPlaced,
    MarkerRemoved, Message, MissionState, Msg, Perturbation, Player, PlayerKind, PlayerSpec,
    PlayerState, RubbleCollapse, RubbleDestroyed, SeatData, SeatReason, Signal, StateData,
    StopReason, Topic, Triage, TrialStart, TrialStop, VERSION, VictimCounts, VictimEvacuated,
    VictimHandedOver, VictimMoved, civil_from_days, days_from_civil, elapsed_milliseconds,
    format_timestamp, hash_hex, mission_timer, parse_timestamp, to_log,
};
