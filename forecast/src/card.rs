//! The model card (`NAME.json` beside `NAME.onnx`): what the runtime needs
//! from it, checked against the feature constants before a model is used.

use crate::{FEATURES_VERSION, ForecastError, N_FEATURES, WINDOW_STEPS, WINDOWS};
use serde::{Deserialize, Serialize};

/// Which target a model forecasts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// The final M1 of the mission, after each window.
    Long,
    /// M1 60 s after each window.
    Short,
}

/// A named tensor of fixed shape, as the card describes the model's input
/// and output.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TensorSpec {
    pub name: String,
    pub shape: Vec<usize>,
}

/// The fields of a model card the runtime reads. Other fields (metrics,
/// data, seed, versions) are kept in the card's text, which
/// [`crate::Forecaster::card_json`] returns whole.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    pub name: String,
    pub kind: Kind,
    #[serde(default)]
    pub architecture: String,
    pub features_version: u32,
    pub window_steps: u32,
    pub windows: usize,
    pub n_features: usize,
    pub input: TensorSpec,
    pub output: TensorSpec,
    /// Validation RMSE of the output at each window (one per window).
    pub residual_std: Vec<f32>,
    #[serde(default)]
    pub opset: Option<u32>,
}

/// Reads a card's JSON; an error names the field that is missing or wrong.
pub(crate) fn read_card<T: serde::de::DeserializeOwned>(json: &str) -> Result<T, ForecastError> {
    let de = &mut serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(de)
        .map_err(|e| ForecastError::Card(format!("at `{}`: {}", e.path(), e.inner())))
}

/// A card that promises `card` for `field` where this build has `expected`.
pub(crate) fn mismatch<T>(
    field: &'static str,
    card: String,
    expected: String,
) -> Result<T, ForecastError> {
    Err(ForecastError::CardMismatch {
        field,
        card,
        expected,
    })
}

impl ModelCard {
    /// Parses a card; an error names the field that is missing or wrong.
    pub fn parse(json: &str) -> Result<ModelCard, ForecastError> {
        let card: ModelCard = read_card(json)?;
        card.check()?;
        Ok(card)
    }

    /// The card's promises against the features this build computes.
    fn check(&self) -> Result<(), ForecastError> {
        if self.features_version != FEATURES_VERSION {
            return mismatch(
                "features_version",
                self.features_version.to_string(),
                FEATURES_VERSION.to_string(),
            );
        }
        if self.n_features != N_FEATURES {
            return mismatch(
                "n_features",
                self.n_features.to_string(),
                N_FEATURES.to_string(),
            );
        }
        if self.windows != WINDOWS {
            return mismatch("windows", self.windows.to_string(), WINDOWS.to_string());
        }
        if self.window_steps != WINDOW_STEPS {
            return mismatch(
                "window_steps",
                self.window_steps.to_string(),
                WINDOW_STEPS.to_string(),
            );
        }
        let input = [1, WINDOWS, N_FEATURES];
        if self.input.shape != input {
            return mismatch(
                "input.shape",
                format!("{:?}", self.input.shape),
                format!("{input:?}"),
            );
        }
        let output = [1, WINDOWS];
        if self.output.shape != output {
            return mismatch(
                "output.shape",
                format!("{:?}", self.output.shape),
                format!("{output:?}"),
            );
        }
        if self.residual_std.len() != WINDOWS {
            return mismatch(
                "residual_std",
                format!("{} values", self.residual_std.len()),
                format!("{WINDOWS} values"),
            );
        }
        if let Some(i) = self
            .residual_std
            .iter()
            .position(|s| !s.is_finite() || *s < 0.0)
        {
            return mismatch(
                "residual_std",
                format!("{} at window {i}", self.residual_std[i]),
                "finite, non-negative values".to_string(),
            );
        }
        Ok(())
    }
}
