//! The browser's session log: a [`Recorder`] plus the JSON-lines text it has
//! produced so far (downloaded from the end screen, replayed natively with
//! `usar replay FILE`). Pure Rust, so it is tested natively too.

use usar_core::grid::{AgentInput, GridSim, N_AGENTS};
use usar_core::log::{Message, PlayerKind, PlayerSpec, Recorder, StopReason};

/// `msg.source` of every line the browser writes.
pub const SOURCE: &str = "usar-web";

/// A session being recorded.
#[derive(Debug)]
pub struct Session {
    rec: Recorder,
    text: String,
    lines: usize,
    error: Option<String>,
}

impl Session {
    /// Starts recording `sim` (fresh, not stepped). Agent `human` (if any) is
    /// recorded as a player of kind `human` named `human_name`; the others as `ai`.
    pub fn new(
        sim: &GridSim,
        human: Option<usize>,
        human_name: &str,
        now_ms: i64,
    ) -> Result<Session, String> {
        let mut players = PlayerSpec::ai_team(sim.config());
        if let Some(h) = human {
            players[h] = PlayerSpec::new(PlayerKind::Human, human_name);
        }
        let trial = format!(
            "web-{}-{}-{}",
            sim.config().mission,
            sim.seeds().parent,
            now_ms
        );
        let (rec, start) =
            Recorder::new(trial, SOURCE, sim, players, now_ms).map_err(|e| e.to_string())?;
        let mut s = Session {
            rec,
            text: String::new(),
            lines: 0,
            error: None,
        };
        s.push(&start);
        Ok(s)
    }

    fn push(&mut self, m: &Message) {
        self.text.push_str(&m.to_line());
        self.text.push('\n');
        self.lines += 1;
    }

    fn keep(&mut self, r: Result<Message, usar_core::log::RecordError>) {
        match r {
            Ok(m) => self.push(&m),
            Err(e) => {
                self.error.get_or_insert(e.to_string());
            }
        }
    }

    /// Records the step `sim` just took with `inputs`.
    pub fn step(&mut self, sim: &GridSim, inputs: &[AgentInput; N_AGENTS], now_ms: i64) {
        match self.rec.step(sim, inputs, now_ms) {
            Ok(ms) => ms.iter().for_each(|m| self.push(m)),
            Err(e) => {
                self.error.get_or_insert(e.to_string());
            }
        }
    }

    /// A chat line sent by agent `from` to agents `to` (empty: everyone).
    pub fn chat(&mut self, from: usize, to: &[u8], text: &str, now_ms: i64) {
        let players = self.rec.players();
        let sender = players[from].participant_id.clone();
        let addressees = to
            .iter()
            .filter_map(|&t| players.get(t as usize))
            .map(|p| p.participant_id.clone())
            .collect();
        let r = self.rec.chat(sender, addressees, text, now_ms);
        self.keep(r);
    }

    /// Ends the trial: `completed` when the episode is over, `aborted` otherwise.
    pub fn stop(&mut self, sim: &GridSim, now_ms: i64) {
        let reason = if sim.done() {
            StopReason::Completed
        } else {
            StopReason::Aborted
        };
        let r = self.rec.stop(sim, reason, now_ms);
        self.keep(r);
    }

    /// The log so far, one JSON object per line.
    pub fn text(&self) -> &str {
        &self.text
    }

    pub fn lines(&self) -> usize {
        self.lines
    }

    /// The first recording error (the log is then incomplete).
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    pub fn steps(&self) -> u32 {
        self.rec.steps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::agents::{AgentParams, Team};
    use usar_core::grid::{Action, GridConfig, MarkerCommand, MarkerKind};
    use usar_core::log::{Data, parse_log, replay};

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_recorded_solo_session_replays_to_the_same_state() {
        let config = GridConfig {
            region: "top-left".into(),
            mission_steps: Some(60),
            ..GridConfig::default()
        };
        let mut sim = GridSim::new(config, 5).unwrap();
        let mut team = Team::new(&sim, AgentParams::default());
        let mut s = Session::new(&sim, Some(0), "medic (you)", 1_700_000_000_000).unwrap();
        let script = [Action::Forward1, Action::TurnRight, Action::Forward1];
        let mut t = 1_700_000_000_000;
        while !sim.done() {
            let mut inputs = [AgentInput::default(); N_AGENTS];
            let k = sim.step_count() as usize;
            inputs[0] = AgentInput {
                action: script[k % script.len()],
                marker: (k == 3).then_some(MarkerCommand::Place(MarkerKind::Sos)),
            };
            for (i, input) in inputs.iter_mut().enumerate().skip(1) {
                *input = team.act_for(&sim, i);
            }
            for line in team.chat().to_vec() {
                s.chat(line.from as usize, &line.to, &line.text, t);
            }
            if k == 10 {
                s.chat(0, &[], "heading west", t);
            }
            sim.step(&inputs);
            t += 250;
            s.step(&sim, &inputs, t);
        }
        s.stop(&sim, t);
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
        assert_eq!(r.score, sim.score());
        assert_eq!(r.state_hash, sim.state_hash());
        assert_eq!(r.steps, sim.step_count());
    }
}
