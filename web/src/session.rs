//! The browser's session log: the JSON-lines text of the lines a
//! [`Trial`](usar_core::trial::Trial) has written so far (downloaded from the
//! end screen, replayed natively with `usar replay FILE`).
//!
//! The trial does all the recording (steps, chat, interventions, the stop
//! line); this only collects what it hands out (`StepReport::lines`,
//! `Trial::take_lines`) and keeps the first error. Pure Rust, so it is tested
//! natively too.

use usar_core::log::Message;
use usar_core::trial::LogSpec;

/// `msg.source` of every line the browser writes.
pub const SOURCE: &str = "usar-web";

/// How a page's trial is logged: `trial_id` names the page, the mission, the
/// seed and the start time.
pub fn log_spec(page: &str, mission: &str, seed: u64, now_ms: i64) -> LogSpec {
    LogSpec {
        trial_id: format!("{page}-{mission}-{seed}-{now_ms}"),
        source: SOURCE.to_string(),
        start_unix_ms: now_ms,
    }
}

/// The log of the session so far.
#[derive(Debug, Default)]
pub struct Session {
    text: String,
    lines: usize,
    error: Option<String>,
}

impl Session {
    pub fn new() -> Session {
        Session::default()
    }

    /// Appends the lines the trial handed out.
    pub fn extend(&mut self, lines: &[Message]) {
        for m in lines {
            self.text.push_str(&m.to_line());
            self.text.push('\n');
            self.lines += 1;
        }
    }

    /// Keeps the first error of the trial (the log is then incomplete).
    pub fn failed(&mut self, error: &impl std::fmt::Display) {
        self.error.get_or_insert_with(|| error.to_string());
    }

    /// The log so far, one JSON object per line.
    pub fn text(&self) -> &str {
        &self.text
    }

    pub fn lines(&self) -> usize {
        self.lines
    }

    /// The first recording error.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::grid::{Action, AgentInput, GridConfig, MarkerCommand, MarkerKind};
    use usar_core::log::{Data, PlayerKind, parse_log, replay};
    use usar_core::trial::{Seat, Trial, TrialConfig};

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_recorded_solo_session_replays_to_the_same_state() {
        let config = GridConfig {
            region: "top-left".into(),
            mission_steps: Some(60),
            ..GridConfig::default()
        };
        let t0 = 1_700_000_000_000;
        let seats = [Seat::human("medic (you)"), Seat::Planner, Seat::Planner];
        let mut trial =
            Trial::new(TrialConfig::new(config, 5, seats).logged(log_spec("web", "x", 5, t0)))
                .unwrap();
        let mut s = Session::new();
        s.extend(&trial.take_lines());
        let script = [Action::Forward1, Action::TurnRight, Action::Forward1];
        let mut t = t0;
        while !trial.done() {
            let k = trial.step_count() as usize;
            let input = AgentInput {
                action: script[k % script.len()],
                marker: (k == 3).then_some(MarkerCommand::Place(MarkerKind::Sos)),
            };
            if k == 10 {
                trial.chat(0, &[], "heading west", t).unwrap();
            }
            t += 250;
            match trial.step(&[Some(input), None, None], t) {
                Ok(report) => s.extend(&report.lines),
                Err(e) => s.failed(&e),
            }
        }
        assert_eq!(s.error(), None);
        let msgs = parse_log(s.text()).unwrap();
        assert_eq!(msgs.len(), s.lines());
        let Data::TrialStart(start) = &msgs[0].data else {
            panic!("first line is not the trial start")
        };
        assert_eq!(start.players[0].kind, PlayerKind::Human);
        assert_eq!(start.players[1].kind, PlayerKind::Ai);
        let chats = msgs
            .iter()
            .filter(|m| matches!(&m.data, Data::Chat(c) if c.text == "heading west"))
            .count();
        assert_eq!(chats, 1);
        let r = replay(&msgs).unwrap();
        let sim = trial.sim();
        assert_eq!(r.score, sim.score());
        assert_eq!(r.state_hash, sim.state_hash());
        assert_eq!(r.steps, sim.step_count());
    }
}
