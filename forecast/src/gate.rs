//! The advisor's learned gate (`static/models/advisor-gate.onnx`, trained by
//! `train/advisor/`): from a candidate intervention's input
//! ([`usar_core::advisor::gate_input`]: the features of the step, the
//! candidate's type, its receiver's role) to the expected change of the
//! final team score M1 if it is delivered.
//!
//! Its card (`NAME.json`, kind `"gate"`) names the 30 inputs in order; the
//! runtime refuses a card whose count, names or feature version differ from
//! what this build's core computes, so a model never reads inputs laid out
//! differently from the ones it was trained on.

use crate::card::{mismatch, read_card};
use crate::{ForecastError, check_names, model_err, plan, run_err};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;
use tract_onnx::tract_hir::internal::DimLike;
use usar_core::advisor::{GATE_INPUTS, Gate, gate_input_names};
use usar_core::features::FEATURES_VERSION;

/// The `kind` of a gate's card.
pub const GATE_KIND: &str = "gate";

/// One dimension of a tensor in a gate's card: a fixed size or a named,
/// free one (the batch).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CardDim {
    Fixed(usize),
    Named(String),
}

impl fmt::Display for CardDim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CardDim::Fixed(n) => write!(f, "{n}"),
            CardDim::Named(s) => write!(f, "{s:?}"),
        }
    }
}

pub(crate) fn shape_text(shape: &[CardDim]) -> String {
    let dims: Vec<String> = shape.iter().map(CardDim::to_string).collect();
    format!("[{}]", dims.join(", "))
}

/// A tensor of a card (the gate's and a teammate's).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CardTensor {
    pub name: String,
    pub shape: Vec<CardDim>,
}

/// The fields of a gate's card the runtime reads. The rest (data, metrics,
/// seed, versions of the tools) stays in the text [`GateModel::card_json`]
/// returns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GateCard {
    pub name: String,
    /// The model's own version.
    pub version: u32,
    /// Always [`GATE_KIND`].
    pub kind: String,
    #[serde(default)]
    pub architecture: String,
    pub features_version: u32,
    pub n_inputs: usize,
    pub input_names: Vec<String>,
    /// `x`, `[batch, 30]`.
    pub input: CardTensor,
    /// `gain`, `[batch]`.
    pub output: CardTensor,
    #[serde(default)]
    pub opset: Option<u32>,
}

impl GateCard {
    /// Parses a card; an error names the field that is missing or wrong.
    pub fn parse(json: &str) -> Result<GateCard, ForecastError> {
        let card: GateCard = read_card(json)?;
        card.check()?;
        Ok(card)
    }

    /// The card's promises against the inputs this build computes.
    fn check(&self) -> Result<(), ForecastError> {
        if self.kind != GATE_KIND {
            return mismatch("kind", format!("{:?}", self.kind), format!("{GATE_KIND:?}"));
        }
        if self.features_version != FEATURES_VERSION {
            return mismatch(
                "features_version",
                self.features_version.to_string(),
                FEATURES_VERSION.to_string(),
            );
        }
        if self.n_inputs != GATE_INPUTS {
            return mismatch(
                "n_inputs",
                self.n_inputs.to_string(),
                GATE_INPUTS.to_string(),
            );
        }
        let names = gate_input_names();
        if self.input_names.len() != names.len() {
            return mismatch(
                "input_names",
                format!("{} names", self.input_names.len()),
                format!("{} names", names.len()),
            );
        }
        if let Some(i) = (0..names.len()).find(|&i| self.input_names[i] != names[i]) {
            return mismatch(
                "input_names",
                format!("{:?} at position {i}", self.input_names[i]),
                format!("{:?}", names[i]),
            );
        }
        let input_ok = matches!(
            self.input.shape.as_slice(),
            [_, CardDim::Fixed(n)] if *n == GATE_INPUTS
        );
        if !input_ok {
            return mismatch(
                "input.shape",
                shape_text(&self.input.shape),
                format!("[batch, {GATE_INPUTS}]"),
            );
        }
        if self.output.shape.len() != 1 {
            return mismatch(
                "output.shape",
                shape_text(&self.output.shape),
                "[batch]".to_string(),
            );
        }
        Ok(())
    }
}

/// The gate's model, parsed, checked against its card and optimized for one
/// candidate at a time.
pub struct GateModel {
    plan: Arc<TypedRunnableModel>,
    card: GateCard,
    card_json: String,
}

impl fmt::Debug for GateModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GateModel")
            .field("card", &self.card)
            .finish_non_exhaustive()
    }
}

impl GateModel {
    /// Loads a gate from its ONNX bytes and its card's JSON text: parses and
    /// checks the card, checks the graph's declared input and output
    /// against it, fixes the batch to one candidate and optimizes once.
    pub fn from_bytes(model: &[u8], card_json: &str) -> Result<GateModel, ForecastError> {
        let card = GateCard::parse(card_json)?;
        let graph = onnx().model_for_read(&mut &model[..]).map_err(model_err)?;
        check_io(&graph, &card)?;
        let out = format!("f32 {}", shape_text(&card.output.shape));
        let plan = plan(graph, &[1, GATE_INPUTS], &[1], out)?;
        Ok(GateModel {
            plan,
            card,
            card_json: card_json.to_string(),
        })
    }

    /// Reads `NAME.onnx` and its card `NAME.json` beside it (native front
    /// ends; the page fetches both and calls [`GateModel::from_bytes`]).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_path(model_path: &std::path::Path) -> Result<GateModel, ForecastError> {
        let (bytes, card) = crate::read_model_and_card(model_path)?;
        GateModel::from_bytes(&bytes, &card)
    }

    /// The expected change of the final M1 (points) if the candidate whose
    /// input is `x` is delivered.
    pub fn expected_gain(&self, x: &[f32; GATE_INPUTS]) -> Result<f32, ForecastError> {
        if let Some(col) = x.iter().position(|v| !v.is_finite()) {
            return Err(ForecastError::NonFinite {
                row: 0,
                col,
                value: x[col],
            });
        }
        let tensor = Tensor::from_shape(&[1, GATE_INPUTS], &x[..]).map_err(run_err)?;
        let outputs = self.plan.run(tvec!(tensor.into())).map_err(run_err)?;
        let out = outputs
            .first()
            .ok_or_else(|| ForecastError::Run("no output".to_string()))?;
        let view = out.to_plain_array_view::<f32>().map_err(run_err)?;
        let values: Vec<f32> = view.iter().copied().collect();
        match values[..] {
            [g] if g.is_finite() => Ok(g),
            [g] => Err(ForecastError::Run(format!("the model returned {g}"))),
            _ => Err(ForecastError::Run(format!(
                "{} output values for one candidate",
                values.len()
            ))),
        }
    }

    /// [`GateModel::expected_gain`] of an input given as a slice (what the
    /// browser passes); a slice of any length but [`GATE_INPUTS`] is refused.
    pub fn expected_gain_flat(&self, x: &[f32]) -> Result<f32, ForecastError> {
        let x: &[f32; GATE_INPUTS] = x.try_into().map_err(|_| ForecastError::InputLength {
            len: x.len(),
            expected: GATE_INPUTS,
        })?;
        self.expected_gain(x)
    }

    /// The parsed card.
    pub fn card(&self) -> &GateCard {
        &self.card
    }

    /// The card's text as given.
    pub fn card_json(&self) -> &str {
        &self.card_json
    }
}

impl Gate for GateModel {
    fn expected_gain(&mut self, input: &[f32; GATE_INPUTS]) -> Result<f32, String> {
        GateModel::expected_gain(self, input).map_err(|e| e.to_string())
    }
}

/// The graph's one input and one output against the card, before the batch
/// is fixed: names, element type, rank and width.
fn check_io(model: &InferenceModel, card: &GateCard) -> Result<(), ForecastError> {
    check_names(model, &card.input.name, &card.output.name)?;
    let fact = model.input_fact(0).map_err(model_err)?;
    let rank = fact.shape.rank().concretize();
    let width = fact
        .shape
        .dim(1)
        .and_then(|d| d.concretize())
        .and_then(|d| d.to_usize().ok());
    let dtype = fact.datum_type.concretize();
    if rank != Some(2) || width != Some(GATE_INPUTS) || dtype != Some(f32::datum_type()) {
        return Err(ForecastError::ModelMismatch {
            what: "input",
            found: format!("{fact:?}"),
            card: format!("f32 {}", shape_text(&card.input.shape)),
        });
    }
    Ok(())
}
