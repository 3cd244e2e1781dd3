//! The [`Recorder`] every producer drives, and the functions that turn the
//! simulator's state and events into log payloads (replay uses them too, to
//! compute what a log should hold).

use super::schema::{
    ActionRefused, ChatData, Data, EventData, EventDetail, FORMAT, Header, Intervention,
    InterventionData, LateInput, MarkerPlaced, MarkerRemoved, Message, MissionState, Msg,
    Perturbation, Player, PlayerSpec, PlayerState, RubbleCollapse, RubbleDestroyed, SeatData,
    Signal, StateData, StopReason, Triage, TrialStart, TrialStop, VERSION, VictimCounts,
    VictimEvacuated, VictimHandedOver, VictimMoved, elapsed_milliseconds, format_timestamp,
    hash_hex, mission_timer,
};
use crate::grid::{AgentInput, Event, EventKind, GridSim, HZ, N_AGENTS, SignalResult, VictimState};
use crate::map::VictimType;
use crate::seed::EpisodeSeeds;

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

pub(super) fn players_of(sim: &GridSim) -> [PlayerState; N_AGENTS] {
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

pub(super) fn state_data(sim: &GridSim, inputs: &[AgentInput; N_AGENTS]) -> StateData {
    let step = sim.step_count();
    StateData {
        step,
        phase: sim.phase(),
        mission_timer: mission_timer(sim.total_steps(), step),
        elapsed_milliseconds: elapsed_milliseconds(step),
        players: players_of(sim),
        inputs: *inputs,
        score: sim.score(),
        late: Vec::new(),
    }
}

/// The log's form of one simulator event of the step just taken.
pub(super) fn event_data(sim: &GridSim, players: &[Player; N_AGENTS], e: &Event) -> EventData {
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
        // A swapped victim is lifted aside and put down on the carrier's old
        // cell: for the testbed's readers, a victim placed there.
        EventKind::VictimDropped {
            victim: v,
            victim_type,
            stabilized,
        }
        | EventKind::VictimSwapped {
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

pub(super) fn message(trial_id: &str, source: &str, unix_ms: i64, data: Data) -> Message {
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
        self.step_late(sim, inputs, &[], unix_ms)
    }

    /// [`Recorder::step`], noting the inputs that arrived late.
    pub fn step_late(
        &mut self,
        sim: &GridSim,
        inputs: &[AgentInput; N_AGENTS],
        late: &[LateInput],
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
        let mut state = state_data(sim, inputs);
        state.late.extend_from_slice(late);
        out.push(self.message(unix_ms, Data::State(state)));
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
        let data = ChatData::new(self.step, self.total_steps, sender, addressees, text);
        self.chat_line(data, unix_ms)
    }

    /// A chat line whose data the producer built ([`ChatData::new`]).
    pub fn chat_line(&self, data: ChatData, unix_ms: i64) -> Result<Message, RecordError> {
        self.check_open()?;
        Ok(self.message(unix_ms, Data::Chat(data)))
    }

    /// An advisor's chat intervention created now.
    pub fn intervention(
        &self,
        intervention: Intervention,
        unix_ms: i64,
    ) -> Result<Message, RecordError> {
        let data = InterventionData::new(intervention, self.step, self.total_steps);
        self.intervention_line(data, unix_ms)
    }

    /// An intervention line whose data the producer built ([`InterventionData::new`]):
    /// `Intervention:Chat`, or `Intervention:Withheld` for a held-back candidate.
    pub fn intervention_line(
        &self,
        data: InterventionData,
        unix_ms: i64,
    ) -> Result<Message, RecordError> {
        self.check_open()?;
        Ok(self.message(unix_ms, data.into_data()))
    }

    /// A seat line whose data the producer built ([`SeatData::new`]).
    pub fn seat_line(&self, data: SeatData, unix_ms: i64) -> Result<Message, RecordError> {
        self.check_open()?;
        Ok(self.message(unix_ms, Data::Seat(data)))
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

pub(super) fn stop_data(sim: &GridSim, reason: StopReason) -> TrialStop {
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
