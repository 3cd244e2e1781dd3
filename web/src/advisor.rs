//! The page's advisor (`&advisor=on|off|rules`): the advisor engine of
//! `usar-core` added to the page's trial, with the models it reads injected
//! through shared slots that the page fills as the models load.
//!
//! - `rules`: every rule, within the engine's limits, no model.
//! - `on` (the default): the same rules, gated by the learned model
//!   (`static/models/advisor-gate.onnx` and its card), run by the second
//!   wasm module as `WasmGate`. Like the score forecaster it loads after the
//!   page's first frame (`index.html`'s `usarLoadGate`); until it has
//!   loaded, every candidate is held back with the reason
//!   [`NOT_LOADED`], and if it cannot load, with that reason and the error,
//!   so the log says why nothing was said.
//! - `off`: no advisor.
//!
//! The projection rule reads the page's own score forecast
//! ([`crate::forecast`]), which publishes its latest projection in a
//! [`ProjectionSlot`]; with `&forecast=off` the engine has no projector.
//!
//! The engine's [`Gate`] and [`Projector`] must be `Send` (an engine may run
//! on a server's worker threads), so the slots are `Arc<Mutex<…>>`. On the
//! page everything runs on the one browser thread, and the model itself is
//! a JavaScript object (`JsValue`, not `Send`), which the browser half wraps
//! in a `SendWrapper` (it would panic if another thread ever touched it,
//! and none exists). The slots are pure Rust, tested natively.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use usar_core::advisor::{AdvisorMode, Engine, GATE_INPUTS, Gate, Projection, Projector};
use usar_core::features::FeatureRow;

/// Why an `on` session holds a candidate back before its model has loaded.
pub const NOT_LOADED: &str = "the model is not loaded yet";
/// The projector's answer before the page has a forecast.
pub const NO_FORECAST: &str = "no forecast yet";

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Nothing panics while holding these locks (and a page aborts on a
    // panic), but a poisoned slot still holds a usable value.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

#[derive(Debug, Default)]
enum GateState {
    /// Not loaded yet (before the first frame, or while it loads).
    #[default]
    Waiting,
    Ready(Box<dyn Gate>),
    /// It could not be loaded (the error, in words).
    Failed(String),
}

/// Where the page puts the learned gate once it has loaded; the engine's
/// gate ([`GateSlot::gate`]) reads from it.
#[derive(Clone, Debug, Default)]
pub struct GateSlot(Arc<Mutex<GateState>>);

impl GateSlot {
    pub fn new() -> GateSlot {
        GateSlot::default()
    }

    /// The model has loaded: from the next candidate on, it decides.
    pub fn fill(&self, gate: Box<dyn Gate>) {
        *lock(&self.0) = GateState::Ready(gate);
    }

    /// The model could not be loaded: candidates stay held back, with `why`.
    pub fn failed(&self, why: impl Into<String>) {
        *lock(&self.0) = GateState::Failed(why.into());
    }

    /// `waiting`, `ready` or `failed`.
    pub fn state(&self) -> &'static str {
        match &*lock(&self.0) {
            GateState::Waiting => "waiting",
            GateState::Ready(_) => "ready",
            GateState::Failed(_) => "failed",
        }
    }

    /// The engine's gate: the slot's model, once there is one.
    pub fn gate(&self) -> Box<dyn Gate> {
        Box::new(SlotGate(self.clone()))
    }
}

#[derive(Debug)]
struct SlotGate(GateSlot);

impl Gate for SlotGate {
    fn ready(&self) -> Result<(), String> {
        match &*lock(&(self.0).0) {
            GateState::Waiting => Err(NOT_LOADED.to_string()),
            GateState::Failed(e) => Err(format!("{NOT_LOADED} ({e})")),
            GateState::Ready(g) => g.ready(),
        }
    }

    fn expected_gain(&mut self, input: &[f32; GATE_INPUTS]) -> Result<f32, String> {
        match &mut *lock(&(self.0).0) {
            GateState::Ready(g) => g.expected_gain(input),
            GateState::Waiting => Err(NOT_LOADED.to_string()),
            GateState::Failed(e) => Err(format!("{NOT_LOADED} ({e})")),
        }
    }
}

/// The page's latest score projection, with the number of feature windows it
/// was made from; the engine's projector ([`ProjectionSlot::projector`])
/// reads it.
#[derive(Clone, Debug, Default)]
pub struct ProjectionSlot(Arc<Mutex<Option<(usize, Projection)>>>);

impl ProjectionSlot {
    pub fn new() -> ProjectionSlot {
        ProjectionSlot::default()
    }

    /// A forecast made after `windows` feature windows.
    pub fn publish(&self, windows: usize, p: Projection) {
        *lock(&self.0) = Some((windows, p));
    }

    /// Forgets the forecast (the page started over).
    pub fn clear(&self) {
        *lock(&self.0) = None;
    }

    pub fn projector(&self) -> Box<dyn Projector> {
        Box::new(SlotProjector(self.clone()))
    }
}

#[derive(Debug)]
struct SlotProjector(ProjectionSlot);

impl Projector for SlotProjector {
    /// The page's latest forecast. The page forecasts once per window after
    /// the ticks of an animation frame, so it may be a window behind the
    /// trial; one made from more windows than `windows` is not of this
    /// mission so far.
    fn project(&mut self, windows: &[FeatureRow]) -> Result<Projection, String> {
        match *lock(&(self.0).0) {
            Some((n, p)) if n <= windows.len() => Ok(p),
            _ => Err(NO_FORECAST.to_string()),
        }
    }
}

/// The advisor engine for `mode` (`None`: off), its gate reading from
/// `gate` and its projection rule from `projection` (`None`: no forecast).
pub fn engine(
    mode: AdvisorMode,
    gate: &GateSlot,
    projection: Option<&ProjectionSlot>,
) -> Option<Engine> {
    let engine = || Engine::with_all_rules(projection.map(ProjectionSlot::projector));
    match mode {
        AdvisorMode::Off => None,
        AdvisorMode::Rules => Some(engine()),
        AdvisorMode::On => Some(engine().gated(gate.gate())),
    }
}

#[cfg(target_arch = "wasm32")]
pub use browser::PageAdvisor;

#[cfg(target_arch = "wasm32")]
mod browser {
    use super::GateSlot;
    use crate::dom::{self, ADVISOR_PANEL};
    use send_wrapper::SendWrapper;
    use usar_core::advisor::{AdvisorMode, GATE_INPUTS, Gate};
    use wasm_bindgen::JsCast;
    use wasm_bindgen::prelude::*;

    /// The gate model the page loads (`static/models/NAME.onnx` and `.json`).
    const MODEL: &str = "advisor-gate";

    /// The learned gate as the second wasm module exports it (`WasmGate`).
    /// `SendWrapper`: the engine's gate must be `Send`, and the page has one
    /// thread, so the object never leaves it.
    struct JsGate(SendWrapper<JsValue>);

    impl std::fmt::Debug for JsGate {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("JsGate")
        }
    }

    /// A JavaScript error in words (an `Error`'s message, not its stack).
    fn words(e: &JsValue) -> String {
        if let Some(s) = e.as_string() {
            return s;
        }
        match e.dyn_ref::<js_sys::Error>() {
            Some(err) => String::from(err.message()),
            None => format!("{e:?}"),
        }
    }

    impl Gate for JsGate {
        fn expected_gain(&mut self, input: &[f32; GATE_INPUTS]) -> Result<f32, String> {
            let words = |e: JsValue| words(&e);
            let f = js_sys::Reflect::get(&self.0, &"expectedGain".into())
                .map_err(words)?
                .dyn_into::<js_sys::Function>()
                .map_err(|_| "the gate has no expectedGain".to_string())?;
            let x = js_sys::Float32Array::from(&input[..]);
            let gain = f.call1(&self.0, &x).map_err(words)?;
            match gain.as_f64() {
                Some(g) if g.is_finite() => Ok(g as f32),
                _ => Err(format!("the gate returned {gain:?}")),
            }
        }
    }

    /// The page's side of an advised session: which advisor runs, and the
    /// learned gate's loading (`#advisor-panel`'s `data-mode` and
    /// `data-gate`: off, waiting, loading, ready, failed).
    #[derive(Debug)]
    pub struct PageAdvisor {
        mode: AdvisorMode,
        gate: GateSlot,
        asked: bool,
    }

    impl PageAdvisor {
        pub fn new(mode: AdvisorMode, gate: GateSlot) -> PageAdvisor {
            dom::set_attr(ADVISOR_PANEL, "data-mode", mode.name());
            let state = if mode == AdvisorMode::On {
                "waiting"
            } else {
                "off"
            };
            dom::set_attr(ADVISOR_PANEL, "data-gate", state);
            PageAdvisor {
                mode,
                gate,
                asked: false,
            }
        }

        /// The page drew a frame: the first one starts loading the gate (an
        /// `on` session only).
        pub fn drawn(&mut self) {
            if self.asked || self.mode != AdvisorMode::On {
                return;
            }
            self.asked = true;
            dom::set_attr(ADVISOR_PANEL, "data-gate", "loading");
            let slot = self.gate.clone();
            wasm_bindgen_futures::spawn_local(async move {
                match load().await {
                    Ok(g) => slot.fill(Box::new(JsGate(SendWrapper::new(g)))),
                    Err(e) => {
                        let msg = words(&e);
                        web_sys::console::warn_1(&format!("no advisor gate: {msg}").into());
                        dom::set_attr(ADVISOR_PANEL, "data-gate-error", &msg);
                        slot.failed(msg);
                    }
                }
                dom::set_attr(ADVISOR_PANEL, "data-gate", slot.state());
            });
        }
    }

    /// Loads the runtime module and the gate model (index.html's loader).
    async fn load() -> Result<JsValue, JsValue> {
        let loader = js_sys::Reflect::get(&js_sys::global(), &"usarLoadGate".into())?
            .dyn_into::<js_sys::Function>()
            .map_err(|_| JsValue::from_str("the page has no usarLoadGate"))?;
        let promise = loader
            .call1(&JsValue::NULL, &MODEL.into())?
            .dyn_into::<js_sys::Promise>()?;
        wasm_bindgen_futures::JsFuture::from(promise).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::grid::{Action, AgentInput, Dir, GridConfig, GridSim, HZ, N_AGENTS, ascii};
    use usar_core::log::{Data, Message};
    use usar_core::trial::{LogSpec, Seat, Trial};

    /// A gate that expects `gain` from every candidate.
    #[derive(Debug)]
    struct Fixed(f32);

    impl Gate for Fixed {
        fn expected_gain(&mut self, _: &[f32; GATE_INPUTS]) -> Result<f32, String> {
            Ok(self.0)
        }
    }

    /// A logged trial of three people on a small map where the medic stands
    /// alone next to a critical victim, advised by `engine`; returns the
    /// intervention lines of every tick: (delivered, withheld reason).
    fn advised(engine: Engine, ticks: u32) -> Vec<(bool, Option<String>)> {
        let rows = [
            "##########",
            "#C.......#",
            "#........#",
            "#........#",
            "##########",
        ];
        let config = GridConfig {
            planning: false,
            ..GridConfig::default()
        };
        let mut sim = GridSim::with_scenario(ascii::scenario(&rows).unwrap(), config, 1).unwrap();
        let poses = [(1, 2, Dir::West), (3, 5, Dir::North), (3, 8, Dir::North)]
            .map(|(r, c, d)| (sim.building().idx(r, c), d));
        sim.set_poses(poses).unwrap();
        let seats = ["m", "e", "t"].map(Seat::human);
        let log = LogSpec {
            trial_id: "t".into(),
            source: "test".into(),
            start_unix_ms: 0,
        };
        let mut trial = Trial::with_sim(sim, seats, Default::default(), Some(log)).unwrap();
        trial.add_advisor(Box::new(engine));
        let still = Some(AgentInput::from(Action::Still));
        let mut out = Vec::new();
        for _ in 0..ticks {
            let r = trial.step(&[still; N_AGENTS], 0).unwrap();
            for m in &r.lines {
                match &m.data {
                    Data::Intervention(_) => out.push((true, None)),
                    Data::Withheld(w) => out.push((false, w.withheld.clone())),
                    _ => {}
                }
            }
            assert_eq!(r.interventions.len(), delivered(&r.lines));
        }
        out
    }

    fn delivered(lines: &[Message]) -> usize {
        lines
            .iter()
            .filter(|m| matches!(m.data, Data::Intervention(_)))
            .count()
    }

    #[test]
    fn an_on_session_holds_back_until_the_model_loads_then_the_model_decides() {
        let slot = GateSlot::new();
        let on = engine(AdvisorMode::On, &slot, None).unwrap();
        assert_eq!(slot.state(), "waiting");
        let got = advised(on, 12 * HZ);
        assert_eq!(got, vec![(false, Some(NOT_LOADED.to_string()))]);

        let slot = GateSlot::new();
        slot.failed("advisor-gate.onnx: HTTP 404");
        let got = advised(engine(AdvisorMode::On, &slot, None).unwrap(), 12 * HZ);
        let why = format!("{NOT_LOADED} (advisor-gate.onnx: HTTP 404)");
        assert_eq!(got, vec![(false, Some(why))]);
        assert_eq!(slot.state(), "failed");

        // The slot is filled after the engine was made, as the page does.
        let slot = GateSlot::new();
        let on = engine(AdvisorMode::On, &slot, None).unwrap();
        slot.fill(Box::new(Fixed(3.0)));
        assert_eq!(slot.state(), "ready");
        assert_eq!(advised(on, 12 * HZ), vec![(true, None)]);
        let slot = GateSlot::new();
        let on = engine(AdvisorMode::On, &slot, None).unwrap();
        slot.fill(Box::new(Fixed(-2.0)));
        let got = advised(on, 12 * HZ);
        assert_eq!(got.len(), 1);
        assert!(!got[0].0, "the model expects it to hurt: {got:?}");
    }

    #[test]
    fn rules_deliver_without_a_model_and_off_has_no_engine() {
        let slot = GateSlot::new();
        assert!(engine(AdvisorMode::Off, &slot, None).is_none());
        let rules = engine(AdvisorMode::Rules, &slot, None).unwrap();
        assert_eq!(advised(rules, 12 * HZ), vec![(true, None)]);
    }

    #[test]
    fn the_projector_gives_the_latest_forecast_once_there_is_one() {
        let slot = ProjectionSlot::new();
        let mut p = slot.projector();
        let rows = vec![[0.0; usar_core::features::N_FEATURES]; 3];
        assert_eq!(p.project(&rows), Err(NO_FORECAST.to_string()));
        let made = Projection {
            score: 420.0,
            low: 360.0,
            high: 480.0,
        };
        slot.publish(2, made);
        assert_eq!(
            p.project(&rows),
            Ok(made),
            "a window behind is still the latest"
        );
        assert_eq!(p.project(&rows[..1]), Err(NO_FORECAST.to_string()));
        slot.clear();
        assert_eq!(p.project(&rows), Err(NO_FORECAST.to_string()));
    }
}
