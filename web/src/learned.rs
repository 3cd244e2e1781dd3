//! Solo mode's learned teammates (`&teammates=learned`): the two AI seats
//! are `Seat::Learned`, played by the policy model
//! (`static/models/teammate-grid-top-left.onnx`) that the second wasm module
//! runs as `WasmPolicy`.
//!
//! A learned seat plays the environment it was trained in: the model card's
//! `training.config` is a `usar_core::grid::GridConfig` (a region of a
//! mission, its length, no planning stage), and the trial refuses a model for
//! another grid. So the page reads the card first (a small fetch, through
//! `static/usar.js`'s `usarLoadCard`), draws its first frame from that
//! config, then loads the runtime and the model (`usarLoadPolicy`), and only
//! then makes the trial: until the model is there the mission does not start,
//! and if it cannot load the page says so (it never falls back to the
//! planning agents).
//!
//! The card's parsing and the trial's config are pure, tested natively; the
//! model is a JavaScript object, which the browser half wraps in a
//! [`usar_core::agents::learned::Policy`] (held in a `SendWrapper`: the
//! policy must be `Send + Sync`, and the page has one thread).

use serde::Deserialize;
use usar_core::grid::GridConfig;
use usar_core::role::Role;

/// The model the learned seats play (`static/models/NAME.onnx` and `.json`).
pub const MODEL: &str = "teammate-grid-top-left";
/// The status line while the model loads.
pub const LOADING: &str = "Loading the learned teammates\u{2026}";

/// What the page needs of the model card.
#[derive(Clone, Debug, PartialEq)]
pub struct Card {
    /// The environment the model was trained in.
    pub config: GridConfig,
    /// The grid its input is, (rows, cols).
    pub grid: (usize, usize),
}

#[derive(Deserialize)]
struct RawCard {
    input: RawInput,
    training: RawTraining,
}

#[derive(Deserialize)]
struct RawInput {
    /// `["batch", rows, cols, channels]`.
    shape: Vec<serde_json::Value>,
}

#[derive(Deserialize)]
struct RawTraining {
    config: GridConfig,
}

/// Reads a policy model's card: its training config and input grid.
pub fn card(text: &str) -> Result<Card, String> {
    let raw: RawCard = serde_json::from_str(text)
        .map_err(|e| format!("the learned teammate's model card cannot be read: {e}"))?;
    let dim = |k: usize| {
        raw.input
            .shape
            .get(k)
            .and_then(serde_json::Value::as_u64)
            .map(|v| v as usize)
    };
    let grid = match (dim(1), dim(2)) {
        (Some(r), Some(c)) => (r, c),
        _ => {
            return Err(format!(
                "the learned teammate's model card has no grid in its input shape {:?}",
                raw.input.shape
            ));
        }
    };
    raw.training
        .config
        .validate()
        .map_err(|e| format!("the learned teammate's training config is refused: {e}"))?;
    Ok(Card {
        config: raw.training.config,
        grid,
    })
}

/// The solo trial's config: the card's, with the participant's role in seat
/// 0 and the other two roles, in the card's order, in seats 1 and 2 (a
/// learned seat sees its own role in its observation, not its seat number).
pub fn solo_config(card: &Card, role: Role) -> GridConfig {
    let mut config = card.config.clone();
    let others: Vec<Role> = config.roles.into_iter().filter(|&r| r != role).collect();
    if others.len() == 2 {
        config.roles = [role, others[0], others[1]];
    }
    config
}

#[cfg(target_arch = "wasm32")]
pub use browser::{JsPolicy, load_card, load_policy};

#[cfg(target_arch = "wasm32")]
mod browser {
    use send_wrapper::SendWrapper;
    use usar_core::agents::learned::{N_ACTIONS, Policy};
    use wasm_bindgen::JsCast;
    use wasm_bindgen::prelude::*;

    /// A JavaScript error in words (an `Error`'s message, not its stack).
    pub fn words(e: &JsValue) -> String {
        if let Some(s) = e.as_string() {
            return s;
        }
        match e.dyn_ref::<js_sys::Error>() {
            Some(err) => String::from(err.message()),
            None => format!("{e:?}"),
        }
    }

    /// The learned teammate's model as the second wasm module exports it
    /// (`WasmPolicy`). `SendWrapper`: a policy must be `Send + Sync`, and
    /// the page has one thread, so the object never leaves it.
    pub struct JsPolicy {
        model: SendWrapper<JsValue>,
        logits: SendWrapper<js_sys::Function>,
        grid: (usize, usize),
    }

    impl std::fmt::Debug for JsPolicy {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "JsPolicy({} × {})", self.grid.0, self.grid.1)
        }
    }

    impl JsPolicy {
        /// The loaded `WasmPolicy`, for a model of `grid`; its card text.
        pub fn new(model: JsValue, grid: (usize, usize)) -> Result<(JsPolicy, String), String> {
            let method = |name: &str| {
                js_sys::Reflect::get(&model, &name.into())
                    .ok()
                    .and_then(|f| f.dyn_into::<js_sys::Function>().ok())
                    .ok_or_else(|| format!("the learned teammate's model has no {name}"))
            };
            let logits = method("logits")?;
            let card = method("card_json")?
                .call0(&model)
                .map_err(|e| words(&e))?
                .as_string()
                .ok_or("the learned teammate's card_json is not text")?;
            Ok((
                JsPolicy {
                    model: SendWrapper::new(model),
                    logits: SendWrapper::new(logits),
                    grid,
                },
                card,
            ))
        }
    }

    impl Policy for JsPolicy {
        fn grid(&self) -> (usize, usize) {
            self.grid
        }

        fn logits(&self, obs: &[f32]) -> Result<[f32; N_ACTIONS], String> {
            let x = js_sys::Float32Array::from(obs);
            let out = self
                .logits
                .call1(&self.model, &x)
                .map_err(|e| words(&e))?
                .dyn_into::<js_sys::Float32Array>()
                .map_err(|v| format!("the learned teammate returned {v:?}"))?;
            let v = out.to_vec();
            <[f32; N_ACTIONS]>::try_from(v.as_slice()).map_err(|_| {
                format!(
                    "the learned teammate returned {} logits, not {N_ACTIONS}",
                    v.len()
                )
            })
        }
    }

    /// Calls the page's loader `name` (installed by `static/usar.js`'s
    /// `load()`) with the model's name, and awaits its promise.
    async fn call(name: &str) -> Result<JsValue, String> {
        let loader = js_sys::Reflect::get(&js_sys::global(), &name.into())
            .map_err(|e| words(&e))?
            .dyn_into::<js_sys::Function>()
            .map_err(|_| format!("the page has no {name} (static/usar.js installs it)"))?;
        let promise = loader
            .call1(&JsValue::NULL, &super::MODEL.into())
            .map_err(|e| words(&e))?
            .dyn_into::<js_sys::Promise>()
            .map_err(|_| format!("{name} did not return a promise"))?;
        wasm_bindgen_futures::JsFuture::from(promise)
            .await
            .map_err(|e| words(&e))
    }

    /// The model card's text (a small fetch, no runtime).
    pub async fn load_card() -> Result<String, String> {
        call("usarLoadCard")
            .await?
            .as_string()
            .ok_or_else(|| "usarLoadCard did not give text".to_string())
    }

    /// The runtime module and the model (`WasmPolicy`).
    pub async fn load_policy() -> Result<JsValue, String> {
        call("usarLoadPolicy").await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use usar_core::agents::learned::{N_ACTIONS, Policy};
    use usar_core::grid::{AgentInput, N_AGENTS};
    use usar_core::trial::{Seat, Trial, TrialConfig};

    const SHIPPED: &str = include_str!("../../static/models/teammate-grid-top-left.json");

    /// Always the same logits (turning right), for a grid of its size.
    #[derive(Debug)]
    struct Turner(usize, usize);

    impl Policy for Turner {
        fn grid(&self) -> (usize, usize) {
            (self.0, self.1)
        }
        fn logits(&self, _: &[f32]) -> Result<[f32; N_ACTIONS], String> {
            let mut l = [0.0; N_ACTIONS];
            l[5] = 40.0;
            Ok(l)
        }
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn the_shipped_card_names_its_environment_and_a_trial_plays_it() {
        let c = card(SHIPPED).unwrap();
        assert!(!c.config.planning, "{:?}", c.config);
        assert!(c.config.mission_steps.is_some());
        for role in Role::ALL {
            let config = solo_config(&c, role);
            assert_eq!(config.roles[0], role);
            let mut roles = config.roles.to_vec();
            roles.sort_by_key(|r| *r as u8);
            assert_eq!(roles, Role::ALL.to_vec(), "every role once");
            let seats = [Seat::human("me"), Seat::Learned, Seat::Learned];
            let policy = Arc::new(Turner(c.grid.0, c.grid.1));
            let mut trial =
                Trial::new(TrialConfig::new(config.clone(), 5, seats).with_policy(policy)).unwrap();
            let names: Vec<&str> = trial
                .players()
                .iter()
                .map(|p| p.participant_id.as_str())
                .collect();
            assert!(names[1].starts_with("learned-"), "{names:?}");
            let mut input = [None; N_AGENTS];
            input[0] = Some(AgentInput::default());
            trial.step(&input, 0).unwrap();
        }
        // A model for another grid is refused by the trial.
        let seats = [Seat::human("me"), Seat::Learned, Seat::Learned];
        let other = Arc::new(Turner(c.grid.0 + 1, c.grid.1));
        let e = Trial::new(TrialConfig::new(c.config, 5, seats).with_policy(other)).unwrap_err();
        assert!(e.to_string().contains("trained on"), "{e}");
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_card_without_a_config_or_a_grid_is_refused_in_words() {
        let e = card("{}").unwrap_err();
        assert!(
            e.starts_with("the learned teammate's model card cannot be read"),
            "{e}"
        );
        let mut v: serde_json::Value = serde_json::from_str(SHIPPED).unwrap();
        v["input"]["shape"] = serde_json::json!(["batch"]);
        let e = card(&v.to_string()).unwrap_err();
        assert!(e.contains("no grid"), "{e}");
    }
}
