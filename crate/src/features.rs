//! Forecasting features: the thesis's per-step summary of a mission
//! (appendix B.3), one row per mission step at 4 Hz.
//!
//! A [`FeatureTracker`] reads a [`GridSim`] after each step, so the same code
//! serves a [`Trial`](crate::trial::Trial) as it runs and a session log as
//! [`Replayer`](crate::log::Replayer) re-simulates it: features from a
//! replayed log equal those computed live by construction, and a test checks
//! it. The tracker reads the simulation's state (positions, victims, the
//! step's events), which is why it lives beside it; what it produces goes to
//! forecasters and the log, never back into the simulation.
//!
//! Invariant: a row depends only on the steps up to and including its own,
//! so a forecast made from the rows so far never peeks ahead. Changing the
//! layout, a definition or the window bumps [`FEATURES_VERSION`]; models
//! record the version they were trained with.

use crate::grid::{EventKind, GridSim, HZ, N_AGENTS, Phase, VictimState};
use crate::log::{Message, ReplayError, Replayer};
use crate::map::{AreaKind, NO_AREA};
use crate::role::Role;

/// Version of the row layout and the definitions below.
pub const FEATURES_VERSION: u32 = 1;
/// Values per row.
pub const N_FEATURES: usize = 18;
/// Mission steps per forecasting window (10 s). Counts are cumulative and
/// positions instantaneous, so the row at a window's last step summarizes it.
pub const WINDOW_STEPS: u32 = 40;
/// Windows in a 15-minute mission (3600 steps).
pub const WINDOWS: usize = 90;
/// How far ahead the short-term target looks: 60 s.
pub const AHEAD_STEPS: u32 = 60 * HZ;

/// Names of the row's values, in order (as in the thesis, with x/z for the
/// map's horizontal coordinates).
pub const FEATURE_NAMES: [&str; N_FEATURES] = [
    "medic_x",
    "medic_z",
    "engineer_x",
    "engineer_z",
    "transporter_x",
    "transporter_z",
    "ratio_unvisited",
    "time_in_seconds",
    "regular_discovered",
    "regular_moved",
    "regular_stabilized",
    "regular_signaled",
    "regular_evacuated",
    "critical_discovered",
    "critical_moved",
    "critical_stabilized",
    "critical_signaled",
    "critical_evacuated",
];

/// One row of features.
pub type FeatureRow = [f32; N_FEATURES];

/// Index of the first task-progress count of a class in a row.
const REGULAR: usize = 8;
const CRITICAL: usize = 13;

/// Per-victim progress flags.
const DISCOVERED: u8 = 1;
const MOVED: u8 = 2;
const STABILIZED: u8 = 4;
const SIGNALED: u8 = 8;
const EVACUATED: u8 = 16;

/// Follows one mission and produces its rows.
#[derive(Clone, Debug)]
pub struct FeatureTracker {
    /// For each area, whether it is a room (only rooms count for exploration).
    is_room: Vec<bool>,
    visited: Vec<bool>,
    rooms: u32,
    unvisited: u32,
    /// Progress flags per victim.
    progress: Vec<u8>,
}

impl FeatureTracker {
    /// A tracker for the mission `sim` plays (call before its first step).
    pub fn new(sim: &GridSim) -> FeatureTracker {
        let is_room: Vec<bool> = sim
            .building()
            .areas
            .iter()
            .map(|a| a.kind == AreaKind::Room)
            .collect();
        let rooms = is_room.iter().filter(|&&r| r).count() as u32;
        let mut t = FeatureTracker {
            visited: vec![false; is_room.len()],
            is_room,
            rooms,
            unvisited: rooms,
            progress: vec![0; sim.victims().len()],
        };
        t.visit(sim);
        t
    }

    /// Reads the step `sim` has just taken. Returns the row for mission
    /// steps (not for the planning stage).
    pub fn observe(&mut self, sim: &GridSim) -> Option<FeatureRow> {
        self.visit(sim);
        for e in sim.events() {
            match e.kind {
                EventKind::VictimPickedUp { victim, .. } => self.flag(victim, MOVED),
                EventKind::VictimStabilized { victim, .. } => {
                    self.flag(victim, STABILIZED | DISCOVERED)
                }
                EventKind::VictimEvacuated {
                    victim,
                    success: true,
                    ..
                } => self.flag(victim, EVACUATED),
                EventKind::Signal { plate, .. } => {
                    let rooms = &sim.mission().signal_plates[plate as usize].rooms;
                    for (v, status) in sim.victims().iter().enumerate() {
                        if status.state == VictimState::Unstabilized
                            && let Some(c) = status.cell
                            && rooms.contains(&sim.building().area_of(c))
                        {
                            self.flag(v as u16, SIGNALED | DISCOVERED);
                        }
                    }
                }
                _ => {}
            }
        }
        let step = mission_step(sim)?;
        let mut row = [0.0; N_FEATURES];
        for role in Role::ALL {
            if let Some(a) = sim.agents().iter().find(|a| a.role == role) {
                let (x, z) = sim.building().xz(a.cell);
                row[2 * role.index()] = x as f32;
                row[2 * role.index() + 1] = z as f32;
            }
        }
        row[6] = if self.rooms == 0 {
            0.0
        } else {
            self.unvisited as f32 / self.rooms as f32
        };
        row[7] = step as f32 / HZ as f32;
        for (v, &flags) in self.progress.iter().enumerate() {
            let base = if sim.victims()[v].victim_type.is_critical() {
                CRITICAL
            } else {
                REGULAR
            };
            for (k, bit) in [DISCOVERED, MOVED, STABILIZED, SIGNALED, EVACUATED]
                .into_iter()
                .enumerate()
            {
                if flags & bit != 0 {
                    row[base + k] += 1.0;
                }
            }
        }
        Some(row)
    }

    fn visit(&mut self, sim: &GridSim) {
        for a in sim.agents().iter().take(N_AGENTS) {
            let area = sim.building().area_of(a.cell);
            if area != NO_AREA {
                let i = area as usize;
                if self.is_room[i] && !self.visited[i] {
                    self.visited[i] = true;
                    self.unvisited -= 1;
                }
            }
        }
    }

    fn flag(&mut self, victim: u16, bits: u8) {
        if let Some(f) = self.progress.get_mut(victim as usize) {
            *f |= bits;
        }
    }
}

/// A [`FeatureTracker`] that keeps only the rows at window ends: what a
/// running trial or a replay view holds for a forecaster (90 rows).
#[derive(Clone, Debug)]
pub struct FeatureWindows {
    tracker: FeatureTracker,
    windows: Vec<FeatureRow>,
    latest: Option<FeatureRow>,
}

impl FeatureWindows {
    /// For the mission `sim` plays (call before its first step).
    pub fn new(sim: &GridSim) -> FeatureWindows {
        FeatureWindows {
            tracker: FeatureTracker::new(sim),
            windows: Vec::new(),
            latest: None,
        }
    }

    /// Reads the step `sim` has just taken.
    pub fn observe(&mut self, sim: &GridSim) {
        let Some(row) = self.tracker.observe(sim) else {
            return;
        };
        if mission_step(sim).is_some_and(|k| k % WINDOW_STEPS == 0) {
            self.windows.push(row);
        }
        self.latest = Some(row);
    }

    /// The row of the last mission step read (`None` during planning).
    pub fn latest(&self) -> Option<&FeatureRow> {
        self.latest.as_ref()
    }

    /// The window-end rows so far.
    pub fn windows(&self) -> &[FeatureRow] {
        &self.windows
    }
}

/// The mission step `sim` is at (1 after the first mission step), `None`
/// during planning.
pub fn mission_step(sim: &GridSim) -> Option<u32> {
    let planning = sim.planning_steps();
    (sim.phase() != Phase::Planning && sim.step_count() > planning)
        .then(|| sim.step_count() - planning)
}

/// The rows and scores of one mission, with the targets derived from them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MissionFeatures {
    /// One row per mission step, in order (`rows[k]` is mission step `k + 1`).
    pub rows: Vec<FeatureRow>,
    /// M1 after each of those steps.
    pub m1: Vec<u32>,
}

impl MissionFeatures {
    /// Appends the row of the step `sim` has just taken, if it is a mission step.
    pub fn record(&mut self, tracker: &mut FeatureTracker, sim: &GridSim) {
        if let Some(row) = tracker.observe(sim) {
            self.rows.push(row);
            self.m1.push(sim.score());
        }
    }

    /// The final M1 (0 for a mission that never left planning).
    pub fn m1_final(&self) -> u32 {
        self.m1.last().copied().unwrap_or(0)
    }

    /// M1 [`AHEAD_STEPS`] after row `k`, clamped to the last recorded step.
    pub fn m1_ahead(&self, k: usize) -> u32 {
        let last = self.m1.len().saturating_sub(1);
        self.m1
            .get((k + AHEAD_STEPS as usize).min(last))
            .copied()
            .unwrap_or(0)
    }

    /// Indices of every `every`-th row (mission steps `every`, `2 × every`, …).
    pub fn sampled(&self, every: u32) -> impl Iterator<Item = usize> + '_ {
        let every = every.max(1) as usize;
        (every - 1..self.rows.len()).step_by(every)
    }

    /// The window-end rows so far (at most [`WINDOWS`]): what a forecaster reads.
    pub fn windows(&self) -> Vec<FeatureRow> {
        self.sampled(WINDOW_STEPS)
            .take(WINDOWS)
            .map(|k| self.rows[k])
            .collect()
    }
}

/// The features of a session log, re-simulated line by line (the log is
/// checked as [`replay`](crate::log::replay()) checks it).
pub fn from_log(messages: &[Message]) -> Result<MissionFeatures, ReplayError> {
    let (mut replayer, rest) = Replayer::from_log(messages)?;
    let mut tracker = FeatureTracker::new(replayer.sim());
    let mut out = MissionFeatures::default();
    for m in rest {
        let before = replayer.step();
        replayer.push(m)?;
        if replayer.step() != before {
            out.record(&mut tracker, replayer.sim());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridConfig;
    use crate::trial::{LogSpec, Players, Trial, TrialConfig};

    fn trial(mission: &str, seed: u64) -> Trial {
        let config = GridConfig {
            mission: mission.to_string(),
            ..GridConfig::default()
        };
        let log = LogSpec {
            trial_id: format!("features-{seed}"),
            source: "test".to_string(),
            start_unix_ms: 0,
        };
        Trial::new(TrialConfig::new(config, seed, Players::Planners.seats()).logged(log)).unwrap()
    }

    /// Plays a whole mission, recording features live and keeping the log.
    fn play_live(mission: &str, seed: u64) -> (MissionFeatures, Vec<Message>, Trial) {
        let mut t = trial(mission, seed);
        let mut tracker = FeatureTracker::new(t.sim());
        let mut live = MissionFeatures::default();
        let mut lines = t.take_lines();
        while !t.done() {
            let now = i64::from(t.step_count() + 1) * 250;
            let report = t.step(&[None; N_AGENTS], now).unwrap();
            lines.extend(report.lines);
            live.record(&mut tracker, t.sim());
        }
        (live, lines, t)
    }

    #[test]
    fn features_from_a_replayed_log_equal_those_computed_live() {
        let (live, lines, t) = play_live("saturn-a", 3);
        assert_eq!(live.rows.len(), 3600, "one row per mission step");
        assert_eq!(live.m1_final(), t.score());
        let replayed = from_log(&lines).unwrap();
        assert_eq!(replayed, live);
        // The mission did something, so the equality is not between empty rows.
        let last = live.rows.last().unwrap();
        assert!(last[6] < 1.0, "rooms were visited");
        assert!(last[REGULAR + 2] > 0.0, "regular victims were stabilized");
        assert_eq!(last[7], 900.0, "time in seconds at the last step");
        assert_eq!(live.windows().len(), WINDOWS);
        assert_eq!(
            t.feature_windows(),
            live.windows(),
            "the trial keeps the same windows"
        );
    }

    #[test]
    fn counts_are_monotone_and_consistent() {
        let (live, _, t) = play_live("saturn-b", 11);
        let mut prev = [0.0f32; N_FEATURES];
        for row in &live.rows {
            for k in REGULAR..N_FEATURES {
                assert!(row[k] >= prev[k], "{} decreased", FEATURE_NAMES[k]);
            }
            assert!(row[6] <= prev[6] || prev[7] == 0.0);
            for base in [REGULAR, CRITICAL] {
                // discovered = stabilized ∪ signaled
                assert!(row[base] >= row[base + 2].max(row[base + 3]));
                assert!(row[base] <= row[base + 2] + row[base + 3]);
                // Every evacuated victim was carried there.
                assert!(row[base + 4] <= row[base + 1]);
            }
            prev = *row;
        }
        // The score is 10 per regular and 50 per critical evacuated.
        let last = live.rows.last().unwrap();
        assert_eq!(
            (last[REGULAR + 4] * 10.0 + last[CRITICAL + 4] * 50.0) as u32,
            t.score()
        );
        assert!(
            last[REGULAR + 3] + last[CRITICAL + 3] > 0.0,
            "the transporter read plates"
        );
    }

    #[test]
    fn targets_look_ahead_sixty_seconds_and_clamp() {
        let f = MissionFeatures {
            rows: vec![[0.0; N_FEATURES]; 300],
            m1: (0..300).collect(),
        };
        assert_eq!(f.m1_ahead(0), 240);
        assert_eq!(f.m1_ahead(59), 299);
        assert_eq!(f.m1_ahead(299), 299);
        assert_eq!(
            f.sampled(40).collect::<Vec<_>>(),
            [39, 79, 119, 159, 199, 239, 279]
        );
        assert_eq!(f.windows().len(), 7);
        assert_eq!(MissionFeatures::default().m1_ahead(0), 0);
    }

    #[test]
    fn an_empty_or_foreign_log_is_an_error() {
        assert!(from_log(&[]).is_err());
    }
}
