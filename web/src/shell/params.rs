//! The page parameters from the URL query (`?mode=solo&mission=…&role=…`).

use usar_core::role::Role;

/// Page parameters from the URL query.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub mode: String,
    pub mission: String,
    pub role: Role,
    pub seed: u64,
    pub speed: f64,
    /// Region of graph mode (`left`, `middle`, `right`, `full`).
    pub region: String,
}

impl Params {
    /// The query keys read by [`Params::from_pairs`].
    pub const KEYS: [&'static str; 6] = ["mode", "mission", "role", "seed", "speed", "region"];

    /// Parses `key=value` pairs (already URL-decoded); unknown keys are ignored,
    /// bad values fall back to the defaults.
    pub fn from_pairs<'a>(pairs: impl IntoIterator<Item = (&'a str, &'a str)>) -> Params {
        let mut p = Params {
            mode: String::new(),
            mission: "saturn-a".to_string(),
            role: Role::Medic,
            seed: 1,
            speed: 1.0,
            region: "right".to_string(),
        };
        for (k, v) in pairs {
            match k {
                "mode" => p.mode = v.to_string(),
                "mission" => p.mission = v.to_string(),
                "role" => p.role = Role::from_name(v).unwrap_or(Role::Medic),
                "region" => p.region = v.to_string(),
                "seed" => p.seed = v.parse().unwrap_or(1),
                "speed" => {
                    p.speed = v
                        .parse::<f64>()
                        .ok()
                        .filter(|s| s.is_finite() && *s > 0.0)
                        .unwrap_or(1.0)
                        .min(1000.0)
                }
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
        let p = Params::from_pairs([
            ("mode", "solo"),
            ("mission", "saturn-b"),
            ("role", "engineer"),
            ("seed", "7"),
            ("speed", "50"),
        ]);
        assert_eq!(p.mode, "solo");
        assert_eq!(p.mission, "saturn-b");
        assert_eq!(p.role, Role::Engineer);
        assert_eq!((p.seed, p.speed), (7, 50.0));
        let d = Params::from_pairs([("speed", "-3"), ("seed", "x")]);
        assert_eq!((d.seed, d.speed, d.role), (1, 1.0, Role::Medic));
    }
}
