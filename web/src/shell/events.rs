//! The events a mission fires to the page that embeds it ([`Event`]), read
//! off the participant's frames one tick at a time by a [`Tracker`], and the
//! summary of the end.
//!
//! Only what the participant's frame holds becomes an event, so an embedding
//! page learns nothing the participant may not know. Pure Rust: tested
//! natively.

use serde::Serialize;
use usar_core::grid::Phase;
use usar_core::log::{StopReason, VictimCounts};
use usar_core::trial::PlayerFrame;

/// The event names, as `Mission.on` takes them.
pub const EVENTS: [&str; 6] = ["phase", "score", "evacuated", "chat", "intervention", "end"];

/// One event, as the listener receives it (a plain object whose `type` is
/// the event's name).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "camelCase")]
pub enum Event {
    /// The phase changed: `planning`, `mission` or `ended`.
    #[serde(rename_all = "camelCase")]
    Phase { phase: Phase, step: u32 },
    /// The team's score changed.
    #[serde(rename_all = "camelCase")]
    Score { score: u32, step: u32 },
    /// The team evacuated a victim: the counts so far, per type.
    #[serde(rename_all = "camelCase")]
    Evacuated { evacuated: VictimCounts, step: u32 },
    /// A chat line the participant may read.
    #[serde(rename_all = "camelCase")]
    Chat {
        from: String,
        to: Vec<String>,
        text: String,
        step: u32,
        mission_timer: String,
    },
    /// An advisor's intervention addressed to the participant.
    #[serde(rename_all = "camelCase")]
    Intervention {
        kind: String,
        content: String,
        advisor: String,
        step: u32,
        mission_timer: String,
    },
    /// The mission is over (once, with the summary).
    End { summary: Summary },
}

impl Event {
    /// The event's name (its `type`).
    pub fn name(&self) -> &'static str {
        match self {
            Event::Phase { .. } => "phase",
            Event::Score { .. } => "score",
            Event::Evacuated { .. } => "evacuated",
            Event::Chat { .. } => "chat",
            Event::Intervention { .. } => "intervention",
            Event::End { .. } => "end",
        }
    }
}

/// How a mission ended, as the `end` event and `Mission.summary()` give it.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Summary {
    pub mode: String,
    /// The mission id (for hosted play: the team's, once the server named it).
    pub mission: Option<String>,
    /// The participant's role.
    pub role: Option<String>,
    pub seed: Option<u64>,
    /// `completed` (the clock ran out) or `aborted` (ended early).
    pub reason: StopReason,
    pub score: u32,
    pub evacuated: VictimCounts,
    /// Steps taken (4 a second of mission time).
    pub steps: u32,
    /// Lines of the session log the page holds (0 in hosted play: the
    /// server keeps the log).
    pub log_lines: usize,
}

/// What the events were computed from so far; turns frames into events.
#[derive(Debug, Default)]
pub struct Tracker {
    last: Option<(Phase, u32, VictimCounts)>,
    ended: bool,
}

impl Tracker {
    pub fn new() -> Tracker {
        Tracker::default()
    }

    /// The events of one tick's frame, in order: phase, score, evacuated,
    /// chat, interventions. `name_of` names a chat sender or addressee.
    pub fn frame(&mut self, f: &PlayerFrame, name_of: impl Fn(&str) -> String) -> Vec<Event> {
        let mut out = Vec::new();
        if self.ended {
            return out;
        }
        let (phase0, score0, evac0) =
            self.last
                .unwrap_or((Phase::Planning, 0, VictimCounts::default()));
        if self.last.is_none() || f.phase != phase0 {
            out.push(Event::Phase {
                phase: f.phase,
                step: f.step,
            });
        }
        if f.score != score0 {
            out.push(Event::Score {
                score: f.score,
                step: f.step,
            });
        }
        if f.evacuated != evac0 {
            out.push(Event::Evacuated {
                evacuated: f.evacuated,
                step: f.step,
            });
        }
        self.last = Some((f.phase, f.score, f.evacuated));
        for c in &f.chat {
            out.push(Event::Chat {
                from: name_of(&c.sender),
                to: c.addressees.iter().map(|a| name_of(a)).collect(),
                text: c.text.clone(),
                step: c.step,
                mission_timer: c.mission_timer.clone(),
            });
        }
        for i in &f.interventions {
            out.push(Event::Intervention {
                kind: i.kind.clone(),
                content: i.content.clone(),
                advisor: i.advisor.clone(),
                step: i.created,
                mission_timer: i.mission_timer.clone(),
            });
        }
        out
    }

    /// The `end` event with `summary` (whose score, evacuations and steps
    /// are filled in from the last frame `f`), once; `None` after the first.
    pub fn end(&mut self, f: Option<&PlayerFrame>, mut summary: Summary) -> Option<Event> {
        if self.ended {
            return None;
        }
        self.ended = true;
        if let Some(f) = f {
            summary.score = f.score;
            summary.evacuated = f.evacuated;
            summary.steps = f.step;
        }
        Some(Event::End { summary })
    }

    pub fn ended(&self) -> bool {
        self.ended
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::grid::GridConfig;
    use usar_core::trial::{Seat, Trial, TrialConfig};

    fn summary() -> Summary {
        Summary {
            mode: "solo".into(),
            mission: Some("saturn-a".into()),
            role: Some("medic".into()),
            seed: Some(3),
            reason: StopReason::Completed,
            score: 0,
            evacuated: VictimCounts::default(),
            steps: 0,
            log_lines: 0,
        }
    }

    /// A short trial's frames give the phases in order, scores that only
    /// change when the frame's does, and one end.
    #[test]
    fn events_of_a_short_trial_come_in_order() {
        let config = GridConfig {
            region: "top-left".into(),
            mission_steps: Some(40),
            ..GridConfig::default()
        };
        let seats = [Seat::human("me"), Seat::Planner, Seat::Planner];
        let mut trial = Trial::new(TrialConfig::new(config, 5, seats)).unwrap();
        let mut t = Tracker::new();
        let mut events = t.frame(&trial.frame(0).unwrap(), str::to_string);
        trial.chat(0, &[], "on my way", 0).unwrap();
        while !trial.done() {
            trial.step(&[None, None, None], 0).unwrap();
            events.extend(t.frame(&trial.frame(0).unwrap(), str::to_string));
        }
        let f = trial.frame(0).unwrap();
        events.extend(t.end(Some(&f), summary()));
        assert!(t.end(Some(&f), summary()).is_none(), "one end only");
        assert!(
            t.frame(&f, str::to_string).is_empty(),
            "nothing after the end"
        );
        let phases: Vec<Phase> = events
            .iter()
            .filter_map(|e| match e {
                Event::Phase { phase, .. } => Some(*phase),
                _ => None,
            })
            .collect();
        assert_eq!(phases.first(), Some(&Phase::Planning));
        assert_eq!(phases.last(), Some(&Phase::Ended));
        assert!(phases.windows(2).all(|w| w[0] != w[1]));
        let chat = events
            .iter()
            .filter(|e| matches!(e, Event::Chat { text, from, .. } if text == "on my way" && from == "me"))
            .count();
        assert_eq!(chat, 1, "{events:?}");
        let Some(Event::End { summary }) = events.last() else {
            panic!("the last event is not the end: {events:?}")
        };
        assert_eq!((summary.score, summary.steps), (f.score, f.step));
        let json = serde_json::to_value(events.last().unwrap()).unwrap();
        assert_eq!(json["type"], "end");
        assert_eq!(json["summary"]["reason"], "completed");
        assert_eq!(json["summary"]["logLines"], 0);
        assert!(json["summary"]["evacuated"]["A"].is_number());
        assert!(EVENTS.iter().all(|n| *n != "x"));
    }

    #[test]
    fn a_score_change_is_one_event() {
        let mut t = Tracker::new();
        let mut f = PlayerFrame::default();
        assert_eq!(
            t.frame(&f, str::to_string).len(),
            1,
            "the first frame's phase"
        );
        f.score = 10;
        f.evacuated.a = 1;
        f.step = 9;
        let e = t.frame(&f, str::to_string);
        assert_eq!(
            e,
            vec![
                Event::Score { score: 10, step: 9 },
                Event::Evacuated {
                    evacuated: f.evacuated,
                    step: 9
                }
            ]
        );
        assert!(t.frame(&f, str::to_string).is_empty());
    }
}
