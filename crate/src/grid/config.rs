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

/// How much of the layout is shuffled at each reset (the thesis's levels).
/// Agent start cells are random at every level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Randomization {
    /// The mission's layout as designed.
    #[default]
    Fixed,
    /// Victim types permuted over the mission's victim cells.
    Victims,
    /// Victims on random room cells, rubble piles on random floor cells, zone types permuted.
    All,
}

/// Optional Study 3 features.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Features {
    /// Stepping on a threat plate fills its range with rubble; re-arms after the mission's interval.
    pub secondary_collapse: bool,
    /// Non-medics cannot tell A from B; nobody sees a victim's type once stabilized;
    /// threat plates are invisible (the engineer knows the threat rooms).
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
    /// Enables the `swap` action (hand a carried victim to the teammate in front, or exchange).
    pub allow_swap: bool,
    /// Enables the `forced_drop` action (drop a carried victim on a free neighbouring cell).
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
            allow_swap: false,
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
