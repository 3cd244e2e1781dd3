//! Learned teammates (`static/models/teammate-grid-top-left.onnx`, trained
//! by `train/il/`): one agent's dense grid observation in, one logit per
//! grid action out. [`PolicyModel`] implements
//! `usar_core::agents::learned::Policy`, which is how a `Trial`'s learned
//! seats use it; the core masks the logits and samples the action.
//!
//! Its card (`NAME.json`, kind `"grid-policy"`) says the grid the model was
//! trained on, the action names in output order and the environment config
//! it was trained in. The runtime refuses a card whose channels or actions
//! differ from this build's core, so a model never reads an observation
//! laid out differently from the one it learned from.

use crate::card::{mismatch, read_card};
use crate::gate::{CardDim, CardTensor, shape_text};
use crate::{ForecastError, check_names, model_err, plan, run_err};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;
use tract_onnx::tract_hir::internal::DimLike;
use usar_core::agents::learned::{N_ACTIONS, Policy};
use usar_core::grid::layout::CHANNELS;
use usar_core::grid::{Action, GridConfig};

/// The `kind` of a learned teammate's card.
pub const POLICY_KIND: &str = "grid-policy";

/// Where the policy was trained: the region's grid.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PolicyMap {
    pub mission: String,
    pub region: String,
    /// (rows, cols).
    pub grid: [usize; 2],
}

/// How the policy was trained; `config` is the environment's `GridConfig`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyTraining {
    pub config: GridConfig,
    #[serde(default)]
    pub kind: String,
    #[serde(default)]
    pub config_name: String,
}

/// The output tensor, with the action of each logit.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PolicyOutput {
    pub name: String,
    pub shape: Vec<CardDim>,
    pub actions: Vec<String>,
}

/// The fields of a teammate's card the runtime reads (the rest, metrics,
/// seeds and tool versions, stays in [`PolicyModel::card_json`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyCard {
    pub name: String,
    pub version: u32,
    /// Always [`POLICY_KIND`].
    pub kind: String,
    #[serde(default)]
    pub architecture: String,
    /// `obs`, `[batch, rows, cols, 6]`.
    pub input: CardTensor,
    /// `logits`, `[batch, 10]`.
    pub output: PolicyOutput,
    pub map: PolicyMap,
    pub training: PolicyTraining,
    #[serde(default)]
    pub opset: Option<u32>,
}

/// The serde names of [`Action::ALL`], the order of a policy's logits.
pub fn action_names() -> Vec<String> {
    Action::ALL.map(|a| a.name().to_string()).to_vec()
}

impl PolicyCard {
    /// Parses a card; an error names the field that is missing or wrong.
    pub fn parse(json: &str) -> Result<PolicyCard, ForecastError> {
        let card: PolicyCard = read_card(json)?;
        card.check()?;
        Ok(card)
    }

    /// (rows, cols) of the grid the model reads.
    pub fn grid(&self) -> (usize, usize) {
        (self.map.grid[0], self.map.grid[1])
    }

    /// The card's promises against what this build's core computes.
    fn check(&self) -> Result<(), ForecastError> {
        if self.kind != POLICY_KIND {
            return mismatch(
                "kind",
                format!("{:?}", self.kind),
                format!("{POLICY_KIND:?}"),
            );
        }
        let (rows, cols) = self.grid();
        let input_ok = matches!(
            self.input.shape.as_slice(),
            [_, CardDim::Fixed(r), CardDim::Fixed(c), CardDim::Fixed(ch)]
                if (*r, *c, *ch) == (rows, cols, CHANNELS)
        );
        if !input_ok {
            return mismatch(
                "input.shape",
                shape_text(&self.input.shape),
                format!("[batch, {rows}, {cols}, {CHANNELS}] (map.grid and the core's channels)"),
            );
        }
        let output_ok = matches!(
            self.output.shape.as_slice(),
            [_, CardDim::Fixed(n)] if *n == N_ACTIONS
        );
        if !output_ok {
            return mismatch(
                "output.shape",
                shape_text(&self.output.shape),
                format!("[batch, {N_ACTIONS}]"),
            );
        }
        let config = &self.training.config;
        if let Err(e) = config.validate() {
            return mismatch(
                "training.config",
                e.to_string(),
                "a valid GridConfig".into(),
            );
        }
        if let Err(e) =
            usar_core::catalog::Catalog::shared().scenario(&config.mission, &config.region)
        {
            return mismatch(
                "training.config",
                format!(
                    "mission {:?}, region {:?} ({e})",
                    config.mission, config.region
                ),
                "a mission and region of the catalog".into(),
            );
        }
        if (config.mission.as_str(), config.region.as_str())
            != (self.map.mission.as_str(), self.map.region.as_str())
        {
            return mismatch(
                "map",
                format!("{} {}", self.map.mission, self.map.region),
                format!("{} {} (training.config)", config.mission, config.region),
            );
        }
        let names = action_names();
        if self.output.actions != names {
            return mismatch(
                "output.actions",
                format!("{:?}", self.output.actions),
                format!("{names:?}"),
            );
        }
        Ok(())
    }
}

/// A learned teammate's model, parsed, checked against its card and
/// optimized for one agent at a time.
pub struct PolicyModel {
    plan: Arc<TypedRunnableModel>,
    card: PolicyCard,
    card_json: String,
}

impl fmt::Debug for PolicyModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PolicyModel")
            .field("name", &self.card.name)
            .field("grid", &self.card.grid())
            .finish_non_exhaustive()
    }
}

impl PolicyModel {
    /// Loads a teammate from its ONNX bytes and its card's JSON text: parses
    /// and checks the card, checks the graph's input and output against it,
    /// fixes the batch to one agent and optimizes once.
    pub fn from_bytes(model: &[u8], card_json: &str) -> Result<PolicyModel, ForecastError> {
        let card = PolicyCard::parse(card_json)?;
        let graph = onnx().model_for_read(&mut &model[..]).map_err(model_err)?;
        check_names(&graph, &card.input.name, &card.output.name)?;
        let (rows, cols) = card.grid();
        let fact = graph.input_fact(0).map_err(model_err)?;
        let dims: Vec<Option<usize>> = (1..4)
            .map(|k| {
                fact.shape
                    .dim(k)
                    .and_then(|d| d.concretize())
                    .and_then(|d| d.to_usize().ok())
            })
            .collect();
        let rank = fact.shape.rank().concretize();
        if rank != Some(4)
            || dims != [Some(rows), Some(cols), Some(CHANNELS)]
            || fact.datum_type.concretize() != Some(f32::datum_type())
        {
            return Err(ForecastError::ModelMismatch {
                what: "input",
                found: format!("{fact:?}"),
                card: format!("f32 {}", shape_text(&card.input.shape)),
            });
        }
        let out = format!("f32 {}", shape_text(&card.output.shape));
        let plan = plan(graph, &[1, rows, cols, CHANNELS], &[1, N_ACTIONS], out)?;
        Ok(PolicyModel {
            plan,
            card,
            card_json: card_json.to_string(),
        })
    }

    /// Reads `NAME.onnx` and its card `NAME.json` beside it.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_path(model_path: &std::path::Path) -> Result<PolicyModel, ForecastError> {
        let (bytes, card) = crate::read_model_and_card(model_path)?;
        PolicyModel::from_bytes(&bytes, &card)
    }

    /// The logits of one observation: rows × cols × 6 raw channel values.
    pub fn logits(&self, obs: &[f32]) -> Result<[f32; N_ACTIONS], ForecastError> {
        let (rows, cols) = self.card.grid();
        let expected = rows * cols * CHANNELS;
        if obs.len() != expected {
            return Err(ForecastError::InputLength {
                len: obs.len(),
                expected,
            });
        }
        if let Some(k) = obs.iter().position(|v| !v.is_finite()) {
            return Err(ForecastError::NonFinite {
                row: k / (cols * CHANNELS),
                col: k % (cols * CHANNELS),
                value: obs[k],
            });
        }
        let tensor = Tensor::from_shape(&[1, rows, cols, CHANNELS], obs).map_err(run_err)?;
        let outputs = self.plan.run(tvec!(tensor.into())).map_err(run_err)?;
        let out = outputs
            .first()
            .ok_or_else(|| ForecastError::Run("no output".to_string()))?;
        let view = out.to_plain_array_view::<f32>().map_err(run_err)?;
        let values: Vec<f32> = view.iter().copied().collect();
        let logits: [f32; N_ACTIONS] = values
            .as_slice()
            .try_into()
            .map_err(|_| ForecastError::Run(format!("{} logits for one agent", values.len())))?;
        if let Some(v) = logits.iter().find(|v| v.is_nan()) {
            return Err(ForecastError::Run(format!("the model returned {v}")));
        }
        Ok(logits)
    }

    /// The parsed card.
    pub fn card(&self) -> &PolicyCard {
        &self.card
    }

    /// The environment the policy was trained in (the mission a learned
    /// team plays).
    pub fn grid_config(&self) -> &GridConfig {
        &self.card.training.config
    }

    /// The card's text as given.
    pub fn card_json(&self) -> &str {
        &self.card_json
    }
}

impl Policy for PolicyModel {
    fn grid(&self) -> (usize, usize) {
        self.card.grid()
    }

    fn logits(&self, obs: &[f32]) -> Result<[f32; N_ACTIONS], String> {
        PolicyModel::logits(self, obs).map_err(|e| e.to_string())
    }
}
