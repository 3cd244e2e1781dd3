//! The spectator's side (watch mode), pure Rust: a session log played line
//! by line through `usar_core::log::Replayer` (a live session's stream or a
//! fetched log, with seeking), and what any agent sees, built from the whole
//! simulator the spectator holds (the trusted view).
//!
//! Whatever feeds the watch page (its own all-AI trial, a server's stream,
//! a log file), the view reads a `&GridSim`: [`agent_frame`] gives the
//! followed agent's first-person frame from it, so the same drawing code
//! serves every source.

use usar_core::features::{FeatureRow, FeatureWindows};
use usar_core::grid::{FovParams, GridSim, N_AGENTS, Visibility, encode_cell, victim_code};
use usar_core::log::{ChatData, Data, Message, ReplayError, Replayer, TrialStart, VictimCounts};
use usar_core::trial::PlayerFrame;

/// The field of view of `sim`'s agents, for [`agent_frame`].
pub fn visibility(sim: &GridSim) -> Visibility {
    let b = sim.building();
    let fov: FovParams = sim.config().fov;
    Visibility::new(b.width, b.height, fov)
}

/// Agent `i`'s frame as the simulator `sim` stands (pose, what it carries,
/// its observation and the shared markers); no chat or events. `vis` is
/// [`visibility`] of the same simulator.
pub fn agent_frame(sim: &GridSim, vis: &Visibility, i: usize, f: &mut PlayerFrame) {
    let Some(a) = sim.agents().get(i) else {
        return;
    };
    f.seat = i as u8;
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
    let o = &mut f.obs;
    vis.compute_into(sim.opaque(), a.cell, a.dir, &mut o.cells);
    o.contents.clear();
    o.contents
        .extend(o.cells.iter().map(|&c| encode_cell(sim, c, Some(a.role))));
    o.markers.clear();
    if !sim.blackout() {
        o.markers
            .extend(sim.marker_cells().iter().map(|&c| (c, sim.marker_code(c))));
    }
    f.events.clear();
    f.chat.clear();
    f.interventions.clear();
}

/// What one [`Playback::step`] took.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stepped {
    /// The simulator stepped (a state line was taken).
    pub stepped: bool,
    /// Chat lines taken.
    pub chat: Vec<ChatData>,
}

/// A session log played through a [`Replayer`]: the lines known so far (a
/// whole log, or a live stream as it arrives) and how far they are taken.
#[derive(Debug, Default)]
pub struct Playback {
    lines: Vec<Message>,
    /// Lines taken (pushed into the replayer, the trial start included).
    taken: usize,
    replayer: Option<Replayer>,
    /// State lines among `lines` (the steps the known log reaches).
    steps: u32,
    /// The forecasting features of the steps taken.
    features: Option<FeatureWindows>,
}

impl Playback {
    pub fn new() -> Playback {
        Playback::default()
    }

    /// Adds lines at the end of the log (a live stream's next batch).
    pub fn extend(&mut self, lines: impl IntoIterator<Item = Message>) {
        for m in lines {
            if matches!(m.data, Data::State(_)) {
                self.steps += 1;
            }
            self.lines.push(m);
        }
    }

    /// Lines known.
    pub fn known(&self) -> usize {
        self.lines.len()
    }

    /// Lines known but not yet taken.
    pub fn pending(&self) -> usize {
        self.lines.len() - self.taken
    }

    /// The steps the known lines reach.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Every line known, in order.
    pub fn lines(&self) -> &[Message] {
        &self.lines
    }

    /// The simulator after the lines taken (none before the first line).
    pub fn sim(&self) -> Option<&GridSim> {
        self.replayer.as_ref().map(Replayer::sim)
    }

    pub fn start(&self) -> Option<&TrialStart> {
        self.replayer.as_ref().map(Replayer::start)
    }

    /// Steps taken so far.
    pub fn step_count(&self) -> u32 {
        self.sim().map_or(0, GridSim::step_count)
    }

    /// The forecasting features at each window end of the steps taken.
    pub fn feature_windows(&self) -> &[FeatureRow] {
        self.features.as_ref().map_or(&[], FeatureWindows::windows)
    }

    /// The trial-stop line has been taken.
    pub fn stopped(&self) -> bool {
        self.replayer.as_ref().is_some_and(Replayer::stopped)
    }

    /// Takes lines up to and including the next state line (one step of
    /// the simulator), or every known line if none is left.
    pub fn step(&mut self) -> Result<Stepped, ReplayError> {
        let mut out = Stepped::default();
        while self.taken < self.lines.len() && !out.stepped {
            let m = &self.lines[self.taken];
            let is_state = matches!(m.data, Data::State(_));
            match self.replayer.as_mut() {
                None => (self.replayer, self.features) = begin(m)?,
                Some(r) => {
                    let chats = r.chats().len();
                    r.push(m)?;
                    out.chat.extend_from_slice(&r.chats()[chats..]);
                    if is_state && let Some(f) = self.features.as_mut() {
                        f.observe(r.sim());
                    }
                }
            }
            out.stepped = is_state;
            self.taken += 1;
        }
        Ok(out)
    }

    /// Re-simulates to step `step` (at most the steps known): forwards from
    /// here, or from the start with a fresh replayer when it lies behind.
    /// The trial start is always taken.
    pub fn seek(&mut self, step: u32) -> Result<(), ReplayError> {
        let step = step.min(self.steps);
        if self.replayer.is_none() || step < self.step_count() {
            self.replayer = None;
            self.features = None;
            self.taken = 0;
            if let Some(first) = self.lines.first() {
                (self.replayer, self.features) = begin(first)?;
                self.taken = 1;
            }
        }
        while self.step_count() < step && self.pending() > 0 {
            self.step()?;
        }
        Ok(())
    }
}

/// A replayer from the trial-start line, and the features of its steps.
fn begin(first: &Message) -> Result<(Option<Replayer>, Option<FeatureWindows>), ReplayError> {
    let r = Replayer::new(first)?;
    let f = FeatureWindows::new(r.sim());
    Ok((Some(r), Some(f)))
}

/// The chat names of a log's players: "name (role)".
pub fn player_names(start: &TrialStart) -> [(String, String); N_AGENTS] {
    std::array::from_fn(|i| {
        let p = &start.players[i];
        (
            p.participant_id.clone(),
            format!("{} ({})", p.name, p.role.name()),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::grid::GridConfig;
    use usar_core::log::{parse_log, replay, to_log};
    use usar_core::trial::{LogSpec, Seat, Trial, TrialConfig};

    /// A short logged all-AI trial with some chat, and its lines.
    fn logged(steps: u32) -> (Trial, Vec<Message>) {
        let config = GridConfig {
            mission_steps: Some(steps),
            planning: false,
            ..GridConfig::default()
        };
        let spec = LogSpec {
            trial_id: "t".into(),
            source: "test".into(),
            start_unix_ms: 0,
        };
        let seats = [Seat::Planner, Seat::Planner, Seat::Planner];
        let mut t = Trial::new(TrialConfig::new(config, 6, seats).logged(spec)).unwrap();
        let mut lines = t.take_lines();
        let mut k = 0;
        while !t.done() {
            lines.extend(t.step(&[None; 3], k).unwrap().lines);
            k += 250;
        }
        lines.extend(t.take_lines());
        // Through the log's text, as a page would fetch it.
        let lines = parse_log(&to_log(&lines)).unwrap();
        (t, lines)
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_log_played_step_by_step_and_seeked_reaches_the_recorded_state() {
        let (t, lines) = logged(160);
        let chats = lines
            .iter()
            .filter(|m| matches!(m.data, Data::Chat(_)))
            .count();
        assert!(chats > 0, "the agents said nothing: pick another seed");
        let mut p = Playback::new();
        assert!(p.sim().is_none() && !p.stopped());
        p.extend(lines.clone());
        assert_eq!(p.steps(), 160);
        let mut seen_chat = 0;
        let mut steps = 0;
        while p.pending() > 0 {
            let s = p.step().unwrap();
            seen_chat += s.chat.len();
            steps += s.stepped as u32;
        }
        assert_eq!((steps, seen_chat), (160, chats));
        assert!(p.stopped());
        let end = p.sim().unwrap().state_hash();
        assert_eq!(end, t.sim().state_hash());
        assert_eq!(replay(&lines).unwrap().state_hash, end);
        // The replay's forecasting features are the trial's own.
        assert_eq!(p.feature_windows().len(), 4);
        assert_eq!(p.feature_windows(), t.feature_windows());
        // Back to step 40 (a fresh replayer), forward to 100, back to 0, to the end.
        p.seek(40).unwrap();
        assert_eq!(p.step_count(), 40);
        let at40 = p.sim().unwrap().state_hash();
        p.seek(100).unwrap();
        assert_eq!(p.step_count(), 100);
        p.seek(40).unwrap();
        assert_eq!(p.sim().unwrap().state_hash(), at40);
        assert_eq!(
            p.feature_windows(),
            &t.feature_windows()[..1],
            "seeking back forgets"
        );
        p.seek(0).unwrap();
        assert_eq!(p.step_count(), 0);
        assert!(p.sim().is_some(), "the trial start is taken");
        p.seek(u32::MAX).unwrap();
        assert_eq!(p.step_count(), 160);
        assert_eq!(p.sim().unwrap().state_hash(), end);
    }

    /// A live stream comes in batches; the playback follows it to the end.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_stream_in_batches_is_followed() {
        let (t, lines) = logged(40);
        let mut p = Playback::new();
        for batch in lines.chunks(7) {
            p.extend(batch.iter().cloned());
            while p.pending() > 0 {
                p.step().unwrap();
            }
        }
        assert!(p.stopped());
        assert_eq!(p.sim().unwrap().state_hash(), t.sim().state_hash());
        let names = player_names(p.start().unwrap());
        assert!(
            names[0]
                .1
                .ends_with(&format!("({})", t.sim().agents()[0].role.name()))
        );
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_broken_log_is_an_error_not_a_panic() {
        let (_, mut lines) = logged(10);
        // A lost state line: the next one is a step ahead of the replay.
        let fifth = (lines.iter().enumerate())
            .filter(|(_, m)| matches!(m.data, Data::State(_)))
            .nth(4)
            .unwrap()
            .0;
        lines.remove(fifth);
        let mut p = Playback::new();
        p.extend(lines);
        let mut err = None;
        while p.pending() > 0 && err.is_none() {
            err = p.step().err();
        }
        assert!(err.is_some(), "a log with a hole replayed");
        let mut q = Playback::new();
        q.extend(logged(5).1.into_iter().skip(1));
        assert!(q.step().is_err(), "a log without its trial start");
    }

    /// The spectator's frame of an agent is the trial's own frame of it, as far
    /// as the views go (pose, observation, markers).
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn agent_frames_from_the_whole_simulator_match_the_trials() {
        let (mut t, _) = logged(30);
        let vis = visibility(t.sim());
        for i in 0..N_AGENTS {
            let mut mine = PlayerFrame::default();
            agent_frame(t.sim(), &vis, i, &mut mine);
            let theirs = t.frame(i).unwrap();
            assert_eq!(mine.obs, theirs.obs, "agent {i}");
            assert_eq!(
                (mine.cell, mine.dir, mine.carrying, mine.step, mine.score),
                (
                    theirs.cell,
                    theirs.dir,
                    theirs.carrying,
                    theirs.step,
                    theirs.score
                )
            );
        }
    }
}
