//! The mission's configuration as the JavaScript API takes it ([`Config`],
//! a plain object with camelCase keys), checked field by field and resolved
//! into the [`Params`] a page starts from.
//!
//! Every mistake is a [`ConfigError`] that names the field and the values it
//! allows, so a researcher's typo is answered in words before anything
//! starts. Pure Rust: tested natively, and through the API in the browser.

use super::Params;
use serde::{Deserialize, Serialize};
use usar_core::advisor::AdvisorMode;
use usar_core::catalog::Catalog;
use usar_core::map::MapError;
use usar_core::protocol::{TeamOptions, Teammates};
use usar_core::role::Role;
use usar_core::trial::Seat;

/// The modes a mission can run in.
pub const MODES: [&str; 5] = ["solo", "play", "watch", "graph", "scene"];
/// The scripted scenes of scene mode: the participant put in front of the
/// first such thing of the mission (or at `row,col,dir`).
pub const SCENES: [&str; 6] = ["victim", "rubble", "door", "zone", "teammate", "signal"];
/// Who plays the seats the participant does not (solo mode; hosted play
/// takes `agents` or `learned`).
pub const TEAMMATES: [&str; 3] = ["agents", "random", "learned"];
/// Why a learned team takes no mission, length or planning stage of the
/// config's (the end of the refusal naming the field).
pub const LEARNED_FIXED: &str = "the learned teammates play the environment they were trained in \
(their model card's mission, region and length, without a planning stage), so leave it out";
/// The fastest a page's clock runs (× real time).
pub const MAX_SPEED: f64 = 1000.0;
/// The largest seed JavaScript holds exactly (2^53 − 1).
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// A mission's configuration, as JavaScript passes it (every key optional;
/// unknown keys are refused, so a misspelt one is not silently ignored).
/// [`Config::resolve`] checks it and fills in the defaults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Config {
    /// `solo` (default), `play` (hosted, on a server), `watch` (an AI team,
    /// a live session or a log), `graph` (the room-graph simulator).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    /// Mission id from the catalog (`saturn-a` … `saturn-d`, `training`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mission: Option<String>,
    /// `medic`, `engineer` or `transporter` (solo: medic by default; play:
    /// any free seat without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub role: Option<String>,
    /// Parent seed, an integer from 0 to 2^53 − 1 (drawn from the browser's
    /// entropy without one, and recorded in the log).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Clock speed, × real time (0 < speed ≤ 1000; 1 by default). Hosted
    /// play: ticks per 250 ms, a whole number, for the team's creator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Solo mode: who plays the other two seats, `agents` (faux-human
    /// planning agents, default), `random` (random actions) or `learned`
    /// (the learned teammate's model, in the environment it was trained
    /// in: no `mission`, `missionSteps` or `planning` with it). Hosted
    /// play: `agents` or `learned`, for the team's creator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teammates: Option<String>,
    /// Solo mode: the advisor, `on` (default), `off` or `rules`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub advisor: Option<String>,
    /// The projected final score on the HUD (true by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forecast: Option<bool>,
    /// Length of the mission in steps (4 a second), planning included:
    /// short missions for practice and tests; the mission's own without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mission_steps: Option<u32>,
    /// Hosted play: whether the team starts with the planning stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planning: Option<bool>,
    /// Hosted play: the server's URL (`https://host:port`; the page's own
    /// server without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub server: Option<String>,
    /// Hosted play: the team code (1–32 letters, digits, `-` or `_`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub team: Option<String>,
    /// Hosted play: the participant's display name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Graph mode: the region (`left`, `middle`, `right`, `full`, …).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<String>,
    /// Watch mode: follow the live session with this id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<String>,
    /// Watch mode: replay the session log at this URL.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log: Option<String>,
    /// Hosted play: the protocol version to claim (tests of a mismatch only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<u32>,
    /// Hosted play: the seat's resume token, as the server issued it (a
    /// study page hands over the one its server gave the participant), in
    /// place of the one the page keeps in `sessionStorage`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resume: Option<String>,
    /// The colours of a participant's views: `standard` (default) or `cb`,
    /// a set people with red-green colour blindness tell apart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub palette: Option<String>,
    /// Solo mode: the guided tutorial (prompts that advance as the player
    /// does each thing once, then free practice); on the training mission
    /// unless `mission` names another.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tutorial: Option<bool>,
    /// Scene mode (tests and screenshots): where the participant stands, in
    /// front of the first `victim`, `rubble`, `door` or `zone` of the
    /// mission, or of the teammate in seat 1 (`teammate`); one step before
    /// a `signal` plate that reports a victim; or at `row,col,dir` (dir 0
    /// north … 3 west). The scene steps once per key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
}

/// A configuration refused: which field, and why (with the allowed values).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ConfigError {}

impl ConfigError {
    /// `field` refused with `message` (which names the field).
    pub fn new(field: &str, message: impl Into<String>) -> ConfigError {
        ConfigError {
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// An error of the deserializer at `path` (`seed: invalid type: …`),
    /// turned into one that names the field; an unknown field lists the
    /// known ones.
    pub fn from_serde(path: &str, error: &str) -> ConfigError {
        let field = match path {
            // A list is read as a struct by position: not a config either.
            p if p.is_empty() || p.starts_with(['.', '?', '[']) => {
                unknown_field(error).unwrap_or("config").to_string()
            }
            p => p.to_string(),
        };
        let message = if let Some(name) = unknown_field(error) {
            format!(
                "{name} is not a config field; the fields are {}",
                FIELDS.join(", ")
            )
        } else if field == "config" {
            format!(
                "the config must be an object of the fields {}: {error}",
                FIELDS.join(", ")
            )
        } else {
            format!("{field}: {error}")
        };
        ConfigError { field, message }
    }
}

/// The field an "unknown field `x`, expected …" error names.
fn unknown_field(error: &str) -> Option<&str> {
    let rest = error.strip_prefix("unknown field `")?;
    Some(&rest[..rest.find('`')?])
}

/// The config's keys, as JavaScript spells them.
pub const FIELDS: [&str; 21] = [
    "mode",
    "mission",
    "role",
    "seed",
    "speed",
    "teammates",
    "advisor",
    "forecast",
    "missionSteps",
    "planning",
    "server",
    "team",
    "name",
    "region",
    "session",
    "log",
    "protocol",
    "resume",
    "palette",
    "tutorial",
    "scene",
];

/// The palettes a participant's views can use.
pub const PALETTES: [&str; 2] = ["standard", "cb"];

/// A pose `row,col,dir` (dir 0 north … 3 west) of scene mode.
pub fn parse_pose(s: &str) -> Option<(usize, usize, u8)> {
    let mut it = s.split(',').map(|p| p.trim().parse::<usize>().ok());
    let (r, c, d) = (it.next()??, it.next()??, it.next()??);
    (it.next().is_none() && d < 4).then_some((r, c, d as u8))
}

/// `a, b or c`.
fn either(values: &[&str]) -> String {
    match values {
        [] => String::new(),
        [one] => one.to_string(),
        [rest @ .., last] => format!("{} or {last}", rest.join(", ")),
    }
}

fn refuse(field: &str, allowed: &str, got: &str) -> ConfigError {
    ConfigError::new(field, format!("{field} must be {allowed}, not {got:?}"))
}

/// A catalog lookup's error as the config's: the field and the known names.
fn unknown(field: &str, e: MapError) -> ConfigError {
    match e {
        MapError::Unknown { name, known, .. } => {
            let known: Vec<&str> = known.split(", ").collect();
            refuse(field, &format!("one of {}", either(&known)), &name)
        }
        e => ConfigError::new(field, format!("{field}: {e}")),
    }
}

impl Config {
    /// Checks every field and fills in the defaults: the resolved config
    /// (what the mission runs with, as `Mission.config` shows it) and the
    /// page's parameters. `entropy_seed` is the seed of a config without one.
    pub fn resolve(&self, entropy_seed: u64) -> Result<(Config, Params), ConfigError> {
        let mode = self.mode.clone().unwrap_or_else(|| "solo".to_string());
        if !MODES.contains(&mode.as_str()) {
            return Err(refuse("mode", &either(&MODES), &mode));
        }
        let hosted = mode == "play";
        let catalog = Catalog::shared();
        let mission = match &self.mission {
            Some(m) => {
                catalog.mission(m).map_err(|e| unknown("mission", e))?;
                Some(m.clone())
            }
            None if hosted => None,
            // The model card names it (the page reads it before the first frame).
            None if self.teammates.as_deref() == Some("learned") => None,
            None if self.tutorial == Some(true) => Some("training".to_string()),
            None => Some("saturn-a".to_string()),
        };
        let palette = self
            .palette
            .as_deref()
            .map(str::trim)
            .unwrap_or("standard")
            .to_string();
        if !PALETTES.contains(&palette.as_str()) {
            return Err(refuse("palette", &either(&PALETTES), &palette));
        }
        let tutorial = self.tutorial.unwrap_or(false);
        if tutorial && mode != "solo" {
            return Err(ConfigError::new(
                "tutorial",
                format!("tutorial is for solo mode only, not {mode}"),
            ));
        }
        let scene = match (mode.as_str(), self.scene.as_deref().map(str::trim)) {
            ("scene", Some(s)) if SCENES.contains(&s) || parse_pose(s).is_some() => {
                Some(s.to_string())
            }
            ("scene", s) => {
                let allowed = format!("{} or row,col,dir", SCENES.join(", "));
                return Err(refuse("scene", &allowed, s.unwrap_or("")));
            }
            (_, None) => None,
            (m, Some(_)) => {
                return Err(ConfigError::new(
                    "scene",
                    format!("scene is for scene mode only, not {m}"),
                ));
            }
        };
        let role_names: Vec<&str> = Role::ALL.iter().map(|r| r.name()).collect();
        let role = match &self.role {
            Some(r) => {
                Some(Role::from_name(r).ok_or_else(|| refuse("role", &either(&role_names), r))?)
            }
            None if hosted => None,
            None => Some(Role::Medic),
        };
        let seed = match self.seed {
            Some(s) if s > MAX_SEED => {
                return Err(ConfigError::new(
                    "seed",
                    format!("seed must be an integer from 0 to {MAX_SEED}, not {s}"),
                ));
            }
            Some(s) => Some(s),
            None if hosted => None,
            None => Some(entropy_seed),
        };
        let speed = match self.speed {
            Some(s) if !(s.is_finite() && s > 0.0 && s <= MAX_SPEED) => {
                return Err(ConfigError::new(
                    "speed",
                    format!("speed must be a number above 0 and at most {MAX_SPEED}, not {s}"),
                ));
            }
            Some(s) if hosted && s.fract() != 0.0 => {
                return Err(ConfigError::new(
                    "speed",
                    format!(
                        "speed must be a whole number of ticks per 250 ms in hosted play, not {s}"
                    ),
                ));
            }
            Some(s) => Some(s),
            None if hosted => None,
            None => Some(1.0),
        };
        let teammates = self
            .teammates
            .clone()
            .unwrap_or_else(|| "agents".to_string());
        if !TEAMMATES.contains(&teammates.as_str()) {
            return Err(refuse("teammates", &either(&TEAMMATES), &teammates));
        }
        let learned = teammates == "learned";
        if learned {
            if !(mode == "solo" || hosted) {
                return Err(ConfigError::new(
                    "teammates",
                    format!("teammates=learned is for solo and play modes only, not {mode}"),
                ));
            }
            let set = [
                ("mission", self.mission.is_some()),
                ("missionSteps", self.mission_steps.is_some()),
                ("planning", self.planning.is_some()),
                ("tutorial", self.tutorial == Some(true)),
            ];
            if let Some((field, _)) = set.iter().find(|(_, s)| *s) {
                return Err(ConfigError::new(
                    field,
                    format!("{field} cannot be set with teammates=learned: {LEARNED_FIXED}"),
                ));
            }
        }
        // The score forecaster was trained on whole missions; the learned
        // teammates' region is not one, so its projection would mislead.
        if learned && self.forecast == Some(true) {
            return Err(ConfigError::new(
                "forecast",
                "forecast cannot be on with teammates=learned: the forecasting model was trained on whole missions, not on the learned teammates' region",
            ));
        }
        let forecast = self.forecast.unwrap_or(!learned);
        if hosted && teammates == "random" {
            return Err(ConfigError::new(
                "teammates",
                "teammates must be agents or learned in hosted play (the server has no random teammates), not \"random\"",
            ));
        }
        let advisor_name = self.advisor.clone().unwrap_or_else(|| "on".to_string());
        let advisor =
            AdvisorMode::parse(advisor_name.trim()).map_err(|e| ConfigError::new("advisor", e))?;
        if self.mission_steps == Some(0) {
            return Err(ConfigError::new(
                "missionSteps",
                "missionSteps must be a whole number of steps above 0, not 0",
            ));
        }
        let team = self
            .team
            .as_deref()
            .map(str::trim)
            .unwrap_or_default()
            .to_string();
        if hosted {
            let ok = (1..=32).contains(&team.len())
                && team
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
            if !ok {
                return Err(refuse(
                    "team",
                    "a team code of 1 to 32 letters, digits, - or _ (teammates use the same)",
                    &team,
                ));
            }
        }
        if let Some(s) = &self.server {
            let ok = ["http://", "https://", "ws://", "wss://"]
                .iter()
                .any(|p| s.starts_with(p) && s.len() > p.len());
            if !ok {
                return Err(refuse(
                    "server",
                    "a URL starting with http://, https://, ws:// or wss://",
                    s,
                ));
            }
        }
        let resume = match self.resume.as_deref().map(str::trim) {
            Some(r)
                if !(1..=128).contains(&r.len())
                    || !r
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') =>
            {
                return Err(refuse(
                    "resume",
                    "a resume token of 1 to 128 letters, digits, - or _ (as the server issued it)",
                    r,
                ));
            }
            r => r.filter(|_| hosted).map(str::to_string),
        };
        let region = self.region.clone().unwrap_or_else(|| "right".to_string());
        catalog.region(&region).map_err(|e| unknown("region", e))?;
        let text = |v: &Option<String>| {
            v.as_deref()
                .map(str::trim)
                .filter(|v| !v.is_empty())
                .map(str::to_string)
        };
        let resolved = Config {
            mode: Some(mode.clone()),
            mission: mission.clone(),
            role: role.map(|r| r.name().to_string()),
            seed,
            speed,
            teammates: Some(teammates.clone()),
            advisor: Some(advisor.name().to_string()),
            forecast: Some(forecast),
            mission_steps: self.mission_steps,
            planning: self.planning,
            server: self.server.clone(),
            team: hosted.then(|| team.clone()),
            name: text(&self.name),
            region: Some(region.clone()),
            session: text(&self.session),
            log: text(&self.log),
            protocol: self.protocol,
            resume: resume.clone(),
            palette: Some(palette.clone()),
            tutorial: Some(tutorial),
            scene: scene.clone(),
        };
        let params = Params {
            mode,
            mission: mission.clone().unwrap_or_else(|| "saturn-a".to_string()),
            role: role.unwrap_or(Role::Medic),
            role_choice: role,
            seed: seed.unwrap_or(entropy_seed),
            speed: speed.unwrap_or(1.0),
            region,
            team,
            name: text(&self.name).unwrap_or_else(|| "Player".to_string()),
            session: resolved.session.clone(),
            log: resolved.log.clone(),
            options: TeamOptions {
                mission,
                seed,
                speed: speed.filter(|_| hosted).map(|s| s as u32),
                planning: self.planning,
                mission_steps: self.mission_steps,
                // The server's default unless the URL names them.
                teammates: match (hosted, self.teammates.as_deref()) {
                    (true, Some("learned")) => Some(Teammates::Learned),
                    (true, Some("agents")) => Some(Teammates::Agents),
                    _ => None,
                },
            },
            protocol: self.protocol,
            forecast,
            advisor: Ok(advisor),
            teammates: match teammates.as_str() {
                "random" => Seat::Random,
                "learned" => Seat::Learned,
                _ => Seat::Planner,
            },
            server: self.server.clone(),
            resume,
            palette,
            tutorial,
            scene,
        };
        Ok((resolved, params))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(json: &str) -> Result<Config, ConfigError> {
        let de = &mut serde_json::Deserializer::from_str(json);
        serde_path_to_error::deserialize(de)
            .map_err(|e| ConfigError::from_serde(&e.path().to_string(), &e.inner().to_string()))
    }

    fn refused(json: &str) -> ConfigError {
        match config(json).and_then(|c| c.resolve(1)) {
            Ok(_) => panic!("{json} was accepted"),
            Err(e) => e,
        }
    }

    #[test]
    fn defaults_are_filled_in_and_the_resolved_config_resolves_to_itself() {
        let (c, p) = config("{}").unwrap().resolve(42).unwrap();
        assert_eq!(c.mode.as_deref(), Some("solo"));
        assert_eq!(c.mission.as_deref(), Some("saturn-a"));
        assert_eq!(c.role.as_deref(), Some("medic"));
        assert_eq!((c.seed, c.speed), (Some(42), Some(1.0)));
        assert_eq!(c.advisor.as_deref(), Some("on"));
        assert_eq!((p.mode.as_str(), p.seed, p.role), ("solo", 42, Role::Medic));
        assert_eq!(p.teammates, Seat::Planner);
        let (again, p2) = c.resolve(7).unwrap();
        assert_eq!(again, c, "a resolved config is a fixed point");
        assert_eq!(p2, p);
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(config(&json).unwrap(), c);
    }

    #[test]
    fn palette_and_tutorial() {
        let (c, p) = config(r#"{"tutorial":true,"palette":"cb"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(
            c.mission.as_deref(),
            Some("training"),
            "the tutorial's mission"
        );
        assert_eq!((p.palette.as_str(), p.tutorial), ("cb", true));
        let (c, p) = config("{}").unwrap().resolve(1).unwrap();
        assert_eq!(
            (c.palette.as_deref(), c.tutorial),
            (Some("standard"), Some(false))
        );
        assert!(!p.tutorial);
        let e = refused(r#"{"palette":"pink"}"#);
        assert_eq!(e.field, "palette");
        assert!(e.message.contains("standard or cb"), "{}", e.message);
        let e = refused(r#"{"mode":"watch","tutorial":true}"#);
        assert_eq!(e.field, "tutorial");
    }

    #[test]
    fn scenes() {
        let (_, p) = config(r#"{"mode":"scene","scene":"door","mission":"training"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(p.scene.as_deref(), Some("door"));
        let (_, p) = config(r#"{"mode":"scene","scene":"12, 7,3"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(p.scene.as_deref(), Some("12, 7,3"));
        assert_eq!(parse_pose("12, 7,3"), Some((12, 7, 3)));
        assert_eq!(parse_pose("1,2,4"), None);
        assert_eq!(parse_pose("1,2"), None);
        let e = refused(r#"{"mode":"scene","scene":"sofa"}"#);
        assert_eq!(e.field, "scene");
        assert!(
            e.message
                .contains("victim, rubble, door, zone, teammate, signal or row,col,dir"),
            "{}",
            e.message
        );
        assert_eq!(refused(r#"{"mode":"scene"}"#).field, "scene");
        assert_eq!(refused(r#"{"scene":"door"}"#).field, "scene");
    }

    #[test]
    fn a_full_solo_config() {
        let c = config(
            r#"{"mode":"solo","mission":"saturn-b","role":"engineer","seed":7,"speed":50,
               "teammates":"random","advisor":"rules","forecast":false,"missionSteps":600}"#,
        )
        .unwrap();
        let (_, p) = c.resolve(1).unwrap();
        assert_eq!(p.mission, "saturn-b");
        assert_eq!((p.role, p.seed, p.speed), (Role::Engineer, 7, 50.0));
        assert_eq!(p.teammates, Seat::Random);
        assert_eq!(p.advisor, Ok(AdvisorMode::Rules));
        assert!(!p.forecast);
        assert_eq!(p.options.mission_steps, Some(600));
    }

    #[test]
    fn hosted_play_keeps_only_the_team_options_given() {
        let c = config(
            r#"{"mode":"play","team":" E2E ","speed":20,"planning":false,"missionSteps":200}"#,
        )
        .unwrap();
        let (r, p) = c.resolve(1).unwrap();
        assert_eq!(p.team, "E2E");
        assert_eq!(r.team.as_deref(), Some("E2E"));
        assert_eq!((p.name.as_str(), p.role_choice), ("Player", None));
        assert_eq!(
            p.options,
            TeamOptions {
                mission: None,
                seed: None,
                speed: Some(20),
                planning: Some(false),
                mission_steps: Some(200),
                teammates: None,
            }
        );
        assert_eq!(
            (r.mission.as_deref(), r.seed, r.role.as_deref()),
            (None, None, None)
        );
        assert!(
            refused(r#"{"mode":"play"}"#)
                .message
                .starts_with("team must be a team code")
        );
        assert_eq!(
            refused(r#"{"mode":"play","team":"A","speed":1.5}"#).field,
            "speed"
        );
        let s = config(r#"{"mode":"play","team":"A","server":"https://usar.example.org:8080"}"#)
            .unwrap()
            .resolve(1)
            .unwrap()
            .1;
        assert_eq!(s.server.as_deref(), Some("https://usar.example.org:8080"));
    }

    /// `teammates=learned`: the learned seats in solo, the team option in
    /// hosted play, and no mission, length, planning stage or tutorial of
    /// the config's (the model card's environment is the one it plays).
    #[test]
    fn learned_teammates_take_the_environment_they_were_trained_in() {
        let (c, p) = config(r#"{"teammates":"learned","seed":3}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(p.teammates, Seat::Learned);
        assert_eq!(c.mission, None, "the card names the mission");
        assert_eq!(c.teammates.as_deref(), Some("learned"));
        assert_eq!(p.options.teammates, None, "solo sends no team options");
        assert!(!p.forecast, "no whole-mission forecast on the region");
        assert_eq!(c.resolve(1).unwrap().0, c, "a fixed point");
        let e = refused(r#"{"teammates":"learned","forecast":true}"#);
        assert_eq!(e.field, "forecast");
        let (_, p) = config(r#"{"teammates":"learned","forecast":false}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert!(!p.forecast);

        let (r, p) = config(r#"{"mode":"play","team":"L1","teammates":"learned","speed":4}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(
            p.options,
            TeamOptions {
                mission: None,
                seed: None,
                speed: Some(4),
                planning: None,
                mission_steps: None,
                teammates: Some(Teammates::Learned),
            }
        );
        assert_eq!(r.resolve(1).unwrap().0, r, "a fixed point");
        let (_, p) = config(r#"{"mode":"play","team":"L1","teammates":"agents"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(p.options.teammates, Some(Teammates::Agents));
        let (_, p) = config(r#"{"mode":"play","team":"L1"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(p.options.teammates, None, "the server's default");

        for mode in [r#""mode":"solo","#, r#""mode":"play","team":"L1","#] {
            for (set, field) in [
                (r#""mission":"saturn-a""#, "mission"),
                (r#""missionSteps":100"#, "missionSteps"),
                (r#""planning":false"#, "planning"),
                (r#""planning":true"#, "planning"),
            ] {
                let e = refused(&format!(r#"{{{mode}"teammates":"learned",{set}}}"#));
                assert_eq!(e.field, field, "{mode} {set}: {e}");
                assert!(
                    e.message.starts_with(&format!(
                        "{field} cannot be set with teammates=learned: the learned teammates play the environment they were trained in"
                    )),
                    "{e}"
                );
            }
        }
        let e = refused(r#"{"teammates":"learned","tutorial":true}"#);
        assert_eq!(e.field, "tutorial");
        for mode in [r#""watch""#, r#""graph""#, r#""scene","scene":"door""#] {
            let e = refused(&format!(r#"{{"mode":{mode},"teammates":"learned"}}"#));
            assert_eq!(e.field, "teammates", "{e}");
            assert!(e.message.contains("solo and play modes only"), "{e}");
        }
        let e = refused(r#"{"mode":"play","team":"L1","teammates":"random"}"#);
        assert_eq!(e.field, "teammates");
        assert!(
            e.message.contains("agents or learned in hosted play"),
            "{e}"
        );
    }

    /// A study page hands over the seat's resume token: kept for hosted
    /// play (trimmed), ignored by the other modes, refused when it cannot be
    /// a token.
    #[test]
    fn hosted_play_takes_a_resume_token() {
        let (r, p) = config(r#"{"mode":"play","team":"S1","resume":" 0f3a-b_9 "}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!(p.resume.as_deref(), Some("0f3a-b_9"));
        assert_eq!(r.resume.as_deref(), Some("0f3a-b_9"));
        assert_eq!(r.resolve(1).unwrap().0, r, "a fixed point");
        let (r, p) = config(r#"{"mode":"play","team":"S1"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!((r.resume, p.resume), (None, None));
        let (r, p) = config(r#"{"mode":"solo","resume":"abc"}"#)
            .unwrap()
            .resolve(1)
            .unwrap();
        assert_eq!((r.resume, p.resume), (None, None), "solo has no seat");
        for bad in [
            r#""""#,
            r#""a b""#,
            r#""<x>""#,
            &format!("\"{}\"", "a".repeat(129)),
        ] {
            let e = refused(&format!(r#"{{"mode":"play","team":"S1","resume":{bad}}}"#));
            assert_eq!(e.field, "resume", "{bad}: {e}");
            assert!(
                e.message.starts_with("resume must be a resume token"),
                "{e}"
            );
        }
        assert_eq!(
            refused(r#"{"mode":"play","team":"S1","resume":7}"#).field,
            "resume"
        );
    }

    /// Each bad field is refused with its name and the values it allows.
    #[test]
    fn bad_configs_name_the_field_and_the_allowed_values() {
        let cases = [
            (
                r#"{"mode":"duet"}"#,
                "mode",
                "mode must be solo, play, watch, graph or scene, not \"duet\"",
            ),
            (
                r#"{"role":"pilot"}"#,
                "role",
                "role must be medic, engineer or transporter, not \"pilot\"",
            ),
            (
                r#"{"advisor":"maybe"}"#,
                "advisor",
                "advisor must be on, off or rules, not \"maybe\"",
            ),
            (
                r#"{"teammates":"humans"}"#,
                "teammates",
                "teammates must be agents, random or learned, not \"humans\"",
            ),
            (
                r#"{"speed":0}"#,
                "speed",
                "speed must be a number above 0 and at most 1000, not 0",
            ),
            (r#"{"speed":5000}"#, "speed", "at most 1000"),
            (
                r#"{"seed":-1}"#,
                "seed",
                "seed: invalid value: integer `-1`, expected u64",
            ),
            (
                r#"{"seed":"7"}"#,
                "seed",
                "seed: invalid type: string \"7\", expected u64",
            ),
            (
                r#"{"seed":9007199254740992}"#,
                "seed",
                "seed must be an integer from 0 to 9007199254740991",
            ),
            (
                r#"{"missionSteps":0}"#,
                "missionSteps",
                "missionSteps must be a whole number",
            ),
            (
                r#"{"server":"usar.example.org"}"#,
                "server",
                "server must be a URL starting with http://",
            ),
            (
                r#"{"forecast":"off"}"#,
                "forecast",
                "forecast: invalid type: string \"off\", expected a boolean",
            ),
            (
                r#"{"colour":"red"}"#,
                "colour",
                "colour is not a config field; the fields are mode, mission, role",
            ),
            (r#"[1]"#, "config", "the config must be an object"),
            (r#""solo""#, "config", "the config must be an object"),
        ];
        for (json, field, message) in cases {
            let e = refused(json);
            assert_eq!(e.field, field, "{json}: {e}");
            assert!(e.message.contains(message), "{json}: {e}");
        }
        let e = refused(r#"{"mission":"saturn-z"}"#);
        assert_eq!(e.field, "mission");
        assert!(
            e.message.starts_with("mission must be one of ") && e.message.contains("saturn-a"),
            "{e}"
        );
        assert!(e.message.ends_with("not \"saturn-z\""), "{e}");
        let e = refused(r#"{"mode":"graph","region":"attic"}"#);
        assert_eq!(e.field, "region");
        assert!(e.message.contains("right"), "{e}");
    }

    #[test]
    fn every_field_is_listed() {
        let all = Config {
            mode: Some("x".into()),
            mission: Some("x".into()),
            role: Some("x".into()),
            seed: Some(1),
            speed: Some(1.0),
            teammates: Some("x".into()),
            advisor: Some("x".into()),
            forecast: Some(true),
            mission_steps: Some(1),
            planning: Some(true),
            server: Some("x".into()),
            team: Some("x".into()),
            name: Some("x".into()),
            region: Some("x".into()),
            session: Some("x".into()),
            log: Some("x".into()),
            protocol: Some(1),
            resume: Some("x".into()),
            palette: Some("x".into()),
            tutorial: Some(true),
            scene: Some("x".into()),
        };
        let v = serde_json::to_value(&all).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut fields = FIELDS.to_vec();
        fields.sort_unstable();
        let mut keys = keys.clone();
        keys.sort_unstable();
        assert_eq!(keys, fields);
    }
}
