//! The USAR simulator in the browser: solo mode (the participant plays one role)
//! with wgpu rendering and a DOM HUD. See `index.html` at the repository root.

pub mod camera;
pub mod graph_scene;
pub mod keys;
pub mod scene;
pub mod session;

#[cfg(target_arch = "wasm32")]
pub mod app;
#[cfg(target_arch = "wasm32")]
pub mod gfx;
#[cfg(target_arch = "wasm32")]
pub mod gpu;
#[cfg(target_arch = "wasm32")]
pub mod graph_mode;
#[cfg(target_arch = "wasm32")]
mod pace;
#[cfg(target_arch = "wasm32")]
pub mod render;
#[cfg(target_arch = "wasm32")]
pub mod watch;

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

#[cfg(target_arch = "wasm32")]
/// Entry point, called by `index.html` after the module is initialised.
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn start() {
    app::start();
}

#[cfg(all(test, target_arch = "wasm32"))]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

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
