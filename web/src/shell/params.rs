//! The page parameters from the URL query (`?mode=solo&mission=…&role=…`).

use usar_core::advisor::AdvisorMode;
use usar_core::protocol::TeamOptions;
use usar_core::role::Role;

/// Page parameters from the URL query.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub mode: String,
    pub mission: String,
    /// The role of solo mode (medic unless `role=` names one).
    pub role: Role,
    /// The role `role=` names, if it names one (hosted play: `None` takes any
    /// free seat).
    pub role_choice: Option<Role>,
    /// The parent seed: `seed=`, else the one [`Params::from_pairs`] is
    /// given (the page draws it from the browser's entropy, so no two visits
    /// replay one hand-picked mission; the session log records it).
    pub seed: u64,
    pub speed: f64,
    /// Region of graph mode (`left`, `middle`, `right`, `full`).
    pub region: String,
    /// Hosted play: the team code (`team=`).
    pub team: String,
    /// Hosted play: the display name (`name=`, "Player" without one).
    pub name: String,
    /// Watch mode: follow the live session with this id (`session=`).
    pub session: Option<String>,
    /// Watch mode: replay the session log at this URL (`log=`).
    pub log: Option<String>,
    /// Hosted play: how the team plays, from the keys the URL gives
    /// (`mission= seed= speed= planning=0|1 mission_steps=`), for the
    /// participant who creates the team.
    pub options: TeamOptions,
    /// The protocol version the page claims (`protocol=`; tests of a version
    /// mismatch only; the page's own version without it).
    pub protocol: Option<u32>,
    /// The projected final score on the HUD (`forecast=off` hides it and
    /// loads no model).
    pub forecast: bool,
    /// Solo mode's advisor (`advisor=on|off|rules`, `on` without one); a
    /// value that names none is kept as the error to show, so the page
    /// never runs another condition than the one asked for.
    pub advisor: Result<AdvisorMode, String>,
}

impl Params {
    /// The query keys read by [`Params::from_pairs`].
    pub const KEYS: [&'static str; 15] = [
        "mode",
        "mission",
        "role",
        "seed",
        "speed",
        "region",
        "team",
        "name",
        "session",
        "log",
        "planning",
        "mission_steps",
        "protocol",
        "forecast",
        "advisor",
    ];

    /// Parses `key=value` pairs (already URL-decoded); unknown keys are ignored,
    /// bad values fall back to the defaults, except a bad `advisor` (a study
    /// condition), which is an error the page shows. `seed` is the seed of a
    /// URL without a valid one.
    pub fn from_pairs<'a>(
        pairs: impl IntoIterator<Item = (&'a str, &'a str)>,
        seed: u64,
    ) -> Params {
        let mut p = Params {
            mode: String::new(),
            mission: "saturn-a".to_string(),
            role: Role::Medic,
            role_choice: None,
            seed,
            speed: 1.0,
            region: "right".to_string(),
            team: String::new(),
            name: "Player".to_string(),
            session: None,
            log: None,
            options: TeamOptions::default(),
            protocol: None,
            forecast: true,
            advisor: Ok(AdvisorMode::default()),
        };
        let text = |v: &str| Some(v.trim().to_string()).filter(|v| !v.is_empty());
        for (k, v) in pairs {
            match k {
                "mode" => p.mode = v.to_string(),
                "mission" => {
                    p.mission = v.to_string();
                    p.options.mission = text(v);
                }
                "role" => {
                    p.role_choice = Role::from_name(v);
                    p.role = p.role_choice.unwrap_or(Role::Medic);
                }
                "region" => p.region = v.to_string(),
                "seed" => {
                    p.options.seed = v.parse().ok();
                    p.seed = p.options.seed.unwrap_or(seed);
                }
                "speed" => {
                    p.speed = v
                        .parse::<f64>()
                        .ok()
                        .filter(|s| s.is_finite() && *s > 0.0)
                        .unwrap_or(1.0)
                        .min(1000.0);
                    p.options.speed = v.parse::<u32>().ok().filter(|&s| s >= 1);
                }
                "team" => p.team = v.trim().to_string(),
                "name" => p.name = text(v).unwrap_or_else(|| "Player".to_string()),
                "session" => p.session = text(v),
                "log" => p.log = text(v),
                "planning" => {
                    p.options.planning = match v {
                        "0" | "false" | "no" => Some(false),
                        "1" | "true" | "yes" => Some(true),
                        _ => None,
                    }
                }
                "mission_steps" => p.options.mission_steps = v.parse().ok().filter(|&s| s > 0),
                "protocol" => p.protocol = v.parse().ok(),
                "forecast" => p.forecast = !matches!(v, "off" | "0" | "false" | "no"),
                "advisor" => p.advisor = AdvisorMode::parse(v.trim()),
                _ => {}
            }
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn params() {
        let p = Params::from_pairs(
            [
                ("mode", "solo"),
                ("mission", "saturn-b"),
                ("role", "engineer"),
                ("seed", "7"),
                ("speed", "50"),
            ],
            1,
        );
        assert_eq!(p.mode, "solo");
        assert_eq!(p.mission, "saturn-b");
        assert_eq!(p.role, Role::Engineer);
        assert_eq!(p.role_choice, Some(Role::Engineer));
        assert_eq!((p.seed, p.speed), (7, 50.0));
        let d = Params::from_pairs([("speed", "-3"), ("seed", "x")], 12);
        assert_eq!((d.seed, d.speed, d.role), (12, 1.0, Role::Medic));
        assert_eq!(d.role_choice, None);
        assert_eq!(d.options, TeamOptions::default());
        assert!(p.forecast && d.forecast, "the projection is on by default");
        assert!(!Params::from_pairs([("forecast", "off")], 1).forecast);
        assert!(Params::from_pairs([("forecast", "on")], 1).forecast);
    }

    /// The advisor is on unless the URL says otherwise, and a value that
    /// names no condition is an error, not a silent default.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn advisor_param() {
        let mode = |v: &str| Params::from_pairs([("mode", "solo"), ("advisor", v)], 1).advisor;
        assert_eq!(
            Params::from_pairs([("mode", "solo")], 1).advisor,
            Ok(AdvisorMode::On)
        );
        assert_eq!(mode("off"), Ok(AdvisorMode::Off));
        assert_eq!(mode("rules"), Ok(AdvisorMode::Rules));
        assert_eq!(mode("on"), Ok(AdvisorMode::On));
        let bad = mode("maybe").unwrap_err();
        assert!(
            bad.contains("on, off or rules") && bad.contains("maybe"),
            "{bad}"
        );
        // The other parameters are read as usual.
        let p = Params::from_pairs([("advisor", "x"), ("seed", "9"), ("role", "engineer")], 1);
        assert!(p.advisor.is_err());
        assert_eq!((p.seed, p.role), (9, Role::Engineer));
    }

    /// Hosted play takes only the team options the URL names, so a joining
    /// participant's defaults never override the team's.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn hosted_play_params() {
        let p = Params::from_pairs(
            [
                ("mode", "play"),
                ("team", " E2E "),
                ("mission", "saturn-a"),
                ("speed", "20"),
                ("planning", "0"),
                ("mission_steps", "200"),
                ("name", ""),
                ("role", "pilot"),
            ],
            1,
        );
        assert_eq!(p.team, "E2E");
        assert_eq!(p.name, "Player");
        assert_eq!(p.role_choice, None);
        assert_eq!(
            p.options,
            TeamOptions {
                mission: Some("saturn-a".into()),
                seed: None,
                speed: Some(20),
                planning: Some(false),
                mission_steps: Some(200),
            }
        );
        assert_eq!(p.protocol, None);
        let w = Params::from_pairs(
            [
                ("mode", "watch"),
                ("session", "ab12"),
                ("log", "/api/log"),
                ("protocol", "1"),
                ("speed", "0.5"),
            ],
            1,
        );
        assert_eq!(w.session.as_deref(), Some("ab12"));
        assert_eq!(w.log.as_deref(), Some("/api/log"));
        assert_eq!(w.protocol, Some(1));
        assert_eq!((w.speed, w.options.speed), (0.5, None));
    }
}
