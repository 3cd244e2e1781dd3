//! The advisor engine: candidate interventions from rules, a gate that
//! decides which are worth giving, and the limits that keep it from talking
//! too much.
//!
//! Every tick of the mission, each [`Rule`] looks at the trial (the whole
//! state, the events, the chat, the AI teammates' board) and proposes
//! [`Candidate`]s. The [`Engine`] then decides, in rule order:
//!
//! 1. a candidate about the same thing (kind and subject) as one decided in
//!    the last [`Limits::repeat_steps`] is dropped without a word: rules
//!    propose for as long as their condition holds, and the log should say
//!    "held back" once, not every tick;
//! 2. a candidate to someone who was advised in the last
//!    [`Limits::receiver_gap_steps`] is held back (rate limit);
//! 3. with a [`Gate`] (the learned model), a candidate whose expected M1
//!    gain is not above [`Limits::min_gain`] is held back, and so is every
//!    candidate while the gate is not ready ([`Gate::ready`]: a page whose
//!    model has not loaded);
//! 4. the rest are delivered.
//!
//! Delivered and held-back candidates are both returned as
//! [`Advice`], so the trial logs both (`Intervention:Chat` and
//! `Intervention:Withheld`). The engine and its rules only read the trial;
//! a delivered candidate reaches the AI teammates through its
//! [`Directive`], never the simulation.
//!
//! Invariant: the engine is a pure function of what it has seen (no clock,
//! no randomness, no `HashMap` iteration), so an advised session does the
//! same thing every time it is re-run from its seed and its human inputs.
//! Models are injected through [`Gate`] and [`Projector`]; the core has no
//! inference runtime of its own.

pub mod counterfactual;
pub mod rules;
#[cfg(test)]
mod tests;

use crate::features::{FeatureRow, N_FEATURES};
use crate::grid::{HZ, N_AGENTS, Phase};
use crate::log::INTERVENTION_DURATION_MS;
use crate::role::Role;
use crate::trial::{Advice, Advisor, AdvisorContext, Directive};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The advisor's id in session logs.
pub const ADVISOR_ID: &str = "ASI_USAR_advisor";

/// The kinds of intervention the rules propose (`type` in the log).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InterventionType {
    /// A critical victim waits for a second player.
    CriticalWaiting,
    /// A stabilized victim is left lying where no one will score it.
    LeftBehind,
    /// Rubble keeps a teammate from where they are going.
    RubbleBlocking,
    /// A player is shut in by rubble.
    Trapped,
    /// A marker the team has not acted on.
    MarkerUnacted,
    /// A request for help nobody answered.
    UnansweredHelp,
    /// The transporter's signal said victims are in a room nobody went to.
    BeepsIgnored,
    /// Stabilized victims wait while the time left runs short.
    LateEvacuation,
    /// The projected score against the time left, from the forecaster.
    Projection,
}

impl InterventionType {
    pub const ALL: [InterventionType; 9] = [
        InterventionType::CriticalWaiting,
        InterventionType::LeftBehind,
        InterventionType::RubbleBlocking,
        InterventionType::Trapped,
        InterventionType::MarkerUnacted,
        InterventionType::UnansweredHelp,
        InterventionType::BeepsIgnored,
        InterventionType::LateEvacuation,
        InterventionType::Projection,
    ];

    /// Its name in the log and in training data.
    pub fn name(self) -> &'static str {
        match self {
            InterventionType::CriticalWaiting => "critical_waiting",
            InterventionType::LeftBehind => "left_behind",
            InterventionType::RubbleBlocking => "rubble_blocking",
            InterventionType::Trapped => "trapped",
            InterventionType::MarkerUnacted => "marker_unacted",
            InterventionType::UnansweredHelp => "unanswered_help",
            InterventionType::BeepsIgnored => "beeps_ignored",
            InterventionType::LateEvacuation => "late_evacuation",
            InterventionType::Projection => "projection",
        }
    }

    pub fn from_name(name: &str) -> Option<InterventionType> {
        InterventionType::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Its position in [`InterventionType::ALL`] (the one-hot of the gate's input).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// An intervention a rule proposes.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub kind: InterventionType,
    /// Seats it is for (at least one).
    pub receivers: Vec<usize>,
    /// What it is about (a victim's cell, a seat, a room, a request id), so
    /// that the same advice about the same thing is not repeated.
    pub subject: u32,
    /// The text shown.
    pub content: String,
    /// Why (logged, not shown).
    pub explanation: String,
    /// What it asks of the AI teammates, if anything.
    pub directive: Option<Directive>,
}

/// A rule that proposes interventions. Rules keep their own memory (how
/// long a victim has waited, which signals were heard) and are called after
/// every tick, planning included, so that memory stays current; the engine
/// ignores what they propose outside the mission.
pub trait Rule: std::fmt::Debug + Send {
    fn kind(&self) -> InterventionType;
    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate>;
}

/// Values of the gate's input: the features of the step, the candidate's
/// kind (one-hot) and the receiver's role (one-hot).
pub const GATE_INPUTS: usize = N_FEATURES + InterventionType::ALL.len() + Role::ALL.len();

/// The gate's input for a candidate of `kind` to a player of `role`, at the
/// step whose features are `row`.
pub fn gate_input(row: &FeatureRow, kind: InterventionType, role: Role) -> [f32; GATE_INPUTS] {
    let mut x = [0.0; GATE_INPUTS];
    x[..N_FEATURES].copy_from_slice(row);
    x[N_FEATURES + kind.index()] = 1.0;
    x[N_FEATURES + InterventionType::ALL.len() + role.index()] = 1.0;
    x
}

/// The names of [`gate_input`]'s values in order: the feature names, then
/// `type_` and each intervention type's name, then `role_` and each role's
/// name. `usar advisor data` writes them into its manifest and a gate's
/// card must list them exactly.
pub fn gate_input_names() -> Vec<String> {
    crate::features::FEATURE_NAMES
        .iter()
        .map(|s| s.to_string())
        .chain(
            InterventionType::ALL
                .iter()
                .map(|t| format!("type_{}", t.name())),
        )
        .chain(Role::ALL.iter().map(|r| format!("role_{}", r.name())))
        .collect()
}

/// A model that says how much a candidate is expected to change the final
/// score (M1 points; positive helps).
pub trait Gate: std::fmt::Debug + Send {
    fn expected_gain(&mut self, input: &[f32; GATE_INPUTS]) -> Result<f32, String>;

    /// `Err(reason)` while the gate cannot judge at all (a page whose model
    /// has not loaded yet): every candidate is held back with `reason` as it
    /// stands, not reported as a failure of the model.
    fn ready(&self) -> Result<(), String> {
        Ok(())
    }
}

/// A score projection for the rest of the mission.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Expected final M1.
    pub score: f32,
    /// A 95% band around it.
    pub low: f32,
    pub high: f32,
}

/// A forecaster of the final score from the window-end features so far.
pub trait Projector: std::fmt::Debug + Send {
    fn project(&mut self, windows: &[FeatureRow]) -> Result<Projection, String>;
}

/// How often the engine may speak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Steps after a delivered intervention before the same player gets another.
    pub receiver_gap_steps: u32,
    /// Steps before a candidate about the same thing is considered again.
    pub repeat_steps: u32,
    /// A gated candidate is delivered only when its expected gain is above this.
    pub min_gain: f32,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            receiver_gap_steps: 20 * HZ,
            repeat_steps: 90 * HZ,
            min_gain: 0.0,
        }
    }
}

/// What the engine did over a mission.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    pub proposed: u32,
    pub delivered: u32,
    pub withheld: u32,
}

/// The advisor: rules, an optional gate, and limits.
#[derive(Debug)]
pub struct Engine {
    rules: Vec<Box<dyn Rule>>,
    gate: Option<Box<dyn Gate>>,
    limits: Limits,
    last_delivered: [Option<u32>; N_AGENTS],
    decided: BTreeMap<(InterventionType, u32), u32>,
    counts: Counts,
}

impl Engine {
    /// An engine with `rules` and no gate: every candidate within the limits
    /// is delivered (the "rules only" condition).
    pub fn new(rules: Vec<Box<dyn Rule>>) -> Engine {
        Engine {
            rules,
            gate: None,
            limits: Limits::default(),
            last_delivered: [None; N_AGENTS],
            decided: BTreeMap::new(),
            counts: Counts::default(),
        }
    }

    /// Every rule of [`rules::all`] (`projector`: for the projection rule).
    pub fn with_all_rules(projector: Option<Box<dyn Projector>>) -> Engine {
        Engine::new(rules::all(projector))
    }

    /// Delivers only what `gate` expects to help (the "rules plus the
    /// learned model" condition).
    pub fn gated(mut self, gate: Box<dyn Gate>) -> Engine {
        self.gate = Some(gate);
        self
    }

    pub fn with_limits(mut self, limits: Limits) -> Engine {
        self.limits = limits;
        self
    }

    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// All candidates of this tick, before any limit (for building the gate's
    /// training data and for tests).
    pub fn propose(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let mut out = Vec::new();
        for rule in &mut self.rules {
            let kind = rule.kind();
            out.extend(
                rule.check(ctx)
                    .into_iter()
                    .filter(|c| !c.receivers.is_empty())
                    .inspect(|c| debug_assert_eq!(c.kind, kind)),
            );
        }
        if ctx.sim.phase() != Phase::Mission {
            out.clear();
        }
        out
    }

    fn decide(&mut self, ctx: &AdvisorContext<'_>, c: &Candidate) -> Option<String> {
        let step = ctx.sim.step_count();
        if let Some(&s) = c
            .receivers
            .iter()
            .filter_map(|&r| self.last_delivered.get(r).copied().flatten())
            .max()
            .as_ref()
            && step < s + self.limits.receiver_gap_steps
        {
            return Some(format!(
                "rate limit: the receiver was advised {} s ago",
                (step - s) / HZ
            ));
        }
        let gate = self.gate.as_mut()?;
        if let Err(why) = gate.ready() {
            return Some(why);
        }
        let Some(row) = ctx.features else {
            return Some("no features yet".to_string());
        };
        let role = ctx.sim.agents()[c.receivers[0]].role;
        match gate.expected_gain(&gate_input(row, c.kind, role)) {
            Ok(g) if g > self.limits.min_gain => None,
            Ok(g) => Some(format!("the model expects {g:+.1} M1 from it")),
            Err(e) => Some(format!("the model failed: {e}")),
        }
    }
}

impl Advisor for Engine {
    fn id(&self) -> &str {
        ADVISOR_ID
    }

    fn advise(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Advice> {
        let step = ctx.sim.step_count();
        let mut out = Vec::new();
        for c in self.propose(ctx) {
            let key = (c.kind, c.subject);
            if self
                .decided
                .get(&key)
                .is_some_and(|&s| step < s + self.limits.repeat_steps)
            {
                continue;
            }
            self.decided.insert(key, step);
            self.counts.proposed += 1;
            let withheld = self.decide(ctx, &c);
            if withheld.is_none() {
                self.counts.delivered += 1;
                for &r in &c.receivers {
                    if let Some(slot) = self.last_delivered.get_mut(r) {
                        *slot = Some(step);
                    }
                }
            } else {
                self.counts.withheld += 1;
            }
            out.push(Advice {
                receivers: c.receivers,
                content: c.content,
                kind: c.kind.name().to_string(),
                duration_ms: INTERVENTION_DURATION_MS,
                explanation: c.explanation,
                directive: c.directive,
                withheld,
            });
        }
        out
    }
}

/// Which advisor a trial runs (`&advisor=` in the page, a study condition).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdvisorMode {
    /// No advisor.
    Off,
    /// Every rule, within the limits, no model.
    Rules,
    /// The rules, gated by the learned model.
    #[default]
    On,
}

impl AdvisorMode {
    pub const ALL: [AdvisorMode; 3] = [AdvisorMode::Off, AdvisorMode::Rules, AdvisorMode::On];

    pub fn name(self) -> &'static str {
        match self {
            AdvisorMode::Off => "off",
            AdvisorMode::Rules => "rules",
            AdvisorMode::On => "on",
        }
    }

    pub fn parse(s: &str) -> Result<AdvisorMode, String> {
        AdvisorMode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("advisor must be on, off or rules, not {s:?}"))
    }
}
