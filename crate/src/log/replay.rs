//! [`replay()`]: re-simulating a log and checking every step against it.

use super::recorder::{event_data, message, players_of, state_data, stop_data};
use super::schema::{
    ChatData, Data, EventData, FORMAT, InterventionData, Message, StateData, StopReason,
    TrialStart, TrialStop, VictimCounts, hash_hex,
};
use crate::grid::{GridSim, HZ, N_AGENTS};
use crate::seed::EpisodeSeeds;
use serde::Serialize;
use std::collections::VecDeque;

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
    /// The candidates the advisors held back, untouched.
    pub withheld: Vec<InterventionData>,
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
    let (mut r, rest) = Replayer::from_log(messages)?;
    for m in rest {
        r.push(m)?;
    }
    r.finish()
}

/// A replay fed one line at a time: what a spectator following a live
/// session, a seekable replay view and a server recovering an interrupted
/// session run. Every line is checked as [`replay()`] checks it; the
/// simulator is always in the state the lines so far describe.
#[derive(Debug)]
pub struct Replayer {
    start: TrialStart,
    trial_id: String,
    source: String,
    sim: GridSim,
    /// Lines taken, the trial start included.
    lines: usize,
    /// Events the simulator produced that the log has not recorded yet.
    pending: VecDeque<EventData>,
    chats: Vec<ChatData>,
    interventions: Vec<InterventionData>,
    withheld: Vec<InterventionData>,
    stop: Option<TrialStop>,
}

impl Replayer {
    /// A replayer from a whole log's first line (the trial start), and the
    /// lines to push after it; an empty log is malformed.
    pub fn from_log(messages: &[Message]) -> Result<(Replayer, &[Message]), ReplayError> {
        let Some((first, rest)) = messages.split_first() else {
            return Err(ReplayError::Malformed {
                line: 1,
                message: "the log is empty".to_string(),
            });
        };
        Ok((Replayer::new(first)?, rest))
    }

    /// Starts from the trial-start line (line 1 of a log).
    pub fn new(first: &Message) -> Result<Replayer, ReplayError> {
        let malformed = |line: usize, message: String| ReplayError::Malformed { line, message };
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
        let sim = GridSim::new(start.config.clone(), start.seeds.parent)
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
        Ok(Replayer {
            start: (**start).clone(),
            trial_id: first.msg.trial_id.clone(),
            source: first.msg.source.clone(),
            sim,
            lines: 1,
            pending: VecDeque::new(),
            chats: Vec::new(),
            interventions: Vec::new(),
            withheld: Vec::new(),
            stop: None,
        })
    }

    /// The trial-start line's data.
    pub fn start(&self) -> &TrialStart {
        &self.start
    }

    /// The simulator after the lines so far.
    pub fn sim(&self) -> &GridSim {
        &self.sim
    }

    /// Steps re-simulated so far.
    pub fn step(&self) -> u32 {
        self.sim.step_count()
    }

    /// Lines taken so far, the trial start included.
    pub fn lines(&self) -> usize {
        self.lines
    }

    /// The trial-stop line has been taken.
    pub fn stopped(&self) -> bool {
        self.stop.is_some()
    }

    /// The chat and interventions of the lines so far.
    pub fn chats(&self) -> &[ChatData] {
        &self.chats
    }

    pub fn interventions(&self) -> &[InterventionData] {
        &self.interventions
    }

    /// The candidates the advisors held back so far.
    pub fn withheld(&self) -> &[InterventionData] {
        &self.withheld
    }

    /// Takes the next line of the log.
    pub fn push(&mut self, m: &Message) -> Result<(), ReplayError> {
        let line = self.lines + 1;
        self.take(line, m)?;
        self.lines = line;
        Ok(())
    }

    fn take(&mut self, line: usize, m: &Message) -> Result<(), ReplayError> {
        let malformed = |line: usize, message: String| ReplayError::Malformed { line, message };
        let diverge =
            |line: usize, step: u32, what: String| ReplayError::Divergence { line, step, what };
        let (sim, start, pending) = (&mut self.sim, &self.start, &mut self.pending);
        let trial_id = &self.trial_id;
        if &m.msg.trial_id != trial_id {
            return Err(malformed(
                line,
                format!(
                    "msg.trial_id `{}` differs from the trial's `{trial_id}`",
                    m.msg.trial_id
                ),
            ));
        }
        if self.stop.is_some() {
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
                if let Some(l) = s.late.iter().find(|l| usize::from(l.agent) >= N_AGENTS) {
                    return Err(malformed(
                        line,
                        format!("data.late: agent {} does not exist", l.agent),
                    ));
                }
                sim.step(&s.inputs);
                let mut exp = state_data(sim, &s.inputs);
                exp.late.clone_from(&s.late);
                if let Some(what) = state_difference(sim, s, &exp) {
                    return Err(diverge(line, s.step, what));
                }
                pending.extend(
                    sim.events()
                        .iter()
                        .map(|e| event_data(sim, &start.players, e)),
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
            Data::Chat(c) => self.chats.push(c.clone()),
            Data::Intervention(i) => self.interventions.push(i.clone()),
            Data::Withheld(i) => self.withheld.push(i.clone()),
            // Who played a seat does not change what its inputs did.
            Data::Seat(_) => {}
            Data::TrialStop(t) => {
                let exp = stop_data(sim, t.reason);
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
                self.stop = Some(t.clone());
            }
        }
        Ok(())
    }

    /// The trial-stop line that closes a log cut short after the lines so far
    /// (a producer that died mid-trial), with the state those lines reach;
    /// push it to finish the replay.
    pub fn stop_line(&self, reason: StopReason, unix_ms: i64) -> Result<Message, ReplayError> {
        if self.stop.is_some() {
            return Err(ReplayError::Malformed {
                line: self.lines,
                message: "the log has a trial stop already".to_string(),
            });
        }
        if let Some(e) = self.pending.front() {
            return Err(ReplayError::Divergence {
                line: self.lines,
                step: self.sim.step_count(),
                what: format!(
                    "the replay produced {} {} that the log does not record",
                    e.detail.sub_type(),
                    json(e)
                ),
            });
        }
        let source = self.source.as_str();
        let data = Data::TrialStop(stop_data(&self.sim, reason));
        Ok(message(&self.trial_id, source, unix_ms, data))
    }

    /// The report of a log that ended with its trial stop.
    pub fn finish(self) -> Result<ReplayReport, ReplayError> {
        let Some(stop) = self.stop else {
            return Err(ReplayError::Malformed {
                line: self.lines,
                message: "the log ends without a trial stop message (truncated?)".to_string(),
            });
        };
        debug_assert!(self.pending.is_empty(), "checked at the stop");
        Ok(ReplayReport {
            trial_id: self.trial_id,
            steps: self.sim.step_count(),
            score: self.sim.score(),
            state_hash: self.sim.state_hash(),
            evacuated: stop.evacuated,
            reason: stop.reason,
            chats: self.chats,
            interventions: self.interventions,
            withheld: self.withheld,
            sim: self.sim,
        })
    }
}
