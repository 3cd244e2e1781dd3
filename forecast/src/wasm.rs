//! The browser's bindings (wasm32 only): [`WasmForecaster`] wraps a
//! [`Forecaster`] for JavaScript, which passes rows as one flat
//! `Float32Array`, [`WasmGate`] wraps the advisor's [`GateModel`] and
//! [`WasmPolicy`] a learned teammate's [`PolicyModel`].

use crate::{Forecaster, GateModel, PolicyModel};
use wasm_bindgen::prelude::*;

/// A loaded model, for the page.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WasmForecaster {
    inner: Forecaster,
}

#[wasm_bindgen]
impl WasmForecaster {
    /// Loads and optimizes a model from its ONNX bytes and card text.
    #[wasm_bindgen(constructor)]
    pub fn new(onnx: &[u8], card: &str) -> Result<WasmForecaster, JsError> {
        Ok(WasmForecaster {
            inner: Forecaster::from_bytes(onnx, card)?,
        })
    }

    /// The forecast after each row; `rows` is row-major, 18 values a row,
    /// at most 90 rows.
    pub fn forecast(&self, rows: &[f32]) -> Result<Vec<f32>, JsError> {
        Ok(self.inner.forecast_flat(rows)?)
    }

    /// Half-width of the 95% band at `window` (0-based).
    pub fn band(&self, window: usize) -> f32 {
        self.inner.band(window)
    }

    /// The model card's JSON text.
    pub fn card_json(&self) -> String {
        self.inner.card_json().to_string()
    }

    /// `"long"` or `"short"`.
    pub fn kind(&self) -> String {
        match self.inner.card().kind {
            crate::Kind::Long => "long",
            crate::Kind::Short => "short",
        }
        .to_string()
    }
}

/// The advisor's gate, for the page: `new WasmGate(onnxBytes, cardText)`,
/// then `expectedGain(Float32Array of 30)` per candidate.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WasmGate {
    inner: GateModel,
}

#[wasm_bindgen]
impl WasmGate {
    /// Loads and optimizes the gate from its ONNX bytes and card text; a card
    /// for other inputs (count, names, feature version) is refused.
    #[wasm_bindgen(constructor)]
    pub fn new(model: &[u8], card: &str) -> Result<WasmGate, JsError> {
        Ok(WasmGate {
            inner: GateModel::from_bytes(model, card)?,
        })
    }

    /// The expected change of the final M1 (points) if the candidate whose
    /// `gate_input` is `x` (30 values) is delivered; any other length is an
    /// error.
    #[wasm_bindgen(js_name = expectedGain)]
    pub fn expected_gain(&self, x: &[f32]) -> Result<f32, JsError> {
        Ok(self.inner.expected_gain_flat(x)?)
    }

    /// The model card's JSON text.
    pub fn card_json(&self) -> String {
        self.inner.card_json().to_string()
    }
}

/// A learned teammate, for the page: `new WasmPolicy(onnxBytes, cardText)`,
/// then `logits(Float32Array of rows × cols × 6)` per agent and step.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WasmPolicy {
    inner: PolicyModel,
}

#[wasm_bindgen]
impl WasmPolicy {
    /// Loads and optimizes the model from its ONNX bytes and card text; a
    /// card for other channels or actions than this build's is refused.
    #[wasm_bindgen(constructor)]
    pub fn new(model: &[u8], card: &str) -> Result<WasmPolicy, JsError> {
        Ok(WasmPolicy {
            inner: PolicyModel::from_bytes(model, card)?,
        })
    }

    /// One logit per grid action for one agent's raw dense observation.
    pub fn logits(&self, obs: &[f32]) -> Result<Vec<f32>, JsError> {
        Ok(self.inner.logits(obs)?.to_vec())
    }

    /// The model card's JSON text.
    pub fn card_json(&self) -> String {
        self.inner.card_json().to_string()
    }
}
