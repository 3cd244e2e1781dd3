//! `usar-forecast`: the score-forecasting models (ONNX, trained in PyTorch by
//! `train/forecast/`) run with tract, natively and in the browser.
//!
//! A [`Forecaster`] is one model and its card. It takes the window-end
//! feature rows of a mission so far (`usar_core::features` layout, one row
//! per 10 s window) and returns the model's forecast after each of them,
//! with [`Forecaster::band`] the half-width of a 95% band at a window.
//!
//! Forecasts advise; they never reach the simulation. Nothing in this crate
//! takes or returns simulator state: only feature rows in, numbers out.
//!
//! A [`GateModel`] is the advisor's learned gate: from a candidate
//! intervention's input (`usar_core::advisor::gate_input`) to the expected
//! change of the final score if it is delivered. It implements
//! `usar_core::advisor::Gate`, which is how the advisor engine uses it.
//!
//! A [`PolicyModel`] is a learned teammate: one agent's dense grid
//! observation in, a logit per action out. It implements
//! `usar_core::agents::learned::Policy`, which is how a trial's learned
//! seats use it.
//!
//! On wasm32 the crate is also the browser's second wasm module
//! (`static/forecast`, built by `scripts/build-web.sh`), exporting
//! [`wasm::WasmForecaster`] and [`wasm::WasmGate`].

mod card;
mod gate;
mod policy;
#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use card::{Kind, ModelCard, TensorSpec};
pub use gate::{CardDim, CardTensor, GATE_KIND, GateCard, GateModel};
pub use policy::{
    POLICY_KIND, PolicyCard, PolicyMap, PolicyModel, PolicyOutput, PolicyTraining, action_names,
};
pub use usar_core::advisor::GATE_INPUTS;

use std::fmt;
use std::sync::Arc;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

/// The feature layout a model must have been trained on: the core's, which
/// computes the rows.
pub use usar_core::features::{FEATURES_VERSION, N_FEATURES, WINDOW_STEPS, WINDOWS};

/// z for a two-sided 95% band.
pub const Z95: f32 = 1.96;

/// How close a runtime's output must be to a model's golden output, as
/// [`golden_error`] measures it.
pub const GOLDEN_TOLERANCE: f32 = 1e-4;

/// The largest difference between `got` and `want`, relative to the
/// output's scale: the largest |want| (at least 1 point). A model's output
/// is z · σ + μ with σ and μ in the hundreds of points, so float32 rounding
/// scales with them, not with a value that happens to be near zero. The
/// export (`train/forecast/export.py`) uses the same rule against
/// onnxruntime, at 1e-5.
pub fn golden_error(got: &[f32], want: &[f32]) -> f32 {
    let scale = want.iter().fold(1f32, |m, w| m.max(w.abs()));
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0f32, f32::max)
        / scale
}

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum ForecastError {
    /// The card is not valid JSON or lacks a field.
    #[error("model card: {0}")]
    Card(String),
    /// The card describes a model for other features or shapes.
    #[error("model card: `{field}` is {card}, this build expects {expected}")]
    CardMismatch {
        field: &'static str,
        card: String,
        expected: String,
    },
    /// The ONNX bytes could not be parsed or optimized.
    #[error("model: {0}")]
    Model(String),
    /// The model's input or output is not what its card says.
    #[error("model {what} is {found}, its card says {card}")]
    ModelMismatch {
        what: &'static str,
        found: String,
        card: String,
    },
    /// More rows than the model has windows.
    #[error("{rows} rows given, the model takes at most {max}")]
    TooManyRows { rows: usize, max: usize },
    /// A flat row buffer whose length is not a multiple of the row width.
    #[error("{len} values do not make whole rows of {width}")]
    RaggedRows { len: usize, width: usize },
    /// A gate input of the wrong length.
    #[error("{len} input values given, the gate takes {expected}")]
    InputLength { len: usize, expected: usize },
    /// A NaN or infinity in the input.
    #[error("row {row}, column {col} is not finite ({value})")]
    NonFinite { row: usize, col: usize, value: f32 },
    /// Running the model failed, or it returned something unexpected.
    #[error("running the model: {0}")]
    Run(String),
    /// A model or card file could not be read.
    #[error("{path}: {error}")]
    Read { path: String, error: String },
}

/// A graph's plan, with its input fixed to `input` (the batch one), optimized
/// once, and its output checked to be f32 of shape `want`; `card` is what
/// the card says of that output, for the error. Every model loads this way.
pub(crate) fn plan(
    graph: InferenceModel,
    input: &[usize],
    want: &[usize],
    card: String,
) -> Result<Arc<TypedRunnableModel>, ForecastError> {
    let graph = graph
        .with_input_fact(0, f32::fact(input).into())
        .map_err(model_err)?
        .into_optimized()
        .map_err(model_err)?;
    let out = graph.output_fact(0).map_err(model_err)?;
    let shape = out.shape.as_concrete().map(<[usize]>::to_vec);
    if out.datum_type != f32::datum_type() || shape.as_deref() != Some(want) {
        return Err(ForecastError::ModelMismatch {
            what: "output",
            found: format!("{out:?}"),
            card,
        });
    }
    graph.into_runnable().map_err(model_err)
}

fn model_err(e: impl fmt::Display) -> ForecastError {
    ForecastError::Model(format!("{e:#}"))
}

fn run_err(e: impl fmt::Display) -> ForecastError {
    ForecastError::Run(format!("{e:#}"))
}

/// The bytes of `NAME.onnx` and the text of its card `NAME.json` beside it.
#[cfg(not(target_arch = "wasm32"))]
fn read_model_and_card(onnx: &std::path::Path) -> Result<(Vec<u8>, String), ForecastError> {
    let read_err = |path: &std::path::Path, e: std::io::Error| ForecastError::Read {
        path: path.display().to_string(),
        error: e.to_string(),
    };
    let card_path = onnx.with_extension("json");
    let bytes = std::fs::read(onnx).map_err(|e| read_err(onnx, e))?;
    let card = std::fs::read_to_string(&card_path).map_err(|e| read_err(&card_path, e))?;
    Ok((bytes, card))
}

/// One forecasting model, parsed, checked against its card and optimized.
pub struct Forecaster {
    plan: Arc<TypedRunnableModel>,
    card: ModelCard,
    card_json: String,
}

impl fmt::Debug for Forecaster {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Forecaster")
            .field("card", &self.card)
            .finish_non_exhaustive()
    }
}

impl Forecaster {
    /// Loads a model from its ONNX bytes and its card's JSON text: parses
    /// and checks the card, checks the model's declared input against it,
    /// optimizes the graph once and checks the output shape.
    pub fn from_bytes(onnx: &[u8], card_json: &str) -> Result<Forecaster, ForecastError> {
        let card = ModelCard::parse(card_json)?;
        let model = tract_onnx::onnx()
            .model_for_read(&mut &onnx[..])
            .map_err(model_err)?;
        check_io(&model, &card)?;
        let out = format!("f32 {:?}", card.output.shape);
        let plan = plan(model, &[1, WINDOWS, N_FEATURES], &[1, WINDOWS], out)?;
        Ok(Forecaster {
            plan,
            card,
            card_json: card_json.to_string(),
        })
    }

    /// Reads `NAME.onnx` and its card `NAME.json` beside it (native front
    /// ends; the page fetches both and calls [`Forecaster::from_bytes`]).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_path(onnx: &std::path::Path) -> Result<Forecaster, ForecastError> {
        let (bytes, card) = read_model_and_card(onnx)?;
        Forecaster::from_bytes(&bytes, &card)
    }

    /// The model's forecast after each of `rows` (the window-end rows so
    /// far, oldest first, at most [`WINDOWS`]); later windows are zeros, and
    /// attention is causal, so they do not change the values returned.
    pub fn forecast(&self, rows: &[[f32; N_FEATURES]]) -> Result<Vec<f32>, ForecastError> {
        if rows.len() > WINDOWS {
            return Err(ForecastError::TooManyRows {
                rows: rows.len(),
                max: WINDOWS,
            });
        }
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        let mut input = vec![0f32; WINDOWS * N_FEATURES];
        for (r, row) in rows.iter().enumerate() {
            for (c, &value) in row.iter().enumerate() {
                if !value.is_finite() {
                    return Err(ForecastError::NonFinite {
                        row: r,
                        col: c,
                        value,
                    });
                }
            }
            input[r * N_FEATURES..(r + 1) * N_FEATURES].copy_from_slice(row);
        }
        let tensor = Tensor::from_shape(&[1, WINDOWS, N_FEATURES], &input).map_err(run_err)?;
        let outputs = self.plan.run(tvec!(tensor.into())).map_err(run_err)?;
        let out = outputs
            .first()
            .ok_or_else(|| ForecastError::Run("no output".to_string()))?;
        let view = out.to_plain_array_view::<f32>().map_err(run_err)?;
        let values: Vec<f32> = view.iter().copied().take(rows.len()).collect();
        if values.len() != rows.len() {
            return Err(ForecastError::Run(format!(
                "{} output values for {} rows",
                values.len(),
                rows.len()
            )));
        }
        Ok(values)
    }

    /// [`Forecaster::forecast`] on rows given as one flat row-major buffer
    /// (what the browser passes).
    pub fn forecast_flat(&self, flat: &[f32]) -> Result<Vec<f32>, ForecastError> {
        let (rows, rest) = flat.as_chunks::<N_FEATURES>();
        if !rest.is_empty() {
            return Err(ForecastError::RaggedRows {
                len: flat.len(),
                width: N_FEATURES,
            });
        }
        self.forecast(rows)
    }

    /// Half-width of the 95% band of the forecast after `window` (0-based):
    /// 1.96 × the card's validation RMSE there. Windows past the last take
    /// the last window's value.
    pub fn band(&self, window: usize) -> f32 {
        let std = &self.card.residual_std;
        Z95 * std[window.min(std.len() - 1)]
    }

    /// The parsed card.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// The card's text as given (with the fields the runtime does not read).
    pub fn card_json(&self) -> &str {
        &self.card_json
    }
}

/// The graph has one input and one output, named as its card says (every
/// model the crate loads: forecasters and the gate).
pub(crate) fn check_names(
    model: &InferenceModel,
    input: &str,
    output: &str,
) -> Result<(), ForecastError> {
    let inputs = model.input_outlets().map_err(model_err)?;
    let outputs = model.output_outlets().map_err(model_err)?;
    if inputs.len() != 1 || outputs.len() != 1 {
        return Err(ForecastError::ModelMismatch {
            what: "inputs and outputs",
            found: format!("{} inputs, {} outputs", inputs.len(), outputs.len()),
            card: "1 input, 1 output".to_string(),
        });
    }
    let name = &model.node(inputs[0].node).name;
    if name != input {
        return Err(ForecastError::ModelMismatch {
            what: "input name",
            found: format!("`{name}`"),
            card: format!("`{input}`"),
        });
    }
    let out_name = model
        .outlet_label(outputs[0])
        .unwrap_or(model.node(outputs[0].node).name.as_str());
    if out_name != output {
        return Err(ForecastError::ModelMismatch {
            what: "output name",
            found: format!("`{out_name}`"),
            card: format!("`{output}`"),
        });
    }
    Ok(())
}

/// The ONNX graph's one input and one output against the card, before
/// anything is overridden: names, element type and fixed shape.
fn check_io(model: &InferenceModel, card: &ModelCard) -> Result<(), ForecastError> {
    check_names(model, &card.input.name, &card.output.name)?;
    let fact = model.input_fact(0).map_err(model_err)?;
    let shape = fact.shape.as_concrete_finite().map_err(model_err)?;
    let dtype = fact.datum_type.concretize();
    if shape.as_deref() != Some(&card.input.shape[..]) || dtype != Some(f32::datum_type()) {
        return Err(ForecastError::ModelMismatch {
            what: "input",
            found: format!("{fact:?} (fixed shapes only)"),
            card: format!("f32 {:?}", card.input.shape),
        });
    }
    Ok(())
}
