//! Configuration of a grid-simulator episode.
//!
//! A config plus a parent seed reproduces an episode exactly; session logs
//! record both. Every field has a default, so `{}` is a valid config (full
//! Saturn A, Study 3 rules), and unknown fields are rejected so a typo in an
//! experiment's config is an error, not a silently ignored setting.

use super::visibility::FovParams;
use crate::map::MapError;
use serde::{Deserialize, Serialize};

use crate::role::Role;

/// How much of the layout is drawn anew at each reset (the thesis's levels,
/// figure 5.3). Agent start cells are random at every level. Threat and
/// signal plates belong to the building's doorways and rooms and stay where
/// the mission puts them at every level; what they report or fill follows
/// the victims and rubble of the episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Randomization {
    /// The mission's layout as designed.
    #[default]
    Fixed,
    /// Every victim (with its type) on a random room floor cell the agents
    /// can reach; rubble and zones as designed.
    Victims,
    /// Victims as in `Victims`; evacuation zones moved (their shapes kept) to
    /// random floor cells, their types permuted and unknown to the agents
    /// until seen; the mission's rubble piles on random floor cells.
    All,
}

/// The collaboration requirement of figure 5.3 (a) and (b): whether the
/// victims can be reached only after the engineer has cleared rubble.
/// Applied after randomization, so it holds at every level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Collaboration {
    /// The mission's rubble as designed (or as randomized); agents start
    /// anywhere they can reach the victims, counting rubble as passable.
    #[default]
    Mission,
    /// Hard: rubble (of the mission's most common height) fills the doorways
    /// of every room holding a victim, and rings any victim still open to the
    /// start area; agents start where no victim can be reached without
    /// clearing rubble.
    Hard,
    /// Soft: the rubble on the cheapest way from the start area to each
    /// victim is removed; agents start where every victim can be reached
    /// without clearing any. Rubble elsewhere stays.
    Soft,
}

/// Optional Study 3 features.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Features {
    /// Stepping on a threat plate fills its range with rubble; re-arms after the mission's interval.
    pub secondary_collapse: bool,
    /// Non-medics cannot tell A from B and see no type once a victim is
    /// stabilized; the medic sees every type, stabilized included; threat
    /// plates are invisible (the engineer knows the threat rooms).
    pub task_visibility: bool,
    /// Players may place and remove marker blocks.
    pub markers: bool,
    /// The transporter on a signal plate learns whether its room holds unstabilized victims.
    pub signals: bool,
    /// The mission's scheduled perturbations (Saturn C rubble, Saturn D blackout).
    pub perturbations: bool,
}

impl Default for Features {
    fn default() -> Self {
        Features {
            secondary_collapse: true,
            task_visibility: true,
            markers: true,
            signals: true,
            perturbations: true,
        }
    }
}

impl Features {
    /// Every optional feature off: the plain thesis environment.
    pub fn none() -> Features {
        Features {
            secondary_collapse: false,
            task_visibility: false,
            markers: false,
            signals: false,
            perturbations: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Mission id (`saturn-a` … `saturn-d`, `training`).
    pub mission: String,
    /// Region id (`full`, `top-left`, `left`, `middle`, `right`).
    pub region: String,
    /// Roles of agents 0, 1 and 2.
    pub roles: [Role; 3],
    /// Run the mission's planning stage first (nobody moves; markers allowed).
    pub planning: bool,
    /// Override of the play length in steps (default: the mission's, 3600 at 4 Hz).
    pub mission_steps: Option<u32>,
    pub randomization: Randomization,
    pub features: Features,
    /// The collaboration requirement (figure 5.3 (a) hard, (b) soft).
    pub collaboration: Collaboration,
    /// Enables the `swap` action: a carrier facing a movable victim trades
    /// places with it (thesis 5.1.3).
    pub allow_swap: bool,
    /// With `allow_swap`, `swap` facing a teammate hands the carried victim
    /// over (or exchanges carried victims): a shortcut of this project, not
    /// a thesis rule.
    pub allow_hand_over: bool,
    /// Enables the `forced_drop` action: put the carried victim down in the
    /// facing evacuation zone whatever its type, without scoring (thesis 5.1.3).
    pub allow_forced_drop: bool,
    /// Reward added (usually negative) when a role acts where it cannot.
    pub invalid_action_penalty: f32,
    /// Radius (cells, Euclidean from the victim) within which a second player must stand
    /// for the medic to triage a critical victim.
    pub critical_radius: u32,
    /// Consecutive toggles the medic needs to stabilize a victim.
    pub triage_toggles: u32,
    /// Agents cannot walk into a cell another agent stands in.
    pub agents_block: bool,
    pub fov: FovParams,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            mission: "saturn-a".to_string(),
            region: "full".to_string(),
            roles: Role::ALL,
            planning: true,
            mission_steps: None,
            randomization: Randomization::Fixed,
            features: Features::default(),
            collaboration: Collaboration::Mission,
            allow_swap: false,
            allow_hand_over: false,
            allow_forced_drop: false,
            invalid_action_penalty: 0.0,
            critical_radius: 2,
            triage_toggles: 1,
            agents_block: true,
            fov: FovParams::default(),
        }
    }
}

/// A config that cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The map error itself is the message (and its source the source), so
    /// it is printed once both by `to_string()` and by a printer that walks
    /// the `source()` chain (anyhow's `{:#}`).
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("config field `{field}`: {message}")]
    Invalid {
        field: &'static str,
        message: String,
    },
}

impl GridConfig {
    /// Parses a JSON config, naming the offending field on error.
    pub fn from_json(file: &str, text: &str) -> Result<GridConfig, ConfigError> {
        let c: GridConfig = crate::map::parse_json(file, text)?;
        c.validate()?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field, message: &str| {
            Err(ConfigError::Invalid {
                field,
                message: message.to_string(),
            })
        };
        if self.roles.iter().filter(|&&r| r == Role::Medic).count() == 0 {
            return bad("roles", "the team needs a medic");
        }
        if self.mission_steps == Some(0) {
            return bad("mission_steps", "must be positive");
        }
        if self.triage_toggles == 0 || self.triage_toggles > 400 {
            return bad("triage_toggles", "must be 1..=400");
        }
        if self.critical_radius == 0 || self.critical_radius > 16 {
            return bad("critical_radius", "must be 1..=16");
        }
        if self.allow_hand_over && !self.allow_swap {
            return bad(
                "allow_hand_over",
                "needs `allow_swap` (hand-over is a use of `swap`)",
            );
        }
        if !self.invalid_action_penalty.is_finite() {
            return bad("invalid_action_penalty", "must be a finite number");
        }
        if !(1..=64).contains(&self.fov.range) {
            return bad("fov.range", "must be 1..=64");
        }
        if !(self.fov.half_angle_deg > 0.0 && self.fov.half_angle_deg < 90.0) {
            return bad("fov.half_angle_deg", "must be in (0, 90)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What anyhow's `{:#}` prints: every message of the `source()` chain, joined by `: `.
    fn chain(e: &dyn std::error::Error) -> String {
        let mut parts = vec![e.to_string()];
        let mut next = e.source();
        while let Some(s) = next {
            parts.push(s.to_string());
            next = s.source();
        }
        parts.join(": ")
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn map_errors_are_printed_once() {
        let e = GridConfig::from_json("cfg.json", "{\"roles\": 3}").unwrap_err();
        let ConfigError::Map(map) = &e else {
            panic!("expected a map error, got {e:?}");
        };
        let text = map.to_string();
        assert!(text.starts_with("cfg.json: "), "{text}");
        assert_eq!(e.to_string(), text);
        let full = chain(&e);
        assert_eq!(full.matches(text.as_str()).count(), 1, "{full}");
    }
}
