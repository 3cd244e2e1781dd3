//! tract against PyTorch: every model's golden output reproduced to 1e-4 of its scale
//! (the fixture of `tests/fixtures/`, made by `make_fixture.py`, and every
//! shipped model of `static/models/`), natively and in headless Chromium;
//! and the errors a malformed model, card or input gives.

use serde::Deserialize;
use usar_forecast::{
    ForecastError, Forecaster, GOLDEN_TOLERANCE, N_FEATURES, WINDOWS, golden_error,
};

include!(concat!(env!("OUT_DIR"), "/shipped_models.rs"));

const FIXTURE_ONNX: &[u8] = include_bytes!("../fixtures/fixture.onnx");
const FIXTURE_CARD: &str = include_str!("../fixtures/fixture.json");
const FIXTURE_GOLDEN: &str = include_str!("../fixtures/fixture.golden.json");

#[derive(Deserialize)]
struct Golden {
    input: Vec<f32>,
    output: Vec<f32>,
}

fn golden(text: &str) -> Golden {
    let g: Golden = serde_json::from_str(text).unwrap();
    assert_eq!(g.input.len(), WINDOWS * N_FEATURES);
    assert_eq!(g.output.len(), WINDOWS);
    g
}

fn rows(flat: &[f32]) -> Vec<[f32; N_FEATURES]> {
    flat.chunks_exact(N_FEATURES)
        .map(|c| c.try_into().unwrap())
        .collect()
}

/// Asserts `got` is `want` to [`GOLDEN_TOLERANCE`] of the output's scale.
fn assert_close(name: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{name}: lengths");
    let error = golden_error(got, want);
    assert!(
        error <= GOLDEN_TOLERANCE,
        "{name}: tract differs from PyTorch by {error:.2e} of the output's scale\n tract {got:?}\n torch {want:?}"
    );
}

/// The golden input whole, and its non-zero prefix alone (the model pads
/// with zeros itself, and attention is causal, so the prefix's outputs are
/// the same).
fn check_golden(name: &str, onnx: &[u8], card: &str, golden_text: &str) {
    let f = Forecaster::from_bytes(onnx, card).unwrap_or_else(|e| panic!("{name}: {e}"));
    let g = golden(golden_text);
    let all = rows(&g.input);
    assert_close(name, &f.forecast(&all).unwrap(), &g.output);
    let used = all
        .iter()
        .rposition(|r| r.iter().any(|&v| v != 0.0))
        .map_or(0, |i| i + 1);
    assert_close(name, &f.forecast(&all[..used]).unwrap(), &g.output[..used]);
    assert_close(name, &f.forecast_flat(&g.input).unwrap(), &g.output);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn fixture_matches_pytorch() {
    check_golden("fixture", FIXTURE_ONNX, FIXTURE_CARD, FIXTURE_GOLDEN);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn shipped_models_match_pytorch() {
    // The page reads both; an empty list would test nothing.
    let names: Vec<&str> = SHIPPED_MODELS.iter().map(|m| m.0).collect();
    assert_eq!(names, ["forecast-long", "forecast-short"]);
    for (name, onnx, card, golden) in SHIPPED_MODELS {
        check_golden(name, onnx, card, golden);
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn forecast_is_causal_and_one_value_per_row() {
    let f = Forecaster::from_bytes(FIXTURE_ONNX, FIXTURE_CARD).unwrap();
    let all = rows(&golden(FIXTURE_GOLDEN).input);
    let full = f.forecast(&all).unwrap();
    for k in [1, 5, 20] {
        let part = f.forecast(&all[..k]).unwrap();
        assert_eq!(part.len(), k);
        assert_close("prefix", &part, &full[..k]);
    }
    assert!(f.forecast(&[]).unwrap().is_empty());
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn band_is_the_cards_residual_times_1_96() {
    let f = Forecaster::from_bytes(FIXTURE_ONNX, FIXTURE_CARD).unwrap();
    let std = &f.card().residual_std;
    assert_eq!(f.band(0), 1.96 * std[0]);
    assert_eq!(f.band(37), 1.96 * std[37]);
    // Past the last window: the last window's band, not a panic.
    assert_eq!(f.band(1000), 1.96 * std[WINDOWS - 1]);
}

fn load_err(onnx: &[u8], card: &str) -> ForecastError {
    Forecaster::from_bytes(onnx, card).expect_err("loading should fail")
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn malformed_models_are_errors() {
    for (what, bytes) in [
        ("truncated", &FIXTURE_ONNX[..FIXTURE_ONNX.len() / 2]),
        ("cut short", &FIXTURE_ONNX[..FIXTURE_ONNX.len() - 7]),
        ("empty", &[][..]),
        ("not onnx", &b"this is not a model"[..]),
    ] {
        let e = load_err(bytes, FIXTURE_CARD);
        assert!(matches!(e, ForecastError::Model(_)), "{what}: {e}");
    }
}

/// The fixture's card with one field replaced.
fn card_with(field: &str, value: serde_json::Value) -> String {
    let mut card: serde_json::Value = serde_json::from_str(FIXTURE_CARD).unwrap();
    let mut target = &mut card;
    let mut parts = field.split('.').peekable();
    while let Some(p) = parts.next() {
        if parts.peek().is_none() {
            target[p] = value;
            break;
        }
        target = &mut target[p];
    }
    card.to_string()
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn cards_that_do_not_fit_are_errors() {
    use serde_json::json;
    let cases = [
        ("n_features", json!(17), "n_features"),
        ("windows", json!(60), "windows"),
        ("features_version", json!(2), "features_version"),
        ("window_steps", json!(20), "window_steps"),
        ("input.shape", json!([1, 90, 17]), "input.shape"),
        ("output.shape", json!([1, 1]), "output.shape"),
        ("residual_std", json!([1.0, 2.0]), "residual_std"),
    ];
    for (field, value, named) in cases {
        let e = load_err(FIXTURE_ONNX, &card_with(field, value));
        assert!(
            matches!(&e, ForecastError::CardMismatch { field, .. } if *field == named),
            "{named}: {e}"
        );
    }
    // A card that matches the features but not the model: names.
    let e = load_err(FIXTURE_ONNX, &card_with("input.name", json!("x")));
    assert!(matches!(e, ForecastError::ModelMismatch { .. }), "{e}");
    let e = load_err(FIXTURE_ONNX, &card_with("output.name", json!("y")));
    assert!(matches!(e, ForecastError::ModelMismatch { .. }), "{e}");
    // Not a card at all, and a field of the wrong type: the error names it.
    let e = load_err(FIXTURE_ONNX, "{");
    assert!(matches!(e, ForecastError::Card(_)), "{e}");
    let e = load_err(FIXTURE_ONNX, &card_with("kind", json!("medium")));
    assert!(e.to_string().contains("kind"), "{e}");
    let e = load_err(FIXTURE_ONNX, &card_with("residual_std", json!("wide")));
    assert!(e.to_string().contains("residual_std"), "{e}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn bad_inputs_are_errors() {
    let f = Forecaster::from_bytes(FIXTURE_ONNX, FIXTURE_CARD).unwrap();
    let too_many = vec![[0f32; N_FEATURES]; WINDOWS + 1];
    assert!(matches!(
        f.forecast(&too_many),
        Err(ForecastError::TooManyRows { rows: 91, max: 90 })
    ));
    let mut nan = vec![[1f32; N_FEATURES]; 3];
    nan[2][7] = f32::NAN;
    assert!(matches!(
        f.forecast(&nan),
        Err(ForecastError::NonFinite { row: 2, col: 7, .. })
    ));
    assert!(matches!(
        f.forecast_flat(&[0.0; N_FEATURES + 1]),
        Err(ForecastError::RaggedRows { len: 19, .. })
    ));
}

/// `static/models/index.json`, which the page reads before fetching a model,
/// lists exactly the shipped `.onnx` files.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn the_page_s_model_list_names_every_shipped_model() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../static/models");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("index.json")).unwrap()).unwrap();
    let mut listed: Vec<String> = index["models"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap().to_string())
        .collect();
    let mut onnx: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".onnx").map(str::to_string)
        })
        .collect();
    listed.sort();
    onnx.sort();
    assert_eq!(listed, onnx);
}
