//! One trial: the loop every producer runs.
//!
//! A [`Trial`] owns the [`GridSim`], the AI seats (planning agents or the
//! random baseline, for any subset of the three roles), the human seats'
//! queued inputs, the session-log [`Recorder`] and the [`Advisor`]s. Each call
//! of [`Trial::step`] is one 4 Hz tick, always in the same order:
//!
//! 1. the AI seats choose their inputs (in seat order) and their chat is recorded;
//! 2. the simulation steps with every seat's input;
//! 3. the recorder writes the state and the events of the step;
//! 4. the advisors look at the result and their interventions are recorded
//!    and delivered;
//! 5. when the mission is over, the trial-stop line is written.
//!
//! `usar generate`, the agents' evaluation, the browser's solo and watch
//! pages and the server all run trials through this type, so they cannot
//! drift apart. Wall-clock time enters only as the `now_ms` parameters (used
//! for log timestamps, never for decisions): a trial is a pure function of
//! its [`TrialConfig`], its seed and the human inputs, which is what lets
//! `log::replay` re-simulate any session exactly.
//!
//! The information boundary: a participant is shown a [`PlayerFrame`]
//! ([`Trial::frame`]), never the simulator. [`Trial::sim`] is for the
//! trusted sides only (the spectator view, evaluation, the server's
//! authority).

mod advisor;
pub mod eval;
mod frame;

pub use advisor::{Advice, Advisor, AdvisorContext, Directive, RELAYED_TTL_STEPS};
pub use eval::{EpisodeResult, Players, play, run_episode, sealed_starts};
pub use frame::PlayerFrame;

use crate::agents::learned::{LearnedError, LearnedTeam, Policy};
use crate::agents::{AgentParams, MsgId, MsgKind, ParamsError, RandomTeam, Team, priority};
use crate::features::{FeatureRow, FeatureWindows};
use crate::grid::{
    AgentInput, ConfigError, Event, GridConfig, GridSim, N_AGENTS, StepOutcome, own_events,
    victim_code,
};
use crate::log::{
    ChatData, Intervention, InterventionData, LateInput, Message, PlayerKind, PlayerSpec,
    RecordError, Recorder, SeatData, SeatReason, StopReason, VictimCounts,
};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Who plays a seat.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Seat {
    /// A person: the seat's inputs come from [`Trial::step`] or [`Trial::queue`].
    Human {
        /// Participant id and display name in the log.
        name: String,
    },
    /// A faux-human planning agent ([`crate::agents`]).
    Planner,
    /// Uniformly random basic actions (the evaluation baseline).
    Random,
    /// A learned policy ([`crate::agents::learned`]): the trial's
    /// [`TrialConfig::policy`].
    Learned,
}

impl Seat {
    pub fn human(name: impl Into<String>) -> Seat {
        Seat::Human { name: name.into() }
    }

    pub fn is_human(&self) -> bool {
        matches!(self, Seat::Human { .. })
    }
}

/// How a trial is logged.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogSpec {
    /// `msg.trial_id` of every line.
    pub trial_id: String,
    /// `msg.source` of every line (`usar-generate`, `usar-web`, …).
    pub source: String,
    /// Timestamp of the trial-start line.
    pub start_unix_ms: i64,
}

/// Everything that decides a trial, besides the human inputs.
#[derive(Clone, Debug)]
pub struct TrialConfig {
    pub grid: GridConfig,
    /// Parent seed of the episode.
    pub seed: u64,
    pub seats: [Seat; N_AGENTS],
    /// Parameters of the planning agents, per seat (used by `Planner` seats).
    pub params: [AgentParams; N_AGENTS],
    /// The session log to write; `None` records nothing (evaluation, training).
    pub log: Option<LogSpec>,
    /// The model of `Learned` seats (needed when a seat is, or becomes, one).
    pub policy: Option<Arc<dyn Policy>>,
}

impl TrialConfig {
    /// A trial of `grid` from `seed` with `seats`, every agent with the
    /// default parameters, not logged.
    pub fn new(grid: GridConfig, seed: u64, seats: [Seat; N_AGENTS]) -> TrialConfig {
        TrialConfig {
            grid,
            seed,
            seats,
            params: Default::default(),
            log: None,
            policy: None,
        }
    }

    /// The model `Learned` seats play with.
    pub fn with_policy(mut self, policy: Arc<dyn Policy>) -> TrialConfig {
        self.policy = Some(policy);
        self
    }

    /// The same parameters for every agent.
    pub fn with_params(mut self, params: &AgentParams) -> TrialConfig {
        self.params = [params.clone(), params.clone(), params.clone()];
        self
    }

    pub fn logged(mut self, log: LogSpec) -> TrialConfig {
        self.log = Some(log);
        self
    }
}

/// What went wrong with a trial call.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("agent parameters: {0}")]
    Params(#[from] ParamsError),
    #[error("session log: {0}")]
    Record(#[from] RecordError),
    #[error("seat {seat} does not exist (a team has {N_AGENTS} seats)")]
    NoSeat { seat: usize },
    #[error("seat {seat} is not played by a person")]
    NotHuman { seat: usize },
    #[error("the trial is over")]
    Ended,
    #[error("seat {seat} is noted late but has no input")]
    NoInput { seat: usize },
    #[error("seat {seat} is already played by {seat_kind}")]
    SameSeat {
        seat: usize,
        seat_kind: &'static str,
    },
    #[error("seat {seat} is a learned teammate, and the trial has no model for it")]
    NoPolicy { seat: usize },
    #[error(transparent)]
    Learned(#[from] LearnedError),
}

/// What one tick produced (for the producer: it names hidden state, so it is
/// never sent to a participant as it is; see [`PlayerFrame`]).
#[derive(Clone, Debug, PartialEq)]
pub struct StepReport {
    /// Steps taken, this one included.
    pub step: u32,
    /// The input every seat played.
    pub inputs: [AgentInput; N_AGENTS],
    pub outcome: StepOutcome,
    pub events: Vec<Event>,
    /// Chat sent since the previous tick, people's and AI teammates' alike.
    pub chat: Vec<ChatData>,
    /// Interventions the advisors gave in this tick.
    pub interventions: Vec<InterventionData>,
    /// Candidates the advisors held back in this tick (`withheld` says why).
    pub withheld: Vec<InterventionData>,
    /// Session-log lines written since the previous report, in order.
    pub lines: Vec<Message>,
    /// The mission is over (the trial-stop line is in `lines`).
    pub ended: bool,
}

/// One running trial.
#[derive(Debug)]
pub struct Trial {
    sim: GridSim,
    seats: [Seat; N_AGENTS],
    players: [PlayerSpec; N_AGENTS],
    team: Option<Team>,
    /// The planning agents' parameters (for a team made when a seat is
    /// handed to an agent mid-trial).
    params: [AgentParams; N_AGENTS],
    random: Option<RandomTeam>,
    /// The model of learned seats, and their team (made when a seat first is one).
    policy: Option<Arc<dyn Policy>>,
    learned: Option<LearnedTeam>,
    queued: [Option<AgentInput>; N_AGENTS],
    recorder: Option<Recorder>,
    advisors: Vec<Box<dyn Advisor>>,
    interventions_given: u32,
    /// Requests the advisors relayed that are still open: (board id, step
    /// relayed, directive).
    relayed: Vec<(MsgId, u32, Directive)>,
    /// Log lines not yet handed out.
    outbox: Vec<Message>,
    /// Chat sent since the last tick (delivered with the next one).
    pending_chat: Vec<ChatData>,
    /// Interventions given by hand since the last tick ([`Trial::intervene`],
    /// delivered with the next one).
    pending_interventions: Vec<InterventionData>,
    /// Chat and interventions of the last tick (what frames show).
    last_chat: Vec<ChatData>,
    last_interventions: Vec<InterventionData>,
    /// Time of the last tick (AI chat of the next tick is stamped with it).
    last_ms: i64,
    stopped: bool,
    /// The forecasting features, read after every tick; only the window-end
    /// rows are kept (90 rows, not 3600, per session on a server).
    features: FeatureWindows,
}

impl Trial {
    /// Starts a trial (the trial-start line, if logged, is the first of
    /// [`Trial::take_lines`] or of the first report).
    pub fn new(config: TrialConfig) -> Result<Trial, TrialError> {
        let sim = GridSim::new(config.grid, config.seed)?;
        Trial::build(sim, config.seats, config.params, config.policy, config.log)
    }

    /// A trial of `sim`, which must not have stepped yet (for callers that
    /// built the simulator from their own scenario).
    pub fn with_sim(
        sim: GridSim,
        seats: [Seat; N_AGENTS],
        params: [AgentParams; N_AGENTS],
        log: Option<LogSpec>,
    ) -> Result<Trial, TrialError> {
        Trial::build(sim, seats, params, None, log)
    }

    fn build(
        sim: GridSim,
        seats: [Seat; N_AGENTS],
        params: [AgentParams; N_AGENTS],
        policy: Option<Arc<dyn Policy>>,
        log: Option<LogSpec>,
    ) -> Result<Trial, TrialError> {
        if sim.step_count() != 0 {
            return Err(RecordError::NotAtStart {
                step: sim.step_count(),
            }
            .into());
        }
        let team = if seats.contains(&Seat::Planner) {
            for (p, s) in params.iter().zip(&seats) {
                if *s == Seat::Planner {
                    p.validate()?;
                }
            }
            Some(Team::with_params(&sim, params.clone()))
        } else {
            None
        };
        let random = seats.contains(&Seat::Random).then(|| RandomTeam::new(&sim));
        let learned = match seats.iter().position(|s| *s == Seat::Learned) {
            None => None,
            Some(seat) => {
                let policy = policy.clone().ok_or(TrialError::NoPolicy { seat })?;
                Some(LearnedTeam::new(&sim, policy)?)
            }
        };
        let mut players = PlayerSpec::ai_team(sim.config());
        for (i, (p, s)) in players.iter_mut().zip(&seats).enumerate() {
            match s {
                Seat::Human { name } => *p = PlayerSpec::new(PlayerKind::Human, name.clone()),
                // The log says which seats the model played.
                Seat::Learned => {
                    let role = sim.config().roles[i].name();
                    *p = PlayerSpec::new(PlayerKind::Ai, format!("learned-{role}-{i}"));
                }
                _ => {}
            }
        }
        let mut outbox = Vec::new();
        let mut last_ms = 0;
        let recorder = match log {
            Some(spec) => {
                let (rec, start) = Recorder::new(
                    spec.trial_id,
                    spec.source,
                    &sim,
                    players.clone(),
                    spec.start_unix_ms,
                )?;
                outbox.push(start);
                last_ms = spec.start_unix_ms;
                Some(rec)
            }
            None => None,
        };
        Ok(Trial {
            features: FeatureWindows::new(&sim),
            sim,
            seats,
            players,
            team,
            params,
            random,
            policy,
            learned,
            queued: [None; N_AGENTS],
            recorder,
            advisors: Vec::new(),
            interventions_given: 0,
            relayed: Vec::new(),
            outbox,
            pending_chat: Vec::new(),
            pending_interventions: Vec::new(),
            last_chat: Vec::new(),
            last_interventions: Vec::new(),
            last_ms,
            stopped: false,
        })
    }

    /// Hands seat `seat` to `to` from the next tick on (a person dropped out
    /// and a planning agent plays for them, or they came back), and logs the
    /// change. The seat keeps its participant id; a planning agent that takes
    /// over starts from what it observes from then on.
    pub fn set_seat(
        &mut self,
        seat: usize,
        to: Seat,
        reason: SeatReason,
        now_ms: i64,
    ) -> Result<(), TrialError> {
        let current = self.seats.get(seat).ok_or(TrialError::NoSeat { seat })?;
        if self.stopped {
            return Err(TrialError::Ended);
        }
        let kind = |s: &Seat| match s {
            Seat::Human { .. } => "a person",
            Seat::Planner => "a planning agent",
            Seat::Random => "the random baseline",
            Seat::Learned => "a learned teammate",
        };
        if std::mem::discriminant(current) == std::mem::discriminant(&to) {
            return Err(TrialError::SameSeat {
                seat,
                seat_kind: kind(current),
            });
        }
        match &to {
            Seat::Planner if self.team.is_none() => {
                self.params[seat].validate()?;
                self.team = Some(Team::with_params(&self.sim, self.params.clone()));
            }
            Seat::Random if self.random.is_none() => {
                self.random = Some(RandomTeam::new(&self.sim));
            }
            Seat::Learned if self.learned.is_none() => {
                let policy = self.policy.clone().ok_or(TrialError::NoPolicy { seat })?;
                self.learned = Some(LearnedTeam::new(&self.sim, policy)?);
            }
            _ => {}
        }
        let played_by = if to.is_human() {
            PlayerKind::Human
        } else {
            PlayerKind::Ai
        };
        self.queued[seat] = None;
        self.seats[seat] = to;
        self.record_seat(seat, played_by, reason, now_ms)
    }

    /// Logs that the participant of seat `seat`, which an AI plays, will not
    /// come back (reason `left`); the seat stays with the AI.
    pub fn seat_left(&mut self, seat: usize, now_ms: i64) -> Result<(), TrialError> {
        let current = self.seats.get(seat).ok_or(TrialError::NoSeat { seat })?;
        if current.is_human() {
            return Err(TrialError::SameSeat {
                seat,
                seat_kind: "a person",
            });
        }
        if self.stopped {
            return Err(TrialError::Ended);
        }
        self.record_seat(seat, PlayerKind::Ai, SeatReason::Left, now_ms)
    }

    fn record_seat(
        &mut self,
        seat: usize,
        played_by: PlayerKind,
        reason: SeatReason,
        now_ms: i64,
    ) -> Result<(), TrialError> {
        let data = SeatData::new(
            self.sim.step_count(),
            self.sim.total_steps(),
            seat as u8,
            self.players[seat].participant_id.clone(),
            played_by,
            reason,
        );
        if let Some(rec) = &self.recorder {
            self.outbox.push(rec.seat_line(data, now_ms)?);
        }
        Ok(())
    }

    /// Adds an advisor; it is asked after every following tick.
    pub fn add_advisor(&mut self, advisor: Box<dyn Advisor>) {
        self.advisors.push(advisor);
    }

    /// The simulator, read-only: for spectators, evaluation and the server's
    /// authority. A participant's view comes from [`Trial::frame`].
    pub fn sim(&self) -> &GridSim {
        &self.sim
    }

    pub fn seats(&self) -> &[Seat; N_AGENTS] {
        &self.seats
    }

    /// The players as the log names them.
    pub fn players(&self) -> &[PlayerSpec; N_AGENTS] {
        &self.players
    }

    /// The planning agents, if any seat has one (their tasks and beliefs, for
    /// the spectator view and tuning).
    pub fn team(&self) -> Option<&Team> {
        self.team.as_ref()
    }

    pub fn step_count(&self) -> u32 {
        self.sim.step_count()
    }

    /// The mission is over.
    pub fn done(&self) -> bool {
        self.sim.done()
    }

    pub fn score(&self) -> u32 {
        self.sim.score()
    }

    /// The forecasting features at the end of each 10 s window of the
    /// mission so far ([`crate::features::MissionFeatures::windows`] of this
    /// trial): what a score forecaster reads.
    pub fn feature_windows(&self) -> &[FeatureRow] {
        self.features.windows()
    }

    fn check_seat(&self, seat: usize) -> Result<(), TrialError> {
        match self.seats.get(seat) {
            None => Err(TrialError::NoSeat { seat }),
            Some(s) if !s.is_human() => Err(TrialError::NotHuman { seat }),
            Some(_) => Ok(()),
        }
    }

    /// Queues the input of human seat `seat` for the next tick (replacing an
    /// earlier queued one). An input passed to [`Trial::step`] wins over it.
    pub fn queue(&mut self, seat: usize, input: AgentInput) -> Result<(), TrialError> {
        self.check_seat(seat)?;
        self.queued[seat] = Some(input);
        Ok(())
    }

    /// Advances one tick. `human[i]` is the input of human seat `i` (`None`:
    /// its queued input, or standing still); it must be `None` for AI seats.
    /// `now_ms` is the wall-clock time of the tick, for log timestamps only.
    pub fn step(
        &mut self,
        human: &[Option<AgentInput>; N_AGENTS],
        now_ms: i64,
    ) -> Result<StepReport, TrialError> {
        self.step_late(human, &[], now_ms)
    }

    /// [`Trial::step`], where some human inputs were made on an earlier
    /// frame than the last one (a server's late arrivals); the log's state
    /// line says which.
    pub fn step_late(
        &mut self,
        human: &[Option<AgentInput>; N_AGENTS],
        late: &[LateInput],
        now_ms: i64,
    ) -> Result<StepReport, TrialError> {
        if self.sim.done() || self.stopped {
            return Err(TrialError::Ended);
        }
        for (i, h) in human.iter().enumerate() {
            if h.is_some() {
                self.check_seat(i)?;
            }
        }
        for l in late {
            let seat = usize::from(l.agent);
            self.check_seat(seat)?;
            if human[seat].is_none() {
                return Err(TrialError::NoInput { seat });
            }
        }
        let mut inputs = [AgentInput::default(); N_AGENTS];
        for (i, input) in inputs.iter_mut().enumerate() {
            let queued = self.queued[i].take();
            *input = match &self.seats[i] {
                Seat::Human { .. } => human[i].or(queued).unwrap_or_default(),
                Seat::Planner => self
                    .team
                    .as_mut()
                    .expect("a team exists when a seat has a planner")
                    .act_for(&self.sim, i),
                Seat::Random => self
                    .random
                    .as_mut()
                    .expect("a random team exists when a seat is random")
                    .act_for(i),
                Seat::Learned => self
                    .learned
                    .as_mut()
                    .expect("a learned team exists when a seat is learned")
                    .act_for(&mut self.sim, i)?,
            };
        }
        // The AI teammates' chat of this tick (people's was recorded when sent).
        let mut chat = std::mem::take(&mut self.pending_chat);
        let ai_lines: Vec<(String, Vec<String>, String)> = self
            .team
            .iter()
            .flat_map(|team| team.chat())
            .filter(|line| !self.seats[line.from as usize].is_human())
            .map(|line| {
                let to = line
                    .to
                    .iter()
                    .filter_map(|&t| self.players.get(t as usize))
                    .map(|p| p.participant_id.clone())
                    .collect();
                let sender = self.players[line.from as usize].participant_id.clone();
                (sender, to, line.text.clone())
            })
            .collect();
        for (sender, to, text) in ai_lines {
            chat.push(self.record_chat(sender, to, text, self.last_ms)?);
        }
        let outcome = self.sim.step(&inputs);
        self.features.observe(&self.sim);
        if let Some(rec) = self.recorder.as_mut() {
            self.outbox
                .extend(rec.step_late(&self.sim, &inputs, late, now_ms)?);
        }
        self.cancel_stale_relays();
        let (advised, withheld) = self.advise(&chat, now_ms)?;
        let mut interventions = std::mem::take(&mut self.pending_interventions);
        interventions.extend(advised);
        let ended = self.sim.done();
        if ended {
            self.finish(StopReason::Completed, now_ms)?;
        }
        self.last_ms = now_ms;
        self.last_chat.clone_from(&chat);
        self.last_interventions.clone_from(&interventions);
        Ok(StepReport {
            step: self.sim.step_count(),
            inputs,
            outcome,
            events: self.sim.events().to_vec(),
            chat,
            interventions,
            withheld,
            lines: std::mem::take(&mut self.outbox),
            ended,
        })
    }

    /// Asks every advisor about the tick just taken; records what they gave
    /// and what they held back, posts the directives of what they gave on
    /// the AI teammates' board, and returns both.
    fn advise(
        &mut self,
        chat: &[ChatData],
        now_ms: i64,
    ) -> Result<(Vec<InterventionData>, Vec<InterventionData>), TrialError> {
        let (mut given, mut held) = (Vec::new(), Vec::new());
        if self.advisors.is_empty() {
            return Ok((given, held));
        }
        let mut advisors = std::mem::take(&mut self.advisors);
        for advisor in &mut advisors {
            let advice = advisor.advise(&self.context(chat));
            for a in advice {
                self.interventions_given += 1;
                let delivered = a.withheld.is_none();
                if delivered && let Some(d) = &a.directive {
                    self.relay(d);
                }
                let intervention = Intervention {
                    id: format!("{}-{}", advisor.id(), self.interventions_given),
                    advisor: advisor.id().to_string(),
                    content: a.content,
                    receivers: a
                        .receivers
                        .iter()
                        .filter_map(|&s| self.players.get(s))
                        .map(|p| p.participant_id.clone())
                        .collect(),
                    kind: a.kind,
                    duration_ms: a.duration_ms,
                    explanation: a.explanation,
                    withheld: a.withheld,
                };
                let data = self.record_intervention(intervention, now_ms)?;
                if delivered {
                    given.push(data);
                } else {
                    held.push(data);
                }
            }
        }
        self.advisors = advisors;
        Ok((given, held))
    }

    /// What an advisor sees now, with `chat` as the tick's chat (the
    /// [`StepReport::chat`] of the last step).
    pub fn context<'a>(&'a self, chat: &'a [ChatData]) -> AdvisorContext<'a> {
        AdvisorContext {
            sim: &self.sim,
            windows: self.features.windows(),
            features: self.features.latest(),
            players: &self.players,
            board: self.team.as_ref().map(|t| t.board()),
            events: self.sim.events(),
            chat,
        }
    }

    /// A copy of this trial for counterfactual continuations ("what if the
    /// advisor had said this here?"): the same state, AI seats and board,
    /// but no session log and no advisors. `seed` (when given) reseeds the
    /// simulator's movement and the agents' random choices, so that one
    /// snapshot can be continued several ways; a fork never writes a log, so
    /// the replay invariant of logged trials is untouched.
    pub fn fork(&self, seed: Option<u64>) -> Trial {
        let mut sim = self.sim.clone();
        let mut team = self.team.clone();
        let mut random = self.random.clone();
        let mut learned = self.learned.clone();
        if let Some(seed) = seed {
            sim.reseed(seed);
            if let Some(t) = team.as_mut() {
                t.reseed(seed);
            }
            if let Some(r) = random.as_mut() {
                r.reseed(seed);
            }
            if let Some(l) = learned.as_mut() {
                l.reseed(seed);
            }
        }
        Trial {
            sim,
            seats: self.seats.clone(),
            players: self.players.clone(),
            team,
            params: self.params.clone(),
            random,
            policy: self.policy.clone(),
            learned,
            queued: self.queued,
            recorder: None,
            advisors: Vec::new(),
            interventions_given: self.interventions_given,
            relayed: self.relayed.clone(),
            outbox: Vec::new(),
            pending_chat: self.pending_chat.clone(),
            pending_interventions: self.pending_interventions.clone(),
            last_chat: self.last_chat.clone(),
            last_interventions: self.last_interventions.clone(),
            last_ms: self.last_ms,
            stopped: self.stopped,
            features: self.features.clone(),
        }
    }

    /// Posts an intervention's directive for the AI teammates, when the seat
    /// it is addressed to (or, for the whole team, any seat) is played by a
    /// planning agent, and says whether it did. Delivered advice is relayed
    /// by the trial itself; this is for counterfactual forks.
    pub fn relay(&mut self, d: &Directive) -> bool {
        let reaches_ai = match d.to {
            Some(t) => self.seats.get(t) == Some(&Seat::Planner),
            None => self.seats.contains(&Seat::Planner),
        };
        if let Some(team) = self.team.as_mut()
            && reaches_ai
            && d.on_behalf < N_AGENTS
        {
            let id = team.relay(&self.sim, d.on_behalf, d.to, d.kind.clone());
            if priority(&d.kind).is_some() {
                self.relayed.push((id, self.sim.step_count(), d.clone()));
            }
            return true;
        }
        false
    }

    /// Cancels the relayed requests that no longer need doing or have been
    /// open for [`RELAYED_TTL_STEPS`] (the player a request stands for is
    /// not an agent that would cancel it itself).
    fn cancel_stale_relays(&mut self) {
        let Some(team) = self.team.as_mut() else {
            return;
        };
        let step = self.sim.step_count();
        let sim = &self.sim;
        self.relayed.retain(|(id, at, d)| {
            let open = d.still_needed(sim) && step < at + RELAYED_TTL_STEPS;
            if !open {
                team.relay(sim, d.on_behalf, None, MsgKind::Cancel { request: *id });
            }
            open
        });
    }

    fn record_chat(
        &mut self,
        sender: String,
        addressees: Vec<String>,
        text: String,
        unix_ms: i64,
    ) -> Result<ChatData, TrialError> {
        let data = ChatData::new(
            self.sim.step_count(),
            self.sim.total_steps(),
            sender,
            addressees,
            text,
        );
        if let Some(rec) = &self.recorder {
            self.outbox.push(rec.chat_line(data.clone(), unix_ms)?);
        }
        Ok(data)
    }

    fn record_intervention(
        &mut self,
        intervention: Intervention,
        unix_ms: i64,
    ) -> Result<InterventionData, TrialError> {
        let data =
            InterventionData::new(intervention, self.sim.step_count(), self.sim.total_steps());
        if let Some(rec) = &self.recorder {
            self.outbox
                .push(rec.intervention_line(data.clone(), unix_ms)?);
        }
        Ok(data)
    }

    /// A chat line from human seat `seat` to seats `to` (empty: everyone),
    /// sent now. It is logged at once, shown in the frames of the next tick,
    /// and posted on the AI teammates' message board.
    pub fn chat(
        &mut self,
        seat: usize,
        to: &[usize],
        text: &str,
        now_ms: i64,
    ) -> Result<(), TrialError> {
        self.check_seat(seat)?;
        if self.stopped {
            return Err(TrialError::Ended);
        }
        let mut addressees = Vec::with_capacity(to.len());
        for &t in to {
            let p = self.players.get(t).ok_or(TrialError::NoSeat { seat: t })?;
            addressees.push(p.participant_id.clone());
        }
        let sender = self.players[seat].participant_id.clone();
        // A quick chat is logged in its canonical text and posted as the
        // structured requests it stands for; free text as planning talk.
        let quick = crate::agents::QuickChat::parse(text);
        let logged = match (&quick, self.team.as_mut()) {
            (Some(q), Some(team)) => team.quick_chat(&self.sim, seat, q),
            (Some(q), None) => q.text(),
            (None, _) => text.to_string(),
        };
        let data = self.record_chat(sender, addressees, logged, now_ms)?;
        self.pending_chat.push(data);
        if let Some(team) = self.team.as_mut()
            && quick.is_none()
        {
            team.post(
                &self.sim,
                seat,
                None,
                MsgKind::Plan {
                    text: text.to_string(),
                },
            );
        }
        Ok(())
    }

    /// A chat line from someone outside the team (the experimenter, by
    /// `sender` id) to seats `to` (empty: everyone), sent now. It is logged
    /// at once and shown in the addressees' frames of the next tick; the AI
    /// teammates do not read it.
    pub fn announce(
        &mut self,
        sender: &str,
        to: &[usize],
        text: &str,
        now_ms: i64,
    ) -> Result<(), TrialError> {
        if self.stopped {
            return Err(TrialError::Ended);
        }
        let mut addressees = Vec::with_capacity(to.len());
        for &t in to {
            let p = self.players.get(t).ok_or(TrialError::NoSeat { seat: t })?;
            addressees.push(p.participant_id.clone());
        }
        let data = self.record_chat(sender.to_string(), addressees, text.to_string(), now_ms)?;
        self.pending_chat.push(data);
        Ok(())
    }

    /// An intervention given by hand (the experimenter's Wizard-of-Oz
    /// advice) to seats `receivers`, now: logged at once as an
    /// `Intervention:Chat` line in the advisors' format, and shown in the
    /// receivers' frames of the next tick beside the advisors' own. Its
    /// `receivers` field is filled from `receivers`; an intervention with
    /// `withheld` set is logged only. Like an advisor's, it never touches
    /// the simulation, so replay is unchanged.
    pub fn intervene(
        &mut self,
        mut intervention: Intervention,
        receivers: &[usize],
        now_ms: i64,
    ) -> Result<InterventionData, TrialError> {
        if self.stopped {
            return Err(TrialError::Ended);
        }
        intervention.receivers = Vec::with_capacity(receivers.len());
        for &r in receivers {
            let p = self.players.get(r).ok_or(TrialError::NoSeat { seat: r })?;
            intervention.receivers.push(p.participant_id.clone());
        }
        let data = self.record_intervention(intervention, now_ms)?;
        if data.withheld.is_none() {
            self.pending_interventions.push(data.clone());
        }
        Ok(data)
    }

    /// A structured message from human seat `seat` for the AI teammates
    /// (the page's request buttons); they hear it next tick.
    pub fn post(
        &mut self,
        seat: usize,
        to: Option<usize>,
        kind: MsgKind,
    ) -> Result<(), TrialError> {
        self.check_seat(seat)?;
        if let Some(team) = self.team.as_mut() {
            team.post(&self.sim, seat, to, kind);
        }
        Ok(())
    }

    /// Ends the trial before the mission is over (or records the end of a
    /// finished one that has not been stopped yet); returns the last lines.
    pub fn stop(&mut self, reason: StopReason, now_ms: i64) -> Result<Vec<Message>, TrialError> {
        if self.stopped {
            return Err(TrialError::Ended);
        }
        self.finish(reason, now_ms)?;
        Ok(self.take_lines())
    }

    fn finish(&mut self, reason: StopReason, now_ms: i64) -> Result<(), TrialError> {
        self.stopped = true;
        if let Some(rec) = self.recorder.as_mut() {
            let m = rec.stop(&self.sim, reason, now_ms)?;
            self.outbox.push(m);
        }
        Ok(())
    }

    /// The trial has been stopped (by the end of the mission or [`Trial::stop`]).
    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// Log lines written since the last call or report.
    pub fn take_lines(&mut self) -> Vec<Message> {
        std::mem::take(&mut self.outbox)
    }

    /// What the participant in `seat` may know now.
    pub fn frame(&mut self, seat: usize) -> Result<PlayerFrame, TrialError> {
        let mut f = PlayerFrame::default();
        self.frame_into(seat, &mut f)?;
        Ok(f)
    }

    /// [`Trial::frame`] into an existing frame, reusing its buffers.
    pub fn frame_into(&mut self, seat: usize, f: &mut PlayerFrame) -> Result<(), TrialError> {
        if seat >= N_AGENTS {
            return Err(TrialError::NoSeat { seat });
        }
        let sim = &mut self.sim;
        let me = &self.players[seat].participant_id;
        let a = sim.agents()[seat].clone();
        f.seat = seat as u8;
        f.role = a.role;
        f.step = sim.step_count();
        f.phase = sim.phase();
        f.planning_steps = sim.planning_steps();
        f.total_steps = sim.total_steps();
        f.score = sim.score();
        f.evacuated = VictimCounts::evacuated(sim);
        f.blackout = sim.blackout();
        f.cell = a.cell;
        f.dir = a.dir;
        f.carrying = a.carrying.map(|v| victim_code(sim, v, Some(a.role)));
        sim.compact_obs(seat, &mut f.obs);
        own_events(sim, seat, &mut f.events);
        f.chat.clear();
        f.chat.extend(
            self.last_chat
                .iter()
                .filter(|c| c.addressees.is_empty() || c.addressees.contains(me) || &c.sender == me)
                .cloned(),
        );
        f.interventions.clear();
        f.interventions.extend(
            self.last_interventions
                .iter()
                .filter(|i| i.receivers.contains(me))
                .cloned(),
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests;
