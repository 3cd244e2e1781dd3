//! The browser's bindings (wasm32 only): [`WasmForecaster`] wraps a
//! [`Forecaster`] for JavaScript, which passes rows as one flat
//! `Float32Array`.

use crate::Forecaster;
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
