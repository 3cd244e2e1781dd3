//! The projected final score on the HUD (`#forecast`), from the long-term
//! forecasting model (`static/models/forecast-long.onnx`) run by the second
//! wasm module (`static/forecast/`, the `usar-forecast` crate with tract).
//!
//! The model and its runtime are large next to the page, so they load only
//! after the page's first frame has been drawn (`Forecast::drawn`), through
//! `usarLoadForecaster` in `index.html`; until then, and if loading fails,
//! the page plays on without a projection. A page feeds the window-end
//! feature rows of the mission so far (`Trial::feature_windows`, or a
//! replay's) to [`Forecast::update`], which runs the model once per new
//! window. The forecast is an advisor's output: it reaches the HUD and, in
//! solo mode, the advisor's projection rule (the latest projection shown is
//! published in an [`advisor::ProjectionSlot`](crate::advisor::ProjectionSlot)),
//! and nothing flows back into the simulation. `&forecast=off` turns it off.
//!
//! [`Projection`] (what is shown) is pure, so it is tested natively.

use usar_core::features::{FeatureRow, N_FEATURES};

/// What the HUD shows after a forecast: the projected final M1 with its 95%
/// band, which never goes below the score already made nor above the
/// mission's maximum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    pub m1: u32,
    pub low: u32,
    pub high: u32,
    /// The window (0-based) the forecast was made after.
    pub window: usize,
}

impl Projection {
    /// From the model's forecast and band half-width at `window`, the score
    /// so far and the mission's maximum.
    pub fn new(forecast: f32, band: f32, window: usize, score: u32, max: u32) -> Projection {
        let clamp = |v: f32| (v.max(0.0).round() as u32).clamp(score, max.max(score));
        Projection {
            m1: clamp(forecast),
            low: clamp(forecast - band),
            high: clamp(forecast + band),
            window,
        }
    }

    pub fn text(&self) -> String {
        format!("{} ({}–{})", self.m1, self.low, self.high)
    }
}

/// Flattens rows for the model's runtime (row-major, 18 values a row).
pub fn flatten(rows: &[FeatureRow]) -> Vec<f32> {
    let mut flat = Vec::with_capacity(rows.len() * N_FEATURES);
    for r in rows {
        flat.extend_from_slice(r);
    }
    flat
}

#[cfg(target_arch = "wasm32")]
pub use browser::Forecast;

#[cfg(target_arch = "wasm32")]
mod browser {
    use super::{Projection, flatten};
    use crate::advisor::ProjectionSlot;
    use crate::dom::{self, FORECAST, FORECAST_M1, PERF};
    use std::cell::RefCell;
    use std::rc::Rc;
    use usar_core::features::FeatureRow;
    use wasm_bindgen::JsCast;
    use wasm_bindgen::prelude::*;

    /// The model the HUD uses.
    const MODEL: &str = "forecast-long";

    enum Model {
        /// Not asked for yet (before the first frame), or turned off.
        Idle,
        Loading,
        Ready(JsValue),
        Failed,
    }

    /// The HUD's projection and the model behind it.
    pub struct Forecast {
        enabled: bool,
        model: Rc<RefCell<Model>>,
        /// Windows already forecast.
        done: usize,
        shown: Option<Projection>,
        /// Where the advisor reads the latest projection (solo mode).
        published: Option<ProjectionSlot>,
    }

    impl std::fmt::Debug for Forecast {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("Forecast")
                .field("enabled", &self.enabled)
                .field("done", &self.done)
                .field("shown", &self.shown)
                .finish()
        }
    }

    impl Forecast {
        /// A projection for the HUD; `enabled` false (`&forecast=off`) keeps
        /// `#forecast` hidden and loads nothing.
        pub fn new(enabled: bool) -> Forecast {
            dom::show(FORECAST, false);
            dom::set_attr(
                FORECAST,
                "data-state",
                if enabled { "waiting" } else { "off" },
            );
            Forecast {
                enabled,
                model: Rc::new(RefCell::new(Model::Idle)),
                done: 0,
                shown: None,
                published: None,
            }
        }

        /// Publishes every projection shown in `slot` too (for the
        /// advisor's projection rule).
        pub fn publish_to(&mut self, slot: ProjectionSlot) {
            self.published = Some(slot);
        }

        /// The page drew a frame: the first one starts loading the model.
        pub fn drawn(&mut self) {
            if !self.enabled || !matches!(*self.model.borrow(), Model::Idle) {
                return;
            }
            *self.model.borrow_mut() = Model::Loading;
            dom::set_attr(FORECAST, "data-state", "loading");
            let model = self.model.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let loaded = load().await;
                let mut m = model.borrow_mut();
                match loaded {
                    Ok(f) => {
                        dom::set_attr(FORECAST, "data-state", "ready");
                        *m = Model::Ready(f);
                    }
                    Err(e) => {
                        let msg = e.as_string().unwrap_or_else(|| format!("{e:?}"));
                        web_sys::console::warn_1(&format!("no score forecast: {msg}").into());
                        dom::set_attr(FORECAST, "data-state", "failed");
                        dom::set_attr(FORECAST, "data-error", &msg);
                        *m = Model::Failed;
                    }
                }
            });
        }

        /// Forecasts again when `windows` has a row the last forecast did not
        /// see; `score` and `max` bound the band.
        pub fn update(&mut self, windows: &[FeatureRow], score: u32, max: u32) {
            if windows.len() < self.done {
                // A replay was seeked back: start over.
                self.reset();
            }
            if !self.enabled || windows.is_empty() || windows.len() == self.done {
                return;
            }
            let Model::Ready(f) = &*self.model.borrow() else {
                return;
            };
            let t0 = dom::now();
            let out = run(f, windows);
            let ms = dom::now() - t0;
            match out {
                Ok((values, band)) => {
                    let w = windows.len() - 1;
                    let Some(&v) = values.get(w) else { return };
                    let p = Projection::new(v, band, w, score, max);
                    dom::set_attr(PERF, "data-forecast-ms", &format!("{ms:.3}"));
                    dom::set_text(FORECAST_M1, &p.text());
                    dom::set_attr(FORECAST, "data-m1", &p.m1.to_string());
                    dom::set_attr(FORECAST, "data-low", &p.low.to_string());
                    dom::set_attr(FORECAST, "data-high", &p.high.to_string());
                    dom::set_attr(FORECAST, "data-window", &w.to_string());
                    dom::show(FORECAST, true);
                    if let Some(slot) = &self.published {
                        let shown = usar_core::advisor::Projection {
                            score: p.m1 as f32,
                            low: p.low as f32,
                            high: p.high as f32,
                        };
                        slot.publish(windows.len(), shown);
                    }
                    self.shown = Some(p);
                }
                Err(e) => {
                    let msg = e.as_string().unwrap_or_else(|| format!("{e:?}"));
                    dom::set_attr(FORECAST, "data-error", &msg);
                }
            }
            self.done = windows.len();
        }

        /// Forgets the projection (a new mission, or a replay seeked back).
        pub fn reset(&mut self) {
            self.done = 0;
            self.shown = None;
            if let Some(slot) = &self.published {
                slot.clear();
            }
            dom::show(FORECAST, false);
        }
    }

    /// Loads the runtime module and the model (index.html's loader).
    async fn load() -> Result<JsValue, JsValue> {
        let loader = js_sys::Reflect::get(&js_sys::global(), &"usarLoadForecaster".into())?
            .dyn_into::<js_sys::Function>()
            .map_err(|_| JsValue::from_str("the page has no usarLoadForecaster"))?;
        let promise = loader
            .call1(&JsValue::NULL, &MODEL.into())?
            .dyn_into::<js_sys::Promise>()?;
        wasm_bindgen_futures::JsFuture::from(promise).await
    }

    /// One forecast: the values after every window, and the band half-width
    /// at the last.
    fn run(f: &JsValue, windows: &[FeatureRow]) -> Result<(Vec<f32>, f32), JsValue> {
        let call = |name: &str, arg: &JsValue| -> Result<JsValue, JsValue> {
            js_sys::Reflect::get(f, &name.into())?
                .dyn_into::<js_sys::Function>()?
                .call1(f, arg)
        };
        let rows = js_sys::Float32Array::from(flatten(windows).as_slice());
        let values = call("forecast", &rows)?
            .dyn_into::<js_sys::Float32Array>()?
            .to_vec();
        let band = call("band", &JsValue::from(windows.len() - 1))?
            .as_f64()
            .unwrap_or(0.0) as f32;
        Ok((values, band))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_stays_between_the_score_made_and_the_maximum() {
        let p = Projection::new(420.4, 60.0, 30, 100, 950);
        assert_eq!((p.m1, p.low, p.high), (420, 360, 480));
        assert_eq!(p.text(), "420 (360–480)");
        // Points already scored cannot be lost; more than the maximum cannot be won.
        let p = Projection::new(150.0, 80.0, 40, 200, 950);
        assert_eq!((p.m1, p.low, p.high), (200, 200, 230));
        let p = Projection::new(940.0, 50.0, 80, 600, 950);
        assert_eq!((p.m1, p.low, p.high), (940, 890, 950));
        let p = Projection::new(-5.0, 10.0, 0, 0, 950);
        assert_eq!((p.m1, p.low, p.high), (0, 0, 5));
    }

    #[test]
    fn rows_are_flattened_row_major() {
        let mut a = [0.0; N_FEATURES];
        a[0] = 1.0;
        a[17] = 2.0;
        let flat = flatten(&[a, a]);
        assert_eq!(flat.len(), 36);
        assert_eq!(
            (flat[0], flat[17], flat[18], flat[35]),
            (1.0, 2.0, 1.0, 2.0)
        );
    }
}
